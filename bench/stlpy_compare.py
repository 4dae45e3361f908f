"""stlpy's NarrowPassage (T = 22) and ReachAvoid (T = 50) with stlc's MIP backend, side by side.

    python bench/stlpy_compare.py [--repeat 5] [--no-smooth]

Both problems as stlpy states them (specs/benchmarks/narrow_passage.toml,
stlpy_reach_avoid.toml: the double integrator x+ = x + v, v+ = v + u, |u| <= 0.5, positions in
[0, 10]^2, |v| <= 1, max robustness without a control cost). Median over ``--repeat`` runs of
the solve time, the total (build + solve; with ``warm_start="smooth"`` the build includes the
smooth plan), the process's CPU time of the solve and the branch-and-bound nodes, for

- ``today``: HiGHS, strategy ``direct`` (the least-violating MILP at once: stlc before issue 14),
- HiGHS and SCIP with ``direct`` and ``satisfy`` (rho >= 0 first),
- the default (``stlc.plan`` with neither solver nor strategy: stlc.synth.mip.AUTO),
- the default with ``warm_start="smooth"`` (unless ``--no-smooth``),
- stlpy + Gurobi (stlpy.solvers.GurobiMICPSolver, its default M = 1000 and presolve) when stlpy
  and gurobipy import and Gurobi's licence takes the model (the pip licence is limited to 2000
  variables and rows, which both problems exceed: the row then says why it is missing).

Each row's rho and rho_check must agree (|rho - rho_check| <= 1e-6) with the same optimum in
every row. Ratios are against ``today`` and against Gurobi, all measured in this process.
(From a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from stlc.scenario import load_scenario

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
PROBLEMS = {"NarrowPassage": ("narrow_passage", 22), "ReachAvoid": ("stlpy_reach_avoid", 50)}
CONFIGS = {
    "today HIGHS/direct": {"solver": "HIGHS", "strategy": "direct"},
    "HIGHS/satisfy": {"solver": "HIGHS", "strategy": "satisfy"},
    "SCIP/direct": {"solver": "SCIP", "strategy": "direct"},
    "SCIP/satisfy": {"solver": "SCIP", "strategy": "satisfy"},
    "default": {},
}
SMOOTH = {"default + smooth start": {"warm_start": "smooth"}}


def stlc_row(sc, T: int, options: dict, repeat: int) -> dict:
    plans = [sc.plan(horizon=T, **options) for _ in range(repeat)]
    p = plans[-1]
    ok = all(q.status == "optimal" and abs(q.rho - q.rho_check) <= 1e-6 for q in plans)
    return {
        "solve": statistics.median(q.solve_time for q in plans),
        "total": statistics.median(q.build_time + q.solve_time for q in plans),
        "cpu": statistics.median(q.info.get("solve_cpu_time", np.nan) for q in plans),
        "nodes": p.info.get("nodes"), "rho": p.rho, "rho_check": p.rho_check, "ok": ok,
        "note": f"{p.solver}: " + "; ".join(p.info.get("path", [])),
    }  # fmt: skip


def gurobi_row(name: str, sc, T: int, repeat: int) -> dict:
    """stlpy + Gurobi on stlpy's own benchmark object, or the reason it cannot run."""
    try:
        import gurobipy  # noqa: F401
        from stlpy import benchmarks
        from stlpy.solvers import GurobiMICPSolver
    except ImportError as err:
        return {"note": f"not run: {err}"}
    if name == "NarrowPassage":
        bench = benchmarks.NarrowPassage(T)
    else:
        goal, obstacle = sc.params["goal"], sc.params["obstacle"]
        bench = benchmarks.ReachAvoid(tuple(goal), tuple(obstacle), T)
    times, rho = [], np.nan
    lo, hi = sc.system.x_bounds
    ulo, uhi = sc.system.u_bounds
    for _ in range(repeat):
        solver = GurobiMICPSolver(bench.GetSpecification(), bench.GetSystem(), sc.x0, T,
                                  verbose=False)  # fmt: skip
        solver.AddControlBounds(np.asarray(ulo, float), np.asarray(uhi, float))
        solver.AddStateBounds(np.asarray(lo, float), np.asarray(hi, float))
        t0 = time.perf_counter()
        try:
            _, _, rho, _ = solver.Solve()
        except Exception as err:  # gurobipy.GurobiError: e.g. the size-limited licence
            return {"note": f"not run: {type(err).__name__}: {err}"}
        times.append(time.perf_counter() - t0)
    return {"solve": statistics.median(times), "total": statistics.median(times),
            "rho": float(rho), "note": "stlpy GurobiMICPSolver"}  # fmt: skip


def _cell(value: float | None, fmt: str) -> str:
    """``value`` formatted with ``fmt`` ("9.3f", "7d"), or a dash as wide."""
    width = int(fmt.split(".")[0].rstrip("df"))
    return "-".rjust(width) if value is None else format(value, fmt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per configuration (median)")
    ap.add_argument("--no-smooth", action="store_true", help="skip the smooth-start row")
    args = ap.parse_args()
    configs = CONFIGS | ({} if args.no_smooth else SMOOTH)
    for name, (file, T) in PROBLEMS.items():
        sc = load_scenario(BENCH / f"{file}.toml")
        sc.plan(horizon=T, time_limit=1e-3)  # warm imports and caches
        rows = {label: stlc_row(sc, T, opts, args.repeat) for label, opts in configs.items()}
        rows["stlpy + Gurobi"] = gurobi_row(name, sc, T, args.repeat)
        today, gurobi = rows["today HIGHS/direct"], rows["stlpy + Gurobi"]
        print(f"\n{name} T = {T} (median of {args.repeat}; times in s)")
        print(f"{'':24}{'solve':>9}{'total':>9}{'cpu':>9}{'nodes':>7}{'rho':>9}{'check':>9}"
              f"{'today/x':>9}{'x/gurobi':>9}  note")  # fmt: skip
        for label, r in rows.items():
            vs_today = today["solve"] / r["solve"] if "solve" in r else None
            vs_gurobi = r["total"] / gurobi["total"] if "total" in r and "total" in gurobi else None
            exact = "" if r.get("ok", True) else " NOT EXACT"
            cells = [(r.get(k), f) for k, f in (("solve", "9.3f"), ("total", "9.3f"),
                     ("cpu", "9.3f"), ("nodes", "7d"), ("rho", "9.4f"), ("rho_check", "9.4f"))]
            cells += [(vs_today, "9.1f"), (vs_gurobi, "9.1f")]
            print(f"{label:24}" + "".join(_cell(v, f) for v, f in cells)
                  + f"  {r['note']}{exact}")  # fmt: skip
        rhos = [r["rho"] for r in rows.values() if "rho" in r]
        print(f"same optimum in every row: {max(rhos) - min(rhos) <= 1e-6} "
              f"(rho {min(rhos):.6f} .. {max(rhos):.6f})")


if __name__ == "__main__":
    main()
