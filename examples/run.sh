#!/usr/bin/env bash
# Runs the embedding examples end to end on the dev builds of the test suite (CI: scripts/test.sh,
# after `cargo test --workspace`, which builds the examples' binaries for their integration test):
#
#   1. rank_graspnet on a sampled GraspNet .npy (`gtpfa sample`), and on a broken one (exit 2);
#   2. synthetic_records → `gtpfa attribute --out models` → diagnose_records with those models.
#
#   examples/run.sh [OUT_DIR]      # default: target/examples-run
#
# The web example (examples/web) runs in headless Chromium in scripts/e2e.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${CARGO_TARGET_DIR:-target}/debug
out=${1:-${CARGO_TARGET_DIR:-target}/examples-run}
mkdir -p "$out"
# `cargo test --workspace --no-run` is a no-op after the test suite; alone it builds the CLI and
# the examples with the workspace's features (`cargo build -p` of one crate would resolve other
# features and compile much of the tree a second time).
for b in gtpfa rank_graspnet synthetic_records diagnose_records; do
  [ -x "$bin/$b" ] || { cargo test --workspace --no-run -q; break; }
done
t0=$SECONDS

echo "-- rank_graspnet: a custom prior and risk model on 2000 sampled candidates"
"$bin/gtpfa" sample --task pull-cube-tool -n 2000 --seed 3 -o "$out/cands.npy" >/dev/null
"$bin/rank_graspnet" "$out/cands.npy" --top 5 --lambda 1 --beta 1 | tee "$out/rank.txt"
grep -q '^g\* = candidate ' "$out/rank.txt" || { echo "rank_graspnet selected nothing" >&2; exit 1; }
head -c 200 "$out/cands.npy" >"$out/truncated.npy"
set +e
"$bin/rank_graspnet" "$out/truncated.npy" 2>"$out/rank-bad.txt"
rc=$?
set -e
cat "$out/rank-bad.txt"
[ "$rc" = 2 ] && grep -q 'truncated.npy: bad GraspNet .npy' "$out/rank-bad.txt" ||
  { echo "rank_graspnet on a truncated file: exit $rc, want 2 and a message naming the file" >&2; exit 1; }
echo "   ($((SECONDS - t0))s)"

t1=$SECONDS
echo "-- diagnose_records: synthetic run → gtpfa attribute → fused p(G1), p(G2), p(P) per failure"
"$bin/synthetic_records" "$out/synth.jsonl" --conditions 40 --trials 8 --seed 0
rm -rf "$out/models"
"$bin/gtpfa" attribute --records "$out/synth.jsonl" --out "$out/models" \
  --epochs-d 30 --epochs-e 30 --batch-d 32 --lr 3e-3 >"$out/attribute.txt"
sed -n 1p "$out/attribute.txt"
"$bin/diagnose_records" "$out/models" "$out/synth.jsonl" >"$out/diagnose.txt"
sed -n 1,5p "$out/diagnose.txt"
echo "   …"
tail -n 1 "$out/diagnose.txt"
# The synthetic run has hook-end (G1) and slipping (G2) failures; trained models see both.
tail -n 1 "$out/diagnose.txt" | grep -Eq '^failures per mode: G1 [1-9][0-9]*, G2 [1-9]' ||
  { echo "diagnose_records: expected both G1 and G2 failures" >&2; exit 1; }
echo "   ($((SECONDS - t1))s)"
echo "examples: all ran in $((SECONDS - t0))s (output in $out)"
