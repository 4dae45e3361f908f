"""Throughput of the exact monitor (``robustness_trace``) in samples per second.

    python bench/monitor.py [--repeat N] [--budget S]

F1 = always[0,100](x >= 0 or eventually[0,20](y <= 0.5))
F2 = (x >= 0.1) until[0,50] (y >= 0.2)
F3 = always[0,10] of a conjunction of 20 predicates over x and y
at T = 1e4, 1e5, 1e6 samples, and F1 with its always-window 100 vs 1000 (the 10x longer window
should cost about the same: sliding-window extrema take ceil(log2 w) passes).

Each figure is the best of at least N runs, more while they take less than S seconds in all
(the machine is shared: the best run is the one least disturbed). With rtamt importable (it is
not a dependency: install it into a separate venv together with stlc), its offline discrete-time
monitor runs the same formulas at T = 1e4 in the same process, once each, and the ratios are
printed with a check that both give the same robustness trace.
"""

from __future__ import annotations

import argparse
import time
from importlib.metadata import version

import numpy as np

import stlc

SPEC = """
signal x, y
param W = 100
spec F1 := always[0, W] (x >= 0 or eventually[0, 20] (y <= 0.5))
spec F2 := (x >= 0.1) until[0, 50] (y >= 0.2)
spec F3 := always[0, 10] (and i in 0..19: x - 0.1 * i * y >= -3 + 0.1 * i)
"""

#: The same formulas in RTAMT's syntax.
RTAMT = {
    "F1": "always[0:100]((x >= 0) or (eventually[0:20](y <= 0.5)))",
    "F2": "(x >= 0.1) until[0:50] (y >= 0.2)",
    "F3": "always[0:10](" + " and ".join(f"(x - {0.1 * i}*y >= {-3 + 0.1 * i})"
                                         for i in range(20)) + ")",
}  # fmt: skip

TARGET_F3_1E4 = 2e7  # samples/s (issue 14)
TARGET_RTAMT = 1000  # x RTAMT for F3 at T = 1e4 (issue 14)


def best_time(fn, repeat: int, budget: float) -> float:
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start < budget:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def signals(rng: np.random.Generator, T: int) -> dict[str, np.ndarray]:
    return {"x": rng.normal(size=T).cumsum() * 0.01, "y": rng.normal(size=T)}


def rtamt_ratios(spec: stlc.Spec, sig: dict[str, np.ndarray], rates: dict) -> float | None:
    """RTAMT's time per formula on ``sig``; the ratio for F3, or None without rtamt."""
    try:
        import rtamt
    except ImportError:
        print("\nrtamt is not importable: no RTAMT ratios (see the docstring)")
        return None
    T = len(sig["x"])
    data = {"time": list(range(T)), "x": sig["x"].tolist(), "y": sig["y"].tolist()}
    print(f"\nRTAMT {version('rtamt')} (offline, discrete time), T = {T}, one run each:")
    ratio = None
    for name, text in RTAMT.items():
        mon = rtamt.StlDiscreteTimeOfflineSpecification()
        mon.declare_var("x", "float")
        mon.declare_var("y", "float")
        mon.spec = text
        mon.parse()
        t0 = time.perf_counter()
        out = mon.evaluate(data)
        t = time.perf_counter() - t0
        same = np.array_equal([v for _, v in out], spec.formula(name).robustness_trace(sig))
        r = rates[name, T] * t / T
        print(f"  {name}: {t:.2f} s, {T / t:.3g} samples/s; stlc {r:.0f}x faster, "
              f"{'same' if same else 'DIFFERENT'} robustness trace")  # fmt: skip
        if name == "F3":
            ratio = r
    return ratio


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="at least this many runs per figure")
    ap.add_argument("--budget", type=float, default=0.5, help="seconds per figure, at most "
                    "about (runs go on while they take less)")  # fmt: skip
    args = ap.parse_args()
    spec = stlc.parse(SPEC, "bench.stl")
    rng = np.random.default_rng(0)
    print(f"{'formula':<10}{'T':>10}{'time [ms]':>12}{'samples/s':>14}")
    rates = {}
    sigs = {}
    for T in (10_000, 100_000, 1_000_000):
        sig = sigs[T] = signals(rng, T)
        for name in ("F1", "F2", "F3"):
            phi = spec.formula(name)
            t = best_time(lambda phi=phi, sig=sig: phi.robustness_trace(sig), args.repeat,
                          args.budget)  # fmt: skip
            rates[name, T] = T / t
            print(f"{name:<10}{T:>10}{t * 1e3:>12.3f}{T / t:>14.3g}")
    T = 100_000
    sig = signals(rng, T)
    w = {}
    for W in (100, 1000):
        phi = spec.formula("F1", W=W)
        w[W] = best_time(lambda phi=phi: phi.robustness_trace(sig), args.repeat, args.budget)
        print(f"F1 W={W:<5}{T:>10}{w[W] * 1e3:>12.3f}{T / w[W]:>14.3g}")
    print(f"\nwindow 1000 vs 100: {w[1000] / w[100]:.2f}x the time (target < 1.5x)")
    print("targets at T = 1e5: F1, F3 >= 1e7 samples/s; F2 >= 3e6 samples/s")
    for name, target in (("F1", 1e7), ("F2", 3e6), ("F3", 1e7)):
        rate = rates[name, 100_000]
        print(f"  {name}: {rate:.3g} samples/s  {'ok' if rate >= target else 'BELOW TARGET'}")
    rate = rates["F3", 10_000]
    print(f"target at T = 1e4: F3 >= {TARGET_F3_1E4:.0e} samples/s\n  F3: {rate:.3g} samples/s  "
          f"{'ok' if rate >= TARGET_F3_1E4 else 'BELOW TARGET'}")  # fmt: skip
    ratio = rtamt_ratios(spec, sigs[10_000], rates)
    if ratio is not None:
        print(f"target: F3 at T = 1e4 >= {TARGET_RTAMT}x RTAMT\n  F3: {ratio:.0f}x  "
              f"{'ok' if ratio >= TARGET_RTAMT else 'BELOW TARGET'}")  # fmt: skip


if __name__ == "__main__":
    main()
