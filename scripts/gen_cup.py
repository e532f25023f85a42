#!/usr/bin/env python3
"""Generates the PourWater cup meshes (pure Python, no dependencies).

The cup of the paper's real-robot PourWater task ("Pick up the red handle of the gray cup and pour
the contents into the blue-gray cup") is not a ManiSkill asset, so its geometry is ours: a
realistic coffee mug.

Object frame: z up, origin at the centre of the cup's bottom face (the cup rests on z = 0), the
handle on the +x side in the x-z plane. Units are metres.

Dimensions (a common 250 ml mug):
    outer radius R = 0.040 (8 cm diameter), height H = 0.090, wall t = 0.004, bottom b = 0.006,
    rim = the top 0.010 of the wall (its own part, so priors can forbid grasps on it),
    handle: a C-shaped sweep of a 8 mm (radial) x 12 mm (y) rectangle: straight stubs at
    z = 0.075 and z = 0.015 that start 3 mm inside the wall (x = 0.037) and a half circle of
    radius 0.030 centred at (0.055, 0, 0.045); 41 mm clear between wall and grip, 52 mm tall.

Writes three closed, consistently outward-oriented triangle meshes (every edge shared by exactly
two triangles; checked here before writing):
    cup_body.obj    outer wall, bottom, inner wall, inner floor and the flat top of the wall
                    below the rim (z in [0, H - rim])
    cup_rim.obj     the top ring of the wall (z in [H - rim, H])
    cup_handle.obj  the handle; its ends overlap the body's wall (not its cavity)

Usage: python3 scripts/gen_cup.py [OUTPUT_DIR]   (default: assets/objects next to this script)
"""

import math
import os
import sys

R = 0.040  # outer radius
T = 0.004  # wall thickness
RI = R - T  # inner radius
H = 0.090  # total height
B = 0.006  # bottom thickness
RIM = 0.010  # rim height
HB = H - RIM  # top of the body part
N = 64  # segments around the axis

# Handle path (x-z plane, y = 0) and section.
HANDLE_X0 = 0.037  # stub ends, 3 mm inside the outer wall (inner wall at 0.036)
HANDLE_XC = 0.055  # centre of the half circle
HANDLE_ZC = 0.045
HANDLE_RHO = 0.030  # half-circle radius of the path
HANDLE_HALF_THICK = 0.004  # section half size in the path plane (normal to the path)
HANDLE_HALF_WIDTH = 0.006  # section half size along y
HANDLE_ARC_SEGMENTS = 32
HANDLE_STUB_SEGMENTS = 2


def revolve(profile):
    """Revolves a closed (r, z) profile polygon about the z axis.

    `profile` lists the outline counter-clockwise in the (r, z) half plane (outward normals point
    to the right of the direction of travel); points with r == 0 become single pole vertices. The
    closing segment between two consecutive axis points is not a surface and is skipped.
    """
    verts = []
    rings = []  # per profile point: list of N vertex indices (or [pole] * N)
    for r, z in profile:
        if r == 0.0:
            verts.append((0.0, 0.0, z))
            rings.append([len(verts) - 1] * N)
        else:
            ring = []
            for k in range(N):
                a = 2.0 * math.pi * k / N
                verts.append((r * math.cos(a), r * math.sin(a), z))
                ring.append(len(verts) - 1)
            rings.append(ring)
    tris = []
    m = len(profile)
    for i in range(m):
        j = (i + 1) % m
        a_ring, b_ring = rings[i], rings[j]
        a_pole = profile[i][0] == 0.0
        b_pole = profile[j][0] == 0.0
        if a_pole and b_pole:
            continue  # along the axis: no surface
        for k in range(N):
            k1 = (k + 1) % N
            a0, a1, b0, b1 = a_ring[k], a_ring[k1], b_ring[k], b_ring[k1]
            # Quad a0 -> b0 -> b1 -> a1; orientation fixed below by the signed volume.
            if not a_pole:
                tris.append((a0, b0, a1))
            if not b_pole:
                tris.append((a1, b0, b1))
    return verts, tris


def sweep_rect(path, half_thick, half_width):
    """Sweeps a rectangle along a smooth path in the x-z plane and caps both ends."""
    verts = []
    rings = []
    n = len(path)
    for i, (px, pz) in enumerate(path):
        if i == 0:
            tx, tz = path[1][0] - px, path[1][1] - pz
        elif i == n - 1:
            tx, tz = px - path[i - 1][0], pz - path[i - 1][1]
        else:
            tx, tz = path[i + 1][0] - path[i - 1][0], path[i + 1][1] - path[i - 1][1]
        ln = math.hypot(tx, tz)
        tx, tz = tx / ln, tz / ln
        nx, nz = -tz, tx  # in-plane normal
        ring = []
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            verts.append((px + a * half_thick * nx, b * half_width, pz + a * half_thick * nz))
            ring.append(len(verts) - 1)
        rings.append(ring)
    tris = []
    for i in range(n - 1):
        r0, r1 = rings[i], rings[i + 1]
        for k in range(4):
            k1 = (k + 1) % 4
            tris.append((r0[k], r0[k1], r1[k1]))
            tris.append((r0[k], r1[k1], r1[k]))
    first, last = rings[0], rings[-1]
    tris.append((first[0], first[2], first[1]))
    tris.append((first[0], first[3], first[2]))
    tris.append((last[0], last[1], last[2]))
    tris.append((last[0], last[2], last[3]))
    return verts, tris


def handle_path():
    pts = []
    # Top stub: from inside the wall outwards (+x) at the top of the half circle.
    z_top = HANDLE_ZC + HANDLE_RHO
    z_bot = HANDLE_ZC - HANDLE_RHO
    for s in range(HANDLE_STUB_SEGMENTS):
        f = s / HANDLE_STUB_SEGMENTS
        pts.append((HANDLE_X0 + f * (HANDLE_XC - HANDLE_X0), z_top))
    # Half circle, clockwise in (x, z) from the top through the outermost point to the bottom.
    for s in range(HANDLE_ARC_SEGMENTS + 1):
        a = math.pi / 2 - math.pi * s / HANDLE_ARC_SEGMENTS
        pts.append((HANDLE_XC + HANDLE_RHO * math.cos(a), HANDLE_ZC + HANDLE_RHO * math.sin(a)))
    # Bottom stub back into the wall (-x).
    for s in range(1, HANDLE_STUB_SEGMENTS + 1):
        f = s / HANDLE_STUB_SEGMENTS
        pts.append((HANDLE_XC + f * (HANDLE_X0 - HANDLE_XC), z_bot))
    return pts


def signed_volume(verts, tris):
    v = 0.0
    for a, b, c in tris:
        ax, ay, az = verts[a]
        bx, by, bz = verts[b]
        cx, cy, cz = verts[c]
        v += (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6.0
    return v


def orient_outward(verts, tris):
    if signed_volume(verts, tris) < 0.0:
        tris = [(a, c, b) for a, b, c in tris]
    return tris


def check_closed(name, verts, tris):
    """Every undirected edge in exactly two triangles, every directed edge exactly once."""
    directed = {}
    for t in tris:
        if len(set(t)) != 3:
            raise SystemExit(f"{name}: degenerate triangle {t}")
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            directed[(a, b)] = directed.get((a, b), 0) + 1
    for (a, b), k in directed.items():
        if k != 1 or directed.get((b, a), 0) != 1:
            raise SystemExit(f"{name}: edge ({a}, {b}) is not manifold/consistently oriented")
    if signed_volume(verts, tris) <= 0.0:
        raise SystemExit(f"{name}: not outward oriented")


def write_obj(path, name, verts, tris, comment):
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(f"# {comment}\n# generated by scripts/gen_cup.py; do not edit by hand\n")
        f.write(f"o {name}\n")
        for x, y, z in verts:
            f.write(f"v {x:.6f} {y:.6f} {z:.6f}\n")
        for a, b, c in tris:
            f.write(f"f {a + 1} {b + 1} {c + 1}\n")


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.normpath(os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "assets", "objects"))
    os.makedirs(out, exist_ok=True)

    # Body: bottom disc, outer wall, flat top of the wall (under the rim), inner wall, inner floor.
    body_profile = [(0.0, 0.0), (R, 0.0), (R, HB), (RI, HB), (RI, B), (0.0, B)]
    rim_profile = [(RI, HB), (R, HB), (R, H), (RI, H)]
    meshes = [
        ("cup_body", revolve(body_profile), "PourWater cup body: hollow mug without the top ring"),
        ("cup_rim", revolve(rim_profile), "PourWater cup rim: the top 10 mm ring of the wall"),
        ("cup_handle", sweep_rect(handle_path(), HANDLE_HALF_THICK, HANDLE_HALF_WIDTH),
         "PourWater cup handle: C-shaped swept 8 x 12 mm rectangle"),
    ]
    for name, (verts, tris), comment in meshes:
        tris = orient_outward(verts, tris)
        check_closed(name, verts, tris)
        path = os.path.join(out, name + ".obj")
        write_obj(path, name, verts, tris, comment)
        print(f"{path}: {len(verts)} vertices, {len(tris)} triangles, "
              f"volume {signed_volume(verts, tris) * 1e6:.2f} cm^3")


if __name__ == "__main__":
    main()
