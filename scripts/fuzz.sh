#!/usr/bin/env bash
# Fuzz the gtpfa parsers for a bounded time.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]
#
# SECONDS is per target (default 30); TARGET is any of `npy`, `object`, `grasps_json`, `points` (default:
# all four). The targets live in fuzz/ (cargo-fuzz layout, its own workspace):
#   npy          gtpfa::io::read_graspnet_npy on arbitrary bytes (+ round trip of what it accepts)
#   points       the point-cloud readers (.npy, PCD) and the Contact-GraspNet .npz reader (zip, pickles)
#   object       the object and mesh readers: ObjectModel::from_toml_str / from_json_str, the PLY
#                reader, Mesh::parse in every format, and ObjectModel::from_file_bytes under every
#                object file name (OBJ, STL, PLY, glTF, GLB, URDF), which also repairs and builds
#   grasps_json  gtpfa::io::read_grasps_json on arbitrary UTF-8 (+ round trip of what it accepts)
#
# Corpora start from fuzz/seeds/<target>/ plus, for `object`, the object files in assets/objects/;
# what libFuzzer finds is kept in fuzz/corpus/<target>/ (git-ignored) and crashes go to
# fuzz/artifacts/<target>/. Reproduce a crash with
#   cargo +nightly fuzz run <target> fuzz/artifacts/<target>/crash-…   (from fuzz/)
# and turn it into a regression test in core/tests/it/io_fuzz_regressions.rs.
#
# Toolchain: cargo-fuzz needs nightly-only compiler flags. A rustup `nightly` toolchain is used if
# one is installed; otherwise stable is used with RUSTC_BOOTSTRAP=1, which unlocks those flags.
# Environment:
#   FUZZ_TOOLCHAIN   auto (default: nightly if installed, else stable) or stable (force stable +
#                    RUSTC_BOOTSTRAP=1)
#   FUZZ_SANITIZER   address (default) or none (faster; still catches panics, overflows, OOM)
#   FUZZ_JOBS        parallel fuzzing jobs per target (default 1)
#   FUZZ_RSS_MB      libFuzzer memory limit per process (default 2048)
# Exit status: 0 when every target ran without finding a crash, 1 otherwise.
set -euo pipefail

seconds=${1:-30}
shift || true
if [[ $# -gt 0 ]]; then targets=("$@"); else targets=(npy object grasps_json points); fi
if ! [[ $seconds =~ ^[0-9]+$ ]] || [[ $seconds -lt 1 ]]; then
    echo "usage: $0 [SECONDS] [npy|object|grasps_json|points ...]" >&2
    exit 2
fi

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root/fuzz"

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "== installing cargo-fuzz"
    # --locked reuses cargo-fuzz's own lock file; if a crate it locks was yanked since, resolve
    # the same cargo-fuzz afresh.
    cargo install cargo-fuzz --locked || cargo install cargo-fuzz
fi

toolchain=()
want=${FUZZ_TOOLCHAIN:-auto}
if [[ $want != stable ]] && rustup run nightly rustc --version >/dev/null 2>&1; then
    toolchain=(+nightly)
    echo "== toolchain: $(rustup run nightly rustc --version)"
else
    export RUSTC_BOOTSTRAP=1
    echo "== toolchain: $(rustc --version) with RUSTC_BOOTSTRAP=1"
fi
sanitizer=${FUZZ_SANITIZER:-address}
jobs=${FUZZ_JOBS:-1}
rss=${FUZZ_RSS_MB:-2048}

# Seed the corpora (copies, so libFuzzer may add to and minimise them freely).
for t in npy object grasps_json points; do
    mkdir -p "corpus/$t"
    cp -f seeds/$t/* "corpus/$t/"
done
for f in "$root"/assets/objects/*.toml "$root"/assets/objects/*.obj; do
    [[ -e $f ]] && cp -f "$f" corpus/object/
done

status=0
summary=()
for t in "${targets[@]}"; do
    echo "== fuzzing $t for ${seconds}s (sanitizer $sanitizer, debug assertions on)"
    log="$root/fuzz/artifacts/$t.log"
    mkdir -p "$root/fuzz/artifacts/$t"
    set +e
    cargo "${toolchain[@]}" fuzz run --sanitizer "$sanitizer" --debug-assertions --jobs "$jobs" "$t" \
        "corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb="$rss" -malloc_limit_mb="$rss" \
        -print_final_stats=1 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    set -e
    execs=$(grep -ao 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s += $2} END {print s + 0}')
    if [[ $rc -ne 0 ]]; then
        status=1
        summary+=("$t: FAILED (exit $rc) after $execs execs; see fuzz/artifacts/$t/ and $log")
    else
        summary+=("$t: ok, $execs execs in ${seconds}s, corpus $(ls "corpus/$t" | wc -l) inputs")
    fi
done

echo "== summary"
printf '  %s\n' "${summary[@]}"
exit $status
