"""Planning time of the STL-MPC against the horizon N (the paper's Fig. 8), smooth and MIP.

For each variant (``smooth``; ``mip``, the MIP MPC with the step durations fixed;
``mip-search``, the MIP MPC's timing search, stlc.loco.mpc_mip) and N = 1..6, runs the closed
ROM loop (stlc.loco.romsim) with each push of ``--push`` and times every re-solve from the
push's start to the end of the step after the pushed one (warm-started from the shifted
previous plan: the MPC's operating condition; the first, cold solve of an episode builds the
problem and is not counted). Wall time (``time.perf_counter``) is what a robot waits for; CPU
time (``time.process_time``) is what the solve costs when the machine is shared (the two
differ by the load of other processes). Writes ``mpc_timing.csv`` (one row per re-solve) and
``mpc_timing.png``, and prints the median and the 10-90 % spread per variant and N with the
ratios time(N)/time(2) and between variants (:data:`RATIOS`), and for the MIP the split of a
re-solve into building the program (0 when re-used), the parameters' values, cvxpy's
compilation (re-applying them) and the solver (the backends' ``timings``), and the number of
MILPs per re-solve; for the smooth backend IPOPT's iterations per re-solve and the re-solves'
CPU time over their iterations (what the horizon's cost splits into), and the size of each
spec's NLP (variables, constraints, the Lagrangian Hessian's non-zeros).

    PYTHONPATH=. python bench/mpc_timing.py --out out/mpc_timing            # all, N = 1..6
    PYTHONPATH=. python bench/mpc_timing.py --backend smooth --N 2 6
    PYTHONPATH=. python bench/mpc_timing.py --backend smooth --backend mip --N 2 --repeat 3

The episodes run in turn (each push for every variant and N, then the next push), so that a
change of the machine's speed during the run reaches every variant alike.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np

from stlc.loco.mpc import StlMpc
from stlc.loco.push import Push
from stlc.loco.rom import Stance
from stlc.loco.romsim import simulate

#: The variants (``--backend``): StlMpc's keywords.
VARIANTS: dict[str, dict] = {
    "smooth": {"backend": "smooth"},
    # the smooth robustness's sharpness of the MuJoCo MPC (stlc.sim.planners.SIM_SHARPNESS)
    "smooth-k5": {"backend": "smooth", "k": 5.0},
    # and its sticky spec chain, without keep: the MuJoCo MPC (stlc.sim.planners._stl_mpc)
    "smooth-k5-sticky": {"backend": "smooth", "k": 5.0, "sticky": True, "keep": False},
    # StlMpc's defaults with the sticky chain (docs/sim-mpc.md, the steered shift)
    "smooth-sticky": {"backend": "smooth", "sticky": True},
    "mip": {"backend": "mip", "options": {"timing": "fixed"}},
    "mip-search": {"backend": "mip", "options": {"timing": "search"}},
}

#: The ratios of median times printed (variant, baseline) when both ran.
RATIOS = (("smooth-k5", "smooth"), ("smooth-k5-sticky", "smooth-k5"), ("mip", "smooth"),
          ("mip-search", "smooth"), ("mip-search", "mip"))

#: Pushes of the default run: recoverable ones from four directions and phases.
PUSHES = ("200@270:0.25", "160@90:0.5", "240@0:0", "200@180:0.75")
FIELDS = ("backend", "N", "push", "step", "elapsed", "wall", "cpu", "build", "parameters",
          "compile", "solver", "milps", "iterations", "status", "spec", "rho_check")


def time_episode(mpc: StlMpc, push: Push) -> list[dict]:
    """Rows of the timed re-solves of one episode: from the push's start in step 0 (the
    left-stance step after the warm-up) to the end of step 1."""
    rows: list[dict] = []
    state = {"step": -1, "stance": None, "push_at": None}

    class Timed:
        name, gait = mpc.name, mpc.gait

        def reset(self) -> None:
            mpc.reset()

        def solve(self, x, stance, elapsed, foot=None):  # type: ignore[no-untyped-def]
            if state["stance"] is not None and stance is not state["stance"]:
                state["step"] += 1
            state["stance"] = stance
            for b in mpc._backends.values():  # the split (MIP) and IPOPT's iterations (smooth)
                if hasattr(b, "timings"):
                    b.timings = {}
            w0, c0 = time.perf_counter(), time.process_time()
            plan = mpc.solve(x, stance, elapsed, foot)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            split = {k: sum(getattr(b, "timings", {}).get(k, 0.0) for b in mpc._backends.values())
                     for k in ("build", "parameters", "compile", "solve", "milps",
                               "iterations")}  # fmt: skip
            step = state["step"]
            if step == 0 and elapsed == 0.0:  # romsim starts the push at phase x this T^0
                state["push_at"] = push.phase * float(plan.T[0])
            pushed = step == 0 and elapsed >= state["push_at"] - 1e-9
            if pushed or step == 1:
                rows.append({"push": str(push), "step": step, "elapsed": round(elapsed, 4),
                             "wall": wall, "cpu": cpu, "build": split["build"],
                             "parameters": split["parameters"], "compile": split["compile"],
                             "solver": split["solve"],
                             "milps": int(split["milps"]),
                             "iterations": int(split["iterations"]), "status": plan.status,
                             "spec": plan.spec, "rho_check": plan.rho_check})  # fmt: skip
            return plan

    simulate(Timed(), push, steps_after=2)
    return rows


def summarize(rows: list[dict]) -> dict[tuple[str, int], dict[str, float]]:
    out = {}
    keys = sorted({(r["backend"], int(r["N"])) for r in rows})
    for key in keys:
        sel = [r for r in rows if (r["backend"], int(r["N"])) == key]
        stats: dict[str, float] = {"n": len(sel)}
        for what in ("wall", "cpu"):
            v = np.array([float(r[what]) for r in sel])
            stats[f"{what}_median"] = float(np.median(v))
            stats[f"{what}_p10"] = float(np.percentile(v, 10))
            stats[f"{what}_p90"] = float(np.percentile(v, 90))
            stats[f"{what}_max"] = float(v.max())
        for what in ("build", "parameters", "compile", "solver", "milps", "iterations"):
            stats[f"{what}_median"] = float(np.median([float(r[what]) for r in sel]))
        stats["milps_mean"] = float(np.mean([float(r["milps"]) for r in sel]))
        iterations = sum(int(r["iterations"]) for r in sel)
        stats["iterations_mean"] = iterations / len(sel)
        stats["cpu_per_iteration"] = (sum(float(r["cpu"]) for r in sel) / iterations
                                      if iterations else float("nan"))  # fmt: skip
        stats["fallbacks"] = sum(r["status"] == "fallback" for r in sel)
        out[key] = stats
    return out


def plot(summary: dict, png: Path, specs: list[str] | None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, what in zip(axes, ("wall", "cpu"), strict=True):
        for backend in sorted({b for b, _ in summary}):
            Ns = sorted(n for b, n in summary if b == backend)
            med = np.array([summary[(backend, n)][f"{what}_median"] for n in Ns]) * 1000
            lo = np.array([summary[(backend, n)][f"{what}_p10"] for n in Ns]) * 1000
            hi = np.array([summary[(backend, n)][f"{what}_p90"] for n in Ns]) * 1000
            ax.errorbar(Ns, med, yerr=[med - lo, hi - med], marker="o", capsize=3,
                        label=f"{backend} (median, 10-90 %)")  # fmt: skip
        ax.set_yscale("log")
        ax.set_xlabel("horizon N (steps)")
        ax.set_title(f"{what} time per re-solve")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("ms")
    axes[0].legend()
    fig.suptitle("STL-MPC planning time vs horizon (re-solves from pushed states; specs "
                 f"{', '.join(specs or ('mpc_each', 'mpc'))})")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", action="append", choices=tuple(VARIANTS),
                    help="variant(s) (repeatable; default all)")
    ap.add_argument("--N", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6], help="horizons")
    ap.add_argument("--push", action="append", help=f"pushes (default {', '.join(PUSHES)})")
    ap.add_argument("--spec", nargs="+", metavar="NAME",
                    help="the MPC's specs in priority order (default: StlMpc's, "
                    "mpc_each then mpc; 'mpc' alone is the paper's phi_loco)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of the pushes (default 1)")
    ap.add_argument("--out", type=Path, default=Path("out/mpc_timing"), help="output directory")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    backends = args.backend or list(VARIANTS)
    pushes = [Push.parse(p) for p in (args.push or PUSHES)]
    args.out.mkdir(parents=True, exist_ok=True)
    tag = "-" + "-".join([*backends, *(args.spec or [])])
    csv_path = args.out / f"mpc_timing{tag}.csv"
    rows: list[dict] = []
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    mpcs = {(b, N): StlMpc(N=N, spec=args.spec, **VARIANTS[b]) for b in backends for N in args.N}
    spent = dict.fromkeys(mpcs, 0.0)
    # episode by episode in turn, so that a machine that speeds up or slows down during the
    # run does so for every variant (the ratios are taken within one run)
    for _ in range(args.repeat):
        for push in pushes:
            for (backend, N), mpc in mpcs.items():
                start = time.perf_counter()
                for r in time_episode(mpc, push):
                    rows.append({"backend": backend, "N": N, **r})
                spent[(backend, N)] += time.perf_counter() - start
    for (backend, N), seconds in spent.items():
        n = sum(r["backend"] == backend and r["N"] == N for r in rows)
        print(f"{backend} N = {N}: {n} re-solves timed ({seconds:.0f} s with the builds)")
        for (spec, stance), b in mpcs[(backend, N)]._backends.items():
            if "hessian_nonzeros" in getattr(b, "sizes", {}) and stance is Stance.LEFT:
                z = b.sizes
                print(f"    {spec}: {z['variables']} variables, {z['constraints']} constraints, "
                      f"Hessian {z['hessian_nonzeros']} non-zeros")
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    summary = summarize(rows)
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
    print("variant     N   n   wall median [p10, p90] (ms)    cpu median [p10, p90] (ms)  "
          "fallbacks")
    for (backend, N), s in summary.items():
        print(f"{backend:10s} {N:2d} {s['n']:3.0f}   {1000 * s['wall_median']:7.1f} "
              f"[{1000 * s['wall_p10']:6.1f}, {1000 * s['wall_p90']:7.1f}]      "
              f"{1000 * s['cpu_median']:7.1f} [{1000 * s['cpu_p10']:6.1f}, "
              f"{1000 * s['cpu_p90']:7.1f}]   {s['fallbacks']:.0f}")  # fmt: skip
    for backend in backends:
        base = summary.get((backend, 2))
        if base is None:
            continue
        for N in args.N:
            s = summary.get((backend, N))
            if s is not None and N != 2:
                print(f"{backend}: time(N={N})/time(N=2) = "
                      f"{s['wall_median'] / base['wall_median']:.2f} (wall), "
                      f"{s['cpu_median'] / base['cpu_median']:.2f} (cpu)")  # fmt: skip
    for (backend, N), s in summary.items():
        if backend.startswith("mip"):
            share = (s["build_median"] + s["compile_median"]) / s["solver_median"]
            print(f"{backend} N = {N}: median build {1000 * s['build_median']:.1f} ms + cvxpy "
                  f"{1000 * s['compile_median']:.1f} ms per re-solve, solver "
                  f"{1000 * s['solver_median']:.1f} ms: build / solve = {share:.1%}; the "
                  f"parameters' values {1000 * s['parameters_median']:.1f} ms; "
                  f"MILPs per re-solve: median {s['milps_median']:.0f}, mean "
                  f"{s['milps_mean']:.1f}")  # fmt: skip
        elif s["iterations_mean"] > 0:
            print(f"{backend} N = {N}: IPOPT iterations per re-solve median "
                  f"{s['iterations_median']:.0f}, mean {s['iterations_mean']:.1f}; re-solve CPU "
                  f"per iteration {1000 * s['cpu_per_iteration']:.2f} ms")  # fmt: skip
    for name, base in RATIOS:
        for N in args.N:
            if (name, N) in summary and (base, N) in summary:
                a, b = summary[(name, N)], summary[(base, N)]
                print(f"N = {N}: {name}/{base} median time = "
                      f"{a['wall_median'] / b['wall_median']:.1f} (wall), "
                      f"{a['cpu_median'] / b['cpu_median']:.1f} (cpu)")
    png = plot(summary, args.out / f"mpc_timing{tag}.png", args.spec)
    print(f"\nwrote {csv_path} and {png}")


if __name__ == "__main__":
    main()
