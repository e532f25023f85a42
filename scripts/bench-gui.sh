#!/usr/bin/env bash
# The desktop tool's overhead on rollouts: the same 20 PickCube episodes (2 grasps x 10 trials,
# one worker, the same seeds) from `gtpfa gui --run --exit-when-done` in a real window (Xvfb)
# and from `gtpfa rollout`, alternated `reps` times; prints each time and the ratio GUI / CLI.
#
#   scripts/bench-gui.sh [reps]      # default 3; the dev build of the test suite (the driver's
#                                    # own work is small beside the simulation), or $GTPFA_BIN
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
gtpfa=${GTPFA_BIN:-${CARGO_TARGET_DIR:-target}/debug/gtpfa}
[ -x "$gtpfa" ] || cargo build -q -p gtpfa-desktop
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$gtpfa" sample --task pick-cube -n 200 --seed 1 -o "$work/c.npy" >/dev/null
args=(--task pick-cube --candidates "$work/c.npy" --rows 0-1 -k 10 --workers 1)
now() { date +%s.%N; }
gui_total=0
cli_total=0
for r in $(seq "$reps"); do
  t0=$(now)
  "$gtpfa" rollout "${args[@]}" --out "$work/cli-$r.jsonl" >/dev/null 2>&1
  t1=$(now)
  xvfb-run -a -s "-screen 0 1600x1000x24" "$gtpfa" gui "${args[@]}" --records "$work/gui-$r.jsonl" --run \
    --exit-when-done >/dev/null 2>&1
  t2=$(now)
  for f in cli gui; do
    n=$(wc -l <"$work/$f-$r.jsonl")
    [ "$n" = 20 ] || { echo "$f run $r wrote $n records, not 20" >&2; exit 1; }
  done
  cmp -s <(cut -d, -f1-6 "$work/cli-$r.jsonl" | sort) <(cut -d, -f1-6 "$work/gui-$r.jsonl" | sort) ||
    echo "note: run $r: the GUI's and the CLI's records differ in their first fields" >&2
  cli=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
  gui=$(awk -v a="$t1" -v b="$t2" 'BEGIN { print b - a }')
  printf 'run %d: CLI %.2f s, GUI %.2f s\n' "$r" "$cli" "$gui"
  cli_total=$(awk -v a="$cli_total" -v b="$cli" 'BEGIN { print a + b }')
  gui_total=$(awk -v a="$gui_total" -v b="$gui" 'BEGIN { print a + b }')
done
awk -v n="$reps" -v c="$cli_total" -v g="$gui_total" \
  'BEGIN { printf "20 episodes, mean of %d: CLI %.2f s, GUI %.2f s, GUI/CLI %.3f\n", n, c / n, g / n, g / c }'
