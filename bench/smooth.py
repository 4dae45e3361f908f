"""The smooth backend (IPOPT on smooth robustness) on the stlpy-style scenarios, next to the
MIP backend in the same run.

    python bench/smooth.py [--out out/smooth] [--horizons 10,20,30,40,50] [--time-limit 600]
                           [--no-mip]

1. reach_avoid and either_or (specs/benchmarks/*.toml) at T = 10..50: the smooth backend with
   method "lse" and "sound" (k = 10, the default initial guess: zero input rolled out from
   x0, with the k-continuation from k = 1) and the MIP backend (the scenario's settings with
   HiGHS, and with SCIP): status, rho_check (the exact monitor on the plan), build time
   (everything before the solver starts) and solve time; for smooth also IPOPT iterations.
2. compile_smooth's expression build time on both scenarios' formulas at T = 25, 50, 100,
   200 (median of 5), expression nodes, a least-squares line through the times and each
   point's deviation from it (linear growth), and the time to evaluate rho~ and its gradient.

Solve results are appended to OUT/smooth.csv; a rerun skips the rows already there (delete
the file to measure again). The build sweep is written to OUT/smooth_build.csv. Timings are
wall-clock on a shared machine: compare within a run. (From a source checkout without an
install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

import casadi as ca
import numpy as np
from tqdm import tqdm

from stlc.backends.smooth import compile_smooth
from stlc.scenario import load_scenario

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
SCENARIOS = ("reach_avoid", "either_or")
#: (label, backend, options): the planners compared.
PLANNERS = (
    ("smooth/lse", "smooth", {"method": "lse"}),
    ("smooth/sound", "smooth", {"method": "sound"}),
    ("mip/HIGHS", "mip", {"solver": "HIGHS"}),
    ("mip/SCIP", "mip", {"solver": "SCIP"}),
)
FIELDS = ["scenario", "T", "planner", "status", "build_s", "solve_s", "iterations", "rho",
          "rho_check", "message"]  # fmt: skip
BUILD_HORIZONS = (25, 50, 100, 200)


def solve_all(out: Path, horizons: list[int], time_limit: float, mip: bool) -> list[dict]:
    path = out / "smooth.csv"
    rows = list(csv.DictReader(path.open())) if path.exists() else []
    done = {(r["scenario"], int(r["T"]), r["planner"]) for r in rows}
    planners = [p for p in PLANNERS if mip or p[1] != "mip"]
    todo = [(s, T, p) for s in SCENARIOS for T in horizons for p in planners
            if (s, T, p[0]) not in done]  # fmt: skip
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, FIELDS)
        if new:
            writer.writeheader()
        for name, T, (label, backend, options) in tqdm(todo, desc="solves", disable=not todo):
            sc = load_scenario(BENCH / f"{name}.toml")
            p = sc.plan(backend, horizon=T, time_limit=time_limit, **options)
            row = {"scenario": name, "T": T, "planner": label, "status": p.status,
                   "build_s": p.build_time, "solve_s": p.solve_time,
                   "iterations": p.info.get("iterations", ""), "rho": p.rho,
                   "rho_check": p.rho_check, "message": p.message}  # fmt: skip
            writer.writerow(row)
            fh.flush()
            rows.append({k: str(v) for k, v in row.items()})
    return rows


def print_solves(rows: list[dict], horizons: list[int]) -> None:
    get = {(r["scenario"], int(r["T"]), r["planner"]): r for r in rows}
    labels = [p[0] for p in PLANNERS if any(r["planner"] == p[0] for r in rows)]
    for name in SCENARIOS:
        print(f"\n{name}: rho_check (monitor) / build [s] / solve [s] (iterations); "
              "* = not rho_check > 0")
        print(f"{'T':>4}" + "".join(f"{label:>30}" for label in labels))
        for T in horizons:
            cells = []
            for label in labels:
                r = get.get((name, T, label))
                if r is None:
                    cells.append(f"{'-':>30}")
                    continue
                rc = float(r["rho_check"])
                mark = "" if rc > 0 else "*"
                its = f" ({r['iterations']})" if r["iterations"] else ""
                text = (f"{rc:.3f}{mark} / {float(r['build_s']):.2f} / "
                        f"{float(r['solve_s']):.2f}{its}") if r["status"] in (
                    "optimal", "feasible") else r["status"]  # fmt: skip
                cells.append(f"{text:>30}")
            print(f"{T:>4}" + "".join(cells))
        smooth = [get.get((name, T, "smooth/lse")) for T in horizons]
        mips = [get.get((name, T, "mip/HIGHS")) for T in horizons]
        pairs = [(float(s["solve_s"]) + float(s["build_s"]), float(m["solve_s"])
                  + float(m["build_s"])) for s, m in zip(smooth, mips, strict=True)
                 if s is not None and m is not None]  # fmt: skip
        if pairs:
            ratios = ", ".join(f"{m / s:.1f}x" for s, m in pairs)
            print(f"  MIP/HiGHS total time over smooth/lse total time, T = "
                  f"{', '.join(map(str, horizons))}: {ratios}")
        ok = all(s is not None and s["status"] == "optimal" and float(s["rho_check"]) > 0
                 for s in smooth)  # fmt: skip
        print(f"  smooth/lse optimal with rho_check > 0 at every T: {'yes' if ok else 'NO'}")


def build_sweep(out: Path, repeat: int) -> None:
    """compile_smooth over SX signals of T + 1 samples: median build time of ``repeat``."""
    path = out / "smooth_build.csv"
    rows = []
    for name in SCENARIOS:
        sc = load_scenario(BENCH / f"{name}.toml")
        print(f"\n{name}: compile_smooth build time (median of {repeat}), nodes, evaluation")
        print(f"{'T':>5}{'build [ms]':>12}{'nodes':>9}{'nodes/T':>9}{'rho [us]':>10}"
              f"{'rho+grad [us]':>15}")  # fmt: skip
        times, counts = [], []
        for T in BUILD_HORIZONS:
            phi = sc.formula(T)
            syms = {s: ca.SX.sym(s, T + 1) for s in phi.signals}
            samples = []
            for _ in range(repeat):
                start = time.perf_counter()
                rho = compile_smooth(phi, syms)
                samples.append(time.perf_counter() - start)
            build = statistics.median(samples)
            z = ca.vertcat(*syms.values())
            f = ca.Function("f", [z], [rho])
            fg = ca.Function("fg", [z], [rho, ca.gradient(rho, z)])
            point = np.random.default_rng(0).uniform(0, 10, z.numel())
            ev = min(_timed(f, point) for _ in range(200))
            evg = min(_timed(fg, point) for _ in range(200))
            nodes = ca.n_nodes(rho)
            times.append(build)
            counts.append(nodes)
            rows.append({"scenario": name, "T": T, "build_s": build, "nodes": nodes,
                         "eval_s": ev, "eval_grad_s": evg})  # fmt: skip
            print(f"{T:>5}{build * 1e3:>12.2f}{nodes:>9}{nodes / T:>9.1f}{ev * 1e6:>10.1f}"
                  f"{evg * 1e6:>15.1f}")  # fmt: skip
        ts = np.array(BUILD_HORIZONS, float)
        slope, intercept = np.polyfit(ts, times, 1)
        fit = slope * ts + intercept
        dev = ", ".join(f"{(t - f_) / f_:+.0%}" for t, f_ in zip(times, fit, strict=True))
        print(f"  build ~ {intercept * 1e3:.2f} ms + {slope * 1e6:.1f} us * T; deviation from "
              f"the line at T = {', '.join(map(str, BUILD_HORIZONS))}: {dev}")
        steps = [(times[i + 1] - times[i]) / (ts[i + 1] - ts[i]) * 1e6
                 for i in range(len(ts) - 1)]  # fmt: skip
        print(f"  build time per added sample between consecutive T: "
              f"{', '.join(f'{s:.0f}' for s in steps)} us (linear: about equal)")
        print(f"  nodes / T: {', '.join(f'{c / t:.1f}' for c, t in zip(counts, ts, strict=True))}")
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _timed(fn: ca.Function, point: np.ndarray) -> float:
    start = time.perf_counter()
    fn(point)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/smooth", help="directory for the CSV files")
    ap.add_argument("--horizons", default="10,20,30,40,50")
    ap.add_argument("--time-limit", type=float, default=600.0, help="per solve [s]")
    ap.add_argument("--repeat", type=int, default=5, help="builds per point of the sweep")
    ap.add_argument("--no-mip", action="store_true", help="skip the MIP solves")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    horizons = [int(h) for h in args.horizons.split(",")]
    rows = solve_all(out, horizons, args.time_limit, not args.no_mip)
    print_solves(rows, horizons)
    build_sweep(out, args.repeat)


if __name__ == "__main__":
    main()
