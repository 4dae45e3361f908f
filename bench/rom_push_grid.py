"""ROM push recovery over the paper's grid (Sec. V-B, Fig. 6 on the ROM).

Runs each chosen planner over the 432 pushes (9 magnitudes 80-400 N x 12 directions x 4 phases
of a left-stance step, 0.1 s on 32 kg) in the closed ROM loop of ``stlc.loco.romsim``, appends
to a resumable CSV, writes the polar plot, and prints per planner how many pushes recovered
(and the ratio to the first planner of the run) and the largest recovered force per direction
and phase.

    python bench/rom_push_grid.py --planner alip --planner smooth-mpc --out out/rom_push

(from a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.mpc import StlMpc
from stlc.loco.plots import plot_push_grid
from stlc.loco.push import PAPER_GRID
from stlc.loco.romsim import max_recovered, run_grid

#: Planner name -> picklable factory (its ``name`` is the CSV's planner column).
PLANNERS = {
    "alip": RomAlipPlanner,
    "smooth-mpc": partial(StlMpc, backend="smooth"),
    "mip-mpc": partial(StlMpc, backend="mip"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", action="append", choices=sorted(PLANNERS),
                    help="planner(s) to run (repeatable; default: all)")
    ap.add_argument("--out", type=Path, default=Path("out/rom_push"), help="output directory")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = ap.parse_args()
    names = args.planner or sorted(PLANNERS)
    csv_path = args.out / "rom_push_grid.csv"
    results = {}
    for name in names:
        start = time.perf_counter()
        rows = run_grid(PLANNERS[name], csv_path, jobs=args.jobs)
        n_ok = sum(r["recovered"] == "1" for r in rows)
        results[name] = (rows, n_ok)
        print(f"{name}: {n_ok}/{len(PAPER_GRID)} pushes recovered "
              f"({len(rows)} in the CSV; this run {time.perf_counter() - start:.1f} s)")
    base = results[names[0]][1]
    for name, (rows, n_ok) in results.items():
        ratio = n_ok / base if base else float("nan")
        print(f"\n{name}: recovered {n_ok} (x{ratio:.2f} vs {names[0]}); largest recovered "
              "force (N) by direction (deg, CCW from forward):")
        best = max_recovered(rows)
        print("phase  " + " ".join(f"{d:>5g}" for d in PAPER_GRID.directions))
        for phase in PAPER_GRID.phases:
            print(f"{phase:5.0%}  " + " ".join(f"{best.get((phase, d), 0):5.0f}"
                                              for d in PAPER_GRID.directions))
    png = plot_push_grid([r for rows, _ in results.values() for r in rows],
                         args.out / "rom_push_grid.png")
    print(f"\nwrote {csv_path} and {png}")


if __name__ == "__main__":
    main()
