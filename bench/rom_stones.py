"""Stepping stones on the ROM (the paper's Sec. V-C, Fig. 7a) with both STL-MPC backends.

A seeded scenario (stlc.loco.stones.Stones.scenario: one stone under each nominal foothold,
moved by random offsets and turned by random yaw) is walked in the closed ROM loop by the
smooth and the MIP MPC planning for phi_loco' (mpc_each_stones, then mpc_stones). Prints, per
backend, every foothold's normalised margin to its stone's edges and the exact monitor's
robustness of ``on_stones`` over the executed footholds (> 0: every foothold on a stone), and
how many footholds the ALIP baseline (which ignores the stones) misses; writes
``rom_stones.png`` and ``rom_stones.json``.

    PYTHONPATH=. python bench/rom_stones.py --seed 0 --steps 6 --out out/rom_stones
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.mpc import StlMpc
from stlc.loco.plots import plot_stones_episode
from stlc.loco.romsim import simulate
from stlc.loco.specs import footholds_on_stones
from stlc.loco.stones import Stones, foothold_sequence


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="scenario seed")
    ap.add_argument("--steps", type=int, default=6, help="steps after step 0")
    ap.add_argument("--backend", action="append", choices=("smooth", "mip"),
                    help="backend(s) (repeatable; default both)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("out/rom_stones"), help="output directory")
    args = ap.parse_args()
    stones = Stones.scenario(seed=args.seed, n=args.steps + 5)
    params = stones.spec_params()
    episodes: dict = {}
    report: dict = {"seed": args.seed, "stones": {k: v.tolist() for k, v in params.items()}}
    for backend in args.backend or ["smooth", "mip"]:
        start = time.perf_counter()
        ep = simulate(StlMpc(backend=backend, stones=stones), None, steps_after=args.steps)
        feet = foothold_sequence(ep)
        margins = stones.margin(feet)
        rho = footholds_on_stones(ep, stones)
        episodes[ep.planner] = ep
        report[ep.planner] = {
            "reason": ep.reason, "on_stones": rho, "foothold_margins": margins.tolist(),
            "footholds": np.round(feet, 4).tolist(), "n_solves": ep.n_solves,
            "fallbacks": ep.fallbacks, "mean_solve_time": ep.solve_time / ep.n_solves,
        }  # fmt: skip
        print(f"{ep.planner}: {len(feet)} footholds, on_stones robustness {rho:.3f} "
              f"({'every foothold on a stone' if rho > 0 else 'OFF A STONE'}); margins "
              f"{', '.join(f'{m:.2f}' for m in margins)}; {ep.reason}; {ep.n_solves} solves, "
              f"{ep.fallbacks} fallbacks, {time.perf_counter() - start:.0f} s")  # fmt: skip
    # the baseline, which knows nothing of the stones: how many footholds it misses
    ep = simulate(RomAlipPlanner(), None, steps_after=args.steps)
    margins = stones.margin(foothold_sequence(ep))
    episodes["alip (no stones)"] = ep
    report["alip"] = {"foothold_margins": margins.tolist(), "misses": int((margins <= 0).sum())}
    print(f"alip (ignores the stones): misses {int((margins <= 0).sum())} of {len(margins)} "
          "footholds")
    args.out.mkdir(parents=True, exist_ok=True)
    png = plot_stones_episode(episodes, stones, args.out / "rom_stones.png")
    (args.out / "rom_stones.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {png} and {args.out / 'rom_stones.json'}")


if __name__ == "__main__":
    main()
