"""Does the STL-MPC keep its own plans? Re-planned through each step on the ROM (issue 13).

The ROM walks from the nominal touchdown state with the MuJoCo loop's MPC (k = 5, the MLPs, the
sticky chain), re-planned every ``--period`` seconds from the exact state: the CoM by the LIPM
flow, the swing foot either on the plan's own path (``plan``: the ROM loop) or on the
executable reference built from it as the MuJoCo adapter builds it (``executed``: started and
arriving at rest, each re-plan continuing the last, re-planned from where that reference has
the foot). Per step it prints the duration, the touchdown the step's first and last plans
planned (a planner that keeps its plans has them equal) and the state at the touchdown; last
the speed, the step durations and lengths.

    PYTHONPATH=. python bench/rom_replan.py --swing plan
    PYTHONPATH=. python bench/rom_replan.py --swing executed
"""

from __future__ import annotations

import argparse

import numpy as np

from stlc.loco.collision import CollisionModel
from stlc.loco.mpc import StlMpc
from stlc.loco.reference import SwingShape, reference_from_plan
from stlc.loco.rom import GaitParams, NominalGait, Stance, flow, switch
from stlc.sim.planners import SIM_SHARPNESS
from stlc.sim.scene import Scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--swing", choices=("plan", "executed"), default="executed")
    ap.add_argument("--period", type=float, default=0.01, help="re-plan period (s)")
    ap.add_argument("--steps", type=int, default=6)
    args = ap.parse_args()
    if not args.period > 0:
        ap.error(f"--period must be a time > 0 s, got {args.period}")
    if args.steps < 3:
        ap.error(f"--steps must be >= 3 (the figures are over the steps after the first 2), "
                 f"got {args.steps}")
    g = GaitParams(mass=Scene().robot.mass, v_nom=0.3)
    mpc = StlMpc(gait=g, collision=CollisionModel.load(), k=SIM_SHARPNESS, sticky=True)
    shape = SwingShape(height=g.swing_height)
    x, stance, dt = NominalGait.of(g).state(Stance.LEFT, 0.0), Stance.LEFT, args.period
    durations, lengths = [], []
    print(" step | T (s) | first / last planned touchdown (s) | touchdown p_com, v_com (m, m/s)")
    for step in range(args.steps):
        el, ref = 0.0, None
        plan = mpc.solve(x, stance, el)
        first = plan.T[0]
        while plan.T[0] > max(1.5 * dt, 0.03):
            if args.swing == "plan":  # the plan's own path, knots at elapsed + i T^0 / K
                times = plan.elapsed + np.arange(plan.knots + 1) * plan.T[0] / plan.knots
                x, el = flow(x, np.zeros(3), dt, g), el + dt
                x[6:9] = [np.interp(el, times, plan.x[0, :, i]) for i in (6, 7, 8)]
                plan = mpc.solve(x, stance, el)
                continue
            if ref is None:  # lift-off, the foot at rest
                rest = (x[6:9].copy(), np.zeros(3), np.zeros(3))
                ref = reference_from_plan(plan, el, g.h, shape=shape, start=rest)
            x, el = flow(x, np.zeros(3), dt, g), el + dt
            state = ref.swing.at(el)
            x[6:9] = state[0]
            plan = mpc.solve(x, stance, el)
            ref = reference_from_plan(plan, el, g.h, shape=shape, start=state).rebased(el, state)
        T = el + plan.T[0]
        x = flow(x, np.zeros(3), plan.T[0], g)
        x[6:9] = plan.x[0, -1, 6:9]
        print(f" {step:4d} | {T:.3f} | {first:.3f} / {T:.3f} | {np.round(x[[0, 1]], 3).tolist()}, "
              f"{np.round(x[[3, 4]], 3).tolist()}")  # fmt: skip
        durations.append(T)
        lengths.append(float(x[6]))
        x, stance = switch(x, stance)
    d, L = np.array(durations[2:]), np.array(lengths[2:])
    print(f"{args.swing}: after 2 steps T {d.mean():.3f} +- "
          f"{d.std():.3f} s, step length {L.mean():.3f} +- {L.std():.3f} m, speed "
          f"{L.sum() / d.sum():.3f} m/s")  # fmt: skip


if __name__ == "__main__":
    main()
