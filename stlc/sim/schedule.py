"""When plans are made and when they reach the controller: the planning-latency rule.

The same rule for every planner of the MuJoCo loop (the paper: the MPC re-initialises from the
latest state as soon as a solve has finished):

- a plan is computed from the estimate at time t and reaches the controller at t + its solve
  time: ``latency="wall"`` the measured wall time of the call, ``"cpu"`` its CPU time (what it
  takes on an unloaded core, the honest figure on a shared machine), or a fixed number of
  seconds (reproducible runs; sweeps use it). A plan cannot be used before it exists;
- the next plan starts as soon as the last one has arrived, but not more often than every
  ``period`` seconds (200 Hz), and at once after a touchdown (or the planner's
  ``after_touchdown`` seconds later, when it has one: the ROM planners on flat ground wait
  out the double support, :class:`stlc.sim.planners.RomPlanner`);
- no plan is started in the last ``freeze`` seconds before the touchdown of the reference in
  use (the foot is landing), and a solve still running at a touchdown is abandoned there (a
  planner with one solver interrupts it: its plan is for a step that has ended) and the new
  step's first plan starts by the rule above;
- the first plan of an episode is made before it starts (in use at t = 0);
- after a touchdown, until a plan made in the new step arrives, the controller follows the
  planner's ``continuation`` (for a ROM plan: its next step, from where the feet are) or, for
  planners without one, holds the swing foot where it lifted off;
- a plan that arrives takes over the swing path continuously
  (:meth:`~stlc.loco.reference.GaitReference.rebased`): the reference in use never jumps;
- between plans, a planner with a ``refine(estimate, current)`` (the ROM planners with a
  plan sensitivity: :meth:`stlc.sim.planners.RomPlanner.refine`) updates the reference in use
  to the estimate every ``period``, outside the freeze window, at once (a first-order update:
  1.6 ms median CPU in the loop, most of it rebuilding the reference; recorded apart, as
  ``refine_*`` in the statistics).

:class:`PlanSchedule` records the latency and the CPU time of every plan, the plans the planner
flagged as fallbacks, and, at every tick, the age of the plan in use (t minus the time of the
estimate it was made from).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from stlc.errors import DataError
from stlc.loco.reference import GaitReference, SwingTrajectory
from stlc.loco.rom import GaitParams
from stlc.sim.estimator import RomEstimate


class ReferencePlanner(Protocol):
    """A planner of the MuJoCo loop. ``plan`` makes a reference from the estimate; ``current``
    is the reference the controller follows now (None before the first plan), whose swing path
    a new plan continues. ``continuation`` (optional) is the reference to follow after a
    touchdown until a plan of the new step arrives (None: hold the foot); ``fell_back``
    (optional) is True when the last plan was a fallback for a failed solve."""

    name: str

    def plan(self, est: RomEstimate, current: GaitReference | None) -> GaitReference: ...

    def continuation(self, est: RomEstimate) -> GaitReference | None: ...

    def reset(self) -> None: ...


_CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def parse_latency(text: str) -> str | float:
    """``wall``, ``cpu`` or a number of seconds >= 0 (command-line form)."""
    if text in _CLOCKS:
        return text
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise DataError(f"latency must be 'wall', 'cpu' or a time in seconds >= 0, got {text!r}")
    return value


@dataclass
class PlanningStats:
    """What the schedule measured over an episode (seconds)."""

    solve_times: list[float] = field(default_factory=list)
    """The latency each plan was given: its measured wall or CPU time, or the fixed figure."""
    cpu_times: list[float] = field(default_factory=list)
    """The CPU time each plan took, measured whatever the latency rule."""
    ages: list[float] = field(default_factory=list)
    dropped: int = 0
    """Solves abandoned at a touchdown, or arriving at it (their step had ended)."""
    fallbacks: int = 0
    """Plans the planner flagged as fallbacks (a failed solve; ``fell_back`` of the planner)."""
    held: float = 0.0
    """Time spent on a continuation or a held foot after touchdowns."""
    refine_times: list[float] = field(default_factory=list)
    """The CPU time of each refinement of the reference in use (``refine``)."""

    def summary(self) -> dict[str, float]:
        """Median, p90 and max of the latencies (``solve_*``), the CPU times (``cpu_*``) and
        the plan ages (NaN when empty), and the counts."""
        out: dict[str, float] = {"plans": float(len(self.solve_times))}
        for name, values in (("solve", self.solve_times), ("cpu", self.cpu_times),
                             ("age", self.ages), ("refine", self.refine_times)):  # fmt: skip
            a = np.asarray(values, dtype=float)
            for stat, f in (("median", np.median), ("p90", lambda v: np.percentile(v, 90)),
                            ("max", np.max)):  # fmt: skip
                out[f"{name}_{stat}"] = float(f(a)) if a.size else math.nan
        out["dropped"], out["fallbacks"] = float(self.dropped), float(self.fallbacks)
        out["held"] = self.held
        return out


class PlanSchedule:
    """The planning-latency rule (module docstring) around a :class:`ReferencePlanner`.

    Call :meth:`reference` at every control tick; it returns the reference in use.
    """

    def __init__(self, planner: ReferencePlanner, gait: GaitParams,
                 latency: str | float = "wall", period: float = 0.005,
                 freeze: float = 0.04) -> None:  # fmt: skip
        if isinstance(latency, str):
            if latency not in _CLOCKS:
                raise DataError(f"latency must be 'wall', 'cpu' or seconds, got {latency!r}")
        elif not (math.isfinite(latency) and latency >= 0):
            raise DataError(f"latency must be >= 0 s, got {latency}")
        self.planner, self.gait, self.latency = planner, gait, latency
        self.period, self.freeze = period, freeze
        self.stats = PlanningStats()
        self.current: GaitReference | None = None
        self._pending: GaitReference | None = None
        self._ready = math.inf
        self._next_start = self._next_refine = -math.inf
        self._bridging = False  # following a continuation or a held foot
        self._holding = False  # a held foot (nothing for a new plan to continue)
        self._t = math.nan

    def _solve(self, est: RomEstimate) -> tuple[GaitReference, float]:
        clock = _CLOCKS.get(self.latency) if isinstance(self.latency, str) else None
        tic, cpu = (clock() if clock else 0.0), time.process_time()
        ref = self.planner.plan(est, self.current)
        self.stats.cpu_times.append(time.process_time() - cpu)
        took = clock() - tic if clock else float(self.latency)
        self.stats.solve_times.append(took)
        self.stats.fallbacks += bool(getattr(self.planner, "fell_back", False))
        return ref, took

    def reference(self, est: RomEstimate) -> GaitReference:
        """The reference the controller follows at ``est.t``."""
        t = est.t
        if self._bridging and math.isfinite(self._t):
            self.stats.held += t - self._t
        self._t = t
        if self.current is None:  # planned before the episode starts
            self.current, _ = self._solve(est)
            self._next_start = t + self.period
        if self._pending is not None and t >= self._ready - 1e-12:
            if self._pending.t0 >= est.t_touchdown and self._pending.stance is est.stance:
                self._adopt(self._pending, t)
            else:
                self.stats.dropped += 1
            self._pending = None
        if self.current.stance is not est.stance:  # touchdown before a plan of this step
            if self._pending is not None:  # a solve for the step that ended: abandoned
                self.stats.dropped += 1
                self._pending = None
            bridge = self.planner.continuation(est)
            self._holding = bridge is None
            self.current = self._hold(est) if bridge is None else bridge
            self._next_start = t + getattr(self.planner, "after_touchdown", 0.0)
            self._bridging = True
        refine = getattr(self.planner, "refine", None)
        starting = (self._pending is None and t >= self._next_start - 1e-12
                    and t <= self.current.touchdown_time - self.freeze)  # fmt: skip
        if starting:
            ref, took = self._solve(est)
            if took <= 0.0:
                self._adopt(ref, t)
            else:
                self._pending, self._ready = ref, t + took
            self._next_start = t + max(took, self.period)
        elif (refine is not None and not self._bridging and t > self.current.t0
              and self._next_refine - 1e-12 <= t <= self.current.touchdown_time - self.freeze):
            cpu = time.process_time()
            ref = refine(est, self.current)
            if ref is not None:
                self.current = ref.rebased(t, self.current.swing.at(t))
            self.stats.refine_times.append(time.process_time() - cpu)
            self._next_refine = t + self.period
        self.stats.ages.append(t - self.current.t0)
        return self.current

    def _adopt(self, ref: GaitReference, t: float) -> None:
        """Make ``ref`` the reference in use from ``t``, continuing the swing path in use."""
        self.current = ref if self._holding else ref.rebased(t, self.current.swing.at(t))
        self._bridging = self._holding = False

    def _hold(self, est: RomEstimate) -> GaitReference:
        """The swing foot held where it is, the step of nominal length."""
        p = est.p_sw.copy()
        return GaitReference(t0=est.t, stance=est.stance, t_remaining=self.gait.T_nom,
                             footholds=p[None, :], swing=SwingTrajectory([est.t], [p], [p * 0]),
                             com_height=self.gait.h)  # fmt: skip
