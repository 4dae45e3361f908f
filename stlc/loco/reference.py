"""The gait reference: what a planner hands to the whole-body controller.

Every planner (the ALIP baseline, the STL-MPC) produces a :class:`GaitReference`; the one
low-level controller (:mod:`stlc.sim.wbc`) executes it. It is planner-agnostic and small: the
current stance leg and the timing of the coming touchdowns, the footholds, a swing-foot
trajectory, the CoM height and the pelvis heading.

Frames (locomotion.md sec. 1): positions are in the current **stance-foot frame**, origin at
the stance foot point, x forward, y to the robot's left, z up, axes parallel to the world's
(:mod:`stlc.loco.rom`). Times are absolute simulation times (s), so that a reference planned at
``t0`` stays valid while the controller runs between re-plans.

The swing trajectory is a list of knots (time, position, velocity), evaluated by cubic Hermite
interpolation: the MPC's knot states and inputs (p_sw, u = v_sw) map onto it directly, and
:func:`swing_knots` samples the ALIP baseline's analytic swing path onto it.
:func:`reference_from_plan` converts any ROM planner's :class:`stlc.loco.plan.LocoPlan` (the
STL-MPC's output type) into a reference.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from stlc.errors import DataError
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import Stance, swing_profile


@dataclass(frozen=True)
class SwingTrajectory:
    """Swing-foot path: ``times`` (K,) increasing, ``positions`` and ``velocities`` (K, 3) in
    the stance-foot frame.

    Between knots: cubic Hermite interpolation (positions and velocities continuous). Before
    the first knot the first position is held (at rest); after the last knot the path continues
    with the last velocity, so that a foot that has not touched down when planned keeps moving
    the way it was going (down, for a trajectory ending in a touchdown).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    def __post_init__(self) -> None:
        t, p, v = (
            np.asarray(a, dtype=float) for a in (self.times, self.positions, self.velocities)
        )
        if t.ndim != 1 or t.size < 1 or p.shape != (t.size, 3) or v.shape != (t.size, 3):
            raise DataError(
                f"SwingTrajectory: need times (K,), positions (K, 3), velocities (K, 3); got "
                f"{t.shape}, {p.shape}, {v.shape}"
            )
        if not (np.isfinite(t).all() and np.isfinite(p).all() and np.isfinite(v).all()):
            raise DataError("SwingTrajectory: knots must be finite")
        if np.any(np.diff(t) <= 0):
            raise DataError("SwingTrajectory: knot times must increase strictly")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "velocities", v)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at time ``t``."""
        ts, ps, vs = self.times, self.positions, self.velocities
        if t < ts[0]:
            return ps[0].copy(), np.zeros(3), np.zeros(3)
        if t >= ts[-1]:
            return ps[-1] + (t - ts[-1]) * vs[-1], vs[-1].copy(), np.zeros(3)
        knots, coefficients = self._cubics
        i = bisect.bisect_right(knots, t) - 1
        h = knots[i + 1] - knots[i]
        u = (t - knots[i]) / h
        basis = np.array([[1.0, u, u * u, u * u * u], [0.0, 1.0 / h, 2.0 * u / h, 3.0 * u * u / h],
                          [0.0, 0.0, 2.0 / (h * h), 6.0 * u / (h * h)]])  # fmt: skip
        pos, vel, acc = basis @ coefficients[i]
        return pos, vel, acc

    @functools.cached_property
    def _cubics(self) -> tuple[list[float], np.ndarray]:
        """The knot times as floats and each interval's cubic in u = (t - t_i) / h_i: (K - 1,
        4, 3) coefficients of 1, u, u^2, u^3 (the Hermite basis multiplied out once; the
        controller evaluates a swing path at every tick)."""
        ts, ps, vs = self.times, self.positions, self.velocities
        h = np.diff(ts)[:, None]
        p0, p1, m0, m1 = ps[:-1], ps[1:], vs[:-1] * h, vs[1:] * h
        c = np.stack([p0, m0, 3 * (p1 - p0) - 2 * m0 - m1, 2 * (p0 - p1) + m0 + m1], axis=1)
        return ts.tolist(), c

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, velocities, accelerations), each (n, 3), at the times ``t`` (n,): :meth:`at`
        for many times at once (:meth:`at` is the scalar form the controller calls every tick)."""
        ts, ps, vs = self.times, self.positions, self.velocities
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, max(ts.size - 2, 0))
        j = np.minimum(i + 1, ts.size - 1)
        h = np.where(j > i, ts[j] - ts[i], 1.0)[:, None]
        u = ((t - ts[i])[:, None] / h).clip(0.0, 1.0)
        u2, u3 = u * u, u * u * u
        p0, p1, m0, m1 = ps[i], ps[j], vs[i] * h, vs[j] * h
        pos = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 \
            + (u3 - u2) * m1
        vel = ((6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1
               + (3 * u2 - 2 * u) * m1) / h  # fmt: skip
        acc = ((12 * u - 6) * p0 + (6 * u - 4) * m0 + (6 - 12 * u) * p1
               + (6 * u - 2) * m1) / (h * h)  # fmt: skip
        before, after = t < ts[0], t >= ts[-1]
        pos[before], vel[before], acc[before] = ps[0], 0.0, 0.0
        pos[after] = ps[-1] + (t[after] - ts[-1])[:, None] * vs[-1]
        vel[after], acc[after] = vs[-1], 0.0
        return pos, vel, acc


@dataclass(frozen=True)
class GaitReference:
    """One plan, as the whole-body controller consumes it.

    ``t0`` is the planner's start time; the current step (stance leg ``stance``) is planned to
    end by a touchdown of the swing foot at ``t0 + t_remaining``; ``durations`` are the planned
    durations of the steps after it (may be empty). ``footholds`` (N >= 1, 3) are the next
    footholds in the current stance-foot frame: row 0 is where the swing foot lands, row 1 the
    foothold after that (expressed in the same frame), and so on. ``swing`` leads the swing foot
    to row 0. ``com_height`` is the CoM height above the stance foot point; ``pelvis_yaw`` the
    pelvis heading (rad, about z from the frame's x axis); the pelvis is otherwise kept level.
    ``planned`` (a reference made from a ROM plan) is the plan's own swing path, which ``swing``
    shapes into one the controller can execute (:func:`reference_from_plan`).
    """

    t0: float
    stance: Stance
    t_remaining: float
    footholds: np.ndarray
    swing: SwingTrajectory
    com_height: float
    pelvis_yaw: float = 0.0
    durations: tuple[float, ...] = field(default=())
    planned: SwingTrajectory | None = None

    def __post_init__(self) -> None:
        f = np.atleast_2d(np.asarray(self.footholds, dtype=float))
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or not np.isfinite(f).all():
            raise DataError(f"GaitReference: footholds must be finite (N, 3), got {f.shape}")
        object.__setattr__(self, "footholds", f)
        if not np.isfinite(self.t_remaining) or self.t_remaining < 0:
            raise DataError(f"GaitReference: t_remaining must be >= 0, got {self.t_remaining}")
        if not (np.isfinite(self.com_height) and self.com_height > 0):
            raise DataError(f"GaitReference: com_height must be positive, got {self.com_height}")
        if not all(np.isfinite(T) and T > 0 for T in self.durations):
            raise DataError(f"GaitReference: durations must be positive, got {self.durations}")

    @property
    def touchdown_time(self) -> float:
        """Planned time of the touchdown that ends the current step."""
        return self.t0 + self.t_remaining

    def rebased(self, t: float, state: tuple[np.ndarray, np.ndarray, np.ndarray],
                knots: int = 16) -> GaitReference:
        """This reference taken over at time ``t`` from a swing foot reference at ``state`` =
        (position, velocity, acceleration): the swing path plus the :func:`quintic` correction
        from the difference at ``t`` to none at the touchdown (at rest), so that the reference
        the controller follows stays continuous when a new plan replaces an older one."""
        t1 = self.touchdown_time
        if t1 - t <= 1e-6:
            return self
        ts = np.linspace(t, t1, knots)
        pos, vel, _ = self.swing.sample(ts)
        here = self.swing.at(t)
        diff = [np.asarray(a, dtype=float) - b for a, b in zip(state, here, strict=True)]
        dp, dv, _ = quintic(*diff, np.zeros(3), t1 - t, ts - t)
        swing = SwingTrajectory(ts, pos + dp, vel + dv)
        return dataclasses.replace(self, swing=swing)


def quintic(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, pf: np.ndarray, duration: float,
    tau: np.ndarray, vf: np.ndarray | float = 0.0, af: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic from (p0, v0, a0) at 0 to (pf, vf, af) at ``duration`` (default: at rest),
    sampled at ``tau``: positions, velocities, accelerations, each (len(tau), dim). The
    minimum-jerk path between those boundary states."""
    D = duration
    p0, v0, a0, pf, vf, af = (np.atleast_1d(np.asarray(x, dtype=float))
                              for x in (p0, v0, a0, pf, vf, af))
    dp = pf - p0
    c3 = (20 * dp - (8 * vf + 12 * v0) * D - (3 * a0 - af) * D**2) / (2 * D**3)
    c4 = (-30 * dp + (14 * vf + 16 * v0) * D + (3 * a0 - 2 * af) * D**2) / (2 * D**4)
    c5 = (12 * dp - 6 * (vf + v0) * D - (a0 - af) * D**2) / (2 * D**5)
    x = np.asarray(tau, dtype=float)[:, None]
    pos = p0 + v0 * x + a0 / 2 * x**2 + c3 * x**3 + c4 * x**4 + c5 * x**5
    vel = v0 + a0 * x + 3 * c3 * x**2 + 4 * c4 * x**3 + 5 * c5 * x**4
    acc = a0 + 6 * c3 * x + 12 * c4 * x**2 + 20 * c5 * x**3
    return pos, vel, acc


@dataclass(frozen=True)
class SwingShape:
    """How the controller moves a swing foot between planned footholds, the same for every
    planner: apex clearance ``height`` (m), lift-off speed ``liftoff_speed`` and touchdown speed
    ``touchdown_speed`` (m/s, up and down). See :func:`vertical_profile`."""

    height: float = 0.1
    liftoff_speed: float = 1.0
    touchdown_speed: float = 0.2


def vertical_profile(t: np.ndarray, t_liftoff: float, T: float, z0: float, zf: float,
                     shape: SwingShape) -> tuple[np.ndarray, np.ndarray]:
    """Swing-foot height and vertical speed at times ``t`` of a step lifting off at
    ``t_liftoff`` from height ``z0`` and touching down ``T`` later at ``zf``; with the phase
    s = (t - t_liftoff)/T::

        p_z(s) = z0 + (zf - z0) b(s) + height sin^2(pi s) + v_td T s^2 (1 - s)
                 + v_lo T s (1 - s)^4,        b(s) = 3 s^2 - 2 s^3

    zero at lift-off and touchdown, apex ~``height`` (:func:`stlc.loco.rom.swing_profile`),
    leaving the ground at ``liftoff_speed`` (the old stance foot unloads at once instead of
    dragging: a lingering double support costs the angular momentum the planners rely on) and
    arriving at ``-touchdown_speed`` (a firm contact even if the ground is a little low)."""
    s = (np.asarray(t, dtype=float) - t_liftoff) / T
    b, db = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / T
    v_td, v_lo, dz, h = shape.touchdown_speed, shape.liftoff_speed, zf - z0, shape.height
    z = z0 + dz * b + h * swing_profile(s) + v_td * T * s**2 * (1 - s) + v_lo * T * s * (1 - s) ** 4
    vz = (dz * db + h * np.pi * np.sin(2 * np.pi * s) / T + v_td * (2 * s - 3 * s**2)
          + v_lo * (1 - s) ** 3 * (1 - 5 * s))
    return z, vz


def swing_knots(
    liftoff: np.ndarray,
    foothold: np.ndarray,
    t_liftoff: float,
    t_touchdown: float,
    t_now: float,
    shape: SwingShape,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    knots: int = 8,
) -> SwingTrajectory:
    """Knots of a swing path to ``foothold`` at ``t_touchdown``, sampled from ``t_now`` on.

    Horizontal: the :func:`quintic` from ``start`` = (position, velocity, acceleration) at
    ``t_now`` (a re-plan continues the previous reference smoothly, however far the foothold
    moved) or, without ``start``, from ``liftoff`` at rest at ``t_liftoff``; it arrives at rest.
    Vertical: :func:`vertical_profile` (after the last knot the path continues downward).
    """
    p0, pf = np.asarray(liftoff, dtype=float), np.asarray(foothold, dtype=float)
    T = t_touchdown - t_liftoff
    if not T > 0:
        raise DataError(
            f"swing_knots: touchdown at {t_touchdown} s precedes lift-off at {t_liftoff} s"
        )
    lo = min(max(t_now, t_liftoff), t_touchdown)
    t = np.linspace(lo, t_touchdown, knots) if t_touchdown - lo > 1e-9 else np.array([lo])
    pos, vel = np.empty((t.size, 3)), np.empty((t.size, 3))
    if start is None:
        t0, h0 = t_liftoff, (p0[:2], np.zeros(2), np.zeros(2))
    else:
        t0, h0 = lo, (start[0][:2], start[1][:2], start[2][:2])
    if t_touchdown - t0 > 1e-9:
        pos[:, :2], vel[:, :2], _ = quintic(*h0, pf[:2], t_touchdown - t0, t - t0)
    else:
        pos[:, :2], vel[:, :2] = pf[:2], 0.0
    pos[:, 2], vel[:, 2] = vertical_profile(t, t_liftoff, T, p0[2], pf[2], shape)
    return SwingTrajectory(t, pos, vel)


def reference_from_plan(
    plan: LocoPlan,
    t0: float,
    com_height: float,
    pelvis_yaw: float = 0.0,
    shape: SwingShape | None = None,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    z_liftoff: float = 0.0,
    ground: float = 0.0,
) -> GaitReference:
    """The gait reference of a ROM plan (:class:`stlc.loco.plan.LocoPlan`) made at time ``t0``.

    The footholds are the plan's stance-foot positions of segments 1..N (segment 0's frame),
    the durations those of segments 1..N. The plan's heights are above the ground, which lies
    at ``ground`` in the stance-foot frame (the ROM's terrain height): the reference adds it to
    every height. Segment 0 (the rest of the current step) gives the
    swing trajectory. Without ``shape``: its K+1 knot positions x[0, k, 6:9] at
    t0 + k T^0/K, with velocities from the plan's piecewise-constant inputs (the mean of the
    two intervals meeting at a knot; the first and last interval at the ends): the ROM's own
    path, which reaches the foothold at full speed just as it reaches the ground.

    With ``shape`` (what the MuJoCo loop uses), the path the controller can execute:

    - horizontally the plan's path plus the :func:`quintic` correction that starts from
      ``start`` = (position, velocity, acceleration) of the previous reference at ``t0`` (so a
      re-plan never makes the reference jump; default: the plan's own start) and makes the foot
      arrive over the planned foothold at rest. The ROM's massless foot moves at constant speed
      up to the touchdown; measured in MuJoCo, such a foot touches the ground (at phase ~0.93)
      while still moving at ~1.1 m/s, sticks there, and lands 3-4 cm short of every foothold,
      which made the STL-MPC walk at 0.5 m/s for 0.3 commanded;
    - vertically the controller's profile for every planner (:func:`vertical_profile`), from
      ``z_liftoff`` at the step's lift-off (``t0 - plan.elapsed``) to the foothold's height.
    """
    K = plan.knots
    t = t0 + np.arange(K + 1) * plan.T[0] / K
    u = plan.u[0]
    vel = np.vstack([u[:1], (u[:-1] + u[1:]) / 2, u[-1:]])
    lift = np.array([0.0, 0.0, ground])
    planned = SwingTrajectory(t, plan.x[0, :, 6:9] + lift, vel)
    swing = planned if shape is None else _executable(planned, plan, shape, start, z_liftoff)
    return GaitReference(
        t0=t0,
        stance=plan.stance[0],
        t_remaining=float(plan.T[0]),
        footholds=plan.footholds[1:] + lift,
        swing=swing,
        com_height=com_height,
        pelvis_yaw=pelvis_yaw,
        durations=tuple(float(T) for T in plan.T[1:]),
        planned=planned,
    )


def _executable(path: SwingTrajectory, plan: LocoPlan, shape: SwingShape,
                start: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
                z_liftoff: float) -> SwingTrajectory:
    """The planned swing ``path`` made executable (see :func:`reference_from_plan`), sampled at
    twice the plan's knots."""
    t0, t1 = path.times[0], path.times[-1]
    eps = 1e-9 * max(t1 - t0, 1.0)
    _, v0, a0 = path.at(t0 + eps)
    _, v1, a1 = path.at(t1 - eps)
    if start is not None:
        c0 = (start[0][:2] - path.positions[0, :2], start[1][:2] - v0[:2], start[2][:2] - a0[:2])
    else:
        c0 = (np.zeros(2), np.zeros(2), np.zeros(2))
    t = np.linspace(t0, t1, 2 * plan.knots + 1)
    pos, vel, _ = path.sample(np.clip(t, t0 + eps, t1 - eps))
    dp, dv, _ = quintic(*c0, np.zeros(2), t1 - t0, t - t0, vf=-v1[:2], af=-a1[:2])
    pos[:, :2] += dp
    vel[:, :2] += dv
    pos[0, :2], pos[-1, :2] = path.positions[0, :2] + c0[0], path.positions[-1, :2]
    t_liftoff = t0 - plan.elapsed
    pos[:, 2], vel[:, 2] = vertical_profile(t, t_liftoff, t1 - t_liftoff, z_liftoff,
                                            path.positions[-1, 2], shape)
    return SwingTrajectory(t, pos, vel)
