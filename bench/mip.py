"""The MIP backend on the stlpy-style scenarios, with and without their control cost.

    python bench/mip.py [--out out/mip] [--horizons 10,20,30,40,50] [--time-limit 600]
                        [--costs "l1 0.01,none"] [--reduced] [--repeat N]

1. reach_avoid and either_or (specs/benchmarks/*.toml) at T = 10..50, each with its L1 control
   cost (``l1 0.01``: a MILP whose objective is rho - 0.01 sum |u|) and without it (``none``:
   max rho), solved by every solver (HiGHS, SCIP) and strategy (``direct``: the
   least-violating MILP at once, what stlc did before issue 14; ``satisfy``: rho >= 0 first;
   ``target``, without the cost only: rho >= the LP relaxation's bound first), SCIP with
   both branching orders (``windows-first``, the default: choices among time windows first;
   ``solver``, SCIP's own, marked ``/own``):
   solve time, the process's CPU time of the solve, branch-and-bound nodes, and the check that
   every plan is optimal with rho = rho_check > 0 and the same objective. The table sets the
   default choice (``solver="auto"``, ``strategy="auto"``: stlc.synth.mip.AUTO) against
   HiGHS/direct, the default before (acceptance: >= 3x faster at every T, same optimum).
   ``--reduced`` adds the reduced encoding (HiGHS and SCIP, direct).
2. Build time of reach_avoid at T = 25, 50, 100, 200 (median of 5; build = everything before
   the solver starts, as Plan.build_time reports it: encoding, dynamics, cvxpy's compilation
   to solver form), a least-squares line through it (linear growth), and the ratio of the
   build to the default solve at T = 50 (acceptance: < 20 %).

Solve results are appended to OUT/mip.csv; a rerun skips the rows already there (delete the
file to measure again). Timings are wall-clock on a shared machine: compare within a run, and
read the CPU column and the node counts when the machine is loaded.
(From a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

from tqdm import tqdm

from stlc.scenario import load_scenario
from stlc.synth.mip import AUTO, BRANCHINGS, cost_class
from stlc.synth.mip_solvers import DEFAULT_REL_GAP as GAP

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
SCENARIOS = ("reach_avoid", "either_or")
COSTS = ("l1 0.01", "none")
#: (encoding, solver, strategy, branching); the first is the default before issue 14. HiGHS
#: takes no branching order (its rows say "solver"); SCIP runs with both.
STRATEGIES = ("direct", "satisfy", "target")
CONFIGS = [("standard", "HIGHS", g, "solver") for g in STRATEGIES] + [
    ("standard", "SCIP", g, b) for g in STRATEGIES for b in BRANCHINGS]  # fmt: skip
REDUCED = [("reduced", s, "direct", "solver") for s in ("HIGHS", "SCIP")]
ENCODINGS = ("standard", "reduced")
FIELDS = ["scenario", "cost", "T", "encoding", "solver", "strategy", "branching", "run", "status",
          "binaries",
          "continuous", "constraints", "build_s", "solve_s", "cpu_s", "nodes", "rho",
          "rho_check", "objective", "path", "message"]  # fmt: skip


def _scenario(name: str, cost: str):
    sc = load_scenario(BENCH / f"{name}.toml")
    if cost == "none":
        sc.cost = None
    else:
        assert sc.cost is not None and f"{sc.cost.norm} {sc.cost.weight:g}" == cost, sc.cost
    return sc


def default_config(sc) -> tuple[str, str, str, str]:
    """What stlc.plan picks for the scenario when neither solver nor strategy is given."""
    return ("standard", *AUTO[cost_class(sc.cost)], BRANCHINGS[0])


def _key(r: dict) -> tuple:
    """A result row's problem and configuration (rows written before the branching column
    ran with SCIP's own order)."""
    return (r["scenario"], r["cost"], int(r["T"]), r["encoding"], r["solver"], r["strategy"],
            r.get("branching") or "solver")  # fmt: skip


def _applies(config: tuple[str, str, str, str], cost: str) -> bool:
    """Whether a configuration is measured with a cost (``target`` is satisfy-first there)."""
    return config[2] != "target" or cost == "none"


def solve_all(out: Path, horizons: list[int], time_limit: float, configs: list,
              costs: tuple[str, ...] = COSTS, repeat: int = 1) -> list[dict]:  # fmt: skip
    """Solve every problem and configuration ``repeat`` times (in turn: run 0 of all, then run
    1, so that a change of the machine's speed reaches every configuration alike)."""
    path = out / "mip.csv"
    rows = list(csv.DictReader(path.open())) if path.exists() else []
    done = {(*_key(r), int(r.get("run") or 0)) for r in rows}
    todo = [(n, c, T, *cfg, run) for run in range(repeat) for n in SCENARIOS for c in costs
            for T in horizons for cfg in configs
            if _applies(cfg, c) and (n, c, T, *cfg, run) not in done]  # fmt: skip
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, FIELDS)
        if new:
            writer.writeheader()
        for name, cost, T, enc, solver, strategy, branching, run in tqdm(
                todo, desc="solves", disable=not todo):  # fmt: skip
            sc = _scenario(name, cost)
            p = sc.plan(horizon=T, solver=solver, encoding=enc, strategy=strategy,
                        branching=branching, time_limit=time_limit)  # fmt: skip
            penalty = 0.0 if sc.cost is None or p.u is None else sc.cost.weight * abs(p.u).sum()
            row = {"scenario": name, "cost": cost, "T": T, "encoding": enc, "solver": solver,
                   "strategy": strategy, "branching": branching, "run": run,
                   "status": p.status,
                   "binaries": p.sizes.get("binary"),
                   "continuous": p.sizes.get("continuous"),
                   "constraints": p.sizes.get("constraints"), "build_s": p.build_time,
                   "solve_s": p.solve_time, "cpu_s": p.info.get("solve_cpu_time"),
                   "nodes": p.info.get("nodes"), "rho": p.rho, "rho_check": p.rho_check,
                   "objective": p.rho - penalty, "path": "; ".join(p.info.get("path", [])),
                   "message": p.message}  # fmt: skip
            writer.writerow(row)
            fh.flush()
            rows.append({k: str(v) for k, v in row.items()})
    return rows


def _ok(r: dict) -> bool:
    return (r["status"] == "optimal" and float(r["rho_check"]) > 0
            and abs(float(r["rho"]) - float(r["rho_check"])) <= 1e-6)  # fmt: skip


def print_solves(rows: list[dict], horizons: list[int], configs: list,
                 costs: tuple[str, ...] = COSTS) -> None:  # fmt: skip
    runs: dict[tuple, list[dict]] = {}
    for r in rows:
        runs.setdefault(_key(r), []).append(r)

    def get(key: tuple) -> dict | None:
        """The runs of a problem and configuration as one row: median times, the first
        status that is not optimal, every run kept (``runs``) for the checks."""
        rs = runs.get(key)
        if not rs:
            return None
        bad = [r for r in rs if r["status"] != "optimal"]
        return {**(bad or rs)[0], "runs": rs,
                **{k: statistics.median(float(r[k]) for r in rs) for k in ("solve_s", "cpu_s")}}
    labels = [(f"{s}/{g}" if e == "standard" else f"red/{s}")
              + ("/own" if s == "SCIP" and b == "solver" else "")
              for e, s, g, b in configs]  # fmt: skip
    speedups = []
    for name in SCENARIOS:
        for cost in costs:
            default = default_config(_scenario(name, cost))
            print(f"\n{name}, cost {cost}: solve [s] per solver/strategy (standard encoding "
                  f"unless 'red'); default {default[1]}/{default[2]}; today = HIGHS/direct; ok "
                  "= all optimal, |rho - rho_check| <= 1e-6, rho_check > 0, objectives within "
                  "the solvers' relative gap 1e-4; SCIP branches windows-first unless '/own' "
                  "(its own order)")  # fmt: skip
            print(f"{'T':>4}{'bin':>6}" + "".join(f"{lab:>15}" for lab in labels)
                  + f"{'today/default':>15}{'cpu ratio':>11}{'rho':>8}  ok")  # fmt: skip
            for T in horizons:
                cells = [get((name, cost, T, *cfg)) if _applies(cfg, cost) else "-"
                         for cfg in configs]  # fmt: skip
                base = get((name, cost, T, *configs[0]))
                dflt = get((name, cost, T, *default))
                if any(c is None for c in cells) or dflt is None:
                    continue
                measured = [r for c in cells if c != "-" for r in c["runs"]]
                objs = [float(c["objective"]) for c in measured]
                ok = all(map(_ok, measured)) and max(objs) - min(objs) <= GAP * max(objs)
                times = "".join(f"{c:>15}" if c == "-" else f"{float(c['solve_s']):>15.3f}"
                                if c["status"] == "optimal" else f"{c['status']:>15}"
                                for c in cells)  # fmt: skip
                ratio = float(base["solve_s"]) / float(dflt["solve_s"])
                cpu = float(base["cpu_s"]) / float(dflt["cpu_s"])
                speedups.append((ratio, cpu))
                print(f"{T:>4}{base['binaries']:>6}{times}{ratio:>15.1f}{cpu:>11.1f}"
                      f"{float(dflt['rho_check']):>8.4f}  {'yes' if ok else 'NO'}")  # fmt: skip
    for i, what in enumerate(("wall", "CPU")):
        r = [pair[i] for pair in speedups]
        if r:
            print(f"today / default solve time ({what}): min {min(r):.1f}x, geometric mean "
                  f"{statistics.geometric_mean(r):.1f}x over {len(r)} problems")


def build_scaling(rows: list[dict], repeat: int = 5) -> None:
    sc = load_scenario(BENCH / "reach_avoid.toml")
    sc.plan(horizon=10, time_limit=1e-3)  # warm imports and caches
    horizons = (25, 50, 100, 200)
    print("\nreach_avoid build time (median of 5; the solver is stopped at once)")
    print(f"{'T':>5}{'std [ms]':>10}{'red [ms]':>10}{'std / sample [us]':>19}"
          f"{'std encode [ms]':>17}{'std cvxpy [ms]':>16}")  # fmt: skip
    med = {}
    for T in horizons:
        parts = []
        for enc in ENCODINGS:
            plans = [sc.plan(horizon=T, encoding=enc, time_limit=1e-3) for _ in range(repeat)]
            med[T, enc] = statistics.median(p.build_time for p in plans)
            if enc == "standard":
                parts = [statistics.median(p.info[k] for p in plans)
                         for k in ("encode_time", "cvxpy_compile_time")]  # fmt: skip
        print(f"{T:>5}{med[T, 'standard'] * 1e3:>10.1f}{med[T, 'reduced'] * 1e3:>10.1f}"
              f"{med[T, 'standard'] / (T + 1) * 1e6:>19.1f}{parts[0] * 1e3:>17.1f}"
              f"{parts[1] * 1e3:>16.1f}")  # fmt: skip
    for enc in ENCODINGS:
        ys = [med[T, enc] for T in horizons]
        slope, icept = _line(list(horizons), ys)
        worst = max(abs(icept + slope * T - y) / y for T, y in zip(horizons, ys, strict=True))
        print(f"{enc}: build = {icept * 1e3:.1f} ms + {slope * 1e6:.1f} us * T "
              f"(largest deviation from the line {worst:.0%}); "
              f"T = 200 / T = 100: {med[200, enc] / med[100, enc]:.2f}")  # fmt: skip
    _, solver, strategy, branching = default_config(sc)
    key = ("reach_avoid", "l1 0.01", 50, "standard", solver, strategy, branching)
    solve = [r for r in rows if _key(r) == key]
    if solve:
        s = statistics.median(float(r["solve_s"]) for r in solve)
        print(f"T = 50: build {med[50, 'standard'] * 1e3:.1f} ms / default ({solver}) solve "
              f"{s:.3f} s = {med[50, 'standard'] / s:.1%} (acceptance < 20 %)")


def _line(xs: list[float], ys: list[float]) -> tuple[float, float]:
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum(
        (x - mx) ** 2 for x in xs
    )
    return slope, my - slope * mx


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/mip"), help="output directory")
    ap.add_argument("--horizons", default="10,20,30,40,50", help="horizons of part 1")
    ap.add_argument("--time-limit", type=float, default=600.0, help="per solve [s]")
    ap.add_argument("--costs", default=",".join(COSTS), help="costs of part 1")
    ap.add_argument("--reduced", action="store_true", help="also the reduced encoding")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of every solve (the table reports medians)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    horizons = [int(h) for h in args.horizons.split(",")]
    t0 = time.perf_counter()
    configs = CONFIGS + (REDUCED if args.reduced else [])
    costs = tuple(c.strip() for c in args.costs.split(","))
    unknown = sorted(set(costs) - set(COSTS))
    if unknown:
        ap.error(f"unknown cost(s) {', '.join(unknown)}; choose from {', '.join(COSTS)}")
    rows = solve_all(args.out, horizons, args.time_limit, configs, costs, args.repeat)
    print_solves(rows, horizons, configs, costs)
    build_scaling(rows)
    print(f"\nresults in {args.out / 'mip.csv'} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
