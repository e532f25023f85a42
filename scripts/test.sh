#!/usr/bin/env bash
# The whole test suite, as CI runs it. Installs what it needs on a fresh Debian 12 machine
# (Rust components and targets; the peer checks install their own Python venv).
set -euo pipefail
cd "$(dirname "$0")/.."
# Each step prints the elapsed time and the free disk space: the build is large, and a full disk
# shows up as an odd linker crash ("Bus error") rather than as a clear message.
step() {
  printf '\n== [%dm%02ds, %s free] %s\n' $((SECONDS / 60)) $((SECONDS % 60)) \
    "$(df -h --output=avail . | tail -1 | tr -d ' ')" "$*"
}
# A one-off build gains nothing from incremental caches, which take gigabytes.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

step "toolchain: rustfmt, clippy, wasm32 target"
rustup component add rustfmt clippy >/dev/null 2>&1 || true
rustup target add wasm32-unknown-unknown

step "format"
cargo fmt --all -- --check

step "clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "SAPIEN/ManiSkill3 rollout worker (Vulkan driver, .venv-sapien; fast when installed)"
desktop/sapien/install.sh >/dev/null

step "gtpfa_sapien Python tests (hard-P reset wrapper, ManiSkill OBB grasps; real ManiSkill envs)"
"${GTPFA_SAPIEN_VENV:-.venv-sapien}/bin/python" -m unittest discover -s desktop/sapien/tests

step "X server without a display for the desktop tool's window test (xvfb)"
if ! command -v xvfb-run >/dev/null || ! command -v xauth >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends xvfb xauth >/dev/null ||
    { apt-get update >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends xvfb xauth >/dev/null; }
fi

step "tests (unit, integration, doc)"
cargo test --workspace

step "embedding examples (examples/embed): rank a sampled .npy; synthetic records → gtpfa attribute → diagnose"
# Their binaries were built by the tests above (the crate's integration test runs them).
examples/run.sh

step "portable core builds for wasm32"
cargo build -p gtpfa-core --target wasm32-unknown-unknown

step "inspector web page (wasm32 + wasm-bindgen) in headless chromium against the CLI"
# Installs chromium (apt), playwright-core (npm, repo-local) and wasm-bindgen-cli when missing;
# the inspector's egui_kittest view tests ran with the tests above.
scripts/e2e.sh

if [ -x scripts/fuzz.sh ]; then
  step "fuzz the parsers for a bounded time"
  scripts/fuzz.sh "${GTPFA_FUZZ_SECONDS:-15}"
fi

step "fuzz the output and input paths (seeded proptest cases over symlinks, FIFOs, devices, directories, stale temporaries)"
# The test binary built above; 96 cases each ran with the tests, this is the longer run.
PROPTEST_CASES="${GTPFA_PATH_FUZZ_CASES:-3000}" cargo test -q --workspace --bin gtpfa -- fuzz_paths

if [ -x scripts/bench-peer.sh ]; then
  step "point-cloud rules agree with graspnetAPI (quick)"
  scripts/bench-peer.sh --quick
fi

step "results pipeline, quick (scripts/results.sh --quick: two tasks at tiny sizes; every stage and table)"
# The dev build of the tests above; the full run (docs/results.md) is the same script without --quick.
GTPFA_BIN="${CARGO_TARGET_DIR:-target}/debug/gtpfa" scripts/results.sh --quick

step "main job (README)"
# (the dev build of the tests above; the README's command is the same with --release)
"${CARGO_TARGET_DIR:-target}/debug/gtpfa" check --task pull-cube-tool -n 300
echo
echo "all checks passed in $((SECONDS / 60))m$((SECONDS % 60))s"
