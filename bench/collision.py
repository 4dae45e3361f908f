"""Collision MLPs: evaluation rates and accuracy against MuJoCo's ground truth.

    python bench/collision.py [--heldout FILE.npz] [--weights W.npz] [--n-truth 1000]

Prints evaluations per second (one state at a time with numpy and CasADi, and batched), next to
the ground truth (IK + mj_geomDistance) measured in the same run, and the per-pair mean and max
absolute error on a held-out set (``--heldout``: a file from ``stlc collision generate`` with a
seed other than the training set's; default: a fresh set of --n-heldout samples, seed 1).
Single-threaded BLAS, so the figures are per core.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # per-core figures: before numpy loads BLAS
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time

import casadi as ca
import numpy as np

from stlc.loco.collision.data import GroundTruth, load, sample_rom
from stlc.loco.collision.model import CollisionModel
from stlc.sim.cassie import PAIRS


def _rate(fn, n: int, repeat: int = 3) -> float:
    """Best of ``repeat`` runs of ``fn()`` (which does ``n`` evaluations): evaluations per
    second of this process's CPU time (the machine is shared: wall time would count the
    other processes' turns)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return n / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None, help="weights (default: shipped)")
    parser.add_argument("--heldout", default=None, help="held-out data set (.npz)")
    parser.add_argument("--n-heldout", type=int, default=5000)
    parser.add_argument("--n-truth", type=int, default=1000)
    args = parser.parse_args()

    model = CollisionModel.load(args.weights)
    rng = np.random.default_rng(2024)
    com, swing = sample_rom(rng, 1_000_000)
    feats = np.concatenate([com, swing], axis=1)
    states = np.concatenate([com, np.zeros_like(com), swing], axis=1)

    n1 = 20000
    single_np = _rate(lambda: [model.predict_features(x) for x in feats[:n1]], n1)
    g = model.casadi("left")
    xs = [s for s in states[:n1]]
    single_ca = _rate(lambda: [g(x) for x in xs], n1)
    nmap = 100_000
    block = states[:nmap].T.copy()
    gmap = g.map(nmap)
    inner_ca = _rate(lambda: gmap(block), nmap)
    jac = ca.Function("J", [g.mx_in(0)], [ca.jacobian(g(g.mx_in(0)), g.mx_in(0))]).map(nmap)
    inner_jac = _rate(lambda: jac(block), nmap)
    gjit = model.casadi("left", jit=True)
    gjit_map = gjit.map(nmap)
    jit_ca = _rate(lambda: gjit_map(block), nmap)
    jit_py = _rate(lambda: [gjit(x) for x in xs], n1)
    batched = _rate(lambda: model.predict_features(feats), len(feats))
    batched_right = _rate(lambda: model.predict_features(feats, "right"), len(feats))

    truth = GroundTruth()
    m = args.n_truth
    gt = _rate(lambda: truth.batch(com[:m], swing[:m]), m, repeat=1)

    print("collision MLPs, evaluations per second of CPU time (one core, single-threaded BLAS)")
    print(f"  ground truth (IK + mj_geomDistance)     {gt:12,.0f} /s   1x   (paper: 1 kHz)")
    for name, r in (
        ("numpy, one state per call", single_np),
        ("CasADi, one state per Python call", single_ca),
        ("CasADi, per state inside CasADi (map)", inner_ca),
        ("CasADi, Jacobian per state inside CasADi", inner_jac),
        ("CasADi jit (C), one state per Python call", jit_py),
        ("CasADi jit (C), per state inside CasADi", jit_ca),
        ("numpy batched (1e6 states), left", batched),
        ("numpy batched (1e6 states), right", batched_right),
    ):
        print(f"  {name:<40}{r:12,.0f} /s   {r / gt:,.0f}x")
    print("  targets: one at a time >= 100 kHz (paper), batched >= 1e6/s")

    if args.heldout:
        ds = load(args.heldout)
        f, d, source = ds.features, ds.distances, f"{args.heldout} (seed {ds.seed})"
        if ds.seed == model.meta.get("data_seed"):
            print(f"WARNING: held-out seed {ds.seed} is the training set's seed")
    else:
        rng = np.random.default_rng(1)
        c, s = sample_rom(rng, int(args.n_heldout * 1.3))
        d, ok, _ = truth.batch(c, s)
        f, d = np.concatenate([c, s], axis=1)[ok][: args.n_heldout], d[ok][: args.n_heldout]
        source = "fresh samples, seed 1"
    err = np.abs(model.predict_features(f) - d)
    near = d.min(1) < 0.1
    trained = f"{model.meta.get('samples', 0):,} samples (seed {model.meta.get('data_seed')})"
    print(f"accuracy on {len(f):,} held-out samples ({source}); trained on {trained}")
    print(f"  {'pair':<6}{'MAE (mm)':>10}{'max (mm)':>10}{'MAE near (mm)':>15}")
    for i, p in enumerate(PAIRS):
        print(f"  {p:<6}{1e3 * err[:, i].mean():>10.3f}{1e3 * err[:, i].max():>10.2f}"
              f"{1e3 * err[near, i].mean():>15.3f}")  # fmt: skip
    print(f"  'near': {near.sum():,} samples with some pair distance below 0.1 m")


if __name__ == "__main__":
    main()
