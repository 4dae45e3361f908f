"""The STL-MPC's warm starts (:mod:`stlc.loco.mpc`): the bounds on the current step's remaining
time, the CoM rolled out under swing inputs, the previous plan shifted to the present (the
warm start of a re-solve and the fallback), a plan retimed to other step durations (the
MIP MPC's start for a candidate timing); each satisfies the MPC's dynamics (eq. 5-6) exactly.
And a plan moved to a later state by its sensitivity (:func:`refined`: the loops with a
planning latency refine the plan in use between solves).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from stlc.loco.plan import SENSITIVE, LocoPlan
from stlc.loco.rom import N_STATE, GaitParams, Stance, discrete_matrices, flow, reset

_FLIP_U = np.array([1.0, -1.0, 1.0])


def first_step_bounds(
    elapsed: float, gait: GaitParams, bounds: tuple[float, float]
) -> tuple[float, float]:
    """Bounds on T^0, the remaining time of the current step, after ``elapsed`` seconds.

    The step must last between T_min and T_max in all: T^0 in [T_min - elapsed, T_max -
    elapsed], and at least half a nominal knot (a touchdown cannot be planned for now). A step
    already longer than T_max may still end within half a knot.
    """
    floor = gait.dt_nom / 2
    lo, hi = max(bounds[0] - elapsed, floor), max(bounds[1] - elapsed, floor)
    return lo, hi


#: The largest move of a plan by :func:`refined`: of the next foothold (m) and of the
#: touchdown time (s); a larger first-order move is scaled down to it (a trust region: the
#: sensitivity holds near the plan's state, and knows nothing of the constraints the solve
#: left inactive). The foothold's 25 cm (5 cm before): with the touchdown held (the MuJoCo
#: loop's ``sensitivity="held"``) a push moves the foothold by up to ALIP's ~30 cm before the
#: re-solve that answers it arrives; on the 24 pushes of 80 and 120 N at s = 0.5 at 70 ms, 21
#: recovered with 25 cm, 20 with 15 cm, 18 with the free sensitivity and 5 cm (docs/sim-mpc.md).
MAX_REFINE = (0.25, 0.05)


def refined(plan: LocoPlan, x: np.ndarray, age: float, gait: GaitParams) -> LocoPlan:
    """``plan``, made ``age`` seconds ago, moved to the ROM state ``x`` measured now (same
    step) by its first-order sensitivity (:attr:`LocoPlan.sensitivity`; the sensitivity-based
    update of advanced-step MPC): ``x`` is carried back by the LIPM flow to the plan's time, and
    the plan moved by its derivative times the difference, within :data:`MAX_REFINE`; the
    touchdown stays in T^0's bounds and at least half a knot from now."""
    back = flow(x, np.zeros(3), -age, gait)
    delta = (back - plan.x[0, 0])[list(SENSITIVE)]
    lo, hi = first_step_bounds(plan.elapsed, gait, (gait.T_min, gait.T_max))
    rest = plan.n_segments - 1
    lower = np.r_[max(lo, age + gait.dt_nom / 2), np.full(rest, gait.T_min)]
    upper = np.r_[hi, np.full(rest, gait.T_max)]
    step = plan.moved(delta, lower, upper)
    foot = np.linalg.norm(step.footholds[1, :2] - plan.footholds[1, :2])
    scale = min(1.0, MAX_REFINE[0] / max(foot, 1e-9),
                MAX_REFINE[1] / max(abs(step.T[0] - plan.T[0]), 1e-9))  # fmt: skip
    return step if scale == 1.0 else plan.moved(scale * delta, lower, upper)


def rollout(x: np.ndarray, u: np.ndarray, T: np.ndarray, gait: GaitParams) -> np.ndarray:
    """(S, K+1, 9) knot states of the MPC's model (Taylor knots, resets) from ``x`` under the
    inputs ``u`` (S, K, 3) and durations ``T``: a guess that satisfies eq. 5-6 exactly."""
    S, K = u.shape[0], u.shape[1]
    xs = np.empty((S, K + 1, N_STATE))
    for j in range(S):
        A, B = discrete_matrices(float(T[j]), gait)
        xs[j, 0] = x if j == 0 else reset(xs[j - 1, K])
        for k in range(K):
            xs[j, k + 1] = A @ xs[j, k] + B @ u[j, k]
    return xs


def shift_plan(
    prev: LocoPlan,
    x: np.ndarray,
    stance: Stance,
    elapsed: float,
    bounds0: tuple[float, float],
    gait: GaitParams,
    steer: bool = False,
) -> LocoPlan | None:
    """The previous plan moved to the present: the warm start of a re-solve and the fallback.

    The previous plan's footholds are kept. Within the same step, segment 0's swing path is
    resampled from ``elapsed`` on; after a touchdown the segments move up by one and the last
    one repeats the previous last step mirrored to the other leg (one period of the gait
    later). Each swing path is then blended (linearly over its knots, its touchdown point
    fixed) to start where the foot is: at the measured position, or where the previous touchdown
    left it. The CoM is rolled out from the measured state under these swing velocities
    (:func:`rollout`), so the guess satisfies eq. 5-6 exactly. None when the previous plan does
    not reach the present (another stance leg, or time ran back).

    ``steer``: each touchdown but the last moves its foothold (the swing path blended to it) by
    the capture point's error there, (p - p_prev) + (v - v_prev) / omega in the horizontal
    plane against the previous plan's state at that touchdown, so that every later step starts
    with the previous plan's capture point: the open-loop CoM of the unstable LIPM otherwise
    runs away from a plan made from a slightly different state (after a push, and over long
    horizons). Unsteered, the previous plan's footholds are kept.
    """
    K, S = prev.knots, prev.n_segments
    sw, Ts = prev.x[..., 6:9].copy(), prev.T.copy()
    origin = prev.origin.copy()
    if stance is prev.stance[0] and elapsed >= prev.elapsed - 1e-9:
        tau, legs, aims = elapsed - prev.elapsed, prev.stance, prev.x[:-1, K]
    elif S > 1 and stance is prev.stance[1]:
        tau, legs, aims = elapsed, (*prev.stance[1:], prev.stance[-1].other), prev.x[1:, K]
        origin = origin + prev.footholds[1]
        sw = np.concatenate([sw[1:], (sw[-1] * _FLIP_U)[None]])
        Ts = np.append(Ts[1:], Ts[-1])
        # Nothing in the specs reads where the old plan's last step landed (nothing follows
        # it), so the plan leaves that foot where it is; now a step follows it: aim both it
        # and the new last step like the step before, mirrored (the periodic gait).
        for j in range(max(S - 2, 1), S):
            k = np.arange(K + 1)[:, None] / K
            sw[j, :, :2] = sw[j, 0, :2] + k * (sw[j - 1, K, :2] * _FLIP_U[:2] - sw[j, 0, :2])
    else:
        return None
    T_new = float(np.clip(Ts[0] - tau, *bounds0))
    t_old = np.arange(K + 1) * Ts[0] / K
    t_new = np.minimum(tau + np.arange(K + 1) * T_new / K, t_old[-1])
    sw[0] = np.stack([np.interp(t_new, t_old, sw[0, :, i]) for i in range(3)], axis=1)
    Ts[0] = T_new
    fade = (1.0 - np.arange(K + 1) / K)[:, None]
    com = x[:6]
    for j in range(S):
        start = x[6:9] if j == 0 else -sw[j - 1, K]
        sw[j] += fade * (start - sw[j, 0])
        sw[j, K, 2] = 0.0  # the guard
        if steer and j < S - 1:  # the capture point's error at the touchdown moves the foothold
            A = discrete_matrices(float(Ts[j]), gait)[0][:6, :6]
            com = np.linalg.matrix_power(A, K) @ com
            error = com[:2] - aims[j, :2] + (com[3:5] - aims[j, 3:5]) / gait.omega
            sw[j, :, :2] += (1.0 - fade) * error
            com = np.r_[com[:3] - sw[j, K], com[3:6]]
    return _along(prev, x, sw, Ts, gait, stance=legs, elapsed=elapsed, origin=origin,
                  status="shifted")  # fmt: skip


def retime(plan: LocoPlan, x: np.ndarray, T: np.ndarray, gait: GaitParams) -> LocoPlan:
    """``plan`` with the step durations ``T``: the same swing-foot knots (footholds, and each
    path at the same knots), segment 0's pinned swing heights moved to their phase over the new
    T^0 (:meth:`~stlc.loco.transcription.Knots.swing_height`), the inputs that move the foot
    between the knots in the new time and the CoM rolled out from ``x`` (:func:`rollout`): the
    MIP MPC's warm start for a candidate timing (it satisfies eq. 5-6 and 9 exactly)."""
    T = np.asarray(T, dtype=float)
    sw = plan.x[..., 6:9].copy()
    pinned = np.array(plan.grid.pinned)
    sw[0, pinned, 2] = plan.grid.swing_height(0, pinned, plan.elapsed, float(T[0]), gait)
    return _along(plan, x, sw, T, gait, status="retimed")


def _along(plan: LocoPlan, x: np.ndarray, sw: np.ndarray, T: np.ndarray, gait: GaitParams,
           **changes: Any) -> LocoPlan:  # fmt: skip
    """``plan`` with the swing-foot knots ``sw`` (S, K+1, 3) reached in the durations ``T``:
    their inputs, and the CoM rolled out from ``x``; the optimiser's fields cleared."""
    us = np.diff(sw, axis=1) / (T / plan.knots)[:, None, None]
    return dataclasses.replace(plan, x=rollout(x, us, T, gait), u=us, T=T, rho=None,
                               rho_check=None, solve_time=None, message="",
                               sensitivity=None, **changes)  # fmt: skip
