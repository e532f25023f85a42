#!/usr/bin/env bash
# The closed loop on all eight tasks, measured: `gtpfa loop` for every task and seed, the
# perturbation ablation of ManiSkill's OBB grasp, then `gtpfa results`, which writes the
# results section of docs/results.md and a plot per task into docs/results/.
#
#   scripts/results.sh             # the full run: release build, every core, several seeds
#   scripts/results.sh             # again: resumes (every stage of every run is kept on disk)
#   scripts/results.sh --quick     # CI: two tasks at tiny sizes into a temporary folder; checks
#                                  # that every stage ran and every table is there
#
# Environment: GTPFA_BIN (a built gtpfa; default: a release build), GTPFA_RESULTS_DIR (where the
# runs go; default results/, ignored by git), GTPFA_RESULTS_SEEDS (default "0 1"),
# GTPFA_RESULTS_TASKS (default: all eight), GTPFA_WORKERS (default: one per core).
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
for a in "$@"; do
  case "$a" in
    --quick) quick=1 ;;
    -h | --help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "results.sh: unknown argument \`$a\` (try --help)" >&2; exit 2 ;;
  esac
done

source scripts/bench-env.sh # $py (the worker's Python, installed when missing) and $gtpfa
py="$(cd "$(dirname "$py")" && pwd)/$(basename "$py")" # absolute: the ablation runs elsewhere
workers="${GTPFA_WORKERS:-$(nproc)}"
tasks="${GTPFA_RESULTS_TASKS:-pull-cube-tool poke-cube lift-peg-upright stack-cube place-sphere pick-cube push-cube pull-cube}"
ablate="pull-cube-tool lift-peg-upright pick-cube stack-cube place-sphere push-cube pull-cube"

if [ "$quick" = 1 ]; then
  root="$(mktemp -d "${TMPDIR:-/tmp}/gtpfa-results-quick.XXXXXX")"
  # Removed when the check passes; kept (and named) when it does not.
  trap 'echo "results.sh --quick: the runs are kept in $root" >&2' ERR
  runs="$root/runs"
  out="$root/results.md"
  plots="$root/plots"
  tasks="${GTPFA_RESULTS_TASKS:-pick-cube pull-cube-tool}"
  ablate="pick-cube"
  seeds="0"
  loop_args=(-n 300 --iters 1 --pool 3 -k 5 --top-k 1 --eval-trials 2 --no-sweep)
  ablation_trials=1
else
  root="${GTPFA_RESULTS_DIR:-results}"
  runs="$root/runs"
  out=docs/results.md
  plots=docs/results
  seeds="${GTPFA_RESULTS_SEEDS:-0 1}"
  # 2 seeds x top-3 x 17 trials: 102 evaluation episodes per method and task.
  loop_args=(--iters 2 --pool 10 -k 5 --top-k 3 --eval-trials 17)
  ablation_trials="${GTPFA_ABLATION_TRIALS:-20}"
fi
mkdir -p "$runs"

start=$SECONDS
# Seeds outside, tasks inside: an interrupted run has every task at its first seeds.
for seed in $seeds; do
  for task in $tasks; do
    dir="$runs/$task-s$seed"
    t0=$SECONDS
    echo "== [$(((SECONDS - start) / 60))m] gtpfa loop --task $task --seed $seed -> $dir"
    "$gtpfa" loop --task "$task" --seed "$seed" "${loop_args[@]}" --workers "$workers" --out "$dir"
    echo $((SECONDS - t0)) >>"$dir/wall_s.txt"
  done
done

for task in $ablate; do
  f="$runs/ablation-$task.json"
  # Done already, with as many trials per setting as asked for now?
  if [ -s "$f" ] && grep -q "\"trials\": $ablation_trials[,}]" "$f"; then
    continue
  fi
  echo "== [$(((SECONDS - start) / 60))m] perturbation ablation of $task ($ablation_trials trials per setting)"
  if ! (cd "${GTPFA_SAPIEN_DIR:-desktop/sapien}" && "$py" -m gtpfa_sapien.perturb_ablation "$task" --trials "$ablation_trials" --json) \
    2>"$f.log" >"$f.tmp"; then
    echo "results.sh: the perturbation ablation of $task failed; its log, $f.log:" >&2
    tail -n 30 "$f.log" >&2
    exit 1
  fi
  mv "$f.tmp" "$f"
  rm -f "$f.log"
done

cpu="$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//' || true)"
mem="$(awk '/MemTotal/ {printf "%.0f", $2 / 1048576}' /proc/meminfo || true)"
gpu="no GPU"
if command -v nvidia-smi >/dev/null && nvidia-smi -L >/dev/null 2>&1; then gpu="$(nvidia-smi -L | head -n1)"; fi
machine="$(nproc) CPU cores (${cpu:-unknown CPU}), ${mem:-?} GiB, $gpu; simulation on physx_cpu"
command="scripts/results.sh   # seeds: $seeds; gtpfa loop ${loop_args[*]} per task and seed"
"$gtpfa" results --runs "$runs" --out "$out" --plots "$plots" --command "$command" --machine "$machine"

if [ "$quick" = 1 ]; then
  # Every stage ran: each run has its report, the solution's records where the task has one,
  # and every table made it into the section.
  for task in $tasks; do
    for f in report.md summary.json eval/eval.jsonl plots/success.png; do
      [ -s "$runs/$task-s0/$f" ] || { echo "results.sh --quick: $runs/$task-s0/$f missing" >&2; exit 1; }
    done
    [ -s "$plots/$task.png" ] || { echo "results.sh --quick: plot $plots/$task.png missing" >&2; exit 1; }
  done
  ls "$runs"/*-s0/eval/solution.jsonl >/dev/null 2>&1 || { echo "results.sh --quick: ManiSkill's solution did not run" >&2; exit 1; }
  for h in "### success_at_end" "### success_once" "### Failure attribution on unseen grasps" "### Time" \
    "### Trial perturbations" "### Against the goals" "ManiSkill solution |"; do
    grep -qF "$h" "$out" || { echo "results.sh --quick: \`$h\` missing from the section" >&2; cat "$out" >&2; exit 1; }
  done
  echo "results.sh --quick: every stage and table produced in $((SECONDS - start)) s"
  rm -rf "$root"
fi
