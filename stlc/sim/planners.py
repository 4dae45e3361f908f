"""Planners for the MuJoCo loop, by name.

A MuJoCo planner is a :class:`stlc.sim.schedule.ReferencePlanner`: ``plan(estimate, current)
-> GaitReference``, ``continuation(estimate)``, ``reset()``; when it is called and when its
plans reach the controller is :class:`stlc.sim.schedule.PlanSchedule`'s rule. The kinds:

- ``alip``: :class:`stlc.sim.alip.AlipPlanner`, the ALIP law on the robot's measured angular
  momentum with its own smooth swing path (the baseline of the experiments);
- ``rom-alip``: the ROM planner :class:`stlc.loco.alip.RomAlipPlanner` run through
  :class:`RomPlanner`, which feeds any :class:`stlc.loco.plan.Planner` (the STL-MPC included)
  the estimated ROM state and turns its :class:`~stlc.loco.plan.LocoPlan` into a reference;
- ``rom-smooth-mpc``, ``rom-mip-mpc``: the STL-MPC (:class:`stlc.loco.mpc.StlMpc`) the same
  way; ``rom-mip-mpc-smooth-start``: the MIP one started from the smooth plan
  (``StlMpc(smooth_start=True)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from stlc.loco import alip as rom_alip
from stlc.loco.plan import LocoPlan, Planner
from stlc.loco.reference import GaitReference, SwingShape, reference_from_plan
from stlc.loco.rom import GaitParams
from stlc.loco.warm_start import first_step_bounds, refined
from stlc.sim.alip import AlipPlanner
from stlc.sim.estimator import RomEstimate
from stlc.sim.schedule import ReferencePlanner

#: A refinement that would move the reference in use by less than this, in the next foothold
#: (m) and the touchdown time (s), is skipped (the reference in use kept): in a steady walk
#: most are, and each costs a new reference and its rebasing.
REFINE_SKIP = (0.001, 0.001)

#: A plan that moves the foothold in use by more than this (m; the first plan of a step is not
#: counted) ends the steady walk until the STEADY_AFTER-th touchdown after it (RomPlanner).
STEADY_MOVE = 0.025
STEADY_AFTER = 2

#: The first plan of a step waits this long (s) after the touchdown, in the steady walk and
#: after pushes alike (``steady=True``): the old stance foot's double support
#: (:class:`RomPlanner`).
DOUBLE_SUPPORT = 0.03


class RomPlanner:
    """A ROM planner in the MuJoCo loop: ``solve(x, stance, elapsed, foot)`` on the estimated
    ROM state, with the stance foot's world position (stepping-stone specs read the world), the
    plan converted by :func:`reference_from_plan` into a path the controller can execute
    (``shape``: the same swing clearance and vertical speeds as the ALIP baseline's). Within a
    step each new reference continues the one in use smoothly (never from the measured foot:
    the reference then chases the foot's tracking error, and the robot fell after 1.4 s).
    After a touchdown, :meth:`continuation` (the last plan's next step) is followed until the
    first plan of the new step arrives.

    **The steady walk.** Re-planned from where the executable reference has the swing foot
    (it leaves the plan's constant-speed path to start and arrive at rest: behind the path
    early in the swing, ahead of it late), each plan moved the touchdown later than the last
    (on the ROM, `bench/rom_replan.py`, re-planned every 10 ms: steps of T_max, 0.50 s, the
    lengths alternating by +/- 1.5 cm, where re-planned from the plan's own path the last plan
    of a step ends it 30 ms after the first did, 0.46 s, every step alike; in MuJoCo at 70 ms
    first plans of a step ended it at 0.35-0.39 s, the last at 0.45, and the gait settled at
    0.25 m/s). And the first plan of a step, made at the touchdown from a state that the old
    stance foot's ~300 N still moves for ~30 ms, ended its step anywhere in 0.26-0.42 s. So
    while the walk is steady, the ROM state's swing foot is the plan in use's own path
    (:attr:`GaitReference.planned`) and the first plan of a step is made
    :data:`DOUBLE_SUPPORT` after the touchdown (:attr:`after_touchdown`): the plans then keep
    (the 20 s walk at 70 ms: 0.303 m/s, steps regular to 1 mm; docs/sim-mpc.md). After a push
    the reference lags the plan's path by far more than the shaping (the foot reached a pushed
    foothold 27 ms late) and the reaction must not wait, so a plan that moves the foothold by
    more than :data:`STEADY_MOVE` ends the steady walk until the :data:`STEADY_AFTER`-th
    touchdown after it: re-plans then start from the reference (the s = 0.5 row at 70 ms: 25
    of 108 recovered against 26 before). The first plan of a step still waits out the double
    support then: a plan made at the switch reads a state the old stance foot has yet to push
    (docs/sim-mpc.md, "The step's first plan after the double support": 108 of the 432 grid
    pushes recovered against 98, 68 of 200 random ones against 61).
    ``steady=False`` re-plans from the reference always, at once after a touchdown (measured
    on stones, docs/sim-mpc.md: with the steady walk seed 0's 6 s walk keeps every foothold on
    its stone, without it three leave theirs).

    Between plans, :meth:`refine` moves the plan in use to the state measured now by the
    plan's own first-order sensitivity (:func:`stlc.loco.warm_start.refined`, when the planner
    gives one; ``refine=False`` turns this off), so that a plan that arrives late still
    answers the state at its arrival, and every tick after it. A move below
    :data:`REFINE_SKIP` keeps the reference in use (a quarter of the loop's CPU went to
    refinements, most of them sub-millimetre in a steady walk)."""

    def __init__(self, planner: Planner, gait: GaitParams, heading: float = 0.0,
                 shape: SwingShape | None = None, refine: bool = True,
                 steady: bool = True) -> None:  # fmt: skip
        self.planner, self.gait, self.heading = planner, gait, heading
        self.shape = SwingShape(height=gait.swing_height) if shape is None else shape
        self.name = f"rom-{planner.name}"
        self.refines, self.steadies = refine, steady
        self._plan: LocoPlan | None = None
        self._step: float | None = None  # touchdown time of the step being planned
        self._z_liftoff = 0.0
        # what each recent reference was made from, by its t0: (plan, swing start, lift-off z,
        # touchdown time of its step)
        self._made: dict[float, tuple[LocoPlan, tuple[np.ndarray, ...], float, float]] = {}
        # steady: the ROM's swing foot is the plan's own path; calm: touchdowns since a plan
        # moved the foothold by more than STEADY_MOVE
        self._steady, self._calm = steady, STEADY_AFTER

    def reset(self) -> None:
        """Forget the last plan; build the planner's problems now if it can (a solve must cost
        what a solve costs: the planning latency counts it)."""
        self.planner.reset()
        getattr(self.planner, "prepare", lambda: None)()
        self._plan, self._step = None, None
        self._steady, self._calm = self.steadies, STEADY_AFTER

    def plan(self, est: RomEstimate, current: GaitReference | None = None) -> GaitReference:
        x = self._rom_state(est)
        if self._step != est.t_touchdown or current is None:  # lift-off: the foot at rest
            self._step, self._z_liftoff = est.t_touchdown, float(est.p_sw[2])
            start = (est.p_sw.copy(), np.zeros(3), np.zeros(3))
            x[6:9] = est.p_sw
        else:
            start = current.swing.at(est.t)
            steady = self._steady and current.planned is not None
            x[6:9] = current.planned.at(est.t)[0] if steady else start[0]
        x[8] -= est.ground
        self._plan = self.planner.solve(x, est.stance, est.t - est.t_touchdown, foot=est.origin)
        if self._plan.status == "kept" and current is not None:
            return current  # the plan in use beat the new solve (StlMpc(keep=True))
        if self._steady and self._of_this_step(current, est):  # not the step's first plan
            moved = self._plan.footholds[1, :2] - current.footholds[0, :2]
            if np.linalg.norm(moved) > STEADY_MOVE:
                self._steady, self._calm = False, 0
        if self._plan.sensitivity is not None:
            self._made = {t0: m for t0, m in self._made.items() if t0 > est.t - 1.0}
            self._made[est.t] = (self._plan, start, self._z_liftoff, est.t_touchdown)
        return self._reference(self._plan, est, start)

    @staticmethod
    def _of_this_step(current: GaitReference | None, est: RomEstimate) -> bool:
        """Whether ``current`` is a plan made in this step (not the continuation)."""
        return current is not None and current.stance is est.stance and current.t0 > est.t_touchdown

    @property
    def after_touchdown(self) -> float:
        """Seconds after a touchdown before the first plan of the new step (read by
        :class:`stlc.sim.schedule.PlanSchedule`): :data:`DOUBLE_SUPPORT`, at once with
        ``steady=False``."""
        return DOUBLE_SUPPORT if self.steadies else 0.0

    def refine(self, est: RomEstimate, current: GaitReference) -> GaitReference | None:
        """The reference in use, ``current``, moved to the state measured now (see the class
        docstring); None when it is not one of this planner's plans with a sensitivity, the
        step has changed since, or the move is below :data:`REFINE_SKIP`."""
        made = self._made.get(current.t0) if self.refines else None
        if made is None or made[3] != est.t_touchdown or made[0].stance[0] is not est.stance:
            return None
        plan, start, z_liftoff, _ = made
        g = self.gait
        moved = refined(plan, self._rom_state(est), est.t - current.t0, g)
        if (np.linalg.norm(moved.footholds[1, :2] - current.footholds[0, :2]) < REFINE_SKIP[0]
                and abs(moved.T[0] - current.t_remaining) < REFINE_SKIP[1]):  # fmt: skip
            return None
        return reference_from_plan(moved, current.t0, g.h, self.heading, self.shape, start=start,
                                   z_liftoff=z_liftoff, ground=est.ground)  # fmt: skip

    @property
    def fell_back(self) -> bool:
        """Whether the last plan is the planner's fallback for a failed solve."""
        return self._plan is not None and self._plan.status == "fallback"

    def continuation(self, est: RomEstimate) -> GaitReference | None:
        """The last plan moved to the new step (:func:`stlc.loco.warm_start.shift_plan`: its next
        step, the swing from the measured foot, the CoM from the measured state). Called at
        every touchdown (it counts them for the steady walk)."""
        from stlc.loco.warm_start import shift_plan

        self._calm += 1  # a touchdown
        self._steady = self.steadies and self._calm >= STEADY_AFTER
        if self._plan is None:
            return None
        g = self.gait
        shifted = shift_plan(self._plan, self._rom_state(est), est.stance, 0.0,
                             first_step_bounds(0.0, g, (g.T_min, g.T_max)), g)  # fmt: skip
        if shifted is None:
            return None
        self._step, self._z_liftoff = est.t_touchdown, float(est.p_sw[2])
        return self._reference(shifted, est, (est.p_sw.copy(), np.zeros(3), np.zeros(3)))

    @staticmethod
    def _rom_state(est: RomEstimate) -> np.ndarray:
        """The ROM state, its swing-foot height above the ground (the ROM's guard is p_sw,z = 0
        at touchdown)."""
        x = est.x
        x[8] -= est.ground
        return x

    def _reference(self, plan: LocoPlan, est: RomEstimate,
                   start: tuple[np.ndarray, np.ndarray, np.ndarray]) -> GaitReference:  # fmt: skip
        return reference_from_plan(plan, est.t, self.gait.h, self.heading, self.shape,
                                   start=start, z_liftoff=self._z_liftoff, ground=est.ground)


#: The smooth robustness's sharpness for the MPC on the robot (StlMpc's default, 10, is the
#: ROM experiments'). Measured at a 70 ms planning latency with the plans refined
#: (docs/sim-mpc.md): the 20 s nominal walk's step spreads 1.75 / 2.2 cm against 5.3 / 4.6 cm
#: at k = 10, the 24 pushes of 80 and 120 N at s = 0.5 18 recovered against 13 (ALIP 16),
#: off that set 6 of 56 random pushes against 7; on the ROM's s = 0.5 row 75 against 74. At
#: k = 10 a 5-10 mm/s change of the state can move the optimum onto another branch. On stones
#: the MPC keeps StlMpc's k and unrefined plans, as measured before (refined, at k = 5 or 10,
#: the stones walk of seed 0 put a foothold off its stone: the first-order move knows nothing
#: of the stones; k = 5 unrefined was not tried there).
SIM_SHARPNESS = 5.0


def _stl_mpc(backend: str, **defaults: Any) -> Callable[[GaitParams, tuple[float, float]],
                                                       RomPlanner]:  # fmt: skip
    """The STL-MPC (stlc.loco.mpc) through RomPlanner, with the self-collision constraint (7)
    of the shipped MLPs (eps = 0.03 m), the smooth robustness at :data:`SIM_SHARPNESS` and a
    sticky spec chain (``StlMpc(sticky=True)``: after a push, a step whose chain fell to the
    weaker spec does not solve the stronger one again at every re-plan, which doubled the
    solve times where they matter most; docs/sim-mpc.md), plans refined between solves by
    their sensitivity with the touchdown time held (``sensitivity="held"``: during a push the
    free sensitivity spent its trust region on an earlier touchdown and moved the foothold 4
    cm where ALIP's moved 30; held, the step keeps its timing and the foothold follows the
    state, as ALIP's does, until a re-solve retimes it), and without ``keep`` (on the robot
    at 70 ms it recovers no more pushes, and the 20 s walk's steps spread by 2.3 cm with it);
    its nominal gait (the Riemannian region's centre) walks at the commanded forward speed;
    ``stones`` (world frame) switch it to the stones specs (StlMpc's defaults otherwise);
    ``defaults``: further StlMpc keywords (``smooth_start`` for the MIP)."""

    def make(gait: GaitParams, v: tuple[float, float], stones: Any = None) -> RomPlanner:
        from stlc.loco.collision import CollisionModel
        from stlc.loco.mpc import StlMpc

        walking = dataclasses.replace(gait, v_nom=v[0]) if v[0] > 0 else gait
        flat = ({"k": SIM_SHARPNESS, "sensitivity": "held", "sticky": True}
                if stones is None else {})  # fmt: skip
        mpc = StlMpc(backend=backend, gait=walking, collision=CollisionModel.load(),
                     stones=stones, keep=False, **flat, **defaults)  # fmt: skip
        return RomPlanner(mpc, gait, refine=stones is None)

    return make


#: Factories by name: (gait, commanded velocity (v_x, v_y)) -> planner; the STL-MPC's also
#: take ``stones=``.
PLANNERS: dict[str, Callable[..., ReferencePlanner]] = {
    "alip": lambda gait, v: AlipPlanner(gait, velocity=v),
    "rom-alip": lambda gait, v: RomPlanner(rom_alip.RomAlipPlanner(gait=gait, v_des=v), gait),
    "rom-smooth-mpc": _stl_mpc("smooth"),
    "rom-mip-mpc": _stl_mpc("mip"),
    "rom-mip-mpc-smooth-start": _stl_mpc("mip", smooth_start=True),
}
