#!/usr/bin/env bash
# Compare gtpfa's point-cloud rules with the GraspNet tools they reproduce.
#
# Sets up a Python venv at .venv-peer with graspnetAPI (installed with --no-deps, plus the
# packages its evaluation code really imports) and open3d, builds our comparison example, and
# runs scripts/peer_graspnet.py, which prints timings, the speed ratio and the agreement, and
# checks that `gtpfa check --points` (the CLI, on .npy/.pcd/.ply scenes and GraspGroup /
# Contact-GraspNet candidates) makes graspnetAPI's decisions.
#
#   scripts/bench-peer.sh            # full sizes (20k x 1k, 100k x 10k), takes minutes
#   scripts/bench-peer.sh --quick    # small sizes, agreement only, seconds once installed
#   scripts/bench-peer.sh --setup-only
#
# Works on a fresh Debian 12 machine as root (installs python3-venv and libusb-1.0-0 if missing).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv-peer"
cd "$root"

setup_only=0
args=()
for a in "$@"; do
    if [[ "$a" == "--setup-only" ]]; then setup_only=1; else args+=("$a"); fi
done

apt_missing=()
# open3d's import needs libusb; its wheel also links libGL and libgomp.
dpkg -s libusb-1.0-0 >/dev/null 2>&1 || apt_missing+=(libusb-1.0-0)
ldconfig -p | grep -q 'libGL.so.1' || apt_missing+=(libgl1)
ldconfig -p | grep -q 'libgomp.so.1' || apt_missing+=(libgomp1)
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || apt_missing+=(python3-venv)
if ((${#apt_missing[@]})); then
    echo "bench-peer: installing Debian packages: ${apt_missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${apt_missing[@]}" >/dev/null
fi

stamp="$venv/.gtpfa-peer-installed"
if [[ ! -f "$stamp" ]]; then
    echo "bench-peer: creating $venv" >&2
    python3 -m venv "$venv"
    "$venv/bin/python" -m pip install -q --upgrade pip
    # graspnetAPI pins ancient numpy/open3d; install it without its declared dependencies and
    # give it what its grasp and evaluation modules import.
    "$venv/bin/python" -m pip install -q \
        numpy scipy transforms3d open3d opencv-python-headless tqdm pillow matplotlib \
        ipython trimesh scikit-image h5py cvxopt autolab_core
    "$venv/bin/python" -m pip install -q --no-deps graspnetAPI
    "$venv/bin/python" -c 'from graspnetAPI.utils.eval_utils import collision_detection; import open3d'
    touch "$stamp"
fi

if ((setup_only)); then
    exit 0
fi

# The agreement check (--quick, in CI) reuses the test build; timings need the release build.
profile=release
for a in "${args[@]+"${args[@]}"}"; do [[ $a == --quick ]] && profile=debug; done
# `gtpfa check --points` (the CLI) is compared with graspnetAPI too.
if [[ $profile == release ]]; then
    cargo build --release -q -p gtpfa-core --example pointcloud_check
    cargo build --release -q -p gtpfa-desktop --bin gtpfa
else
    cargo build -q -p gtpfa-core --example pointcloud_check
    cargo build -q -p gtpfa-desktop --bin gtpfa
fi
target="${CARGO_TARGET_DIR:-$root/target}"
exec "$venv/bin/python" "$root/scripts/peer_graspnet.py" \
    --ours "$target/$profile/examples/pointcloud_check" --gtpfa "$target/$profile/gtpfa" "${args[@]+"${args[@]}"}"
