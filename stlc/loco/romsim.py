"""Closed-loop push recovery on the ROM, and the batch runner for the paper's push grid.

The loop (:func:`simulate`). The robot starts on the nominal periodic gait at the touchdown of
a right-stance warm-up step; the push comes during the following LEFT-stance step (step 0), at
``phase`` of that step's duration as planned at its touchdown. Every replanning period
(T_nom/K, the nominal knot spacing: 25 Hz) the planner is called with the measured state, the
stance leg and the time elapsed in the step; its plan is executed exactly: the CoM follows the
exact LIPM flow (with the push's F/m while it acts), the swing foot integrates the plan's
piecewise-constant velocities, also across the plan's own knots. When the plan's remaining step
time is under 1.5 periods the loop runs straight to it: touchdown, the foot is set on the ground
(the guard residual is recorded), the reset map switches the frame and the stance leg.

Recovery test (:attr:`Episode.recovered`). The CoM stays within the legs' reach (horizontal
distance to the stance foot at most ``GaitParams.reach``, checked at every integration point and
for the new stance leg at each touchdown), and the keyframe (p_com_x = 0, found exactly on the
flow) of the second step after the pushed one, and of every later simulated step, lies inside
the Riemannian region (rho_riem > 0): "back inside within two steps, and stays".

The verdict (:func:`recovery_verdict`) is the one both loops use: the MuJoCo loop applies it
to the robot's measured keyframes.

The push grid runs through :mod:`stlc.sweep` as its ``rom`` loop (:mod:`stlc.sweep.rom`).
:func:`max_recovered` and :func:`stlc.loco.plots.plot_push_grid` summarise the rows.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from stlc.errors import DataError, StlcError
from stlc.loco.plan import LocoPlan, Planner
from stlc.loco.push import Push
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams, NominalGait, Stance, flow, switch

_ZERO_U = np.zeros(3)

#: The paper's recovery criterion: the keyframe back inside the region within two steps.
RECOVER_BY = 2
#: Steps whose keyframes are judged, from the ``recover_by``-th after the pushed one: inside
#: the region, and still inside one step later.
JUDGED_STEPS = 2


def recovery_verdict(rhos: Sequence[float | None], first: int,
                     needed: int = JUDGED_STEPS) -> tuple[bool | None, str]:  # fmt: skip
    """The recovery verdict of both loops (ROM and MuJoCo) from the keyframes of the judged
    steps: ``rhos`` holds rho_riem of the keyframe of steps ``first``, ``first + 1``, ...
    after the pushed one (those that have ended so far, in order; None for a step without a
    keyframe; steps are counted from the pushed one). Recovered when ``needed`` of them are
    all inside the region (rho > 0);
    not recovered at the first that is not; None while undecided. Returns (verdict, reason).
    """
    for j, rho in enumerate(rhos[:needed], start=first):
        if rho is None:
            return False, f"no keyframe (p_com_x = 0) in step {j}"
        if not rho > 0:
            return False, f"keyframe of step {j} outside the Riemannian region (rho = {rho:.3f})"
    if len(rhos) < needed:
        return None, ""
    return True, "recovered"


@dataclass(frozen=True)
class Keyframe:
    """A sagittal apex (p_com_x = 0) met on the simulated trajectory."""

    step: int
    stance: Stance
    t: float
    x: np.ndarray
    rho: float
    """rho_riem of the keyframe state."""


@dataclass
class Episode:
    """The outcome and the log of one closed-loop ROM episode."""

    planner: str
    push: Push | None
    recovered: bool = False
    reason: str = ""
    keyframes: list[Keyframe] = field(default_factory=list)
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n,) log times (s); a touchdown appears twice (before and after the reset)."""
    step: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(n,) step index of each log row (step 0 is the pushed left-stance step)."""
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))
    """(n, 9) ROM state in the stance frame."""
    foot: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(n, 3) world position of the stance foot."""
    stance: list[Stance] = field(default_factory=list)
    push_window: tuple[float, float] | None = None
    min_reach_margin: float = math.inf
    """Smallest reach - |p_com,xy| over the episode (m)."""
    max_guard_error: float = 0.0
    """Largest swing-foot height at a touchdown (the plan's guard residual, m)."""
    n_solves: int = 0
    solve_times: list[float] = field(default_factory=list)
    """Wall time of each solve (s)."""
    fallbacks: int = 0
    """Plans whose status was not ok (e.g. a failed solve replaced by the previous plan)."""
    first_inside: int | None = None
    """First step >= 1 whose keyframe is inside the region."""

    @property
    def solve_time(self) -> float:
        """Total wall time of the episode's solves (s)."""
        return float(sum(self.solve_times))

    @property
    def com(self) -> np.ndarray:
        """(n, 3) world CoM positions."""
        return self.foot + self.x[:, 0:3]

    @property
    def swing(self) -> np.ndarray:
        """(n, 3) world swing-foot positions."""
        return self.foot + self.x[:, 6:9]

    def keyframe_rho(self, step: int) -> float | None:
        """Best rho_riem among the keyframes of ``step`` (None if the step had none)."""
        values = [k.rho for k in self.keyframes if k.step == step]
        return max(values) if values else None


class _Log:
    def __init__(self) -> None:
        self.rows: list[tuple[float, int, np.ndarray, np.ndarray, Stance]] = []

    def add(self, t: float, step: int, x: np.ndarray, foot: np.ndarray, stance: Stance) -> None:
        self.rows.append((t, step, x.copy(), foot.copy(), stance))

    def store(self, ep: Episode) -> None:
        ep.t = np.array([r[0] for r in self.rows])
        ep.step = np.array([r[1] for r in self.rows], dtype=int)
        ep.x = np.array([r[2] for r in self.rows])
        ep.foot = np.array([r[3] for r in self.rows])
        ep.stance = [r[4] for r in self.rows]


def _swing(plan: LocoPlan, p0: np.ndarray, tau: float) -> np.ndarray:
    """Swing-foot position tau seconds into ``plan``: p0 + integral of its first segment's
    piecewise-constant velocities (held at the last knot's end)."""
    dt = plan.dt[0]
    edges = np.arange(plan.knots) * dt
    return p0 + np.clip(tau - edges, 0.0, dt) @ plan.u[0]


def simulate(
    planner: Planner,
    push: Push | None = None,
    gait: GaitParams | None = None,
    box: RiemannianBox | None = None,
    steps_after: int = 3,
    recover_by: int = RECOVER_BY,
) -> Episode:
    """Run one episode: a warm-up step, the pushed left-stance step 0, ``steps_after`` steps.

    ``gait`` defaults to the planner's own ``gait`` attribute (or :class:`GaitParams`), ``box``
    to the Riemannian region of that gait. The episode is recovered when the reach holds
    throughout and the keyframes of steps ``recover_by`` .. ``steps_after`` are inside the
    region. A planner error ends the episode as not recovered, with the error as the reason.
    """
    g = gait or getattr(planner, "gait", None) or GaitParams()
    box = box or RiemannianBox.of(g)
    if not 1 <= recover_by <= steps_after:
        raise DataError(f"need 1 <= recover_by <= steps_after, got {recover_by}, {steps_after}")
    planner.reset()
    ep = Episode(planner=getattr(planner, "name", type(planner).__name__), push=push)
    log = _Log()
    stance, step = Stance.RIGHT, -1
    x = NominalGait.of(g).state(stance, 0.0)
    foot = np.array([0.0, stance.sign * g.step_width / 2, 0.0])
    t = elapsed = 0.0
    period = g.dt_nom
    accel = np.zeros(2) if push is None else push.vector() / g.mass
    window: tuple[float, float] | None = None
    log.add(t, step, x, foot, stance)

    def fail(reason: str) -> Episode:
        ep.reason = reason
        log.store(ep)
        return ep

    def out_of_reach(x: np.ndarray) -> bool:
        """Record the reach margin of state ``x``; whether the CoM left the reach."""
        ep.min_reach_margin = min(ep.min_reach_margin, g.reach - math.hypot(x[0], x[1]))
        return math.hypot(x[0], x[1]) > g.reach

    while step <= steps_after:
        try:
            plan = planner.solve(x.copy(), stance, elapsed, foot=foot.copy())
        except StlcError as err:
            return fail(f"planner error at t = {t:.3f} s: {err}")
        ep.n_solves += 1
        ep.solve_times.append(plan.solve_time or 0.0)
        ep.fallbacks += not plan.ok
        if push is not None and step == 0 and elapsed == 0.0:
            start = t + push.phase * float(plan.T[0])
            window = ep.push_window = (start, start + push.duration)
        t_rem = float(plan.T[0])
        if elapsed + t_rem > 2 * g.T_max:
            return fail(f"no touchdown: the planner asks for a step of {elapsed + t_rem:.3f} s "
                        f"(T_max {g.T_max} s) at t = {t:.3f} s, step {step}")
        touchdown = t_rem < 1.5 * period
        interval = t_rem if touchdown else period
        cuts = {0.0, interval}
        if window is not None:
            cuts |= {w - t for w in window if 0.0 < w - t < interval}
        cuts = sorted(cuts)
        p_sw0 = x[6:9].copy()
        for a, b in itertools.pairwise(cuts):
            pushed = window is not None and window[0] <= t + (a + b) / 2 < window[1]
            acc = tuple(accel) if pushed else (0.0, 0.0)
            xa = x.copy()
            x = flow(xa, _ZERO_U, b - a, g, accel=acc)
            x[6:9] = _swing(plan, p_sw0, b)
            if not np.all(np.isfinite(x)):
                return fail(f"non-finite state at t = {t + b:.3f} s")
            kf = _keyframe(xa, b - a, acc, g)
            if kf is not None:
                tau, xk = kf
                xk[6:9] = _swing(plan, p_sw0, a + tau)
                ep.keyframes.append(Keyframe(step, stance, t + a + tau, xk,
                                             float(box.rho(xk, stance))))
            log.add(t + b, step, x, foot, stance)
            if out_of_reach(x):
                return fail(f"reach: the CoM is {math.hypot(x[0], x[1]):.3f} m from the "
                            f"stance foot (reach {g.reach:.3f} m) at t = {t + b:.3f} s, "
                            f"step {step}")
        t += interval
        elapsed += interval
        if touchdown:
            ep.max_guard_error = max(ep.max_guard_error, abs(x[8]))
            x[8] = 0.0  # the foot is on the ground
            foot = foot + x[6:9]
            x, stance = switch(x, stance)
            step += 1
            elapsed = 0.0
            log.add(t, step, x, foot, stance)
            if out_of_reach(x):
                return fail(f"reach: the new stance foot lands {math.hypot(x[0], x[1]):.3f} m "
                            f"from the CoM (reach {g.reach:.3f} m) at t = {t:.3f} s, "
                            f"step {step}")
    log.store(ep)
    inside = [j for j in range(1, steps_after + 1) if (ep.keyframe_rho(j) or -1.0) > 0]
    ep.first_inside = inside[0] if inside else None
    judged = range(recover_by, steps_after + 1)
    verdict, ep.reason = recovery_verdict([ep.keyframe_rho(j) for j in judged], recover_by,
                                          len(judged))  # fmt: skip
    ep.recovered = bool(verdict)
    return ep


def _keyframe(
    x0: np.ndarray,
    length: float,
    accel: tuple[float, float],
    gait: GaitParams,
) -> tuple[float, np.ndarray] | None:
    """The time in (0, length] where p_com_x crosses 0 on the exact flow from x0 and the state
    there (its swing foot is the caller's to set); None without a crossing. Without a push
    the axis moves as a cosh + b sinh, which crosses 0 at most once; under a push (a constant
    offset c is added) a piece of at most 0.06 s could hold two crossings, which read as none."""

    def px(tau: float) -> float:
        return float(flow(x0, _ZERO_U, tau, gait, accel=accel)[0])

    f0, f1 = x0[0], px(length)
    if f0 == 0.0 or f0 * f1 > 0:
        return None
    tau = length if f1 == 0.0 else brentq(px, 0.0, length, xtol=1e-12)
    return tau, flow(x0, _ZERO_U, tau, gait, accel=accel)


# ----------------------------------------------------------------------------------------------
# The push grid (run by stlc.sweep.rom)

#: Steps simulated after the pushed one (the verdict judges steps RECOVER_BY..STEPS_AFTER).
STEPS_AFTER = 3


def rom_outcome(recovered: bool, reason: str) -> str:
    """The outcome word of a ROM episode (the MuJoCo loop's words where they mean the same)."""
    if recovered:
        return "recovered"
    for prefix, kind in (("reach", "reach"), ("planner error", "planner-error"),
                         ("no touchdown", "no-touchdown"), ("non-finite", "nan")):  # fmt: skip
        if reason.startswith(prefix):
            return kind
    return "not-steady"


def max_recovered(rows: Iterable[dict[str, str]]) -> dict[tuple[float, float], float]:
    """{(phase, direction): the largest force F such that every grid force <= F recovered}
    (0 when the smallest fails): the paper's "maximum allowable force" per direction and
    phase. Rows of one planner."""
    by_case: dict[tuple[float, float], list[tuple[float, bool]]] = {}
    for r in rows:
        key = (float(r["phase"]), float(r["direction"]))
        by_case.setdefault(key, []).append((float(r["force"]), r["recovered"] == "1"))
    out = {}
    for key, results in by_case.items():
        best = 0.0
        for force, ok in sorted(results):
            if not ok:
                break
            best = force
        out[key] = best
    return out
