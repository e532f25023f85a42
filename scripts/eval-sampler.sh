#!/usr/bin/env bash
# The sampler's evaluation set: real table-top meshes from the `pybullet` wheel's pybullet_data
# (the random_urdfs whose number ends in 5, with their URDF scales, plus a mug, a duck, a teddy,
# lego and small primitives), each rested in its most probable stable pose, sampled and checked.
# Prints one row per object (size, pass rate, samples drawn per passing candidate, seconds) and
# the median pass rate.
#
#   scripts/eval-sampler.sh                 # the whole set, release build, ~2-4 minutes
#   scripts/eval-sampler.sh -n 300 --only 005,mug
#   scripts/eval-sampler.sh --gripper robotiq-2f85
#
# Downloads the wheel once (about 100 MB, PyPI) into .cache/eval/ and unpacks only the meshes.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cache="$root/.cache/eval"
mkdir -p "$cache"
cd "$root"
if ! ls "$cache"/pybullet-*.whl >/dev/null 2>&1; then
    echo "eval-sampler: downloading the pybullet wheel (meshes only are used)" >&2
    python3 -m pip download -q pybullet==3.2.7 --no-deps --only-binary=:all: -d "$cache"
fi
cargo build --release -q -p gtpfa-desktop
exec python3 "$root/scripts/eval_sampler.py" --gtpfa "${CARGO_TARGET_DIR:-$root/target}/release/gtpfa" \
    --wheel "$(ls "$cache"/pybullet-*.whl | head -1)" --work "$cache" "$@"
