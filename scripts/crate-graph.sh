#!/usr/bin/env bash
# Prints the workspace's crate graph (which gtpfa crate depends on which) as a Mermaid diagram,
# from `cargo metadata`; ARCHITECTURE.md's graph is this script's output.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo metadata --no-deps --format-version 1 | python3 -c '
import json, sys
m = json.load(sys.stdin)
names = {p["name"] for p in m["packages"]}
print("```mermaid\ngraph TD")
for p in sorted(m["packages"], key=lambda p: p["name"]):
    for d in sorted({d["name"] for d in p["dependencies"] if d["name"] in names and d["kind"] is None}):
        print("  " + p["name"] + " --> " + d)
print("```")
'
