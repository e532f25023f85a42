#!/usr/bin/env bash
# Times the training of gtpfa's learned models in candle (gtpfa-core) against the same network in
# PyTorch on the CPU, one table per model:
#
# - D, the failure-attribution discriminator (core/examples/train_d_time.rs,
#   scripts/peer_torch_d.py): same data set, split, initial weights, epochs, batch, learning
#   rate, optimizer (Adam) and class-weighted sampler (torch draws with its own RNG);
# - BC, the behaviour-cloning policy (core/examples/train_bc_time.rs, scripts/peer_torch_bc.py):
#   same demonstrations and weights, initial weights and normalisers, Adam, and exactly the same
#   batches (candle's seeded order is written out), so the loss curves agree up to rounding.
#
# Both sides time the training call only (normalisation, epochs, per-epoch validation), not data
# generation, file reading or imports. For BC the candle time is `fine_tune` from the written
# initial policy; `train_policy` from scratch is timed too (same history, reported alongside).
#
#   scripts/bench-train.sh                 # both models at their defaults:
#                                          #   D: 20000 rows, 80 epochs, batch 1024, lr 3e-4
#                                          #   BC: 8000 rows × 58 inputs, 30 epochs, batch 256, lr 1e-3
#   scripts/bench-train.sh --model d|bc|both
#   scripts/bench-train.sh --quick         # D: 2000 rows, 5 epochs; BC: 1000 rows, 2 epochs;
#                                          # debug build (CI: runs, no timing)
#   scripts/bench-train.sh --rows N --epochs E --batch B --lr LR --threads T
#                                          # (given explicitly, these apply to each model run)
#   scripts/bench-train.sh --repeat R      # R alternating candle/torch runs per model; the table
#                                          # shows each side's fastest (all times listed below it)
#
# Threads: candle's matrix products use RAYON_NUM_THREADS threads; torch gets the same number
# with torch.set_num_threads. Default 1: on a shared machine a busy core makes multi-threaded
# timings (torch's OpenMP pool above all) swing with the other load. `--threads "$(nproc)"` for
# all cores. Needs the .venv-sapien Python (torch); desktop/sapien/install.sh creates it when
# missing.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
model=both seed=0 threads=1 quick=0 repeat=1 rows='' epochs='' batch='' lr=''
out="$root/target/bench-train"
while (($#)); do
    case "$1" in
        --quick) quick=1 ;;
        --model | --rows | --epochs | --batch | --lr | --seed | --threads | --repeat | --out)
            [[ $# -ge 2 ]] || { echo "bench-train: $1 needs a value" >&2; exit 2; }
            declare "${1#--}=$2"
            shift
            ;;
        -h | --help) sed -n '2,31p' "$0"; exit 0 ;;
        *) echo "bench-train: unknown argument \`$1\` (see --help)" >&2; exit 2 ;;
    esac
    shift
done
[[ $repeat =~ ^[1-9][0-9]*$ ]] || { echo "bench-train: --repeat $repeat: expected a positive integer" >&2; exit 2; }
case "$model" in
    d) models=(d) ;;
    bc) models=(bc) ;;
    both) models=(d bc) ;;
    *) echo "bench-train: --model $model: expected d, bc or both" >&2; exit 2 ;;
esac

py="$root/.venv-sapien/bin/python"
if ! "$py" -c 'import torch, numpy' >/dev/null 2>&1; then
    echo "bench-train: $py has no torch; running desktop/sapien/install.sh" >&2
    py="$("$root/desktop/sapien/install.sh" | tail -n1)"
fi

# --quick (CI) checks that both sides run and agree in kind; it reuses the test (debug) build,
# so its timings say nothing. Timings need the release build.
profile=release
((quick)) && profile=debug
examples=()
for m in "${models[@]}"; do examples+=(--example "train_${m}_time"); done
if [[ $profile == release ]]; then
    cargo build --release -q -p gtpfa-core "${examples[@]}"
else
    cargo build -q -p gtpfa-core "${examples[@]}"
fi

summary='{}'
for m in "${models[@]}"; do
    # Defaults per model; explicit flags win.
    if [[ $m == d ]]; then
        if ((quick)); then r=2000 e=5; else r=20000 e=80; fi
        b=1024 l=3e-4 dir="$out"
    else
        if ((quick)); then r=1000 e=2; else r=8000 e=30; fi
        b=256 l=1e-3 dir="$out/bc"
    fi
    r="${rows:-$r}" e="${epochs:-$e}" b="${batch:-$b}" l="${lr:-$l}"
    load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
    candle='' torch=''
    for ((k = 0; k < repeat; k++)); do
        candle+="$(RAYON_NUM_THREADS="$threads" "$root/target/$profile/examples/train_${m}_time" \
            --rows "$r" --epochs "$e" --batch "$b" --lr "$l" --seed "$seed" --out "$dir")"$'\n'
        torch+="$("$py" "$root/scripts/peer_torch_${m}.py" "$dir" --threads "$threads")"$'\n'
    done
    load_after="$(cut -d' ' -f1-3 /proc/loadavg)"

    res="$("$py" - "$m" "$candle" "$torch" "$load_before" "$load_after" "$profile" "$summary" <<'PYEOF'
import json, sys
m = sys.argv[1]
runs_c = [json.loads(line) for line in sys.argv[2].splitlines() if line.strip()]
runs_t = [json.loads(line) for line in sys.argv[3].splitlines() if line.strip()]
c, t = min(runs_c, key=lambda r: r["train_ms"]), min(runs_t, key=lambda r: r["train_ms"])
out = sys.stdout  # the table, then the running JSON summary as the last line
if m == "d":
    print(f"D training, {c['rows']} rows (0.8 train), {c['epochs']} epochs, batch {c['batch']}, lr {c['lr']}, "
          f"{c['threads']} threads; load average before {sys.argv[4]}, after {sys.argv[5]}", file=out)
    print("| impl | threads | train ms | first loss | final loss | val loss | val acc |", file=out)
    print("|---|---:|---:|---:|---:|---:|---:|", file=out)
    for r in (c, t):
        name = r["impl"] + (f" {r['torch']}" if "torch" in r else "")
        print(f"| {name} | {r['threads']} | {r['train_ms']:.0f} | {r['first_train_loss']:.4f} | "
              f"{r['final_train_loss']:.4f} | {r['final_val_loss']:.4f} | {r['final_val_accuracy']:.4f} |", file=out)
else:
    print(f"BC training, {c['rows']} rows × {c['inputs']} inputs, hidden {c['hidden']}, {c['epochs']} epochs, "
          f"batch {c['batch']}, lr {c['lr']}, same batch order, {c['threads']} threads; "
          f"load average before {sys.argv[4]}, after {sys.argv[5]}", file=out)
    print("| impl | threads | train ms | first loss | final loss |", file=out)
    print("|---|---:|---:|---:|---:|", file=out)
    for r in (c, t):
        name = r["impl"] + (f" {r['torch']}" if "torch" in r else " fine_tune")
        print(f"| {name} | {r['threads']} | {r['train_ms']:.0f} | {r['first_train_loss']:.6f} | "
              f"{r['final_train_loss']:.6f} |", file=out)
    same = "same history" if c["train_policy_same_history"] else "HISTORY DIFFERS from fine_tune"
    print(f"(candle train_policy from scratch: {c['train_policy_ms']:.0f} ms, {same})", file=out)
if len(runs_c) > 1:
    print(f"fastest of {len(runs_c)} runs each; all candle ms: {[round(r['train_ms']) for r in runs_c]}, "
          f"torch ms: {[round(r['train_ms']) for r in runs_t]}", file=out)
ratio = t["train_ms"] / c["train_ms"]
print(f"ratio torch_ms / candle_ms = {ratio:.2f} ({'candle faster' if ratio > 1 else 'torch faster'})"
      + ("" if sys.argv[6] == "release" else "  [debug build: not a timing]"), file=out)
print("", file=out)
s = json.loads(sys.argv[7])
s[m] = {"candle": c, "torch": t, "ratio_torch_over_candle": ratio,
        "candle_ms": [r["train_ms"] for r in runs_c], "torch_ms": [r["train_ms"] for r in runs_t]}
print(json.dumps(s))
PYEOF
)"
    printf '%s\n' "$res" | sed '$d'
    summary="$(printf '%s\n' "$res" | tail -n1)"
done
echo "$summary"
