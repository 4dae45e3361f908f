"""The closed ROM loop: the unperturbed gait, the pushed flow against an ODE solver, the
recovery test, planner failures, and the push grid as a sweep."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlc.errors import DataError
from stlc.loco.alip import RomAlipPlanner
from stlc.loco.plots import plot_episode, plot_push_grid
from stlc.loco.push import Push, PushGrid
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams, NominalGait
from stlc.loco.romsim import max_recovered, simulate
from stlc.sweep.rom import specs
from stlc.sweep.runner import run_sweep

GAIT = GaitParams()
NOM = NominalGait.of(GAIT)
BOX = RiemannianBox.of(GAIT)


def test_unperturbed_alip_walks_the_nominal_gait():
    ep = simulate(RomAlipPlanner(GAIT))
    assert ep.recovered and ep.reason == "recovered"
    assert ep.n_solves == 5 * GAIT.knots  # warm-up + pushed step + 3 steps, 10 replans each
    assert [k.step for k in ep.keyframes] == [-1, 0, 1, 2, 3]
    for k in ep.keyframes:
        assert k.rho == pytest.approx(1.0)
        assert k.t == pytest.approx((k.step + 1.5) * GAIT.T_nom)
    feet = np.unique(ep.foot.round(12), axis=0)
    np.testing.assert_allclose(np.diff(feet[:, 0]), NOM.step_length)
    np.testing.assert_allclose(np.abs(feet[:, 1]), GAIT.step_width / 2)
    assert ep.max_guard_error < 1e-12


def test_pushed_com_follows_the_ode_with_the_force():
    push = Push(force=150.0, direction=240.0, phase=0.4)
    ep = simulate(RomAlipPlanner(GAIT), push)
    t0, t1 = ep.push_window
    assert t0 == pytest.approx(GAIT.T_nom * (1 + push.phase))
    rows = np.flatnonzero(ep.step == 0)
    start = rows[0]
    a = push.vector() / GAIT.mass
    w2 = GAIT.g / GAIT.h

    def rhs(t, s):
        on = t0 <= t < t1
        return [s[2], s[3], w2 * s[0] + a[0] * on, w2 * s[1] + a[1] * on]

    x0 = ep.x[start][[0, 1, 3, 4]]
    sol = solve_ivp(rhs, (ep.t[start], ep.t[rows[-1]]), x0, rtol=1e-11, atol=1e-12,
                    dense_output=True, max_step=0.005)
    for i in rows:
        np.testing.assert_allclose(ep.x[i][[0, 1, 3, 4]], sol.sol(ep.t[i]), atol=1e-7)
    assert np.sum((ep.t > t0) & (ep.t < t1)) >= 2  # the window was integrated, not skipped


def test_keyframes_are_exact_apexes():
    ep = simulate(RomAlipPlanner(GAIT), Push.parse("120@300:0.25"))
    for k in ep.keyframes:
        assert abs(k.x[0]) < 1e-9
        assert k.rho == pytest.approx(float(BOX.rho(k.x, k.stance)))


def test_recovery_and_its_failure_modes():
    planner = RomAlipPlanner(GAIT)
    wide = simulate(planner, Push.parse("100@270:0.5"))  # a wide step during left stance
    assert wide.recovered and wide.first_inside == 2
    assert wide.keyframe_rho(1) < 0 < wide.keyframe_rho(2)
    cross = simulate(planner, Push.parse("200@90:0.5"))  # needs a crossed leg: ALIP clamps
    assert not cross.recovered and "step 2 outside the Riemannian region" in cross.reason
    far = simulate(planner, Push.parse("400@0:0"))
    assert not far.recovered and far.reason.startswith("reach")
    assert far.min_reach_margin < 0


class _Failing:
    """ALIP that gives up (a planner error) after some solves, flags its plans as fallbacks,
    and optionally stretches their step durations."""

    name = "failing"

    def __init__(self, fail_after=None, stretch=1.0):
        self.inner, self.fail_after, self.calls = RomAlipPlanner(GAIT), fail_after, 0
        self.stretch = stretch

    def reset(self):
        self.calls = 0

    def solve(self, x, stance, elapsed, foot=None):
        self.calls += 1
        if self.fail_after is not None and self.calls > self.fail_after:
            raise DataError("solver exploded")
        plan = self.inner.solve(x, stance, elapsed, foot)
        return replace(plan, status="fallback", T=plan.T * self.stretch)


def test_planner_failures_end_or_flag_the_episode():
    ep = simulate(_Failing(fail_after=12))
    assert not ep.recovered and "solver exploded" in ep.reason and ep.n_solves == 12
    flagged = simulate(_Failing())
    assert flagged.recovered and flagged.fallbacks == flagged.n_solves
    endless = simulate(_Failing(stretch=10.0))  # a planner that never lets the foot land
    assert not endless.recovered and endless.reason.startswith("no touchdown")
    with pytest.raises(DataError):
        simulate(RomAlipPlanner(GAIT), recover_by=4, steps_after=3)


def test_the_grid_through_the_sweep_runner_and_its_plot(tmp_path):
    """The ROM loop as stlc.sweep's ``rom`` loop: a spec's row is simulate()'s episode (the
    runner itself: tests/test_sweep.py)."""
    small = PushGrid(forces=(80.0, 400.0), directions=(0.0, 270.0), phases=(0.5,))
    summary = run_sweep(specs("alip", small), tmp_path / "grid.csv", progress=False)
    for row in summary.rows:
        ep = simulate(RomAlipPlanner(GAIT), Push(float(row["force"]), float(row["direction"]), 0.5))
        assert row["recovered"] == str(int(ep.recovered)) and row["reason"] == ep.reason
        assert float(row["min_reach_margin"]) == pytest.approx(ep.min_reach_margin, rel=1e-5)
    assert [r["recovered"] for r in summary.rows] == ["1", "1", "1", "0"]  # 400 N forward too
    png = plot_push_grid([{**r, "planner": r["controller"]} for r in summary.rows],
                         tmp_path / "grid.png")
    assert png.stat().st_size > 10_000


def test_max_recovered_is_the_monotone_threshold():
    rows = [{"phase": "0.5", "direction": "90", "force": f, "recovered": ok}
            for f, ok in (("80", "1"), ("120", "1"), ("160", "0"), ("200", "1"))]
    rows += [{"phase": "0.5", "direction": "0", "force": "80", "recovered": "0"}]
    assert max_recovered(rows) == {(0.5, 90.0): 120.0, (0.5, 0.0): 0.0}


def test_episode_plot(tmp_path):
    ep = simulate(RomAlipPlanner(GAIT), Push.parse("150@270:0.25"))
    assert plot_episode(ep, tmp_path / "ep.png").stat().st_size > 10_000
