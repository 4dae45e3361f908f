"""ALIP foot placement (Gong & Grizzle 2021; locomotion.md sec. 6): pure numpy, no simulator.

State per horizontal axis: the CoM position relative to the contact point and the angular
momentum L about the contact point. For a point mass at constant height h, L = m h (-v_y, v_x)
(:func:`angular_momentum`), and with l = sqrt(g/h)::

    x' = L_y/(m h),  L_y' = m g x           y' = -L_x/(m h),  L_x' = -m g y
    x(t) = cosh(lt) x0 + sinh(lt)/(m h l) L_y0,    L_y(t) = m h l sinh(lt) x0 + cosh(lt) L_y0

(:func:`alip_flow`). L about the contact point does not jump at touchdown (it only depends on
the CoM's height and velocity), which makes it the quantity to predict.

The law (:func:`alip_step`): predict L^- at the end of the current step from the remaining time
T_r; then choose the CoM position relative to the new foot at the start of the next step of
duration T so that L at *its* end equals L_des::

    x_c+ = (L_y_des - cosh(lT) L_y^-) / (m h l sinh(lT))
    y_c+ = -(L_x_des - cosh(lT) L_x^-) / (m h l sinh(lT))

and the foot goes to CoM^- - (x_c+, y_c+). The targets are those of the periodic gait with
mean velocity v_des and step width W (sign by the *next* stance leg, the one being placed)::

    L_y_des = m h v_des,x c,     L_x_des = sign(next) (1/2) m h W l tanh(lT/2) - m h v_des,y c

with c = (lT/2)/tanh(lT/2). c converts the desired *mean* speed into the touchdown speed of the
periodic LIPM gait (an improvement over locomotion.md, whose L_y_des = m h v_des makes v_des the
touchdown speed, ~16% above the mean at T = 0.4 s). With these targets the law reproduces the
nominal gait of :class:`stlc.loco.rom.NominalGait` exactly, and it is dead-beat: from any state
the second step after a disturbance is nominal again, unless the clamp binds.

The clamp keeps the new foot from crossing the stance foot (a lateral gap of at least
``min_foot_separation``: the baseline has no self-collision model) and within the leg reach of
the predicted touchdown CoM (the step length is shortened to fit). The MuJoCo ALIP planner
uses this same function with the simulator's measured L.

:class:`RomAlipPlanner` wraps the law as a ROM planner returning a :class:`LocoPlan` (the baseline
of the push-recovery comparison): fixed step duration T_nom, the law applied at every replan,
and the horizon rolled out with the exact flow so that the plan has the same shape as the
STL-MPC's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from stlc.errors import DataError
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import GaitParams, Stance, flow, swing_profile, switch


def angular_momentum(v_xy: np.ndarray, gait: GaitParams) -> np.ndarray:
    """(L_x, L_y) about the contact point of a point mass at height h: m h (-v_y, v_x)."""
    v = np.asarray(v_xy, dtype=float)
    return gait.mass * gait.h * np.stack([-v[..., 1], v[..., 0]], axis=-1)


def alip_flow(
    com_xy: np.ndarray, L_xy: np.ndarray, t: float, gait: GaitParams
) -> tuple[np.ndarray, np.ndarray]:
    """(CoM (x, y), L (L_x, L_y)) after time t of the ALIP dynamics (no push)."""
    com, L = np.asarray(com_xy, dtype=float), np.asarray(L_xy, dtype=float)
    mhl = gait.mass * gait.h * gait.omega
    ch, sh = math.cosh(gait.omega * t), math.sinh(gait.omega * t)
    x = ch * com[0] + sh / mhl * L[1]
    Ly = mhl * sh * com[0] + ch * L[1]
    y = ch * com[1] - sh / mhl * L[0]
    Lx = -mhl * sh * com[1] + ch * L[0]
    return np.array([x, y]), np.array([Lx, Ly])


@dataclass(frozen=True)
class AlipStep:
    """The ALIP decision for the next foothold, in the current stance-foot frame."""

    foothold: np.ndarray
    """(x, y) of the next stance foot (the foot now swinging) at touchdown."""
    com_touchdown: np.ndarray
    """Predicted CoM (x, y) at touchdown, relative to the current stance foot."""
    L_touchdown: np.ndarray
    """Predicted (L_x, L_y) at touchdown (kg m^2/s): the one-step-ahead prediction."""
    L_des: np.ndarray
    """Targets (L_x, L_y) for the end of the next step."""
    clamped: bool
    """True if the no-crossing or reach clamp moved the foothold."""


def alip_step(
    com_xy: np.ndarray,
    L_xy: np.ndarray,
    stance: Stance,
    t_remaining: float,
    gait: GaitParams,
    v_des: tuple[float, float] | None = None,
    step_width: float | None = None,
    T_next: float | None = None,
    clamp: bool = True,
) -> AlipStep:
    """The next foothold from the CoM position (relative to the stance foot) and L about it.

    ``t_remaining`` is the time left in the current step (>= 0), ``T_next`` the duration of the
    next step (default ``gait.T_nom``), ``v_des`` the desired mean velocity (default
    ``(gait.v_nom, 0)``), ``step_width`` W (default ``gait.step_width``).
    """
    if t_remaining < 0:
        raise DataError(f"alip_step: t_remaining must be >= 0, got {t_remaining}")
    T = gait.T_nom if T_next is None else T_next
    if T <= 0:
        raise DataError(f"alip_step: T_next must be positive, got {T}")
    vx_des, vy_des = (gait.v_nom, 0.0) if v_des is None else v_des
    W = gait.step_width if step_width is None else step_width
    l, mh = gait.omega, gait.mass * gait.h
    com_td, L_td = alip_flow(com_xy, L_xy, t_remaining, gait)

    c = (l * T / 2) / math.tanh(l * T / 2)
    nxt = stance.other
    L_des = np.array([
        nxt.sign * 0.5 * mh * W * l * math.tanh(l * T / 2) - mh * vy_des * c,
        mh * vx_des * c,
    ])
    ch, sh = math.cosh(l * T), math.sinh(l * T)
    xc = (L_des[1] - ch * L_td[1]) / (mh * l * sh)
    yc = -(L_des[0] - ch * L_td[0]) / (mh * l * sh)
    foot = com_td - np.array([xc, yc])
    clamped = False
    if clamp:
        foot, clamped = _clamp(foot, com_td, stance, gait)
    return AlipStep(foothold=foot, com_touchdown=com_td, L_touchdown=L_td, L_des=L_des,
                    clamped=clamped)


def _clamp(
    foot: np.ndarray, com: np.ndarray, stance: Stance, gait: GaitParams
) -> tuple[np.ndarray, bool]:
    """No crossing (the new foot stays ``min_foot_separation`` on its own side of the stance
    foot), then the reach disc around the touchdown CoM by shortening the step length. If the
    disc misses the allowed half-plane, the lateral limit wins and the foot stays out of
    reach: the closed loop reports that failure."""
    x, y = float(foot[0]), float(foot[1])
    side = -stance.sign  # the new foot belongs on this side (left stance -> right side)
    y_lim = side * gait.min_foot_separation
    if side * y < side * y_lim:
        y = y_lim
    dx, dy = x - com[0], y - com[1]
    r = gait.reach
    if dx * dx + dy * dy > r * r and abs(dy) < r:
        x = com[0] + math.copysign(math.sqrt(r * r - dy * dy), dx)
    new = np.array([x, y])
    return new, not np.allclose(new, foot, rtol=0, atol=1e-12)


@dataclass
class RomAlipPlanner:
    """The ALIP baseline as a ROM planner (see the module docstring).

    Each ``solve`` places the next foothold with :func:`alip_step` and rolls the law out over
    ``n_steps`` further steps with the exact LIPM flow. The swing foot moves linearly (in knot
    index) from where it is to the foothold, its height follows ``swing_height`` times
    :func:`stlc.loco.rom.swing_profile` of the step phase, and it lands at height 0.
    """

    gait: GaitParams = field(default_factory=GaitParams)
    n_steps: int = 2
    v_des: tuple[float, float] | None = None
    clamp: bool = True
    name: str = "alip"

    def reset(self) -> None:
        """ALIP has no memory."""

    def solve(self, x: np.ndarray, stance: Stance, elapsed: float,
              foot: np.ndarray | None = None) -> LocoPlan:  # fmt: skip
        """The ALIP plan (``foot``, the stance foot's world position, only sets the plan's
        origin: the law does not look at the world)."""
        start = time.perf_counter()
        g, K = self.gait, self.gait.knots
        t_rem = g.T_nom - elapsed
        if t_rem <= 0:
            raise DataError(
                f"ALIP: {elapsed:.3f} s elapsed in a step of fixed duration {g.T_nom} s"
            )
        x = np.asarray(x, dtype=float)
        xs, us, Ts, legs = [], [], [], []
        for j in range(self.n_steps + 1):
            T = t_rem if j == 0 else g.T_nom
            done = elapsed if j == 0 else 0.0
            step = alip_step(x[:2], angular_momentum(x[3:5], g), stance, T, g,
                             v_des=self.v_des, clamp=self.clamp)
            t = np.arange(K + 1) * T / K
            seg = flow(x, np.zeros(3), t, g)
            frac = np.arange(K + 1)[:, None] / K
            seg[:, 6:8] = x[6:8] + (step.foothold - x[6:8]) * frac
            seg[:, 8] = g.swing_height * swing_profile((done + t) / g.T_nom)
            seg[0, 8], seg[K, 8] = x[8], 0.0
            xs.append(seg)
            us.append(np.diff(seg[:, 6:9], axis=0) / (T / K))
            Ts.append(T)
            legs.append(stance)
            x, stance = switch(seg[K], stance)
        return LocoPlan(x=np.stack(xs), u=np.stack(us), T=np.array(Ts), stance=tuple(legs),
                        elapsed=elapsed, planner=self.name, status="ok",
                        solve_time=time.perf_counter() - start,
                        origin=np.zeros(3) if foot is None else foot)  # fmt: skip
