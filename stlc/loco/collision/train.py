"""Training the collision MLPs (torch: the optional ``train`` extra; nothing else imports it).

All six networks train at once as one batched model (each pair its own weights), on standardised
inputs and outputs, with Adam on a Huber loss (quadratic below HUBER = 0.01 standard deviations,
~1.5 mm, linear above: it targets the mean absolute error) and a one-cycle learning-rate schedule.
A small validation split (``val_fraction`` of the shuffled set) is reported; the acceptance
figures come from an independent set of another seed (``bench/collision.py``).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from stlc.errors import StlcError
from stlc.loco.collision.data import FEATURES, load
from stlc.loco.collision.model import HIDDEN, CollisionModel
from stlc.loco.collision.pairs import PAIRS

#: Training defaults (chosen by measurement, docs/collision.md: the number of Adam steps matters
#: most; a peak rate of 1e-2 beat 3e-3, and Huber beat the squared error on the MAE).
EPOCHS = 150
BATCH = 256
LR = 1e-2
HUBER = 0.01


def _torch():
    try:
        import torch
    except ImportError as err:
        raise StlcError(
            "training the collision model needs torch: pip install 'stlc[train]' "
            "(evaluation does not)"
        ) from err
    return torch


def train(
    data: str | os.PathLike,
    epochs: int = EPOCHS,
    batch: int = BATCH,
    lr: float = LR,
    seed: int = 0,
    val_fraction: float = 0.01,
    threads: int | None = None,
    progress: bool = True,
) -> CollisionModel:
    """Fit the six MLPs to a data set written by ``stlc collision generate``."""
    torch = _torch()
    from tqdm import tqdm

    ds = load(data)
    if len(ds) < 100:
        raise StlcError(f"{data}: {len(ds)} samples are too few to train on")
    if threads:
        torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(ds))
    n_val = max(1, int(val_fraction * len(ds)))
    x_all, y_all = ds.features[order], ds.distances[order]
    x_mean, x_scale = x_all.mean(0), x_all.std(0)
    y_mean, y_scale = y_all.mean(0), y_all.std(0)
    x = torch.tensor((x_all - x_mean) / x_scale, dtype=torch.float32)
    y = torch.tensor((y_all - y_mean) / y_scale, dtype=torch.float32)
    x_tr, y_tr, x_va, y_va = x[n_val:], y[n_val:], x[:n_val], y[:n_val]

    P, H, D = len(PAIRS), HIDDEN, len(FEATURES)
    params = {
        "w1": _init(torch, (P, H, D), D), "b1": torch.zeros(P, H),
        "w2": _init(torch, (P, H, H), H), "b2": torch.zeros(P, H),
        "w3": _init(torch, (P, H), H), "b3": torch.zeros(P),
    }  # fmt: skip
    for p in params.values():
        p.requires_grad_(True)

    def forward(xb):
        h1 = torch.tanh(torch.einsum("phd,nd->pnh", params["w1"], xb) + params["b1"][:, None])
        h2 = torch.tanh(torch.einsum("pkh,pnh->pnk", params["w2"], h1) + params["b2"][:, None])
        return (torch.einsum("pnh,ph->np", h2, params["w3"]) + params["b3"]).contiguous()

    opt = torch.optim.Adam(params.values(), lr=lr)
    steps = epochs * (-(-len(x_tr) // batch))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.05)
    scale = torch.tensor(y_scale, dtype=torch.float32)
    t0 = time.perf_counter()
    history = []
    bar = tqdm(range(epochs), unit="epoch", disable=not progress)
    for _ in bar:
        perm = torch.randperm(len(x_tr))
        for s in range(0, len(x_tr), batch):
            idx = perm[s : s + batch]
            residual = forward(x_tr[idx]) - y_tr[idx]
            loss = torch.nn.functional.huber_loss(residual, torch.zeros_like(residual), delta=HUBER)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
        with torch.no_grad():
            mae = (torch.abs(forward(x_va) - y_va) * scale).mean(0).numpy()
        history.append(mae.tolist())
        bar.set_postfix(val_mae_mm=f"{1e3 * mae.max():.2f}")
    seconds = time.perf_counter() - t0
    arrays = {k: v.detach().double().numpy() for k, v in params.items()}
    arrays.update(x_mean=x_mean, x_scale=x_scale, y_mean=y_mean, y_scale=y_scale)
    meta: dict[str, Any] = {
        "data": os.path.basename(str(data)), "samples": len(ds), "data_seed": ds.seed,
        "epochs": epochs, "batch": batch, "lr": lr, "huber": HUBER, "seed": seed,
        "train_seconds": seconds,
        "threads": torch.get_num_threads(), "val_mae": dict(zip(PAIRS, history[-1], strict=True)),
        "val_mae_history_max": [max(h) for h in history], "torch": torch.__version__,
    }  # fmt: skip
    return CollisionModel(arrays, meta)


def _init(torch, shape: tuple[int, ...], fan_in: int):
    """Xavier-uniform initialisation for tanh layers."""
    fan_out = shape[-2] if len(shape) == 3 else 1
    bound = float(np.sqrt(6.0 / (fan_in + fan_out)))
    return torch.empty(shape).uniform_(-bound, bound)
