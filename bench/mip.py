"""The MIP backend on the stlpy-style scenarios: sizes, build and solve times, both encodings.

    python bench/mip.py [--out out/mip] [--horizons 10,20,30,40,50] [--time-limit 600]

1. For reach_avoid and either_or (specs/benchmarks/*.toml) at T = 10..50: binaries of the
   standard and the reduced encoding, build time, solve time with HiGHS and with SCIP for
   both encodings, and the check that the plan is optimal with rho = rho_check > 0.
2. Build time of reach_avoid at T = 25, 50, 100, 200 (median of 5; build = everything before
   the solver starts, as Plan.build_time reports it: encoding, dynamics, cvxpy's compilation
   to solver form), a least-squares line through it (linear growth), and the ratio of the
   build to the HiGHS solve at T = 50 (acceptance: < 20 %).

Solve results are appended to OUT/mip.csv; a rerun skips the rows already there (delete the
file to measure again). Timings are wall-clock on a shared machine: compare within a run.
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

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
SCENARIOS = ("reach_avoid", "either_or")
ENCODINGS = ("standard", "reduced")
SOLVERS = ("HIGHS", "SCIP")
FIELDS = ["scenario", "T", "encoding", "solver", "status", "binaries", "continuous",
          "constraints", "build_s", "solve_s", "rho", "rho_check", "message"]  # fmt: skip


def solve_all(out: Path, horizons: list[int], time_limit: float) -> list[dict]:
    path = out / "mip.csv"
    rows = list(csv.DictReader(path.open())) if path.exists() else []
    done = {(r["scenario"], int(r["T"]), r["encoding"], r["solver"]) for r in rows}
    todo = [(s, T, e, v) for s in SCENARIOS for T in horizons for e in ENCODINGS
            for v in SOLVERS if (s, T, e, v) not in done]  # fmt: skip
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, FIELDS)
        if new:
            writer.writeheader()
        for name, T, enc, solver in tqdm(todo, desc="solves", disable=not todo):
            sc = load_scenario(BENCH / f"{name}.toml")
            p = sc.plan(horizon=T, solver=solver, encoding=enc, time_limit=time_limit)
            row = {"scenario": name, "T": T, "encoding": enc, "solver": solver,
                   "status": p.status, "binaries": p.sizes.get("binary"),
                   "continuous": p.sizes.get("continuous"),
                   "constraints": p.sizes.get("constraints"), "build_s": p.build_time,
                   "solve_s": p.solve_time, "rho": p.rho, "rho_check": p.rho_check,
                   "message": p.message}  # fmt: skip
            writer.writerow(row)
            fh.flush()
            rows.append({k: str(v) for k, v in row.items()})
    return rows


def print_solves(rows: list[dict], horizons: list[int]) -> None:
    get = {(r["scenario"], int(r["T"]), r["encoding"], r["solver"]): r for r in rows}
    for name in SCENARIOS:
        print(f"\n{name}: binaries, build [s] (standard), solve [s] per encoding/solver; "
              "ok = optimal and |rho - rho_check| <= 1e-6 and rho_check > 0")  # fmt: skip
        print(f"{'T':>4}{'bin std':>9}{'bin red':>9}{'build':>8}"
              + "".join(f"{e[:3] + '/' + s:>12}" for e in ENCODINGS for s in SOLVERS)
              + f"{'rho_check':>11}  ok")  # fmt: skip
        for T in horizons:
            cells = [get.get((name, T, e, s)) for e in ENCODINGS for s in SOLVERS]
            if any(c is None for c in cells):
                continue
            ok = all(c["status"] == "optimal" and abs(float(c["rho"]) - float(c["rho_check"]))
                     <= 1e-6 and float(c["rho_check"]) > 0 for c in cells)  # fmt: skip
            std = get[(name, T, "standard", "HIGHS")]
            red = get[(name, T, "reduced", "HIGHS")]
            times = "".join(f"{float(c['solve_s']):>12.3f}" if c["status"] == "optimal"
                            else f"{c['status']:>12}" for c in cells)  # fmt: skip
            print(f"{T:>4}{std['binaries']:>9}{red['binaries']:>9}{float(std['build_s']):>8.3f}"
                  f"{times}{float(std['rho_check']):>11.4f}  {'yes' if ok else 'NO'}")  # fmt: skip
    for enc in ENCODINGS[1:]:
        for s in SOLVERS:
            ratios = [float(get[(n, T, enc, s)]["solve_s"]) / float(get[(n, T, "standard", s)]
                      ["solve_s"]) for n in SCENARIOS for T in horizons
                      if (n, T, enc, s) in get and (n, T, "standard", s) in get]  # fmt: skip
            if ratios:
                print(f"solve time {enc} / standard with {s}: geometric mean "
                      f"{statistics.geometric_mean(ratios):.2f} over {len(ratios)} problems")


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
    solve = [r for r in rows if (r["scenario"], r["T"], r["encoding"], r["solver"])
             == ("reach_avoid", "50", "standard", "HIGHS")]  # fmt: skip
    if solve:
        s = float(solve[0]["solve_s"])
        print(f"T = 50: build {med[50, 'standard'] * 1e3:.1f} ms / HiGHS solve {s:.3f} s = "
              f"{med[50, 'standard'] / s:.1%} (acceptance < 20 %)")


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
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    horizons = [int(h) for h in args.horizons.split(",")]
    t0 = time.perf_counter()
    rows = solve_all(args.out, horizons, args.time_limit)
    print_solves(rows, horizons)
    build_scaling(rows)
    print(f"\nresults in {args.out / 'mip.csv'} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
