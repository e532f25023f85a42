#!/usr/bin/env python3
"""Runs the sampler's evaluation set through the real `gtpfa` binary and prints the table.

For each object: `gtpfa sample --alone --rest stable -n N --stats` (the placed antipodal
sampler), then `gtpfa check` on those candidates in the same pose. The pass rate is the share of
returned candidates that pass every geometry check; "draws/pass" is how many surface points the
sampler drew per passing candidate. Standard library only.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import zipfile

# Objects of our own choosing besides the random_urdfs (paths inside pybullet_data/).
EXTRA = [
    "objects/mug.urdf",
    "duck_vhacd.urdf",
    "teddy_vhacd.urdf",
    "lego/lego.urdf",
    "cube_small.urdf",
    "sphere_small.urdf",
]


# Objects standing lower than this above the table (metres) offer no parallel-jaw grasp.
FLAT = 0.003


def unpack(wheel, work, ending):
    """Extracts the URDFs (random ones whose number ends in `ending`, and EXTRA) and their
    meshes; returns the list of URDF paths."""
    base = os.path.join(work, "pybullet_data")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        urdfs = []
        for n in names:
            parts = n.split("/")
            if len(parts) == 4 and parts[1] == "random_urdfs" and parts[2].endswith(ending) and n.endswith(".urdf"):
                urdfs.append(n)
        urdfs.sort()
        urdfs += ["pybullet_data/" + e for e in EXTRA if "pybullet_data/" + e in names]
        wanted = set()
        for u in urdfs:
            folder = u.rsplit("/", 1)[0] + "/"
            text = z.read(u).decode("utf-8", "replace")
            wanted.add(u)
            for n in names:
                if n.startswith(folder) and n.count("/") == folder.count("/") and not n.endswith("/"):
                    # Only the files the URDF names, plus material files next to them.
                    leaf = n[len(folder):]
                    if leaf in text or leaf.endswith(".mtl"):
                        wanted.add(n)
        for n in sorted(wanted):
            if not os.path.exists(os.path.join(work, n)):
                z.extract(n, work)
    return [os.path.join(work, u) for u in urdfs]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gtpfa", required=True)
    ap.add_argument("--wheel", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("-n", type=int, default=1000, help="candidates to sample per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gripper", default="panda")
    ap.add_argument("--only", default="", help="comma-separated substrings of object paths")
    ap.add_argument("--json", default="", help="also write the rows here")
    ap.add_argument("--ending", default="5", help="use the random_urdfs whose number ends in this (default 5; "
                    "another digit gives a held-out set)")
    ap.add_argument("--no-place", action="store_true", help="the raw antipodal sampler, for comparison")
    a = ap.parse_args()

    urdfs = unpack(a.wheel, a.work, a.ending)
    if a.only:
        keys = a.only.split(",")
        urdfs = [u for u in urdfs if any(k in u for k in keys)]
    rows = []
    failures = []
    header = f"{'object':<28} {'size cm':>16} {'returned':>8} {'pass':>6} {'pass %':>7} {'draws/pass':>10} {'s':>6}"
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        for u in urdfs:
            name = os.path.relpath(u, os.path.join(a.work, "pybullet_data"))
            cands = os.path.join(tmp, "c.npy")
            stats_path = os.path.join(tmp, "s.json")
            report = os.path.join(tmp, "r.json")
            scene = ["--object", u, "--alone", "--rest", "stable", "--gripper", a.gripper]
            rc, _, err = run([a.gtpfa, "sample", *scene, "-n", str(a.n), "--seed", str(a.seed), "-o", cands, "--stats", stats_path]
                             + (["--no-place"] if a.no_place else []))
            if rc != 0:
                failures.append((name, err.strip().splitlines()[-1] if err.strip() else f"exit {rc}"))
                print(f"{name:<28} sample failed: {failures[-1][1]}")
                continue
            with open(stats_path) as f:
                st = json.load(f)
            rc, _, err = run([a.gtpfa, "check", *scene, "-c", cands, "--out", report])
            if rc != 0:
                failures.append((name, err.strip().splitlines()[-1] if err.strip() else f"exit {rc}"))
                print(f"{name:<28} check failed: {failures[-1][1]}")
                continue
            with open(report) as f:
                summary = json.load(f)["summary"]
            returned = st["returned"]
            height = st["world_size"][2]
            passed = summary["passed"]
            rate = passed / returned if returned else 0.0
            per = st["points_drawn"] / passed if passed else float("inf")
            size = "x".join(f"{100 * s:.1f}" for s in st["world_size"])
            # A parallel jaw cannot close on an object that stands lower above the table than a
            # finger pad needs to touch it (a few millimetres): no grasp of it exists.
            flat = height < FLAT
            rows.append(dict(object=name, size=st["size"], height=height, flat=flat, returned=returned,
                             passed=passed, rate=rate, draws_per_pass=per, seconds=st["seconds"],
                             rejected=st["rejected"]))
            note = f"  (flat: {1000 * height:.1f} mm tall, no grasp exists)" if flat else ""
            print(f"{name:<28} {size:>16} {returned:>8} {passed:>6} {100 * rate:>6.1f}% {per:>10.2f} {st['seconds']:>6.2f}{note}")
    flat = [r for r in rows if r["flat"]]
    rows = [r for r in rows if not r["flat"]]
    if flat:
        print(f"left out of the figures below: {len(flat)} flat object(s): {', '.join(r['object'] for r in flat)}")
    if rows:
        rates = [r["rate"] for r in rows]
        none = [r["object"] for r in rows if r["passed"] == 0]
        print("-" * len(header))
        print(f"{len(rows)} objects: median pass rate {100 * statistics.median(rates):.1f}% "
              f"(lowest {100 * min(rates):.1f}%, highest {100 * max(rates):.1f}%), "
              f"median draws per passing candidate {statistics.median(r['draws_per_pass'] for r in rows):.2f}, "
              f"{len(none)} with no passing candidate{': ' + ', '.join(none) if none else ''}")
    for name, why in failures:
        print(f"FAILED {name}: {why}", file=sys.stderr)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
