"""The ROM closed loop as the ``rom`` loop of the sweep runner (:mod:`stlc.loco.romsim`).

:func:`specs` makes the specs of a :class:`~stlc.loco.push.PushGrid` (the paper's 432 pushes by
default) for a planner of :data:`ROM_PLANNERS`; a spec's options are ``steps_after`` and the
planner's keywords. :func:`run_spec` runs one (one planner per worker process, reset between
episodes by ``simulate``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from stlc.errors import DataError
from stlc.loco.alip import RomAlipPlanner
from stlc.loco.plan import Planner
from stlc.loco.push import PAPER_GRID, PushGrid
from stlc.loco.rom import GaitParams
from stlc.loco.romsim import RECOVER_BY, STEPS_AFTER, rom_outcome, simulate
from stlc.sweep.spec import EpisodeSpec, grid_specs
from stlc.sweep.table import solve_stats


def _stl_mpc(backend: str, options: dict[str, Any] | None = None,
             **defaults: Any) -> Callable[..., Planner]:  # fmt: skip
    """A factory of StlMpc with the backend ``options`` and the keyword ``defaults``."""

    def make(collision: bool = False, **kw: Any) -> Planner:
        """``collision``: constraint (7) with the shipped self-collision MLPs."""
        from stlc.loco.collision import CollisionModel
        from stlc.loco.mpc import StlMpc

        return StlMpc(backend=backend, collision=CollisionModel.load() if collision else None,
                      options=options, **{**defaults, **kw})  # fmt: skip

    return make


#: The ROM loop's planners by name (a spec's controller): factory(gait=..., **options).
ROM_PLANNERS: dict[str, Callable[..., Planner]] = {
    "alip": RomAlipPlanner,
    "smooth-mpc": _stl_mpc("smooth"),
    "mip-mpc": _stl_mpc("mip"),
    "mip-mpc-search": _stl_mpc("mip", {"timing": "search"}),
    "mip-mpc-smooth-start": _stl_mpc("mip", {"timing": "search"}, smooth_start=True),
}


def specs(controller: str, grid: PushGrid = PAPER_GRID, speed: float | None = None,
          steps_after: int = STEPS_AFTER, recover_by: int = RECOVER_BY,
          **planner_options: Any) -> list[EpisodeSpec]:  # fmt: skip
    """The ROM loop's specs of a grid for a planner of :data:`ROM_PLANNERS`: options are the
    planner's keywords and ``steps_after``; ``speed`` defaults to the gait's v_nom."""
    v = GaitParams().v_nom if speed is None else speed
    return grid_specs("rom", controller, v, grid, recover_by,
                      {"steps_after": steps_after, **planner_options})  # fmt: skip


def prepare(specs: Sequence[Any], executor: Any = None, cache: Any = None,
            snapshots: bool = True, progress: bool = True) -> None:  # fmt: skip
    """Check a sweep's ROM specs (nothing is shared between episodes)."""
    for spec in specs:
        if spec.controller not in ROM_PLANNERS:
            raise DataError(f"unknown ROM planner {spec.controller!r}: expected one of "
                            f"{', '.join(ROM_PLANNERS)}")  # fmt: skip
        if spec.speed <= 0:
            raise DataError(f"the ROM push grid needs forward walking, got speed {spec.speed}")
        steps_after = spec.options.get("steps_after", STEPS_AFTER)
        if int(steps_after) != steps_after or not 1 <= spec.recover_by <= steps_after:
            raise DataError(f"need 1 <= recover_by <= steps_after, got {spec.recover_by}, "
                            f"{steps_after}")  # fmt: skip


_PLANNERS: dict[tuple[str, ...], Planner] = {}


def _planner(spec: Any) -> tuple[Planner, GaitParams, int]:
    """This process's planner for a spec (built once per controller, speed and options:
    ``simulate`` resets it)."""
    options = dict(spec.options)
    steps_after = int(options.pop("steps_after", STEPS_AFTER))
    gait = GaitParams(v_nom=spec.speed)
    key = (spec.controller, spec.key[2], spec.key[-1])
    if key not in _PLANNERS:
        _PLANNERS[key] = ROM_PLANNERS[spec.controller](gait=gait, **options)
    return _PLANNERS[key], gait, steps_after


def run_spec(spec: Any, shared: Any = None) -> dict[str, Any]:
    """Run one ROM episode of a sweep; its result columns (:data:`stlc.sweep.table.RESULTS`)."""
    planner, gait, steps_after = _planner(spec)
    tic = time.perf_counter()
    ep = simulate(planner, spec.push, gait=gait, steps_after=steps_after,
                  recover_by=spec.recover_by)  # fmt: skip
    rhos = [ep.keyframe_rho(j) for j in range(spec.recover_by, steps_after + 1)]
    rhos = [r for r in rhos if r is not None]
    return {
        "recovered": int(ep.recovered), "outcome": rom_outcome(ep.recovered, ep.reason),
        "reason": ep.reason, "t_end": float(ep.t[-1]) if len(ep.t) else 0.0,
        "steps": int(ep.step[-1]) + 1 if len(ep.step) else 0, "first_inside": ep.first_inside,
        "rho_judged": min(rhos) if rhos else None, "min_reach_margin": ep.min_reach_margin,
        "n_solves": ep.n_solves, **solve_stats(ep.solve_times), "fallbacks": ep.fallbacks,
        "sim_time": float(ep.t[-1]) if len(ep.t) else 0.0,
        "wall_time": time.perf_counter() - tic, "snapshot": 0,
    }  # fmt: skip


