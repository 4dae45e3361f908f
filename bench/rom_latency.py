"""Does the planning latency cost the STL-MPC its ROM advantage? The ROM loop under the MuJoCo
loop's latency rule (issue 13).

The ROM push loop (stlc.loco.romsim) re-plans every nominal knot (40 ms) and executes each plan
at once. Here the planner is wrapped by the MuJoCo loop's rule (stlc.sim.schedule): a plan made
from the state at t is used from t + ``--latency``; the next solve starts when it has arrived;
until then the plan in use is executed from the measured state (its footholds and swing path,
:func:`stlc.loco.warm_start.shift_plan`), moved by its sensitivity to that state
(:func:`stlc.loco.warm_start.refined`, as :meth:`stlc.sim.planners.RomPlanner.refine` does) unless
``--no-refine``; a solve still running at a touchdown is abandoned, and the new step follows the
last plan's next step until its first plan arrives. The ROM is the MPC's own model, so what the
latency costs here it costs on any robot. The MPC has the MuJoCo loop's settings (k = 5, the
MLPs, the sticky chain) and the robot's mass and speed; ALIP's closed form runs without latency.
The loop calls the planner every 40 ms, so latencies are taken in multiples of it. The MPC
keeps a previous plan that beats the new solve (``StlMpc(keep=True)``, the default:
:class:`Delayed` then keeps the plan in use when such a solve arrives); ``--no-keep`` uses
every solve's plan.

Prints the recovered count per controller and latency and how many pushes recover at every
latency given; writes one CSV row per episode (``--out``).

    PYTHONPATH=. python bench/rom_latency.py --latency 0 0.04 0.08 --phases 0.5 \\
        --out out/rom_latency.csv
    PYTHONPATH=. python bench/rom_latency.py --no-keep --phases 0.5
"""

from __future__ import annotations

import argparse
import csv
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from stlc.loco.plan import LocoPlan, Planner
from stlc.loco.push import PAPER_GRID, Push, PushGrid, random_pushes
from stlc.loco.rom import GaitParams, Stance
from stlc.loco.romsim import simulate
from stlc.loco.warm_start import first_step_bounds, refined, shift_plan


class Delayed:
    """``inner`` under the latency rule of the module docstring (``latency`` > 0 s)."""

    def __init__(self, inner: Planner, latency: float, refine: bool = True) -> None:
        self.inner, self.latency, self.refine = inner, latency, refine
        self.name, self.gait = inner.name, inner.gait
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self._current: tuple[LocoPlan, float] | None = None  # (plan, time it was made from)
        self._pending: tuple[LocoPlan, float] | None = None  # (plan, made), ready at made + L
        self._last: tuple[float, Stance, float, LocoPlan] | None = None  # the last call's
        self._step_start = 0.0

    def solve(self, x: np.ndarray, stance: Stance, elapsed: float,
              foot: np.ndarray | None = None) -> LocoPlan:  # fmt: skip
        g, t = self.gait, 0.0
        if self._last is not None:
            t_last, stance_last, elapsed_last, returned = self._last
            if stance is stance_last and elapsed >= elapsed_last:
                t = t_last + elapsed - elapsed_last
            else:  # the loop ran to the touchdown of the plan it was given
                t = t_last + float(returned.T[0])
                self._step_start, self._pending = t, None  # a solve for the old step: abandoned
        if self._pending is not None and t >= self._pending[1] + self.latency - 1e-9:
            if self._pending[0].status != "kept":  # kept: the plan in use beat the solve
                self._current = self._pending
            self._pending = None
        if self._pending is None:
            plan = self.inner.solve(x, stance, elapsed, foot)
            if self._current is None:  # the episode's first plan: made before it starts
                self._current = (plan, t)
            else:
                self._pending = (plan, t)
        plan, made = self._current
        if self.refine and plan.sensitivity is not None and made >= self._step_start and t > made:
            plan = refined(plan, x, t - made, g)
        bounds0 = first_step_bounds(elapsed, g, getattr(self.inner, "T_bounds",
                                                        (g.T_min, g.T_max)))  # fmt: skip
        out = plan if t == made else shift_plan(plan, x, stance, elapsed, bounds0, g)
        if out is None:  # the plan in use does not reach the present: use the newest solve
            out = (self._pending or self._current)[0]
        self._last = (t, stance, elapsed, out)
        return out


def _planner(controller: str, latency: float, refine: bool, keep: bool) -> Planner:
    from stlc.loco.alip import RomAlipPlanner
    from stlc.loco.collision import CollisionModel
    from stlc.loco.mpc import StlMpc
    from stlc.sim.planners import SIM_SHARPNESS
    from stlc.sim.scene import Scene

    g = GaitParams(mass=Scene().robot.mass, v_nom=0.3)
    if controller == "alip":
        inner: Planner = RomAlipPlanner(gait=g, v_des=(0.3, 0.0))
    else:
        inner = StlMpc(gait=g, collision=CollisionModel.load(), k=SIM_SHARPNESS,
                       sensitivity="held" if refine else False, sticky=True,
                       keep=keep)  # fmt: skip
    return inner if latency == 0 else Delayed(inner, latency, refine)


_PLANNERS: dict[tuple[str, float, bool, bool], Planner] = {}


def _episode(job: tuple[str, float, bool, bool, str]) -> dict:
    controller, latency, refine, keep, push = job
    key = (controller, latency, refine, keep)
    if key not in _PLANNERS:  # one planner per worker and configuration (the NLPs' build)
        _PLANNERS[key] = _planner(controller, latency, refine, keep)
    ep = simulate(_PLANNERS[key], Push.parse(push))
    return {"controller": controller, "latency": latency, "refine": refine, "keep": keep,
            "push": push, "recovered": bool(ep.recovered), "reason": ep.reason}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--latency", type=float, nargs="+", default=[0.0, 0.04, 0.08])
    ap.add_argument("--controller", action="append", choices=("smooth-mpc", "alip"))
    ap.add_argument("--no-refine", action="store_true")
    ap.add_argument("--no-keep", action="store_true",
                    help="StlMpc(keep=False): every solve's plan is used")
    ap.add_argument("--phases", type=float, nargs="+", default=[0.5])
    ap.add_argument("--random", type=int, default=0, help="random pushes instead of the grid")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="out/rom_latency.csv")
    args = ap.parse_args()
    if any(not (L >= 0) for L in args.latency):
        ap.error(f"--latency must be times >= 0 s, got {args.latency}")
    if args.random < 0 or args.workers < 1:
        ap.error(f"--random must be >= 0 and --workers >= 1, got {args.random}, {args.workers}")
    pushes = ([str(p) for p in random_pushes(args.random, args.seed)] if args.random else
              [str(p) for p in PushGrid(PAPER_GRID.forces, PAPER_GRID.directions,
                                        tuple(args.phases)).cases()])  # fmt: skip
    refine, keep = not args.no_refine, not args.no_keep
    controllers = args.controller or ["alip", "smooth-mpc"]
    jobs = [("alip", 0.0, refine, keep, p) for p in pushes if "alip" in controllers]
    for L in args.latency:
        if "smooth-mpc" in controllers:
            jobs += [("smooth-mpc", L, refine, keep, p) for p in pushes]
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    rows = []
    with ProcessPoolExecutor(args.workers) as pool, open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["controller", "latency", "refine", "keep", "push",
                                               "recovered", "reason"])  # fmt: skip
        writer.writeheader()
        for i, row in enumerate(pool.map(_episode, jobs, chunksize=4)):
            writer.writerow(row)
            f.flush()
            rows.append(row)
            if (i + 1) % 50 == 0:
                print(f"{i + 1}/{len(jobs)} episodes", flush=True)
    sets: dict[tuple[str, float], set[str]] = {}
    for r in rows:
        sets.setdefault((r["controller"], r["latency"]), set())
        if r["recovered"]:
            sets[(r["controller"], r["latency"])].add(r["push"])
    print(f"{len(pushes)} pushes; refined between solves: {refine}; keep: {keep}")
    for (controller, L), s in sorted(sets.items()):
        print(f"{controller:10s} latency {1000 * L:5.0f} ms: {len(s)} recovered")
    mpc = [s for (c, _), s in sets.items() if c == "smooth-mpc"]
    if len(mpc) > 1:
        print(f"smooth-mpc at every latency: {len(set.intersection(*mpc))}")
    png = plot(sets, len(pushes), os.path.splitext(args.out)[0] + ".png")
    print(f"wrote {args.out} and {png}")


def plot(sets: dict[tuple[str, float], set[str]], n: int, png: str) -> str:
    """Recovered pushes against the latency: the MPC's bars, ALIP's count as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    mpc = sorted((L, len(s)) for (c, L), s in sets.items() if c == "smooth-mpc")
    if mpc:
        ax.bar([f"{1000 * L:.0f}" for L, _ in mpc], [k for _, k in mpc], color="tab:blue",
               label="smooth STL-MPC")  # fmt: skip
    for (c, _), s in sets.items():
        if c == "alip":
            ax.axhline(len(s), color="tab:orange", label="ALIP (no latency)")
    ax.set_xlabel("planning latency (ms)")
    ax.set_ylabel(f"recovered (of {n})")
    ax.set_title("ROM push recovery under the MuJoCo loop's latency rule", fontsize=9)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


if __name__ == "__main__":
    main()
