"""``stlc plan --loco``: one STL-MPC plan or one closed-loop ROM episode, printed and plotted.

- without ``--push`` and ``--stones``: one plan from the nominal keyframe (left stance, half a
  nominal step elapsed): its status, rho (the optimiser's) and rho_check (the monitor's), step
  durations and footholds; ``plan.png`` (CoM and foot paths from above, and against time);
- with ``--push F@DEG:PHASE``: the ROM episode of stlc.loco.romsim with that push during the
  left-stance step 0, replanning every knot; the recovery verdict, the keyframes' rho_riem, the
  executed step durations; ``episode.png`` and the log ``episode.csv``;
- with ``--stones SEED``: a walk over the seeded stepping stones (stlc.loco.stones), every
  foothold checked by the monitor (``on_stones``); ``stones.png`` and ``episode.csv``.

Every mode writes its report as ``summary.json`` too. ``--backend`` is the MPC's (smooth or
mip), or ``alip`` for the baseline. Exit status 0 when the plan is ok, the push was recovered,
or every foothold is on a stone; else 1.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from stlc.commands.options import writable_dir
from stlc.commands.output import number, to_json
from stlc.errors import DataError
from stlc.loco.plan import LocoPlan, Planner

#: Values of ``--backend`` with ``--loco``.
LOCO_BACKENDS = ("smooth", "mip", "alip")


def make_planner(backend: str, stones: Any = None) -> Planner:
    """The planner of a ``--backend`` value."""
    if backend not in LOCO_BACKENDS:
        raise DataError(f"--loco: unknown backend {backend!r}; choose one of "
                        f"{', '.join(LOCO_BACKENDS)}")  # fmt: skip
    if backend == "alip":
        if stones is not None:
            raise DataError("--stones needs an STL-MPC backend (smooth or mip): ALIP knows "
                            "nothing of stones")  # fmt: skip
        from stlc.loco.alip import RomAlipPlanner

        return RomAlipPlanner()
    from stlc.loco.mpc import StlMpc

    return StlMpc(backend=backend, stones=stones)


def _plan_report(plan: LocoPlan) -> dict[str, Any]:
    return {
        "planner": plan.planner, "spec": plan.spec, "status": plan.status,
        "message": plan.message, "rho": plan.rho, "rho_check": plan.rho_check,
        "durations": [round(float(T), 6) for T in plan.T],
        "footholds": np.round(plan.footholds[1:, :2], 6).tolist(),
        "solve_time": plan.solve_time,
    }  # fmt: skip


def _steps(ep: Any) -> list[float]:
    starts = [float(ep.t[i]) for i in range(1, len(ep.t)) if ep.step[i] != ep.step[i - 1]]
    return [round(b - a, 6) for a, b in itertools.pairwise(starts)]


def run_loco(
    backend: str = "smooth",
    push: str | None = None,
    out: str | None = None,
    stones_seed: int | None = None,
    steps: int = 3,
    as_json: bool = False,
) -> int:
    """The ``stlc plan --loco`` command (see the module docstring); returns the exit code."""
    from stlc.loco import plots
    from stlc.loco.push import Push
    from stlc.loco.rom import GaitParams, NominalGait, Stance
    from stlc.loco.romsim import RECOVER_BY

    if steps < RECOVER_BY:
        raise DataError(f"--steps {steps}: an episode needs at least {RECOVER_BY} steps after "
                        "the pushed one (the recovery test looks at step 2)")  # fmt: skip
    if stones_seed is not None and stones_seed < 0:
        raise DataError(f"--stones {stones_seed}: the seed must be a non-negative integer")
    stones = None
    if stones_seed is not None:
        from stlc.loco.stones import Stones

        stones = Stones.scenario(seed=stones_seed, n=steps + 5)
    planner = make_planner(backend, stones)
    out_dir = writable_dir(out) if out is not None else None
    the_push = Push.parse(push) if push else None
    if push is None and stones is None:
        gait = GaitParams()
        x = NominalGait.of(gait).keyframe(Stance.LEFT)
        plan = planner.solve(x, Stance.LEFT, gait.T_nom / 2)
        if plan.rho_check is None:  # ALIP: check it against the MPC's first spec
            from stlc.loco.riemannian import RiemannianBox
            from stlc.loco.specs import DEFAULT_SPECS, bind_spec

            phi = bind_spec(DEFAULT_SPECS[0], gait, RiemannianBox.of(gait), plan.n_segments - 1)
            plan = _with_check(plan, phi)
        report = {"mode": "plan", **_plan_report(plan)}
        if out_dir:
            report["png"] = str(plots.plot_plan(plan, out_dir / "plan.png"))
        _print(report, as_json, plan_lines(plan), out_dir)
        return 0 if plan.ok else 1
    from stlc.loco.romsim import simulate

    ep = simulate(planner, the_push, steps_after=steps)
    report = {
        "mode": "stones" if stones is not None else "episode", "planner": ep.planner,
        "push": push, "recovered": ep.recovered, "reason": ep.reason,
        "keyframes": [{"step": k.step, "t": round(k.t, 4), "rho_riem": round(k.rho, 4)}
                      for k in ep.keyframes],
        "step_durations": _steps(ep), "n_solves": ep.n_solves, "fallbacks": ep.fallbacks,
        "mean_solve_time": ep.solve_time / max(ep.n_solves, 1),
    }  # fmt: skip
    lines = [f"{ep.planner}: {'push ' + push if push else 'no push'} -> {ep.reason}",
             "  keyframes (step: rho_riem): " + ", ".join(
                 f"{k.step}: {k.rho:.3f}" for k in ep.keyframes),
             "  step durations (s): " + ", ".join(f"{d:.3f}" for d in report["step_durations"]),
             f"  {ep.n_solves} solves ({ep.fallbacks} fallbacks), mean "
             f"{1000 * report['mean_solve_time']:.1f} ms"]  # fmt: skip
    success = ep.recovered
    if stones is not None:
        from stlc.loco.specs import footholds_on_stones
        from stlc.loco.stones import foothold_sequence

        margins = stones.margin(foothold_sequence(ep))
        rho = footholds_on_stones(ep, stones)
        success = rho >= 0
        report["on_stones"] = rho
        report["foothold_margins"] = np.round(margins, 4).tolist()
        # the walk's purpose is the stones: they make the headline, the gait verdict follows
        lines[0] = (f"{ep.planner}: stepping stones (seed {stones_seed}) -> "
                    f"{'every foothold on a stone' if success else 'a foothold OFF its stone'} "
                    f"(on_stones robustness {number(rho, '.3f')})")  # fmt: skip
        lines.insert(1, f"  gait: {ep.reason}")
        lines.append(f"  foothold margins: {', '.join(number(m, '.2f') for m in margins)}")
    if out_dir:
        if stones is not None:
            png = plots.plot_stones_episode({ep.planner: ep}, stones, out_dir / "stones.png")
        else:
            png = plots.plot_episode(ep, out_dir / "episode.png")
        report["png"] = str(png)
        report["csv"] = str(write_episode_csv(ep, out_dir / "episode.csv"))
    _print(report, as_json, lines, out_dir)
    return 0 if success else 1


def write_episode_csv(ep: Any, path: Path) -> Path:
    """The episode's log: time, step, stance leg, world CoM, stance foot and swing foot, and
    the CoM velocity (a touchdown has two rows, before and after the reset)."""
    header = ["t", "step", "stance", "com_x", "com_y", "com_z", "foot_x", "foot_y", "foot_z",
              "swing_x", "swing_y", "swing_z", "v_x", "v_y", "v_z"]  # fmt: skip
    stance = np.array([s.sign for s in ep.stance], dtype=float)
    table = np.column_stack([ep.t, ep.step, stance, ep.com, ep.foot, ep.swing, ep.x[:, 3:6]])
    np.savetxt(path, table + 0.0, delimiter=",", header=",".join(header), comments="",
               fmt="%.10g")  # fmt: skip
    return path


def plan_lines(plan: LocoPlan) -> list[str]:
    """The human-readable report of one plan."""
    rho = "-" if plan.rho is None else f"{plan.rho:.4f}"
    return [
        f"{plan.planner} [{plan.spec or 'no spec'}]: {plan.status} ({plan.message})",
        f"  rho {rho} (optimiser), rho_check {plan.rho_check:.4f} (monitor)",
        "  step durations T (s): " + ", ".join(f"{T:.3f}" for T in plan.T),
        "  footholds (m, stance frame): " + ", ".join(
            f"({f[0]:.3f}, {f[1]:.3f})" for f in plan.footholds[1:]),
        f"  solve time {1000 * (plan.solve_time or 0):.1f} ms",
    ]  # fmt: skip


def _with_check(plan: LocoPlan, phi: Any) -> LocoPlan:
    import dataclasses

    return dataclasses.replace(plan, rho_check=plan.robustness(phi),
                               spec=phi.name)  # fmt: skip


def _print(report: dict[str, Any], as_json: bool, lines: list[str], out: Path | None) -> None:
    if out:
        report["json"] = str(out / "summary.json")
        (out / "summary.json").write_text(to_json(report) + "\n")
    if as_json:
        print(to_json(report))
        return
    for line in lines:
        print(line)
    if out:
        print(f"  wrote {', '.join(report[k] for k in ('png', 'csv', 'json') if k in report)}")
