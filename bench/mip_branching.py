"""The MIP backend's branching orders off the benchmark: random either-or problems.

    python bench/mip_branching.py [--seed 9090] [--cases 12] [--horizon 30]
                                  [--out out/mip_branching]

Draws ``--cases`` variants of specs/benchmarks/either_or.toml (the two targets, the goal and
the obstacle at random places of the 10 x 10 field, unit boxes but the obstacle, 2 x 2; the
start at random, with its L1 cost) from ``--seed`` (the branching order was measured on the
benchmark itself, never on these), solves each with SCIP (satisfy-first, the default for a
cost) in both branching orders, ``windows-first`` (the default: stlc.synth.mip) and SCIP's
own (``solver``), and prints per case the CPU time, the branch-and-bound nodes and whether
both found the same optimum (objective rho - w sum |u| within the solvers' gap 1e-4), then
the geometric mean of the ratio own / windows-first. Rows go to OUT/mip_branching.csv.
(From a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import statistics
from pathlib import Path

import numpy as np

from stlc.scenario import load_scenario
from stlc.synth.mip import BRANCHINGS
from stlc.synth.mip_solvers import DEFAULT_REL_GAP as GAP

SCENARIO = Path(__file__).resolve().parents[1] / "specs" / "benchmarks" / "either_or.toml"


def _box(rng: np.random.Generator, size: float) -> list[float]:
    x, y = rng.uniform(0.5, 9.5 - size, 2)
    return [float(x), float(x + size), float(y), float(y + size)]


def draw(rng: np.random.Generator, base):
    """An either-or scenario with the boxes and the start drawn at random."""
    params = {"target1": _box(rng, 1.0), "target2": _box(rng, 1.0), "goal": _box(rng, 1.0),
              "obstacle": _box(rng, 2.0)}  # fmt: skip
    x0 = np.concatenate([rng.uniform(0.5, 9.5, 2), np.zeros(2)])
    return dataclasses.replace(base, params={**base.params, **params}, x0=x0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=9090)
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--horizon", type=int, default=30)
    ap.add_argument("--time-limit", type=float, default=120.0, help="per solve [s]")
    ap.add_argument("--out", type=Path, default=Path("out/mip_branching"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    base = load_scenario(SCENARIO)
    rng = np.random.default_rng(args.seed)
    rows, ratios = [], []
    print(f"{'case':>4}" + "".join(f"{b + ' cpu [s]':>22}{'nodes':>8}" for b in BRANCHINGS)
          + f"{'own / windows':>15}  same optimum")  # fmt: skip
    for case in range(args.cases):
        sc = draw(rng, base)
        plans = {b: sc.plan(horizon=args.horizon, solver="SCIP", branching=b,
                            time_limit=args.time_limit) for b in BRANCHINGS}  # fmt: skip
        objs = {b: (p.rho - sc.cost.weight * np.abs(p.u).sum() if p.u is not None else None)
                for b, p in plans.items()}  # fmt: skip
        cpu = {b: p.info.get("solve_cpu_time", float("nan")) for b, p in plans.items()}
        solved = all(p.status == "optimal" for p in plans.values())
        same = solved and abs(objs[BRANCHINGS[0]] - objs[BRANCHINGS[1]]) <= GAP * max(
            1.0, abs(objs[BRANCHINGS[0]]))  # fmt: skip
        ratio = cpu[BRANCHINGS[1]] / cpu[BRANCHINGS[0]]
        if solved:
            ratios.append(ratio)
        cells = "".join(f"{cpu[b]:>22.3f}{plans[b].info.get('nodes', '-')!s:>8}"
                        for b in BRANCHINGS)  # fmt: skip
        verdict = "yes" if same else f"NO: {[p.status for p in plans.values()]}"
        print(f"{case:>4}{cells}{ratio:>15.2f}  {verdict}")
        for b, p in plans.items():
            rows.append({"seed": args.seed, "case": case, "T": args.horizon, "branching": b,
                         "status": p.status, "cpu_s": cpu[b], "nodes": p.info.get("nodes"),
                         "rho": p.rho, "objective": objs[b], "params": sc.params,
                         "x0": sc.x0.tolist()})  # fmt: skip
    with (args.out / "mip_branching.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    if ratios:
        print(f"own / windows-first CPU: geometric mean {statistics.geometric_mean(ratios):.2f}x,"
              f" min {min(ratios):.2f}x, max {max(ratios):.2f}x over {len(ratios)} solved cases")
    print(f"rows in {args.out / 'mip_branching.csv'}")


if __name__ == "__main__":
    main()
