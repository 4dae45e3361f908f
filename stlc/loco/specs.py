"""The locomotion specs (``specs/loco.stl``, ``specs/stones.stl``): loading and binding.

The specs take every number as a parameter; :func:`spec_params` supplies them from
:class:`~stlc.loco.rom.GaitParams`, the Riemannian region (:class:`~stlc.loco.riemannian.
RiemannianBox`) and the stones, so a planner binds a spec with :func:`bind_spec` and hands the
:class:`~stlc.formula.Formula` to a backend that knows nothing of locomotion.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from stlc.formula import Formula
from stlc.lang import Spec, load
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams
from stlc.loco.stones import Stones, foothold_sequence

#: The locomotion specs (stones.stl includes loco.stl, so one file has every name).
SPEC_FILE = Path(__file__).resolve().parents[1] / "specs" / "stones.stl"

#: Unit of the reach predicate (m): (reach - |p_com|) / REACH_MARGIN near the bound, so it is
#: ~4 on the nominal gait and only binds within a few centimetres of the legs' reach.
REACH_MARGIN = 0.1

#: The MPC's specs in priority order (see :class:`~stlc.loco.mpc.StlMpc`): every planned
#: step's keyframe inside the region, else the paper's phi_loco (the last step's), both within
#: the reach.
DEFAULT_SPECS = ("mpc_each", "mpc")
#: The same on stepping stones.
STONE_SPECS = ("mpc_each_stones", "mpc_stones")


@cache
def load_specs() -> Spec:
    """The parsed ``specs/stones.stl`` (with loco.stl), read once."""
    return load(SPEC_FILE)


def spec_params(
    gait: GaitParams,
    box: RiemannianBox,
    n_steps: int,
    stones: Stones | None = None,
    reach_margin: float = REACH_MARGIN,
) -> dict[str, Any]:
    """The parameter values of the locomotion specs for a gait, a region and a horizon."""
    params: dict[str, Any] = {
        "N": n_steps,
        "K": gait.knots,
        "reach": gait.reach,
        "reach_margin": reach_margin,
        **box.spec_params(),
    }
    if stones is not None:
        params.update(stones.spec_params())
    return params


def bind_spec(
    name: str,
    gait: GaitParams,
    box: RiemannianBox,
    n_steps: int,
    stones: Stones | None = None,
    reach_margin: float = REACH_MARGIN,
) -> Formula:
    """The spec ``name`` of the locomotion specs bound for this gait, region and horizon."""
    return load_specs().formula(name, **spec_params(gait, box, n_steps, stones, reach_margin))


def footholds_on_stones(ep: Any, stones: Stones) -> float:
    """The exact monitor's robustness of ``on_stones`` (specs/stones.stl) on the executed
    footholds of an episode (romsim.Episode): > 0 when every stance foot stood on a stone."""
    return on_stones(foothold_sequence(ep), stones)


def on_stones(feet: np.ndarray, stones: Stones) -> float:
    """The exact monitor's robustness of ``on_stones`` on footholds ``feet`` (n, 2), world."""
    phi = load_specs().formula("on_stones", **stones.spec_params())
    return float(phi.robustness({"foot_x": feet[:, 0], "foot_y": feet[:, 1]}))
