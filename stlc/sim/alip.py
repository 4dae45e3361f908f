"""The ALIP baseline in MuJoCo: Gong & Grizzle's foot placement as a planner of gait references.

Each call to :meth:`AlipPlanner.plan` takes the estimated CoM position and the angular momentum
about the stance foot (:class:`stlc.sim.estimator.RomEstimate`, measured on the full robot),
predicts L at the end of the step and places the next foot so that L at the end of the *next*
step is the periodic gait's: :func:`stlc.loco.alip.alip_step`, the one implementation of the
law (locomotion.md sec. 6), with its no-crossing and reach clamps. Step durations are fixed
(T_nom); the swing foot follows :func:`stlc.loco.reference.swing_knots`, re-aimed at every plan
from where the previous reference was (a quintic, so the reference stays smooth when a push
moves the foothold).
"""

from __future__ import annotations

import numpy as np

from stlc.loco.alip import alip_step
from stlc.loco.reference import GaitReference, SwingShape, swing_knots
from stlc.loco.rom import GaitParams
from stlc.sim.estimator import RomEstimate


class AlipPlanner:
    """ALIP foot placement producing :class:`GaitReference` s.

    ``velocity`` is the desired mean walking velocity (v_x, v_y) in m/s, ``heading`` the pelvis
    yaw (rad), ``shape`` the swing foot's clearance and vertical speeds (default: the gait's
    swing height, the controller's defaults otherwise). When plans are made (and frozen before
    a touchdown) is the loop's rule, :mod:`stlc.sim.schedule`.
    """

    name = "alip"

    def __init__(
        self,
        gait: GaitParams,
        velocity: tuple[float, float] = (0.0, 0.0),
        heading: float = 0.0,
        shape: SwingShape | None = None,
        knots: int = 8,
    ) -> None:
        self.gait = gait
        self.velocity = np.asarray(velocity, dtype=float)
        self.heading = heading
        self.shape = SwingShape(height=gait.swing_height) if shape is None else shape
        self.knots = knots
        self._step_start: float | None = None
        self._liftoff = np.zeros(3)

    def plan(self, est: RomEstimate, current: GaitReference | None = None) -> GaitReference:
        """The reference from the current estimate; ``current`` (the reference in use) is
        continued smoothly after the first plan of a step."""
        T = self.gait.T_nom
        t_end = est.t_touchdown + T
        t_rem = max(t_end - est.t, 0.0)
        new_step = self._step_start != est.t_touchdown
        if new_step:  # the swing foot lifts off here
            self._step_start, self._liftoff = est.t_touchdown, est.p_sw.copy()
        v = self.velocity
        step = alip_step(est.p_com[:2], est.L[:2], est.stance, t_rem, self.gait, v_des=(v[0], v[1]))
        foothold = np.array([step.foothold[0], step.foothold[1], est.ground])
        start = None if new_step or current is None else current.swing.at(est.t)
        swing = swing_knots(
            self._liftoff, foothold, est.t_touchdown, t_end, est.t, self.shape, start=start,
            knots=self.knots,
        )
        return GaitReference(
            t0=est.t,
            stance=est.stance,
            t_remaining=t_rem,
            footholds=foothold[None, :],
            swing=swing,
            com_height=self.gait.h,
            pelvis_yaw=self.heading,
            durations=(T,),
        )

    def continuation(self, est: RomEstimate) -> None:
        """None: ALIP's closed form needs no bridge (the foot is held for the microseconds its
        first plan of a step takes)."""
        return None

    def reset(self) -> None:
        """Forget the step in progress."""
        self._step_start = None
