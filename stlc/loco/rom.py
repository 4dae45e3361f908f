"""The reduced-order model of walking: LIPM + swing foot (paper eq. 1-2, locomotion.md sec. 1).

Frames. Every state is expressed in the frame of the current **stance foot**: x forward, y to
the robot's left, z up, axes parallel to the world's (the robot walks without yaw). The stance
leg flips at every touchdown; the frame moves to the new stance foot (the reset map).

State, input, output::

    x = [p_com (3), v_com (3), p_sw (3)]      CoM and swing foot relative to the stance foot
    u = v_sw (3)                              swing-foot velocity
    y = [x; u]                                the 12 signals of the specs (names: Y_NAMES)

Dynamics. The CoM is a linear inverted pendulum of constant height h, w = sqrt(g/h)::

    p_d'' = w^2 p_d   (d = x, y),   p_z'' = 0,   p_sw' = u

Its exact flow per horizontal axis is p(t) = p0 cosh(wt) + (v0/w) sinh(wt),
v(t) = p0 w sinh(wt) + v0 cosh(wt) (:func:`flow`). The planners discretise a step of duration T
into K knots, dt = T/K, with the **full** second-order Taylor expansion of exp(A dt),
A = [[0, 1], [w^2, 0]] (:func:`taylor_step`)::

    p+ = (1 + w^2 dt^2/2) p + dt v,   v+ = w^2 dt p + (1 + w^2 dt^2/2) v,   p_sw+ = p_sw + dt u

T may be a CasADi symbol (the smooth MPC's step durations are decision variables).

Touchdown (guard p_sw,z = terrain height, i.e. 0 relative to the stance foot on flat ground)
applies the reset map (eq. 2, :func:`reset`): p_com+ = p_com- - p_sw-, v+ = v-, p_sw+ = -p_sw-,
and the stance leg flips (:func:`switch`). :func:`mirror` is the lateral frame flip y -> -y: it
maps a right-stance state onto the equivalent left-stance one; the flow, the Taylor step and the
reset map commute with it.

All robot and gait constants live in :class:`GaitParams`; every locomotion module reads them
from there.
"""

from __future__ import annotations

import math as _pymath
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from stlc.errors import DataError
from stlc.loco._array import components, is_casadi, length, math, stack

#: Names of the 12 ROM output signals y = [x; u], in column order.
Y_NAMES: tuple[str, ...] = (
    "p_com_x", "p_com_y", "p_com_z",
    "v_com_x", "v_com_y", "v_com_z",
    "p_sw_x", "p_sw_y", "p_sw_z",
    "u_x", "u_y", "u_z",
)
N_STATE = 9
N_INPUT = 3


class Stance(Enum):
    """The stance leg. ``sign`` is +1 for the left leg, -1 for the right (y points left)."""

    LEFT = 1
    RIGHT = -1

    @property
    def sign(self) -> int:
        return self.value

    @property
    def other(self) -> Stance:
        return Stance.RIGHT if self is Stance.LEFT else Stance.LEFT


@dataclass(frozen=True)
class GaitParams:
    """Robot and gait constants of the ROM: the one place every locomotion module reads.

    Values from the paper and the cited works (locomotion.md sec. 6-7); "chosen" ones are
    decisions of this project (docs/locomotion-rom.md says why).
    """

    g: float = 9.81
    """Gravity (m/s^2)."""
    h: float = 0.8
    """CoM height above the stance foot (m), constant in the LIPM (ALIP authors' Cassie value)."""
    mass: float = 32.0
    """Robot mass (kg) for pushes and angular momentum: the paper's 32 kg (MuJoCo model: 33.3)."""
    T_nom: float = 0.4
    """Nominal step duration (s), as in the ALIP controller."""
    T_min: float = 0.2
    """Shortest step the MPC may choose (s). Chosen."""
    T_max: float = 0.5
    """Longest step the MPC may choose (s). Chosen: the Taylor step errs by ~1 mm at 0.5 s."""
    knots: int = 10
    """Knots per step (the paper's K = 10)."""
    step_width: float = 0.3
    """W: lateral distance between consecutive footholds of the nominal gait (m)."""
    v_nom: float = 0.3
    """Nominal forward walking speed, averaged over a step (m/s). Chosen."""
    swing_height: float = 0.1
    """Swing-foot apex clearance (m), as in the ALIP controller."""
    leg_length_max: float = 0.98
    """Longest virtual leg, hip to foot (m): the top of Cassie's IK range (locomotion.md sec. 7).
    The ROM puts the hips at the CoM, so the horizontal reach is sqrt(l_max^2 - h^2)."""
    min_foot_separation: float = 0.1
    """Lateral gap the ALIP clamp keeps between the feet (m): its swing foot never crosses the
    stance foot (the baseline has no collision model). Chosen."""

    def __post_init__(self) -> None:
        for name in ("g", "h", "mass", "T_nom", "T_min", "T_max", "leg_length_max"):
            if not getattr(self, name) > 0:
                raise DataError(f"GaitParams.{name} must be positive, got {getattr(self, name)}")
        if not self.T_min <= self.T_nom <= self.T_max:
            raise DataError(
                f"GaitParams: need T_min <= T_nom <= T_max, got {self.T_min}, {self.T_nom}, "
                f"{self.T_max}"
            )
        if self.knots < 1:
            raise DataError(f"GaitParams.knots must be >= 1, got {self.knots}")
        if self.leg_length_max <= self.h:
            raise DataError(
                f"GaitParams: leg_length_max ({self.leg_length_max} m) must exceed the CoM "
                f"height h ({self.h} m)"
            )

    @property
    def omega(self) -> float:
        """w = sqrt(g/h), the LIPM's natural frequency (1/s)."""
        return _pymath.sqrt(self.g / self.h)

    @property
    def dt_nom(self) -> float:
        """Knot spacing of a nominal step, T_nom/K (s): also the replanning period of romsim."""
        return self.T_nom / self.knots

    @property
    def reach(self) -> float:
        """Horizontal reach of a leg from the CoM (m): sqrt(l_max^2 - h^2)."""
        return _pymath.sqrt(self.leg_length_max**2 - self.h**2)


# ----------------------------------------------------------------------------------------------
# Dynamics


def flow(x: Any, u: Any, t: Any, gait: GaitParams, accel: tuple[float, float] = (0.0, 0.0)) -> Any:
    """Exact flow of the ROM over time t with constant swing velocity u.

    ``accel`` = (a_x, a_y) is a constant extra horizontal CoM acceleration (a push F/m); the
    axis then moves about the shifted equilibrium p_e = -a/w^2:
    p(t) = (p0 - p_e) cosh(wt) + (v0/w) sinh(wt) + p_e. Works on numpy ``(..., 9)`` and CasADi.
    """
    px, py, pz, vx, vy, vz, sx, sy, sz = components(x, N_STATE)
    ux, uy, uz = components(u, N_INPUT)
    w = gait.omega
    m = math(x, u, t)
    ch, sh = m.cosh(w * t), m.sinh(w * t)
    out = []
    for p, v, a in ((px, vx, accel[0]), (py, vy, accel[1])):
        pe = -a / w**2
        out.append(((p - pe) * ch + v / w * sh + pe, (p - pe) * w * sh + v * ch))
    (px1, vx1), (py1, vy1) = out
    return stack([px1, py1, pz + vz * t, vx1, vy1, vz, sx + ux * t, sy + uy * t, sz + uz * t])


def taylor_step(x: Any, u: Any, T: Any, gait: GaitParams) -> Any:
    """One knot of the planners' discrete dynamics (paper eq. 5), dt = T/K.

    The full second-order Taylor form of exp(A dt) on each horizontal axis, exact on the
    vertical axis and the swing foot (see the module docstring). T may be a CasADi symbol.
    """
    px, py, pz, vx, vy, vz, sx, sy, sz = components(x, N_STATE)
    ux, uy, uz = components(u, N_INPUT)
    w2 = gait.omega**2
    dt = T / gait.knots
    c = 1 + w2 * dt**2 / 2
    return stack([
        c * px + dt * vx, c * py + dt * vy, pz + dt * vz,
        w2 * dt * px + c * vx, w2 * dt * py + c * vy, vz,
        sx + dt * ux, sy + dt * uy, sz + dt * uz,
    ])


def discrete_matrices(T: float, gait: GaitParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with x+ = A x + B u equal to :func:`taylor_step` for a fixed T.

    The MIP MPC fixes T, so the dynamics are linear and go to a ``stlc.synth.LinearSystem``.
    """
    eye = np.eye(N_STATE)
    A = taylor_step(eye, np.zeros(N_INPUT), T, gait).T
    B = taylor_step(np.zeros(N_STATE), np.eye(N_INPUT), T, gait).T
    return A, B


def reset(x: Any) -> Any:
    """Reset map at touchdown (paper eq. 2): the frame moves to the new stance foot.

    p_com+ = p_com- - p_sw-,  v_com+ = v_com-,  p_sw+ = -p_sw-. It is an involution
    (reset(reset(x)) = x) and preserves every world position.
    """
    px, py, pz, vx, vy, vz, sx, sy, sz = components(x, N_STATE)
    return stack([px - sx, py - sy, pz - sz, vx, vy, vz, -sx, -sy, -sz])


def switch(x: Any, stance: Stance) -> tuple[Any, Stance]:
    """Touchdown: the reset map and the stance-leg flip."""
    return reset(x), stance.other


def mirror(x: Any) -> Any:
    """The lateral frame flip y -> -y of a state (9) or output (12) vector.

    A right-stance state mirrored is the equivalent left-stance state (and vice versa): the
    dynamics, the reset map and the Riemannian box commute with it, so code written for one
    stance leg serves the other (the collision model uses this).
    """
    n = length(x)
    if n not in (N_STATE, len(Y_NAMES)):
        raise DataError(f"mirror: expected a state (9) or an output (12), got length {n}")
    parts = components(x, n)
    for i in (1, 4, 7, 10)[: 4 if n == len(Y_NAMES) else 3]:
        parts[i] = -parts[i]
    return stack(parts)


# ----------------------------------------------------------------------------------------------
# The nominal periodic gait


def swing_profile(phase: Any) -> Any:
    """Swing-foot height as a fraction of ``swing_height`` at step phase in [0, 1]:
    sin^2(pi phase), zero with zero vertical speed at lift-off and touchdown (numpy or
    CasADi: the MPC pins its swing height to it)."""
    if is_casadi(phase):
        return math(phase).sin(_pymath.pi * phase) ** 2
    return np.sin(np.pi * np.asarray(phase, dtype=float)) ** 2


@dataclass(frozen=True)
class NominalGait:
    """The periodic LIPM gait of a :class:`GaitParams`: step T_nom, width W, mean speed v_nom.

    Sagittal: symmetric about mid-stance, p(t) = (v_apex/w) sinh(w(t - T/2)); the step length
    is L = 2 (v_apex/w) sinh(wT/2), so the mean speed L/T = v_nom gives
    v_apex = v_nom (wT/2) / sinh(wT/2). Lateral: p_y(t) = -sign d cosh(w(t - T/2)) with the
    lateral apex offset d = W / (2 cosh(wT/2)), so that the CoM crosses the midline between the
    feet at touchdown. The swing foot moves linearly from (-L, -sign W) to (L, -sign W) while
    rising to ``swing_height`` (:func:`swing_profile`).
    """

    gait: GaitParams
    v_apex: float
    step_length: float
    lateral_offset: float

    @classmethod
    def of(cls, gait: GaitParams) -> NominalGait:
        half = gait.omega * gait.T_nom / 2
        v_apex = gait.v_nom * half / _pymath.sinh(half)
        return cls(
            gait=gait,
            v_apex=v_apex,
            step_length=gait.v_nom * gait.T_nom,
            lateral_offset=gait.step_width / (2 * _pymath.cosh(half)),
        )

    def state(self, stance: Stance, t: float) -> np.ndarray:
        """Nominal ROM state at time t in [0, T_nom] after touchdown of ``stance``."""
        g, w = self.gait, self.gait.omega
        tau = t - g.T_nom / 2
        d, L, sgn = self.lateral_offset, self.step_length, stance.sign
        return np.array([
            self.v_apex / w * np.sinh(w * tau), -sgn * d * np.cosh(w * tau), g.h,
            self.v_apex * np.cosh(w * tau), -sgn * d * w * np.sinh(w * tau), 0.0,
            -L + 2 * L * t / g.T_nom, -sgn * g.step_width,
            g.swing_height * swing_profile(t / g.T_nom),
        ])

    def keyframe(self, stance: Stance) -> np.ndarray:
        """The nominal keyframe (sagittal apex, p_com_x = 0) of a ``stance`` step."""
        return self.state(stance, self.gait.T_nom / 2)

    @property
    def touchdown_velocity(self) -> float:
        """Forward CoM speed at touchdown, v_apex cosh(wT/2) (m/s)."""
        return self.v_apex * _pymath.cosh(self.gait.omega * self.gait.T_nom / 2)
