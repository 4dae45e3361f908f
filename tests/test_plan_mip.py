"""stlc.plan with the MIP backend: the benchmark scenarios, solver statuses, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import stlc
from stlc.errors import DataError, NonlinearPredicateError
from stlc.scenario import load_scenario
from stlc.synth import Cost, LinearSystem, plan
from stlc.synth.mip import reachable_bounds

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
SCENARIOS = ("reach_avoid", "either_or")


def check(p):
    """Acceptance 2: optimal, the optimiser's rho is the monitor's, and positive."""
    assert p.status == "optimal", p.message
    assert p.rho_check == pytest.approx(p.rho, abs=1e-6)
    assert p.rho_check > 0
    assert p.y.shape == (p.x.shape[0], 2) and p.build_time > 0 and p.solve_time > 0


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_scenarios_short_horizon(name, solver):
    check(load_scenario(BENCH / f"{name}.toml").plan(horizon=10, solver=solver))


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("T", [20, 30, 40, 50])
@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_scenarios_all_horizons(name, T, solver):
    check(load_scenario(BENCH / f"{name}.toml").plan(horizon=T, solver=solver))


def test_reduced_encoding_plans_the_same_robustness():
    sc = load_scenario(BENCH / "either_or.toml")
    a, b = sc.plan(horizon=10), sc.plan(horizon=10, encoding="reduced")
    check(b)
    assert b.sizes["binary"] < a.sizes["binary"]
    # same optimum of rho - cost (the plans themselves may differ)
    cost = [p.rho - 0.01 * np.abs(p.u).sum() for p in (a, b)]
    assert cost[0] == pytest.approx(cost[1], abs=1e-5)


def test_quadratic_cost_is_a_miqp_for_scip():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    p = sc.plan(horizon=10, cost=Cost("quadratic", 0.01))
    assert p.solver == "SCIP"
    check(p)
    with pytest.raises(DataError, match=r"MIQP.*SCIP"):
        sc.plan(horizon=10, cost=Cost("quadratic", 0.01), solver="HIGHS")


# ----------------------------------------------------------------- statuses, bad input
def test_horizon_shorter_than_the_spec():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    with pytest.raises(DataError, match=r"planning horizon 5 is shorter.*10 samples"):
        plan(sc.formula(10), sc.system, sc.x0, 5)


def test_infeasible_rho_min_is_a_status():
    """The robustness of 'inside the goal' is at most its half-width 0.5."""
    sc = load_scenario(BENCH / "reach_avoid.toml")
    for solver in ("HIGHS", "SCIP"):
        p = sc.plan(horizon=10, rho_min=0.6, solver=solver)
        assert p.status == "infeasible" and "nfeasible" in p.message
        assert p.x is None and np.isnan(p.rho) and np.isnan(p.rho_check)
    check(sc.plan(horizon=10, rho_min=0.45))


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_time_limit_is_a_status(solver):
    sc = load_scenario(BENCH / "reach_avoid.toml")
    p = sc.plan(horizon=50, solver=solver, time_limit=0.05)
    assert p.status in ("feasible", "time_limit"), (p.status, p.message)
    assert "time limit" in p.message
    if p.status == "feasible":  # a solution, not proven optimal: rho is still sound
        assert p.rho <= p.rho_check + 1e-6


def test_nonlinear_spec_in_plan():
    phi = stlc.parse("signal px, py\nspec s := eventually[0, 3] px * py >= 2\n", "nl.stl").formula()
    sc = load_scenario(BENCH / "reach_avoid.toml")
    with pytest.raises(NonlinearPredicateError, match=r"nl.stl:2:"):
        plan(phi, sc.system, sc.x0, 5)


def test_nonlinear_system_needs_the_smooth_backend():
    phi = stlc.parse("signal y\nspec s := eventually[0, 3] y >= 1\n").formula()
    sys_ = stlc.NonlinearSystem(lambda x, u: x + u, lambda x, u: x, n_states=1, n_inputs=1)
    with pytest.raises(DataError, match=r"needs a LinearSystem.*smooth"):
        plan(phi, sys_, [0.0], 3)


def test_unknown_option_and_solver():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    with pytest.raises(DataError, match=r"unknown option.*encodng"):
        sc.plan(horizon=10, encodng="reduced")
    with pytest.raises(DataError, match="unknown MIP solver"):
        sc.plan(horizon=10, solver="GUROBI")
    with pytest.raises(DataError, match="rho_min"):
        sc.plan(horizon=10, rho_min=float("nan"))


def test_unsatisfiable_spec_is_infeasible():
    phi = stlc.parse("signal px, py\nspec s := eventually[0, 3] false\n").formula()
    sc = load_scenario(BENCH / "reach_avoid.toml")
    p = plan(phi, sc.system, sc.x0, 5)
    assert p.status == "infeasible" and "false whatever" in p.message


def test_x0_outside_the_state_bounds():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    with pytest.raises(DataError, match="x0 violates the state bounds at entry 0"):
        plan(sc.formula(10), sc.system, [-1, 2, 0, 0], 10)


def test_dt_converts_the_spec_bounds():
    """A 1-D integrator sampled at dt = 0.5 s must reach x >= 2 within 2 s = 4 samples with
    |u| <= 1 per sample: x_4 <= 0 + 4 * 0.5 = 2, so rho = 0 exactly at the bound."""
    phi = stlc.parse("signal x\nspec s := eventually[0, 2 s] x >= 2\n").formula()
    sys_ = LinearSystem([[1.0]], [[0.5]], [[1.0]], [[0.0]], u_bounds=(-1, 1), dt=0.5)
    p = plan(phi, sys_, [0.0], 4)
    assert p.status == "optimal" and p.rho == pytest.approx(0.0, abs=1e-7)
    assert p.rho_check == pytest.approx(p.rho, abs=1e-7)
    with pytest.raises(DataError, match="shorter"):
        plan(phi, sys_, [0.0], 3)


def test_reachable_bounds_contain_every_trajectory():
    """Interval reachability of the outputs against random feasible trajectories (random
    inputs within bounds, trajectories that leave the state bounds discarded), and exact for
    the 1-D integrator (x0 +/- k u_max)."""
    sc = load_scenario(BENCH / "either_or.toml")
    sys_, T = sc.system, 12
    lo, hi = reachable_bounds(sys_, sc.x0, T)
    rng = np.random.default_rng(0)
    (u_lo, u_hi), (x_lo, x_hi) = sys_.u_bounds, sys_.x_bounds
    kept = 0
    for _ in range(400):
        u = rng.uniform(u_lo, u_hi, (T + 1, 2)) * rng.uniform(0.1, 1.0)
        x = [sc.x0]
        for k in range(T):
            x.append(sys_.A @ x[-1] + sys_.B @ u[k])
        x = np.array(x)
        if np.any(x < x_lo) or np.any(x > x_hi):
            continue
        kept += 1
        y = x @ sys_.C.T + u @ sys_.D.T
        assert np.all(y >= lo - 1e-12) and np.all(y <= hi + 1e-12)
    assert kept > 100
    one = LinearSystem([[1.0]], [[1.0]], [[1.0]], [[0.0]], u_bounds=(-1, 1))
    lo, hi = reachable_bounds(one, np.array([3.0]), 5)
    assert np.allclose(lo[:, 0], 3 - np.arange(6)) and np.allclose(hi[:, 0], 3 + np.arange(6))
