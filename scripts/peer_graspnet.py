#!/usr/bin/env python3
"""Compare gtpfa's point-cloud rules with the GraspNet tools on identical inputs.

Run through scripts/bench-peer.sh, which sets up the venv and builds our example binary.

For each size it generates (seeded) a depth-camera-like scene (a box on a table next to a
cylinder), grasps around the box, writes them to .npy files and then:

* calls graspnetAPI's own ``collision_detection`` (imported from the installed package) and our
  ``pointcloud_check --rule eval`` on the same points, grasps, rotation matrices and crop box, and
  reports timings, the speed ratio and the agreement of every decision (collision_mask, empty_mask
  and the box-only collision);
* times our model-free detector (graspnet-baseline's rule; graspnet-baseline is not a package on
  any registry we can reach, so it has no peer run here);
* checks our voxel downsampling against open3d's ``voxel_down_sample`` (same set of points);
* runs the real CLI, ``gtpfa check --points`` (``--gtpfa``), on the same scene written as ``.npy``,
  as binary ``.pcd`` (with an extra ``rgb`` field and NaN points, which must be dropped) and as
  binary ``.ply``, with the grasps as a GraspGroup ``.npy`` and graspnetAPI's crop (``--crop`` the
  object's model points), and compares every decision of its JSON report with graspnetAPI's
  ``collision_detection``: on the GraspGroup matrices as written, and on the matrices rebuilt from
  the quaternions the CLI reports (bit-identical to the ones it used). The same grasps are also
  written as Contact-GraspNet predictions (an ``np.savez`` of dicts of 4x4 poses, scores and
  contact points) and must come back, through the CLI, with the same centres and axes and
  graspnetAPI's decisions for the grasps the CLI reports; ``--rule model-free`` through the CLI
  must match the example binary's model-free detector on the reported grasps.

Inputs are float64 on the peer side (our rules compute in float64 from float32 inputs). The
rotation matrices are built from each grasp's float32 quaternion with the same arithmetic as
``gtpfa::pointcloud::GraspFrame`` so both sides see bit-identical matrices.

Exit status 1 when any decision or downsampled point differs.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def box_surface(rng, n, size, centre):
    """n points uniformly on the surface of an axis-aligned box."""
    sx, sy, sz = size
    areas = np.array([sy * sz, sy * sz, sx * sz, sx * sz, sx * sy, sx * sy])
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = (rng.random((n, 3)) - 0.5) * np.array(size)
    axis = face // 2
    sign = np.where(face % 2 == 0, -1.0, 1.0)
    p[np.arange(n), axis] = sign * np.array(size)[axis] / 2
    return p + np.array(centre)


def cylinder_surface(rng, n, radius, height, centre):
    theta = rng.random(n) * 2 * np.pi
    z = rng.random(n) * height
    return np.stack([np.cos(theta) * radius, np.sin(theta) * radius, z], axis=1) + np.array(centre)


BOX_SIZE = (0.10, 0.08, 0.12)
BOX_CENTRE = (0.0, 0.0, 0.06)


def make_scene(rng, n):
    """Scene points (float32) and the target box's model points (float32)."""
    n_box, n_cyl = int(n * 0.65), int(n * 0.15)
    n_table = n - n_box - n_cyl
    box = box_surface(rng, n_box, BOX_SIZE, BOX_CENTRE)
    cyl = cylinder_surface(rng, n_cyl, 0.03, 0.10, (0.11, 0.06, 0.0))
    table = np.stack([rng.uniform(-0.25, 0.25, n_table), rng.uniform(-0.25, 0.25, n_table), np.zeros(n_table)], axis=1)
    scene = np.concatenate([box, cyl, table]) + rng.normal(0.0, 0.0005, (n, 3))
    model = box_surface(rng, 4000, BOX_SIZE, BOX_CENTRE)
    return scene.astype(np.float32), model.astype(np.float32)


def frames_to_quat(x, y, z):
    """Unit quaternions (x, y, z, w) of rotation matrices with columns x, y, z."""
    from scipy.spatial.transform import Rotation

    m = np.stack([x, y, z], axis=2)
    return Rotation.from_matrix(m).as_quat()


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def make_grasps(rng, model, m):
    """(m, 10) float32: quaternion xyzw (gtpfa frame: z approach, y closing), t, width, depth, height."""
    n_top = m // 3
    n_rest = m - n_top
    # Top-down across the box's 8 cm side, some of them clean grasps.
    yaw = rng.normal(0.0, 0.15, n_top)
    approach_top = np.tile([0.0, 0.0, -1.0], (n_top, 1))
    closing_top = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros(n_top)], axis=1)
    centre_top = np.stack(
        [rng.uniform(-0.04, 0.04, n_top), rng.uniform(-0.01, 0.01, n_top), rng.uniform(0.095, 0.125, n_top)], axis=1
    )
    width_top = rng.uniform(0.075, 0.1, n_top)
    # Around the box: approach towards its centre (perturbed) or random, from a surface point.
    anchor = model[rng.integers(0, len(model), n_rest)].astype(np.float64)
    towards = unit(np.array(BOX_CENTRE) - anchor + rng.normal(0.0, 0.03, (n_rest, 3)))
    random_dir = unit(rng.normal(size=(n_rest, 3)))
    approach_rest = np.where((np.arange(n_rest) % 2 == 0)[:, None], towards, random_dir)
    centre_rest = anchor + approach_rest * rng.uniform(-0.01, 0.03, (n_rest, 1))
    width_rest = rng.uniform(0.01, 0.1, n_rest)
    approach = np.concatenate([approach_top, approach_rest])
    helper = unit(rng.normal(size=(m, 3)))
    closing_rest = unit(np.cross(approach[n_top:], helper[n_top:]))
    closing = np.concatenate([closing_top, closing_rest])
    binormal = np.cross(closing, approach)
    quat = frames_to_quat(binormal, closing, approach)
    centre = np.concatenate([centre_top, centre_rest])
    width = np.concatenate([width_top, width_rest])
    depth = rng.choice([0.01, 0.02, 0.03, 0.04], m)
    height = np.full(m, 0.02)
    return np.concatenate([quat, centre, width[:, None], depth[:, None], height[:, None]], axis=1).astype(np.float32)


def graspnet_rotations(quat_f32):
    """GraspNet rotation matrices (columns approach, closing, height) from float32 quaternions,
    with exactly the arithmetic of gtpfa's GraspFrame::from_grasp, in float64."""
    q = quat_f32.astype(np.float64)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    x2, y2, z2 = x + x, y + y, z + z
    xx, xy, xz = x * x2, x * y2, x * z2
    yy, yz, zz = y * y2, y * z2, z * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    col_x = np.stack([1.0 - (yy + zz), xy + wz, xz - wy], axis=1)
    col_y = np.stack([xy - wz, 1.0 - (xx + zz), yz + wx], axis=1)
    col_z = np.stack([xz + wy, yz - wx, 1.0 - (xx + yy)], axis=1)
    r = np.empty((len(q), 3, 3))
    r[:, :, 0] = col_z  # GraspNet x = our approach z
    r[:, :, 1] = col_y  # GraspNet y = our closing y
    r[:, :, 2] = -col_x  # GraspNet z = our -x
    return r


def graspnet_array(grasps_f32):
    """graspnetAPI's (M, 17) grasp array in float64: score, width, height, depth, R, t, object id."""
    m = len(grasps_f32)
    g = grasps_f32.astype(np.float64)
    out = np.zeros((m, 17))
    out[:, 0] = 1.0
    out[:, 1] = g[:, 7]
    out[:, 2] = g[:, 9]
    out[:, 3] = g[:, 8]
    out[:, 4:13] = graspnet_rotations(grasps_f32).reshape(m, 9)
    out[:, 13:16] = g[:, 4:7]
    return out


def peer_eval(scene, model, garr, chunk, empty_thresh=10):
    """graspnetAPI collision_detection in grasp chunks (it is per grasp; chunks bound its memory)."""
    from graspnetAPI.utils.eval_utils import collision_detection

    scene64 = scene.astype(np.float64)
    model64 = model.astype(np.float64)
    coll, empty = [], []
    t0 = time.perf_counter()
    for s in range(0, len(garr), chunk):
        c, e = collision_detection(
            [garr[s : s + chunk]], [model64], [None], [np.eye(4)], scene64, outlier=0.05, empty_thresh=empty_thresh
        )
        coll.append(np.asarray(c[0], dtype=bool))
        empty.append(np.asarray(e[0], dtype=bool))
    return np.concatenate(coll), np.concatenate(empty), time.perf_counter() - t0


def run_ours(binary, args):
    out = subprocess.run([binary, *args], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def sorted_rows(a):
    return a[np.lexsort(a.T[::-1])]


def compare_voxel(binary, tmp, points_path, scene, voxel):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(scene.astype(np.float64))
    t0 = time.perf_counter()
    theirs = np.asarray(cloud.voxel_down_sample(voxel).points)
    t_peer = time.perf_counter() - t0
    out = os.path.join(tmp, "voxel.npy")
    info = run_ours(binary, ["--rule", "voxel", "--points", points_path, "--out", out, "--voxel", str(voxel)])
    ours = np.load(out)
    same_count = len(ours) == len(theirs)
    diff = float(np.abs(sorted_rows(ours) - sorted_rows(theirs)).max()) if same_count and len(ours) else float("nan")
    ok = same_count and diff <= 1e-12
    return ok, dict(points=len(scene), voxel=voxel, ours=len(ours), open3d=len(theirs), max_abs_diff=diff,
                    ours_s=info["build_s"], open3d_s=t_peer)


def write_pcd_binary(path, pts):
    """PCL binary PCD with fields x y z rgb (rgb a packed uint32, ignored by gtpfa)."""
    n = len(pts)
    rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    rec["rgb"] = 0x00808080
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\n"
        f"TYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(rec.tobytes())


def write_ply_binary(path, pts):
    """Binary little-endian PLY with one vertex element (x y z float)."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment gtpfa peer check\n"
        f"element vertex {len(pts)}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.ascontiguousarray(pts, dtype="<f4").tobytes())


CGN_BASELINE = 0.1034  # Contact-GraspNet: gripper base to the pad line along the approach (m)


def write_contact_graspnet(path, grasps_f32):
    """The grasps as Contact-GraspNet saves predictions: dicts keyed by a numpy-integer segment
    id of (K, 4, 4) poses (x closing, z approach, origin CGN_BASELINE behind the centre), scores
    and contact points (the contact at centre - width/2 along x)."""
    g = grasps_f32.astype(np.float64)
    rot = graspnet_rotations(grasps_f32)  # columns approach, closing, -binormal
    approach, closing = rot[:, :, 0], rot[:, :, 1]
    centre, width = g[:, 4:7], g[:, 7]
    poses = np.tile(np.eye(4), (len(g), 1, 1))
    poses[:, :3, 0] = closing
    poses[:, :3, 1] = np.cross(approach, closing)
    poses[:, :3, 2] = approach
    poses[:, :3, 3] = centre - CGN_BASELINE * approach
    contacts = centre - width[:, None] / 2 * closing
    key = np.uint8(1)
    np.savez(path, pred_grasps_cam={key: poses}, scores={key: np.linspace(1.0, 0.0, len(g))},
             contact_pts={key: contacts})


def run_cli(gtpfa, points, cands, report, extra):
    cmd = [gtpfa, "check", "--points", points, "--candidates", cands, "--out", report, *extra]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"gtpfa check --points failed ({out.returncode}):\n{' '.join(cmd)}\n{out.stderr}")
    with open(report) as f:
        rep = json.load(f)
    rows = rep["candidates"]
    coll = np.array(["collision_points" in r["reasons"] for r in rows])
    empty = np.array(["empty" in r["reasons"] for r in rows])
    return rep, coll, empty, out.stderr


def reported_grasps(rep):
    """(m, 10) float32 in the example binary's layout from the CLI report's grasps."""
    return np.array([[*r["grasp"]["rotation_xyzw"], *r["grasp"]["translation"], r["grasp"]["width"],
                      r["grasp"]["depth"], r["grasp"]["height"]] for r in rep["candidates"]], dtype=np.float32)


def cli_checks(gtpfa, binary, tmp, tag, scene, model, grasps, chunk, peer_coll, peer_empty):
    """Runs gtpfa check --points on every format and compares with graspnetAPI."""
    rng = np.random.default_rng(len(scene))
    paths = {fmt: os.path.join(tmp, f"scene_{tag}.{fmt}") for fmt in ("npy", "pcd", "ply")}
    np.save(paths["npy"], scene)
    # NaN points (missing depth pixels) spread through the PCD: gtpfa must drop and count them.
    n_nan = 37
    with_nan = np.insert(scene, rng.integers(0, len(scene), n_nan), np.nan, axis=0)
    write_pcd_binary(paths["pcd"], with_nan)
    write_ply_binary(paths["ply"], scene)
    model_path = os.path.join(tmp, f"model_{tag}.npy")
    np.save(model_path, model)
    garr = graspnet_array(grasps)
    gg_path = os.path.join(tmp, f"graspgroup_{tag}.npy")
    np.save(gg_path, garr)
    report = os.path.join(tmp, f"report_{tag}.json")
    res = {}
    exact_grasps = None
    for fmt, path in paths.items():
        rep, coll, empty, err = run_cli(gtpfa, path, gg_path, report, ["--crop", model_path])
        if fmt == "pcd" and f"{n_nan} of {len(with_nan)} points" not in err:
            raise SystemExit(f"gtpfa did not report the {n_nan} NaN points of the .pcd:\n{err}")
        if exact_grasps is None:
            exact_grasps = reported_grasps(rep)
            # graspnetAPI on the matrices rebuilt from the reported quaternions (what gtpfa used).
            ex_coll, ex_empty, _ = peer_eval(scene, model, graspnet_array(exact_grasps), chunk)
        res[fmt] = dict(
            dropped=rep["points"]["dropped_non_finite"],
            mismatch_file_matrices=int(((coll | empty) != peer_coll).sum() + (empty != peer_empty).sum()),
            mismatch_reported_matrices=int(((coll | empty) != ex_coll).sum() + (empty != ex_empty).sum()),
        )
    # Contact-GraspNet predictions of the same grasps.
    npz_path = os.path.join(tmp, f"cgn_{tag}.npz")
    write_contact_graspnet(npz_path, grasps)
    rep, coll, empty, _ = run_cli(gtpfa, paths["npy"], npz_path, report, ["--crop", model_path])
    back = reported_grasps(rep)
    centre_err = float(np.abs(back[:, 4:7] - grasps[:, 4:7]).max())
    rot_err = float(np.abs(graspnet_rotations(back)[:, :, :2] - graspnet_rotations(grasps)[:, :, :2]).max())
    # Widths come back as min(w + 0.005, 0.08) (Contact-GraspNet's opening rule).
    width_err = float(np.abs(back[:, 7] - np.minimum(grasps[:, 7].astype(np.float64) + 0.005, 0.08)).max())
    c_coll, c_empty, _ = peer_eval(scene, model, graspnet_array(back), chunk)
    res["contact_graspnet_npz"] = dict(
        centre_max_err=centre_err, axes_max_err=rot_err, width_max_err=width_err,
        mismatch_reported_matrices=int(((coll | empty) != c_coll).sum() + (empty != c_empty).sum()),
    )
    conversion_ok = centre_err < 1e-5 and rot_err < 1e-5 and width_err < 1e-6
    # Model-free through the CLI against the example binary on the same (reported) grasps.
    rep, coll, empty, _ = run_cli(gtpfa, paths["npy"], gg_path, report, ["--rule", "model-free", "--voxel", "0.005"])
    g_path = os.path.join(tmp, f"reported_{tag}.npy")
    np.save(g_path, reported_grasps(rep))
    out_mf = os.path.join(tmp, f"mf_cli_{tag}.npy")
    run_ours(binary, ["--rule", "model-free", "--points", paths["npy"], "--grasps", g_path, "--out", out_mf])
    mf = np.load(out_mf)
    res["model_free_vs_library"] = int(((mf[:, 0] > 0.5) != coll).sum() + ((mf[:, 1] > 0.5) != empty).sum())
    ok = conversion_ok and res["model_free_vs_library"] == 0 and all(
        v["mismatch_reported_matrices"] == 0 and v.get("mismatch_file_matrices", 0) == 0
        for k, v in res.items() if isinstance(v, dict)
    )
    return ok, res


def run_size(binary, tmp, n_points, n_grasps, seed, chunk, quick, repeat, gtpfa=None):
    rng = np.random.default_rng(seed)
    scene, model = make_scene(rng, n_points)
    grasps = make_grasps(rng, model, n_grasps)
    crop = np.stack([model.astype(np.float64).min(0) - 0.05, model.astype(np.float64).max(0) + 0.05])
    tag = f"{n_points}x{n_grasps}"
    pts_path = os.path.join(tmp, f"points_{tag}.npy")
    g_path = os.path.join(tmp, f"grasps_{tag}.npy")
    c_path = os.path.join(tmp, f"crop_{tag}.npy")
    np.save(pts_path, scene)
    np.save(g_path, grasps)
    np.save(c_path, crop)

    # graspnetAPI evaluation rule: peer.
    garr = graspnet_array(grasps)
    peer_coll, peer_empty, t_peer = peer_eval(scene, model, garr, chunk)
    # Box-only collision for the empty grasps (the first call folds empty into collision_mask).
    box_only = peer_coll.copy()
    idx = np.flatnonzero(peer_empty)
    if len(idx):
        c2, e2, _ = peer_eval(scene, model, garr[idx], chunk, empty_thresh=0)
        assert not e2.any()
        box_only[idx] = c2

    out_eval = os.path.join(tmp, f"eval_{tag}.npy")
    info = run_ours(binary, ["--rule", "eval", "--points", pts_path, "--grasps", g_path, "--crop", c_path,
                             "--out", out_eval, "--repeat", str(repeat)])
    ours = np.load(out_eval)
    o_coll, o_empty = ours[:, 0] > 0.5, ours[:, 1] > 0.5
    mismatch = dict(
        collision_mask=int(((o_coll | o_empty) != peer_coll).sum()),
        empty_mask=int((o_empty != peer_empty).sum()),
        box_collision=int((o_coll != box_only).sum()),
    )
    ours_s = info["build_s"] + info["check_s"]
    res = dict(
        size=tag,
        grasps_rejected=int(peer_coll.sum()),
        grasps_empty=int(peer_empty.sum()),
        grasps_box_collision=int(box_only.sum()),
        grasps_pass=int((~peer_coll).sum()),
        mismatches=mismatch,
        agree=all(v == 0 for v in mismatch.values()),
    )
    if not quick:
        res.update(peer_s=t_peer, peer_chunk=chunk, ours_index_s=info["build_s"], ours_check_s=info["check_s"],
                   ours_total_s=ours_s, speedup=t_peer / ours_s)

    # Model-free rule: ours only (no installable peer).
    out_mf = os.path.join(tmp, f"mf_{tag}.npy")
    info_mf = run_ours(binary, ["--rule", "model-free", "--points", pts_path, "--grasps", g_path, "--out", out_mf,
                                "--repeat", str(repeat)])
    mf = np.load(out_mf)
    res["model_free"] = dict(collision=int((mf[:, 0] > 0.5).sum()), empty=int((mf[:, 1] > 0.5).sum()))
    if not quick:
        res["model_free"].update(downsample_index_s=info_mf["build_s"], detect_s=info_mf["check_s"])

    vox_ok, vox = compare_voxel(binary, tmp, pts_path, scene, 0.005)
    if quick:
        vox.pop("ours_s")
        vox.pop("open3d_s")
    res["voxel_downsample"] = vox
    res["voxel_agree"] = vox_ok
    if gtpfa:
        cli_ok, cli = cli_checks(gtpfa, binary, tmp, tag, scene, model, grasps, chunk, peer_coll, peer_empty)
        res["cli"] = cli
        res["cli_agree"] = cli_ok
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ours", required=True, help="path of the pointcloud_check example binary")
    ap.add_argument("--gtpfa", default=None, help="path of the gtpfa binary: also check gtpfa check --points")
    ap.add_argument("--quick", action="store_true", help="small sizes, agreement only")
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument("--chunk", type=int, default=250, help="grasps per graspnetAPI call (bounds its memory)")
    ap.add_argument("--sizes", default=None, help="comma list of POINTSxGRASPS, e.g. 20000x1000")
    ap.add_argument("--repeat", type=int, default=3, help="runs of ours; the best time is kept")
    args = ap.parse_args()
    if args.sizes:
        sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    elif args.quick:
        sizes = [(3000, 300), (6000, 200)]
    else:
        sizes = [(20000, 1000), (100000, 10000)]
    ok = True
    with tempfile.TemporaryDirectory(prefix="gtpfa-peer-") as tmp:
        for i, (n, m) in enumerate(sizes):
            res = run_size(args.ours, tmp, n, m, args.seed + i, args.chunk, args.quick, 1 if args.quick else args.repeat,
                           args.gtpfa)
            ok &= res["agree"] and res["voxel_agree"] and res.get("cli_agree", True)
            print(json.dumps(res, indent=2))
            sys.stdout.flush()
    what = "identical decisions and downsampled points" + (", gtpfa check --points included" if args.gtpfa else "")
    print("agreement: " + (what if ok else "DIFFERENCES FOUND"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
