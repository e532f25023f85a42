#!/usr/bin/env bash
# Times the training of the failure-attribution discriminator D in candle (gtpfa-core) against
# the same network in PyTorch on the CPU: same data set, split, initial weights, epochs, batch,
# learning rate, optimizer (Adam) and class-weighted sampler. Both time the training call only
# (normaliser fit, epochs, per-epoch validation), not data generation, file reading or imports.
#
#   scripts/bench-train.sh                 # 20000 rows, 80 epochs, batch 1024 (D's defaults)
#   scripts/bench-train.sh --quick         # 2000 rows, 5 epochs, debug build (CI: runs, no timing)
#   scripts/bench-train.sh --rows N --epochs E --batch B --threads T
#
# Threads: candle's matrix products use RAYON_NUM_THREADS threads; torch gets the same number
# with torch.set_num_threads. Default 1: D's products are small (batch 1024 × at most 64), a
# second thread gains little, and on a shared machine a busy core makes multi-threaded timings
# (torch's OpenMP pool above all) swing with the other load. `--threads "$(nproc)"` for all
# cores. Needs the .venv-sapien Python (torch); desktop/sapien/install.sh creates it when missing.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
rows=20000 epochs=80 batch=1024 lr=3e-4 seed=0 threads=1 quick=0
out="$root/target/bench-train"
while (($#)); do
    case "$1" in
        --quick) rows=2000 epochs=5 quick=1 ;;
        --rows | --epochs | --batch | --lr | --seed | --threads | --out)
            [[ $# -ge 2 ]] || { echo "bench-train: $1 needs a value" >&2; exit 2; }
            declare "${1#--}=$2"
            shift
            ;;
        -h | --help) sed -n '2,15p' "$0"; exit 0 ;;
        *) echo "bench-train: unknown argument \`$1\` (see --help)" >&2; exit 2 ;;
    esac
    shift
done

py="$root/.venv-sapien/bin/python"
if ! "$py" -c 'import torch, numpy' >/dev/null 2>&1; then
    echo "bench-train: $py has no torch; running desktop/sapien/install.sh" >&2
    py="$("$root/desktop/sapien/install.sh" | tail -n1)"
fi

# --quick (CI) checks that both sides run and agree in kind; it reuses the test (debug) build,
# so its timings say nothing. Timings need the release build.
profile=release
((quick)) && profile=debug
if [[ $profile == release ]]; then
    cargo build --release -q -p gtpfa-core --example train_d_time
else
    cargo build -q -p gtpfa-core --example train_d_time
fi
load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
candle="$(RAYON_NUM_THREADS="$threads" "$root/target/$profile/examples/train_d_time" \
    --rows "$rows" --epochs "$epochs" --batch "$batch" --lr "$lr" --seed "$seed" --out "$out")"
torch="$("$py" "$root/scripts/peer_torch_d.py" "$out" --threads "$threads")"
load_after="$(cut -d' ' -f1-3 /proc/loadavg)"

"$py" - "$candle" "$torch" "$load_before" "$load_after" "$profile" <<'EOF'
import json, sys
c, t = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(f"D training, {c['rows']} rows (0.8 train), {c['epochs']} epochs, batch {c['batch']}, lr {c['lr']}, "
      f"{c['threads']} threads; load average before {sys.argv[3]}, after {sys.argv[4]}")
print("| impl | threads | train ms | first loss | final loss | val loss | val acc |")
print("|---|---:|---:|---:|---:|---:|---:|")
for r in (c, t):
    name = r["impl"] + (f" {r['torch']}" if "torch" in r else "")
    print(f"| {name} | {r['threads']} | {r['train_ms']:.0f} | {r['first_train_loss']:.4f} | "
          f"{r['final_train_loss']:.4f} | {r['final_val_loss']:.4f} | {r['final_val_accuracy']:.4f} |")
ratio = t["train_ms"] / c["train_ms"]
print(f"ratio torch_ms / candle_ms = {ratio:.2f} ({'candle faster' if ratio > 1 else 'torch faster'})"
      + ("" if sys.argv[5] == "release" else "  [debug build: not a timing]"))
print(json.dumps({"candle": c, "torch": t, "ratio_torch_over_candle": ratio}))
EOF
