"""stlc.plan with the MIP backend: the benchmark scenarios, solver statuses, bad input."""

from __future__ import annotations

import time
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import stlc
from stlc.backends.mip import compile_mip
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


# ------------------------------------------------------------ strategies and incumbents
def _integrator():
    """x+ = x + u, |u| <= 1, x0 = 0: x_3 in [-3, 3]."""
    return LinearSystem([[1.0]], [[1.0]], [[1.0]], [[0.0]], u_bounds=(-1, 1))


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
@pytest.mark.parametrize("strategy", ["target", "satisfy", "direct"])
def test_unsatisfiable_spec_gives_the_least_violating_plan(strategy, solver):
    """eventually[0,3] (x >= 5 or x <= -6) with x_k in [-k, k]: the best is x_3 = 3, rho = 3 -
    5 = -2 (the other disjunct gives at best -3). satisfy first finds rho >= 0 infeasible and
    falls back; direct solves the least-violating problem at once."""
    phi = stlc.parse("signal x\nspec s := eventually[0, 3] (x >= 5 or x <= -6)\n").formula()
    p = plan(phi, _integrator(), [0.0], 3, solver=solver, strategy=strategy)
    assert p.status == "optimal", p.message
    assert p.rho == pytest.approx(-2.0, abs=1e-7) and p.rho_check == pytest.approx(-2.0, abs=1e-7)
    assert p.x[3, 0] == pytest.approx(3.0, abs=1e-7)
    if strategy == "direct":
        assert p.info["path"] == ["solve: optimal"]
        return
    assert "no plan satisfies the spec" in p.message
    assert p.info["path"][-1] == "least-violating: optimal"
    if strategy == "satisfy":
        assert p.info["path"] == ["satisfy (rho >= 0): infeasible", "least-violating: optimal"]
    else:  # the LP relaxation bounds rho from above; every bound tried before was infeasible
        assert p.info["path"][0].startswith("LP relaxation: optimal, rho <= ")
        assert p.info["lp_bound"] >= p.rho - 1e-9
        assert all(step.endswith(": infeasible") for step in p.info["path"][1:-1])


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_target_reaches_the_optimum_of_direct(solver):
    """strategy="target" (max robustness): rho >= the LP relaxation's bound less the solvers'
    gap, so the first plan found is optimal; where the bound is not tight (either_or at T = 10:
    LP 0.5, optimum 0.25) the target is infeasible and satisfy-first takes over. Both reach the
    optimum of the least-violating MILP solved at once. With a cost it is satisfy-first."""
    paths = []
    for name, T in (("either_or", 10), ("either_or", 20), ("reach_avoid", 20)):
        sc = load_scenario(BENCH / f"{name}.toml")
        a = sc.plan(horizon=T, solver=solver, strategy="target", cost=None)
        b = sc.plan(horizon=T, solver=solver, strategy="direct", cost=None)
        check(a), check(b)
        assert a.rho == pytest.approx(b.rho, abs=1e-4 * b.rho)
        assert a.info["lp_bound"] >= b.rho - 1e-9
        paths.append(a.info["path"][1:])
    assert ["target (rho >= 0.49995): infeasible", "satisfy (rho >= 0): optimal"] in paths
    assert ["target (rho >= 0.49995): optimal"] in paths
    sc = load_scenario(BENCH / "either_or.toml")
    p = sc.plan(horizon=10, solver=solver, strategy="target")
    assert p.info["path"] == ["satisfy (rho >= 0): optimal"] and "lp_bound" not in p.info


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_satisfy_and_direct_reach_the_same_optimum(solver):
    sc = load_scenario(BENCH / "either_or.toml")
    for cost in (None, sc.cost):
        a = sc.plan(horizon=10, solver=solver, strategy="satisfy", cost=cost)
        b = sc.plan(horizon=10, solver=solver, strategy="direct", cost=cost)
        check(a), check(b)
        w = 0.0 if cost is None else cost.weight
        assert a.rho - w * np.abs(a.u).sum() == pytest.approx(b.rho - w * np.abs(b.u).sum(),
                                                              abs=1e-5)  # fmt: skip
        assert a.info["path"] == ["satisfy (rho >= 0): optimal"]


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_incumbent_is_a_mip_start_and_a_bound(solver):
    """A plan handed back as warm_start: its robustness (recomputed by rolling its inputs out)
    is the lower bound on rho, the solver gets it as a start, the optimum is unchanged; with
    the L1 cost it is only a start (no bound on rho)."""
    sc = load_scenario(BENCH / "reach_avoid.toml")
    first = sc.plan(horizon=10, solver=solver, cost=None)
    check(first)
    again = sc.plan(horizon=10, solver=solver, cost=None, warm_start=first)
    check(again)
    assert again.rho == pytest.approx(first.rho, abs=1e-6)
    assert again.info["start_given"]
    assert again.info["path"][0] == f"incumbent: the warm start, rho {first.rho_check:.6g}"
    assert again.info["path"][1].startswith(f"solve (rho >= {first.rho_check:.6g}")
    costly = sc.plan(horizon=10, solver=solver, strategy="direct", warm_start={"u": first.u})
    check(costly)
    assert costly.info["start_given"]
    assert costly.info["path"][1] == "solve: optimal"  # no bound on rho


def test_smooth_incumbent():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    p = sc.plan(horizon=10, cost=None, warm_start="smooth")
    check(p)
    assert p.info["path"][0].startswith("incumbent: the smooth plan, rho ")
    assert p.rho == pytest.approx(0.5, abs=1e-6)  # half the goal box's width


def test_incumbent_outside_the_state_bounds_is_not_used():
    """Inputs that drive the state out of its bounds: no start, a note, the same optimum."""
    sc = load_scenario(BENCH / "reach_avoid.toml")
    u = np.full((11, 2), -1.0)  # px, py leave [0, 10] below at once
    p = sc.plan(horizon=10, cost=None, warm_start={"u": u})
    check(p)
    assert p.info["path"][0] == "no incumbent: the warm start leaves the state bounds at t = 2"
    assert not p.info["start_given"]


@pytest.mark.parametrize(("warm_start", "match"), [
    ({"u": np.zeros((5, 2))}, r"inputs of shape \(5, 2\), expected \(11, 2\)"),
    ({"u": np.full((11, 2), np.nan)}, "NaN or inf"),
    ({"u": [["a", "b"]] * 11}, "not numbers"),
    ({"x": np.zeros((11, 4))}, "exactly the key 'u'"),
    ("warm", "must be a Plan"),
    (3.0, "must be a Plan"),
])  # fmt: skip
def test_bad_incumbent_is_a_clear_error(warm_start, match):
    sc = load_scenario(BENCH / "reach_avoid.toml")
    with pytest.raises(DataError, match=match):
        sc.plan(horizon=10, warm_start=warm_start)


def test_both_branching_orders_reach_the_same_optimum():
    """SCIP's own order against the choice of a time window first (either_or with its L1 cost
    at T = 20, where the two search different trees: 83 and 21 nodes measured); an unknown
    order is a clear error."""
    sc = load_scenario(BENCH / "either_or.toml")
    own = sc.plan(horizon=20, solver="SCIP", branching="solver")
    wide = sc.plan(horizon=20, solver="SCIP")
    check(own), check(wide)
    w = sc.cost.weight
    assert wide.rho - w * np.abs(wide.u).sum() == pytest.approx(
        own.rho - w * np.abs(own.u).sum(), abs=1e-5)  # fmt: skip
    with pytest.raises(DataError, match="branching must be one of windows-first, solver"):
        sc.plan(horizon=10, branching="depth")


def test_failed_plan_as_incumbent_and_bad_strategy():
    sc = load_scenario(BENCH / "reach_avoid.toml")
    failed = sc.plan(horizon=10, rho_min=0.6)
    assert failed.status == "infeasible"
    with pytest.raises(DataError, match="the plan has no solution"):
        sc.plan(horizon=10, warm_start=failed)
    with pytest.raises(DataError, match="strategy must be one of auto, target, satisfy, direct"):
        sc.plan(horizon=10, strategy="fast")


# ------------------------------------------------------------------- API input checks
@pytest.mark.parametrize(("matrices", "match"), [
    (([[np.nan]], [[1]], [[1]], [[0]]), "LinearSystem: A must be finite"),
    (([[1]], [[np.inf]], [[1]], [[0]]), "LinearSystem: B must be finite"),
    (([[1, 0], [0]], [[1], [1]], [[1, 0]], [[0]]), r"LinearSystem: A must be a \(rectangular\)"),
    (([[1]], [["a"]], [[1]], [[0]]), r"LinearSystem: B must be a \(rectangular\) array"),
])  # fmt: skip
def test_linear_system_needs_finite_rectangular_matrices(matrices, match):
    with pytest.raises(DataError, match=match):
        LinearSystem(*matrices)


@pytest.mark.parametrize("horizon", [float("nan"), float("inf"), 3.5, -1, "ten", None])
def test_plan_horizon_must_be_a_whole_number(horizon):
    phi = stlc.parse("signal x\nspec s := eventually[0, 3] x >= 1\n").formula()
    with pytest.raises(DataError, match="the planning horizon must be a whole number >= 0"):
        plan(phi, _integrator(), [0.0], horizon)


def test_plan_refuses_a_huge_build_before_building():
    phi = stlc.parse("signal x\nspec s := eventually[0, 3] x >= 1\n").formula()
    t0 = time.perf_counter()
    with pytest.raises(DataError, match="too large to build"):
        plan(phi, _integrator(), [0.0], 10**9)
    assert time.perf_counter() - t0 < 1.0  # refused, not attempted
    with pytest.raises(DataError, match=r"x0 must be a \(rectangular\) array"):
        plan(phi, _integrator(), [[0.0], [1.0, 2.0]], 4)


def test_bounds_for_an_unknown_signal_are_refused():
    phi = stlc.parse("signal x\nspec s := eventually[0, 3] x >= 1\n").formula()
    with pytest.raises(DataError, match=r"bounds for unknown signal\(s\) 'z'; the signals are 'x'"):
        compile_mip(phi, {"x": cp.Variable(4)}, bounds={"x": (-5, 5), "z": (0, 1)})
