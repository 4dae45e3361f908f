"""Planners for the MuJoCo loop, by name.

A MuJoCo planner has ``plan(RomEstimate) -> GaitReference``. Two kinds:

- ``alip``: :class:`stlc.sim.alip.AlipPlanner`, the ALIP law on the robot's measured angular
  momentum with its own smooth swing path (the baseline of the experiments);
- ``rom-alip``: the ROM planner :class:`stlc.loco.alip.AlipPlanner` run through
  :class:`RomPlanner`, which feeds any :class:`stlc.loco.plan.Planner` (the STL-MPC included)
  the estimated ROM state and turns its :class:`~stlc.loco.plan.LocoPlan` into a reference;
- ``rom-smooth-mpc``, ``rom-mip-mpc``: the STL-MPC (:class:`stlc.loco.mpc.StlMpc`) the same
  way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from stlc.loco import alip as rom_alip
from stlc.loco.plan import Planner
from stlc.loco.reference import GaitReference, SwingShape, reference_from_plan
from stlc.loco.rom import GaitParams
from stlc.sim.alip import AlipPlanner
from stlc.sim.estimator import RomEstimate


class RomPlanner:
    """A ROM planner in the MuJoCo loop: ``solve(x, stance, elapsed, foot)`` on the estimated
    ROM state, with the stance foot's world position (stepping-stone specs read the world), the
    plan converted by :func:`reference_from_plan` into a path the controller can execute
    (``shape``: the same swing clearance and vertical speeds as the ALIP baseline's). The swing
    is planned on from where its reference is, not from the measured foot, and the reference
    continues the previous one smoothly. In the last ``freeze`` seconds of a step (and after its
    planned end) the last reference is kept: a ROM plan of a step that is about to end (or
    overran) has nothing left to say."""

    def __init__(self, planner: Planner, gait: GaitParams, heading: float = 0.0,
                 freeze: float = 0.04, shape: SwingShape | None = None) -> None:  # fmt: skip
        self.planner, self.gait, self.heading, self.freeze = planner, gait, heading, freeze
        self.shape = SwingShape(height=gait.swing_height) if shape is None else shape
        self.name = f"rom-{planner.name}"
        self._last: GaitReference | None = None
        self._z_liftoff = 0.0

    def plan(self, est: RomEstimate) -> GaitReference:
        last = self._last
        same_step = last is not None and last.t0 >= est.t_touchdown
        if same_step and est.t > last.touchdown_time - self.freeze:
            return last
        x = est.x
        if same_step:
            start = last.swing.at(est.t)
        else:  # lift-off: the foot at rest where it is
            start = (est.p_sw.copy(), np.zeros(3), np.zeros(3))
            self._z_liftoff = float(est.p_sw[2])
        x[6:9] = start[0]
        plan = self.planner.solve(x, est.stance, est.t - est.t_touchdown, foot=est.origin)
        self._last = reference_from_plan(plan, est.t, self.gait.h, self.heading, self.shape,
                                         start=start, z_liftoff=self._z_liftoff)  # fmt: skip
        return self._last


def _stl_mpc(backend: str) -> Callable[[GaitParams, tuple[float, float]], RomPlanner]:
    """The STL-MPC (stlc.loco.mpc) through RomPlanner; its nominal gait (the Riemannian
    region's centre) walks at the commanded forward speed."""

    def make(gait: GaitParams, v: tuple[float, float]) -> RomPlanner:
        from stlc.loco.mpc import StlMpc

        walking = dataclasses.replace(gait, v_nom=v[0]) if v[0] > 0 else gait
        return RomPlanner(StlMpc(backend=backend, gait=walking), gait)

    return make


#: Factories by name: (gait, commanded velocity (v_x, v_y)) -> planner.
PLANNERS: dict[str, Callable[[GaitParams, tuple[float, float]], object]] = {
    "alip": lambda gait, v: AlipPlanner(gait, velocity=v),
    "rom-alip": lambda gait, v: RomPlanner(rom_alip.AlipPlanner(gait=gait, v_des=v), gait),
    "rom-smooth-mpc": _stl_mpc("smooth"),
    "rom-mip-mpc": _stl_mpc("mip"),
}
