"""Recorded STL-MPC behaviour: the equivalence check of refactors that must not change it.

Two records, made once from a known-good tree and committed under ``tests/fixtures/``:

- ``mpc_plans.npz``: for each backend (smooth, mip) and each case of :func:`cases` (seeded ROM
  states: nominal ones, states logged in ALIP episodes after pushes, two on stepping stones
  and two with the shipped collision MLPs), a first solve from a reset MPC and a second,
  continuing solve from the first plan's knot 1 (the shifted warm start and, for IPOPT, its
  multipliers): the plans' x, u, T, rho, rho_check, status, spec and message.
- ``rom_grid.csv``: the ROM push grid (:func:`stlc.loco.romsim.simulate` per push) on
  :data:`GRID` (24 pushes) for ALIP and the smooth STL-MPC, in the grid table's old columns
  without the solve-time column.

``tests/test_mpc_equivalence.py`` compares the current code with both. The MPCs run without
``keep`` (a re-solve's plan always used, as when the records were made): the records check the
backends' solves, and ``keep`` is tested apart (tests/test_loco_mpc.py). Regenerate (only when a
behaviour change is intended, and say so in the commit)::

    python tests/mpc_fixture.py            # both records
    python tests/mpc_fixture.py --plans    # mpc_plans.npz only
    python tests/mpc_fixture.py --plans --backend mip   # only the MIP backend's plans
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FIXTURES = Path(__file__).resolve().parent / "fixtures"
PLANS = FIXTURES / "mpc_plans.npz"
GRID_CSV = FIXTURES / "rom_grid.csv"
BACKENDS = ("smooth", "mip")

#: Columns of the grid rows compared (every CSV column but the wall-clock solve time).
GRID_FIELDS = ("planner", "force", "direction", "phase", "recovered", "reason", "first_inside",
               "rho_step2", "rho_last", "min_reach_margin", "n_solves", "fallbacks")
#: Pushes whose ALIP episodes supply logged states: (force, direction, phase, solve indices).
PUSHED = ((240.0, 90.0, 0.25, (16, 23)), (200.0, 270.0, 0.5, (18, 21)),
          (300.0, 0.0, 0.0, (13, 24)), (160.0, 180.0, 0.75, (20,)))


@dataclass(frozen=True)
class Case:
    """One MPC state: the planner's options (``kind``) and its solve arguments."""

    kind: str
    """"default" (default specs), "stones" (a seeded stone scenario) or "collision"."""
    x: np.ndarray
    stance: Any
    elapsed: float
    foot: np.ndarray = field(default_factory=lambda: np.zeros(3))


def grid():
    """The 24-push subset of the paper's grid the record runs."""
    from stlc.loco.push import PushGrid

    return PushGrid(forces=(160.0, 280.0, 400.0), directions=(0.0, 90.0, 180.0, 270.0),
                    phases=(0.25, 0.75))


def cases() -> list[Case]:
    """The seeded states: 10 with the default specs, 2 on stones, 2 with collision MLPs."""
    from stlc.loco.push import Push
    from stlc.loco.rom import GaitParams, NominalGait, Stance
    from stlc.loco.romsim import simulate

    gait = GaitParams()
    nom = NominalGait.of(gait)
    out = [Case("default", nom.keyframe(Stance.LEFT), Stance.LEFT, gait.T_nom / 2),
           Case("default", nom.state(Stance.RIGHT, 0.0), Stance.RIGHT, 0.0),
           Case("default", nom.state(Stance.LEFT, 0.3), Stance.LEFT, 0.3)]
    for force, direction, phase, picks in PUSHED:
        recorder = _recorder_class()(gait)
        simulate(recorder, Push(force, direction, phase))
        out += [Case("default", *recorder.calls[i]) for i in picks]
    out += [Case("stones", nom.state(Stance.LEFT, 0.1), Stance.LEFT, 0.1,
                 np.array([0.0, 0.15, 0.0])),
            Case("stones", nom.state(Stance.RIGHT, 0.0), Stance.RIGHT, 0.0,
                 np.array([0.1, -0.15, 0.0]))]
    pushed = out[5]
    out += [Case("collision", nom.state(Stance.RIGHT, 0.05), Stance.RIGHT, 0.05),
            Case("collision", pushed.x, pushed.stance, pushed.elapsed)]
    return out


def _recorder_class() -> type:
    from stlc.loco.alip import RomAlipPlanner

    class Recorder(RomAlipPlanner):
        """The ALIP planner, recording the arguments of its solves."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.calls: list[tuple] = []

        def solve(self, x, stance, elapsed, foot=None):
            self.calls.append((np.array(x), stance, float(elapsed), np.array(foot)))
            return super().solve(x, stance, elapsed, foot)

    return Recorder


def planner(backend: str, kind: str) -> Any:
    """A fresh STL-MPC for a case kind."""
    from stlc.loco.collision import CollisionModel
    from stlc.loco.mpc import StlMpc
    from stlc.loco.stones import Stones

    if kind == "stones":
        return StlMpc(backend=backend, stones=Stones.scenario(seed=2, n=6, start=(0.0, 0.15)),
                      keep=False)  # fmt: skip
    if kind == "collision":
        return StlMpc(backend=backend, collision=CollisionModel.load().casadi("left"),
                      collision_form="exact", keep=False)  # fmt: skip
    return StlMpc(backend=backend, keep=False)


def solve_case(mpc: Any, case: Case) -> tuple[Any, Any]:
    """The two recorded solves of a case: the first from the reset MPC, the second (a
    continuing one) from the first plan's knot 1, one knot interval later."""
    mpc.reset()
    first = mpc.solve(case.x, case.stance, case.elapsed, case.foot)
    second = mpc.solve(first.x[0, 1], case.stance, case.elapsed + float(first.dt[0]), case.foot)
    return first, second


def solves(backend: str) -> Iterator[tuple[str, Any]]:
    """(key, plan) of every recorded solve of a backend, in order."""
    mpcs: dict[str, Any] = {}
    for i, case in enumerate(cases()):
        mpc = mpcs.get(case.kind)
        if mpc is None:
            mpc = mpcs[case.kind] = planner(backend, case.kind)
        for s, plan in enumerate(solve_case(mpc, case)):
            yield f"{backend}/{i}/{s}", plan


def plan_record(plan: Any) -> dict[str, np.ndarray]:
    """The recorded fields of a plan (no wall-clock time)."""
    nan = float("nan")
    return {"x": plan.x, "u": plan.u, "T": plan.T,
            "rho": np.array(nan if plan.rho is None else plan.rho),
            "rho_check": np.array(nan if plan.rho_check is None else plan.rho_check),
            "status": np.array(plan.status), "spec": np.array(plan.spec),
            "message": np.array(plan.message)}  # fmt: skip


def grid_rows(planner_name: str) -> list[dict[str, str]]:
    """The grid rows of ``"alip"`` or ``"smooth-mpc"`` on :func:`grid` (fields GRID_FIELDS)."""
    from stlc.loco.alip import RomAlipPlanner
    from stlc.loco.mpc import StlMpc
    from stlc.loco.romsim import simulate

    planner = RomAlipPlanner() if planner_name == "alip" else StlMpc(backend="smooth", keep=False)

    def num(v: float | None) -> str:
        return "" if v is None else f"{v:.4f}"

    rows = []
    for push in grid().cases():
        ep = simulate(planner, push)
        rows.append({"planner": ep.planner, "force": f"{push.force:g}",
                     "direction": f"{push.direction:g}", "phase": f"{push.phase:g}",
                     "recovered": str(int(ep.recovered)), "reason": ep.reason,
                     "first_inside": "" if ep.first_inside is None else str(ep.first_inside),
                     "rho_step2": num(ep.keyframe_rho(2)),
                     "rho_last": num(ep.keyframe_rho(int(ep.step[-1]) if len(ep.step) else 0)),
                     "min_reach_margin": num(ep.min_reach_margin),
                     "n_solves": str(ep.n_solves), "fallbacks": str(ep.fallbacks)})
    return rows


def read_grid() -> list[dict[str, str]]:
    with GRID_CSV.open(newline="") as fh:
        return list(csv.DictReader(fh))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", action="store_true", help="record mpc_plans.npz only")
    ap.add_argument("--backend", choices=BACKENDS,
                    help="re-record this backend's plans only (the others' are kept)")
    args = ap.parse_args()
    FIXTURES.mkdir(exist_ok=True)
    record: dict[str, np.ndarray] = {}
    if args.backend is not None:
        with np.load(PLANS) as f:
            record = {k: f[k] for k in f.files if not k.startswith(f"{args.backend}/")}
    for backend in BACKENDS if args.backend is None else (args.backend,):
        for key, plan in solves(backend):
            record.update({f"{key}/{name}": v for name, v in plan_record(plan).items()})
            print(key, plan.status, plan.spec, f"rho_check {plan.rho_check:.4f}", flush=True)
    np.savez_compressed(PLANS, **record)
    print(f"wrote {PLANS}")
    if args.plans:
        return
    rows = [r for name in ("alip", "smooth-mpc") for r in grid_rows(name)]
    with GRID_CSV.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=GRID_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {GRID_CSV} ({len(rows)} rows)")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    main()
