"""The planning-latency rule (stlc.sim.schedule) on a scripted planner and scripted estimates:
when plans are made, when they are used, continuity at a take-over, touchdowns, statistics."""

import itertools
import time

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.reference import GaitReference, SwingTrajectory
from stlc.loco.rom import GaitParams, Stance
from stlc.sim.estimator import RomEstimate
from stlc.sim.schedule import PlanSchedule, parse_latency

GAIT = GaitParams()
TICK = 0.0005


def _est(t, stance=Stance.LEFT, t_touchdown=0.0, p_sw=(-0.1, -0.3, 0.0)):
    z = np.zeros(3)
    return RomEstimate(
        t=t, stance=stance, t_touchdown=t_touchdown, phase=(t - t_touchdown) / 0.4,
        switched=False, origin=z, p_com=z, v_com=z, p_sw=np.asarray(p_sw, float), v_sw=z,
        L=z, v_lip=z, ground=0.0, foot_force={"left": 0.0, "right": 0.0}, pelvis_pos=z,
        pelvis_rot=np.eye(3), pelvis_omega=z,
    )  # fmt: skip


class Scripted:
    """Each plan sends the swing foot in a straight line to a foothold that moves 1 cm further
    forward with every call; ``continuation`` as given."""

    name = "scripted"

    def __init__(self, bridge=True):
        self.calls, self.bridge = [], bridge

    def reset(self):
        self.calls = []

    def plan(self, est, current):
        self.calls.append(est.t)
        end = est.t_touchdown + 0.4
        foot = np.array([0.1 + 0.01 * len(self.calls), est.stance.other.sign * 0.3, 0.0])
        times = np.array([est.t, end])
        start = est.p_sw if current is None else current.swing.at(est.t)[0]
        vel = np.tile((foot - start) / (end - est.t), (2, 1))
        return GaitReference(est.t, est.stance, end - est.t, foot[None],
                             SwingTrajectory(times, np.vstack([start, foot]), vel), GAIT.h)

    def continuation(self, est):
        if not self.bridge:
            return None
        return GaitReference(est.t, est.stance, 0.4, np.array([[0.2, 0.3, 0.0]]),
                             SwingTrajectory([est.t], [est.p_sw], [np.zeros(3)]), GAIT.h)


def _run(schedule, t0, t1, **kw):
    out = []
    for t in np.arange(t0, t1, TICK):
        out.append((t, schedule.reference(_est(round(t, 10), **kw))))
    return out


def test_a_plan_reaches_the_controller_its_latency_after_its_estimate():
    planner = Scripted()
    s = PlanSchedule(planner, GAIT, latency=0.012, period=0.005)
    refs = _run(s, 0.0, 0.1)
    first = refs[0][1]
    assert first.t0 == 0.0  # the first plan, made before the start, is in use at once
    # the second plan is made at t = 0.005 (one period) and used from 0.017 on, not before
    assert planner.calls[1] == pytest.approx(0.005)
    used = {round(t, 4): r for t, r in refs}
    assert used[0.0165].t0 == 0.0 and used[0.017].t0 == pytest.approx(0.005)
    # then one plan every 12 ms (as soon as the last has arrived), never faster than 5 ms
    assert np.allclose(np.diff(planner.calls[1:]), 0.012)
    ages = np.array(s.stats.ages)
    # a plan stays in use until the next arrives, 2 latencies after it was made (less a tick)
    assert ages.max() == pytest.approx(0.012 + 0.012 - TICK, abs=1e-9)
    assert s.stats.summary()["solve_median"] == pytest.approx(0.012)


def test_fast_plans_come_every_period():
    planner = Scripted()
    s = PlanSchedule(planner, GAIT, latency=0.0, period=0.005)
    _run(s, 0.0, 0.05)
    assert np.allclose(np.diff(planner.calls), 0.005)


def test_the_reference_in_use_is_continuous_when_a_plan_takes_over():
    s = PlanSchedule(Scripted(), GAIT, latency=0.012, period=0.005)
    refs = _run(s, 0.0, 0.2)
    for (_, a), (t1, b) in itertools.pairwise(refs):
        if a is not b:  # a take-over at t1: old and new agree there, in position and speed
            pa, va, _ = a.swing.at(t1)
            pb, vb, _ = b.swing.at(t1)
            np.testing.assert_allclose(pb, pa, atol=1e-9)
            np.testing.assert_allclose(vb, va, atol=1e-6)
    # and the newest plan's foothold is reached at the touchdown
    last = refs[-1][1]
    np.testing.assert_allclose(last.swing.at(last.touchdown_time)[0], last.footholds[0],
                               atol=1e-12)


def test_no_plan_starts_in_the_last_moments_of_a_step():
    planner = Scripted()
    s = PlanSchedule(planner, GAIT, latency=0.0, period=0.005, freeze=0.04)
    _run(s, 0.0, 0.4)
    assert max(planner.calls) <= 0.36 + 1e-9


def test_after_a_touchdown_the_continuation_bridges_until_a_plan_of_the_new_step():
    planner = Scripted()
    s = PlanSchedule(planner, GAIT, latency=0.03, period=0.005)
    _run(s, 0.0, 0.33)  # a plan made at 0.305 s is still pending at the touchdown
    pending_before = s._pending is not None
    refs = _run(s, 0.33, 0.45, stance=Stance.RIGHT, t_touchdown=0.33, p_sw=(-0.2, 0.3, 0.0))
    assert pending_before and s.stats.dropped == 1  # made for the left step: abandoned
    bridge = refs[0][1]
    assert bridge.stance is Stance.RIGHT and bridge.footholds[0][0] == 0.2  # the continuation
    new = [r for t, r in refs if r.t0 >= 0.33 and r is not bridge]
    # re-planned at the touchdown (the old step's solve, due at 0.335, is abandoned) ...
    assert new and new[0].t0 == pytest.approx(0.33)
    assert 0.305 not in [r.t0 for _, r in refs]  # ... whose plan is never used
    first_use = next(t for t, r in refs if r is new[0])
    assert first_use == pytest.approx(0.36)  # ... and used a latency later
    assert s.stats.held == pytest.approx(0.03, abs=TICK)


def test_a_planner_may_wait_after_a_touchdown_before_the_first_plan_of_the_step():
    """``after_touchdown`` (the ROM planners in a steady walk: the double support): the new
    step's first plan starts that much later, the continuation bridges until it arrives."""
    planner = Scripted()
    planner.after_touchdown = 0.03
    s = PlanSchedule(planner, GAIT, latency=0.02, period=0.005)
    _run(s, 0.0, 0.33)
    refs = _run(s, 0.33, 0.45, stance=Stance.RIGHT, t_touchdown=0.33, p_sw=(-0.2, 0.3, 0.0))
    assert min(t for t in planner.calls if t >= 0.33) == pytest.approx(0.36)
    first_use = next(t for t, r in refs if r.t0 > 0.33)
    assert first_use == pytest.approx(0.38)  # made 30 ms after the touchdown, 20 ms latency
    assert s.stats.held == pytest.approx(0.05, abs=TICK)


class Refining(Scripted):
    """Scripted plans, refined between plans by moving the foothold to x = 1 + t (a planner's
    first-order update); no refinement after ``stop``."""

    def __init__(self, stop=np.inf):
        super().__init__()
        self.refined, self.stop = [], stop

    def refine(self, est, current):
        if est.t > self.stop:
            return None
        self.refined.append(est.t)
        return GaitReference(current.t0, current.stance, current.t_remaining,
                             np.array([[1.0 + est.t, 0.3, 0.0]]), current.swing, GAIT.h)


def test_between_plans_the_reference_in_use_is_refined_every_period_and_stays_continuous():
    planner = Refining()
    s = PlanSchedule(planner, GAIT, latency=0.012, period=0.005, freeze=0.04)
    refs = _run(s, 0.0, 0.4)
    calls = np.array(planner.refined)
    # never on a tick that starts a plan, never within the freeze window before the touchdown
    assert not set(np.round(calls, 6)) & set(np.round(planner.calls, 6))
    assert calls.max() <= 0.36 + 1e-9 and np.diff(calls).min() >= 0.005 - 1e-9
    assert len(calls) >= 0.36 / 0.012  # at least once per plan in use
    for (_, a), (t1, b) in itertools.pairwise(refs):
        if a is not b:  # refined or a new plan: the swing reference does not jump
            np.testing.assert_allclose(b.swing.at(t1)[0], a.swing.at(t1)[0], atol=1e-9)
    _t_last, last = max((t, r) for t, r in refs if t <= 0.36)
    assert last.footholds[0][0] == pytest.approx(1.0 + planner.refined[-1])
    assert len(s.stats.refine_times) == len(calls) and "refine_median" in s.stats.summary()
    none = Refining(stop=-1.0)  # a planner that cannot refine leaves the plans as they are
    refs = _run(PlanSchedule(none, GAIT, latency=0.012, period=0.005), 0.0, 0.1)
    assert all(r.footholds[0][0] < 1.0 for _, r in refs)


def test_without_a_continuation_the_swing_foot_is_held():
    s = PlanSchedule(Scripted(bridge=False), GAIT, latency=0.01, period=0.005)
    _run(s, 0.0, 0.2)
    refs = _run(s, 0.4, 0.405, stance=Stance.RIGHT, t_touchdown=0.4, p_sw=(-0.2, 0.3, 0.0))
    held = refs[0][1]
    np.testing.assert_allclose(held.swing.at(0.403)[0], [-0.2, 0.3, 0.0])
    np.testing.assert_allclose(held.swing.at(0.403)[1], 0.0)


class Costly(Scripted):
    """Burns ~10 ms of CPU per plan; every third plan is flagged as a fallback."""

    @property
    def fell_back(self):
        return len(self.calls) % 3 == 0

    def plan(self, est, current):
        tic = time.process_time()
        while time.process_time() - tic < 0.01:
            pass
        return super().plan(est, current)


def test_statistics_hold_the_cpu_time_and_the_fallbacks_under_a_fixed_latency():
    """With a fixed latency the schedule uses the fixed figure, but measures each plan's CPU
    time (the cost a sweep row reports) and counts the plans the planner flagged."""
    planner = Costly()
    s = PlanSchedule(planner, GAIT, latency=0.02, period=0.005)
    _run(s, 0.0, 0.2)
    n = len(planner.calls)
    assert n >= 6 and s.stats.solve_times == [0.02] * n
    assert len(s.stats.cpu_times) == n and min(s.stats.cpu_times) >= 0.01
    assert s.stats.fallbacks == n // 3
    summary = s.stats.summary()
    assert summary["fallbacks"] == n // 3 and 0.01 <= summary["cpu_median"] < 0.05


def test_latency_arguments():
    assert parse_latency("wall") == "wall" and parse_latency("cpu") == "cpu"
    assert parse_latency("0.015") == 0.015
    for bad in ("-1", "nan", "soon", "inf"):
        with pytest.raises(DataError, match="latency"):
            parse_latency(bad)
    with pytest.raises(DataError, match="latency"):
        PlanSchedule(Scripted(), GAIT, latency=-0.1)
    # measured latencies are positive and recorded
    s = PlanSchedule(Scripted(), GAIT, latency="cpu")
    _run(s, 0.0, 0.02)
    assert len(s.stats.solve_times) >= 3 and min(s.stats.solve_times) >= 0.0
