"""ROM push recovery over the paper's grid (Sec. V-B, Fig. 6 on the ROM).

Runs each chosen planner over the 432 pushes (9 magnitudes 80-400 N x 12 directions x 4 phases
of a left-stance step, 0.1 s on 32 kg) in the closed ROM loop of ``stlc.loco.romsim``, through
the sweep runner (``stlc.sweep``: a resumable table, ``--workers`` local processes or Dask),
prints per planner how many pushes recovered (and the ratio to the first planner of the run)
and the largest recovered force per direction and phase, and writes the report of
``stlc report`` (``rom_push_grid.png``, ``rom_push_grid.md``).

    python bench/rom_push_grid.py --planner alip --planner smooth-mpc --out out/rom_push

``--collision`` gives the STL-MPC the self-collision constraint (7) with the shipped MLPs,
``--no-keep`` uses every re-solve's plan (``StlMpc(keep=False)``; the default keeps a previous
plan that beats the re-solve);
``--random N --seed S`` replaces the grid by N pushes drawn at random (forces 100-350 N, any
direction, phases 0-0.8: the off-grid check of issue 13).

(from a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stlc.commands.options import run_script
from stlc.loco.push import PAPER_GRID, PushGrid, random_pushes
from stlc.sweep import report
from stlc.sweep.executors import default_workers, make_executor
from stlc.sweep.rom import ROM_PLANNERS, specs
from stlc.sweep.runner import run_sweep


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", action="append", choices=sorted(ROM_PLANNERS),
                    help="planner(s) to run (repeatable; default: all)")
    ap.add_argument("--out", type=Path, default=Path("out/rom_push"), help="output directory")
    ap.add_argument("--workers", type=int, default=default_workers(),
                    help="worker processes (default: the core count)")
    ap.add_argument("--dask", action="store_true", help="on a Dask LocalCluster")
    ap.add_argument("--scheduler", help="on the Dask scheduler at this address")
    ap.add_argument("--phases", type=lambda s: tuple(float(x) for x in s.split(",")),
                    default=PAPER_GRID.phases, help="phases of the grid (default: the paper's)")
    ap.add_argument("--collision", action="store_true",
                    help="the STL-MPC with the self-collision MLPs (constraint 7)")
    ap.add_argument("--no-keep", action="store_true",
                    help="StlMpc(keep=False): every re-solve's plan is used")
    ap.add_argument("--random", type=int, metavar="N",
                    help="N random pushes (100-350 N, any direction, phases 0-0.8) instead")
    ap.add_argument("--seed", type=int, default=0, help="seed of --random")
    args = ap.parse_args()
    names = args.planner or sorted(ROM_PLANNERS)
    grid = (random_pushes(args.random, args.seed) if args.random
            else PushGrid(PAPER_GRID.forces, PAPER_GRID.directions, args.phases))
    mpc_options = {**({"collision": True} if args.collision else {}),
                   **({"keep": False} if args.no_keep else {})}
    path = args.out / "rom_push_grid.csv"
    executor = make_executor(args.workers, args.dask, args.scheduler)
    try:
        grid_specs = [s for name in names
                      for s in specs(name, grid, **({} if name == "alip" else mpc_options))]
        summary = run_sweep(grid_specs, path, executor)
    finally:
        executor.close()
    print(report.counts_table(summary.rows))
    if report.is_grid(summary.rows):
        print()
        print(report.max_force_table(summary.rows))
    png, md = report.write(summary.rows, args.out, stem="rom_push_grid")
    print(summary.line())
    print(f"wrote {path}, {png} and {md}")
    return 0


if __name__ == "__main__":
    run_script(main)
