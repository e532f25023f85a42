#!/usr/bin/env python3
"""The behaviour-cloning policy in PyTorch (CPU), trained like gtpfa's candle trainer.

Peer of ``core/examples/train_bc_time.rs`` (``scripts/bench-train.sh --model bc`` runs both).
Reads the demonstration set, the initial policy and the batch order that the example wrote to
DIR and trains the same network the same way:

- ``nn.Sequential(Linear, ReLU, …, Linear)`` with the sizes of ``meta.json`` (default
  58 → 256 → 256 → 8); initial weights are the candle ones (``init.net.<i>.*.npy``, the
  tensors of ``init.safetensors``);
- inputs and actions standardised with the policy's normalisers (``meta.json``, the same as
  ``init.json``), ``(x − mean) / std``;
- the loss ``Σ w·‖f(x) − a‖² / (d·Σ w)`` per batch; Adam (β 0.9/0.999, ε 1e-8, no weight
  decay: candle_nn's ``ParamsAdamW`` defaults with ``weight_decay`` 0);
- exactly candle's batches: ``epoch_rows.npy`` holds each epoch's rows in the order the candle
  trainer's seeded shuffle gives, cut into batches of ``batch``; the epoch loss is the
  weight-averaged batch loss, as in candle.

With the same order and initial weights the two loss curves differ only by float rounding.
The timing covers normalisation and the epochs (the same part as candle's ``fine_tune``);
reading the files and importing torch are not timed. Prints one JSON line.

    peer_torch_bc.py DIR [--threads T]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def fail(msg: str) -> None:
    print(f"peer_torch_bc: {msg}", file=sys.stderr)
    sys.exit(2)


def load(dir_: str, name: str, np):
    path = os.path.join(dir_, f"{name}.npy")
    try:
        return np.load(path)
    except (OSError, ValueError) as e:
        fail(f"{path}: {e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="folder written by train_bc_time")
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: all cores)")
    a = ap.parse_args()

    meta_path = os.path.join(a.dir, "meta.json")
    try:
        with open(meta_path) as f:
            meta = json.load(f)
        epochs, batch, lr = int(meta["epochs"]), int(meta["batch"]), float(meta["lr"])
        sizes = [int(meta["inputs"]), *map(int, meta["hidden"]), int(meta["actions"])]
        layers = list(meta["layers"])
        adam = meta["adam"]
        in_mean, in_std = meta["input_norm"]["mean"], meta["input_norm"]["std"]
        out_mean, out_std = meta["action_norm"]["mean"], meta["action_norm"]["std"]
    except (OSError, KeyError, TypeError, ValueError) as e:
        fail(f"{meta_path}: {e}")
    if len(layers) != len(sizes) - 1:
        fail(f"{meta_path}: {len(layers)} layers for sizes {sizes}")

    import numpy as np
    import torch
    from torch import nn

    threads = a.threads if a.threads > 0 else (os.cpu_count() or 1)
    torch.set_num_threads(threads)

    x_raw = torch.from_numpy(load(a.dir, "inputs", np).astype(np.float32))
    a_raw = torch.from_numpy(load(a.dir, "actions", np).astype(np.float32))
    w_all = torch.from_numpy(load(a.dir, "weights", np).astype(np.float32))
    rows = torch.from_numpy(load(a.dir, "epoch_rows", np).astype(np.int64))
    n = x_raw.shape[0]
    if x_raw.shape != (n, sizes[0]) or a_raw.shape != (n, sizes[-1]) or w_all.shape != (n,):
        fail(f"{a.dir}: inputs/actions/weights disagree with meta.json")
    if rows.ndim != 2 or rows.shape[0] != epochs or rows.numel() == 0 or rows.max() >= n:
        fail(f"{a.dir}: epoch_rows.npy does not fit {epochs} epochs of {n} rows")

    mods = []
    for i, (d_in, d_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        mods.append(nn.Linear(d_in, d_out))
        if i + 2 < len(sizes):
            mods.append(nn.ReLU())
    model = nn.Sequential(*mods)
    with torch.no_grad():
        lins = [m for m in model if isinstance(m, nn.Linear)]
        for name, lin in zip(layers, lins):
            for part in ("weight", "bias"):
                src = torch.from_numpy(load(a.dir, f"init.{name}.{part}", np).astype(np.float32))
                dst = getattr(lin, part)
                if tuple(src.shape) != tuple(dst.shape):
                    fail(f"{a.dir}: init.{name}.{part}.npy has shape {tuple(src.shape)}, expected {tuple(dst.shape)}")
                dst.copy_(src)
    opt = torch.optim.Adam(
        model.parameters(),
        lr=lr,
        betas=(float(adam["beta1"]), float(adam["beta2"])),
        eps=float(adam["eps"]),
        weight_decay=float(adam["weight_decay"]),
    )
    d = sizes[-1]
    im, is_ = torch.tensor(in_mean, dtype=torch.float32), torch.tensor(in_std, dtype=torch.float32)
    om, os_ = torch.tensor(out_mean, dtype=torch.float32), torch.tensor(out_std, dtype=torch.float32)

    start = time.perf_counter()
    x = ((x_raw - im) / is_).contiguous()
    t = ((a_raw - om) / os_).contiguous()
    train_loss = []
    for e in range(epochs):
        total, weight = 0.0, 0.0
        for b in torch.split(rows[e], batch):
            wb = w_all[b]
            y = model(x[b])
            ws = wb.sum()
            loss = (((y - t[b]) ** 2).sum(dim=1) * wb).sum() / (ws * d)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            bw = ws.item()
            total += loss.item() * bw
            weight += bw
        train_loss.append(total / max(weight, 1e-300))
    ms = (time.perf_counter() - start) * 1e3
    print(
        json.dumps(
            {
                "impl": "torch",
                "model": "bc",
                "torch": torch.__version__,
                "rows": n,
                "epochs": epochs,
                "batch": batch,
                "lr": lr,
                "threads": torch.get_num_threads(),
                "train_ms": ms,
                "first_train_loss": train_loss[0],
                "final_train_loss": train_loss[-1],
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
