#!/usr/bin/env python3
"""The failure-attribution discriminator D in PyTorch (CPU), trained like gtpfa's candle trainer.

Peer of ``core/examples/train_d_time.rs`` (``scripts/bench-train.sh`` runs both). Reads the data
set, the train/validation split and the initial weights that the example wrote to DIR, and
trains the same network the same way:

- four encoders (task, state, grasp, ξ), each ``Linear → ReLU → Linear → ReLU`` (32 hidden,
  16 out), concatenated, then ``Linear(64, 64) → ReLU → Linear(64, 3)``; initial weights are
  the candle ones, loaded from ``init.*.npy``;
- per-feature standardisation fitted on the training rows (population std, a std below 1e-6
  only centres), as ``Normaliser::fit``;
- soft cross-entropy ``mean −Σ t·log_softmax``; Adam (β 0.9/0.999, ε 1e-8, no weight decay);
- each epoch a class-weighted draw with replacement of as many rows as the training split has,
  probability ∝ 1 / size of the row's class (class = argmax of the target), cut into batches in
  draw order; validation loss and accuracy after each epoch.

The sampler uses torch's RNG (seeded), not candle's ChaCha stream, so the batches differ in
detail while following the same distribution. The timing covers the same part as the candle
side: normaliser fit, the epochs and the per-epoch validation; reading the files and importing
torch are not timed. Prints one JSON line.

    peer_torch_d.py DIR [--epochs E] [--batch B] [--lr LR] [--seed S] [--threads T]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

GROUPS = ("task", "state", "grasp", "xi")


def fail(msg: str) -> None:
    print(f"peer_torch_d: {msg}", file=sys.stderr)
    sys.exit(2)


def load(dir_: str, name: str, np):
    path = os.path.join(dir_, f"{name}.npy")
    try:
        return np.load(path)
    except (OSError, ValueError) as e:
        fail(f"{path}: {e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="folder written by train_d_time")
    ap.add_argument("--epochs", type=int)
    ap.add_argument("--batch", type=int)
    ap.add_argument("--lr", type=float)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: all cores)")
    a = ap.parse_args()

    meta_path = os.path.join(a.dir, "meta.json")
    try:
        with open(meta_path) as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{meta_path}: {e}")
    try:
        epochs = a.epochs if a.epochs is not None else int(meta["epochs"])
        batch = a.batch if a.batch is not None else int(meta["batch"])
        lr = a.lr if a.lr is not None else float(meta["lr"])
        seed = a.seed if a.seed is not None else int(meta["seed"])
        layers = list(meta["layers"])
    except (KeyError, TypeError, ValueError) as e:
        fail(f"{meta_path}: bad or missing field: {e}")
    if epochs <= 0 or batch <= 0 or not lr > 0:
        fail("epochs, batch and lr must be positive")

    import numpy as np
    import torch
    from torch import nn

    threads = a.threads if a.threads > 0 else (os.cpu_count() or 1)
    torch.set_num_threads(threads)
    torch.manual_seed(seed)

    xs = [load(a.dir, g, np).astype(np.float32) for g in GROUPS]
    targets = load(a.dir, "targets", np).astype(np.float32)
    train_idx = load(a.dir, "train_idx", np).astype(np.int64)
    val_idx = load(a.dir, "val_idx", np).astype(np.int64)
    n = targets.shape[0]
    if any(x.ndim != 2 or x.shape[0] != n for x in xs) or targets.shape != (n, 3):
        fail(f"{a.dir}: feature/target arrays disagree in shape")
    if train_idx.size == 0 or train_idx.max() >= n or (val_idx.size and val_idx.max() >= n):
        fail(f"{a.dir}: split indices out of range")
    init = {name: torch.from_numpy(load(a.dir, f"init.{name}", np).astype(np.float32)) for name in layers}

    def mlp(sizes, final_relu):
        mods = []
        for i, (d_in, d_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            mods.append(nn.Linear(d_in, d_out))
            if i + 2 < len(sizes) or final_relu:
                mods.append(nn.ReLU())
        return nn.Sequential(*mods)

    class D(nn.Module):
        def __init__(self, dims):
            super().__init__()
            self.enc = nn.ModuleList(mlp([d, 32, 16], True) for d in dims)
            self.head = mlp([64, 64, 3], False)

        def forward(self, x):
            return self.head(torch.cat([e(xi) for e, xi in zip(self.enc, x)], dim=1))

    model = D([x.shape[1] for x in xs])
    # candle names linear layers `<prefix>.<k>`; in a Sequential the k-th Linear sits at 2k.
    with torch.no_grad():
        linears = [(f"enc{g}", m) for g, m in enumerate(model.enc)] + [("head", model.head)]
        for prefix, seq in linears:
            lins = [m for m in seq if isinstance(m, nn.Linear)]
            for k, lin in enumerate(lins):
                for part in ("weight", "bias"):
                    key = f"{prefix}.{k}.{part}"
                    if key not in init:
                        fail(f"{a.dir}: init.{key}.npy missing")
                    src, dst = init[key], getattr(lin, part)
                    if tuple(src.shape) != tuple(dst.shape):
                        fail(f"{a.dir}: init.{key}.npy has shape {tuple(src.shape)}, expected {tuple(dst.shape)}")
                    dst.copy_(src)

    raw = [torch.from_numpy(x) for x in xs]
    t_all = torch.from_numpy(targets)
    cls = torch.from_numpy(np.argmax(targets, axis=1))  # ties: the first, as Mode::argmax
    tr = torch.from_numpy(train_idx)
    va = torch.from_numpy(val_idx)
    gen = torch.Generator().manual_seed(seed + 1)
    opt = torch.optim.Adam(model.parameters(), lr=lr, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.0)

    def soft_ce(logits, t):
        return -(t * torch.log_softmax(logits, dim=1)).sum(dim=1).mean()

    start = time.perf_counter()
    # Normaliser fit on the training rows (f64 sums, population std; tiny std only centres).
    xn = []
    for x in raw:
        xt = x[tr].double()
        mean = xt.mean(dim=0)
        std = (xt.pow(2).mean(dim=0) - mean.pow(2)).clamp(min=0.0).sqrt()
        std = torch.where(std < 1e-6, torch.ones_like(std), std)
        xn.append(((x - mean.float()) / std.float()).contiguous())
    counts = torch.bincount(cls[tr], minlength=3).double()
    w = 1.0 / counts[cls[tr]]
    val_x = [x[va] for x in xn]
    val_t = t_all[va]
    val_c = cls[va]
    train_loss, val_loss, val_acc = [], [], []
    for _ in range(epochs):
        model.train()
        order = tr[torch.multinomial(w, tr.numel(), replacement=True, generator=gen)]
        total, count = 0.0, 0
        for b in torch.split(order, batch):
            logits = model([x[b] for x in xn])
            loss = soft_ce(logits, t_all[b])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * b.numel()
            count += b.numel()
        train_loss.append(total / max(count, 1))
        if va.numel():
            with torch.no_grad():
                logits = model(val_x)
                val_loss.append(soft_ce(logits, val_t).item())
                val_acc.append((logits.argmax(dim=1) == val_c).double().mean().item())
    ms = (time.perf_counter() - start) * 1e3
    nan = float("nan")
    print(
        json.dumps(
            {
                "impl": "torch",
                "torch": torch.__version__,
                "rows": n,
                "epochs": epochs,
                "batch": batch,
                "lr": lr,
                "threads": torch.get_num_threads(),
                "train_ms": ms,
                "first_train_loss": train_loss[0],
                "final_train_loss": train_loss[-1],
                "final_val_loss": val_loss[-1] if val_loss else nan,
                "final_val_accuracy": val_acc[-1] if val_acc else nan,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
