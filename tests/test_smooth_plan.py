"""Planning with IPOPT on smooth robustness: plans obey their dynamics, satisfy the spec by
the exact monitor, and failures come back as statuses."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from stlc.backends.smooth import compile_smooth
from stlc.cli import main
from stlc.core import Always, And, Eventually, Not, Num, Pred, Signal
from stlc.errors import DataError
from stlc.formula import Formula
from stlc.scenario import load_scenario
from stlc.synth import Cost, LinearSystem, NonlinearSystem, plan, plan_problem
from stlc.synth.smooth import SmoothPlanner

P, V = Signal("p"), Signal("v")

#: A double integrator: position p, velocity v, acceleration input.
A = np.array([[1.0, 1.0], [0.0, 1.0]])
B = np.array([[0.0], [1.0]])
DOUBLE = LinearSystem(A, B, np.eye(2), np.zeros((2, 1)), u_bounds=(-0.5, 0.5),
                      outputs=["p", "v"])  # fmt: skip

#: Reach p in [4, 5] between t = 5 and 15, never enter p in [1.5, 2.5] before t = 3, keep
#: |v| <= 1 throughout.
REACH = Formula(And((
    Eventually(5, 15, And((Pred(P, ">=", Num(4.0)), Pred(P, "<=", Num(5.0))))),
    Always(0, 3, Not(And((Pred(P, ">=", Num(1.5)), Pred(P, "<=", Num(2.5)))))),
    Always(0, None, And((Pred(V, "<=", Num(1.0)), Pred(V, ">=", Num(-1.0))))),
)), ("p", "v"))  # fmt: skip


def smooth_rho(phi: Formula, y: np.ndarray, **kw) -> float:
    return compile_smooth(phi, {"p": y[:, 0], "v": y[:, 1]}, **kw)


@pytest.mark.parametrize("method", ["lse", "sound"])
@pytest.mark.parametrize("norm", ["quadratic", "l1"])
def test_linear_plan_satisfies_and_obeys_dynamics(method, norm):
    result = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", method=method,
                  cost=Cost(norm=norm, weight=0.01))  # fmt: skip
    assert result.status == "optimal", result.message
    assert result.rho_check > 0
    x, u = result.x, result.u
    assert x.shape == (21, 2) and u.shape == (21, 1)
    np.testing.assert_allclose(x[0], [0.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(x[1:], x[:-1] @ A.T + u[:-1] @ B.T, atol=1e-7)
    assert np.all(np.abs(u) <= 0.5 + 1e-7)
    np.testing.assert_allclose(result.y, x, atol=1e-12)
    assert result.rho == pytest.approx(smooth_rho(REACH, result.y, method=method), abs=1e-9)
    if method == "sound":
        assert result.rho <= result.rho_check + 1e-9
    # The objective IPOPT reports is the cost (l1 through slacks) minus rho~.
    norm_u = np.sum(np.abs(u)) if norm == "l1" else np.sum(u**2)
    assert result.info["objective"] == pytest.approx(0.01 * norm_u - result.rho, abs=1e-6)


def test_robustness_as_constraint():
    result = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=Cost(weight=1.0),
                  rho_min=0.1, rho_weight=0.0, method="sound")  # fmt: skip
    assert result.status == "optimal"
    assert result.rho == pytest.approx(0.1, abs=1e-6)  # the constraint is active
    assert result.rho_check >= 0.1 - 1e-6  # sound: rho >= rho~
    assert result.info["objective"] == pytest.approx(np.sum(result.u**2), rel=1e-6)


def test_nonlinear_system_matches_linear():
    f = ca.Function("f", [x := ca.SX.sym("x", 2), u := ca.SX.sym("u")],
                    [ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B), u)])  # fmt: skip
    nonlinear = NonlinearSystem(f, lambda x, u: x, u_bounds=(-0.5, 0.5), outputs=["p", "v"])
    a = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=Cost(weight=0.01))
    b = plan(REACH, nonlinear, [0.0, 0.0], 20, backend="smooth", cost=Cost(weight=0.01))
    assert b.status == "optimal"
    np.testing.assert_allclose(b.x, a.x, atol=1e-6)
    assert b.rho_check == pytest.approx(a.rho_check, abs=1e-6)


def test_nonlinear_unicycle_reaches_goal():
    # x = (px, py, heading), u = (speed, turn rate); reach the disc |p - (3, 2)| <= 0.5.
    def step(x, u):
        return ca.vertcat(x[0] + 0.5 * u[0] * ca.cos(x[2]), x[1] + 0.5 * u[0] * ca.sin(x[2]),
                          x[2] + 0.5 * u[1])  # fmt: skip

    unicycle = NonlinearSystem(step, lambda x, u: x[:2], n_states=3, n_inputs=2,
                               u_bounds=([0.0, -1.0], [1.0, 1.0]), outputs=["px", "py"])
    px, py = Signal("px"), Signal("py")
    from stlc.core import Apply

    dist2 = Apply("+", (Apply("^", (Apply("-", (px, Num(3.0))), Num(2.0))),
                        Apply("^", (Apply("-", (py, Num(2.0))), Num(2.0)))))  # fmt: skip
    phi = Formula(Eventually(0, 15, Pred(dist2, "<=", Num(0.25))), ("px", "py"))
    result = plan(phi, unicycle, [0.0, 0.0, 0.0], 15, backend="smooth",
                  cost=Cost(weight=0.01), guess={"u": np.tile([0.5, 0.1], (16, 1))})
    assert result.status == "optimal", result.message
    assert result.rho_check > 0
    x, u = result.x, result.u
    for i in range(15):
        np.testing.assert_allclose(x[i + 1], np.asarray(step(x[i], u[i])).reshape(-1),
                                   atol=1e-7)  # fmt: skip


def test_resolve_without_rebuilding_matches_fresh_plan():
    problem = plan_problem(REACH, DOUBLE, [0.0, 0.0], 20, cost=Cost(weight=0.01))
    planner = SmoothPlanner(problem)
    first = planner.solve()
    moved = planner.solve(x0=[0.5, 0.2], guess=first)
    fresh = plan(REACH, DOUBLE, [0.5, 0.2], 20, backend="smooth", cost=Cost(weight=0.01))
    assert moved.status == fresh.status == "optimal"
    np.testing.assert_allclose(moved.x, fresh.x, atol=1e-5)
    assert moved.rho_check == pytest.approx(fresh.rho_check, abs=1e-6)
    again = planner.solve(guess=first)  # warm start at the optimum
    assert again.info["iterations"] < first.info["iterations"]


def test_failures_are_statuses():
    cost = Cost(weight=0.01)
    limit = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=cost, rho_min=0.3,
                 rho_weight=0.0, max_iter=1)  # fmt: skip
    assert limit.status == "iteration_limit" and "Maximum_Iterations_Exceeded" in limit.message
    assert limit.x is None and "last_iterate" in limit.info
    # Reaching p >= 4 needs more than 2 samples under |u| <= 0.5.
    short = plan(Formula(Eventually(0, 2, Pred(P, ">=", Num(4.0))), ("p", "v")), DOUBLE,
                 [0.0, 0.0], 2, backend="smooth", cost=cost, rho_min=0.0)  # fmt: skip
    assert short.status == "infeasible" and "Infeasible_Problem_Detected" in short.message
    with pytest.raises(DataError, match="LinearSystem: A must be finite"):  # before any solve
        LinearSystem(np.array([[1.0, np.nan], [0.0, 1.0]]), B, np.eye(2), np.zeros((2, 1)),
                     outputs=["p", "v"])  # fmt: skip
    nan_guess = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=cost,
                     guess={"u": np.full(21, np.nan)})  # fmt: skip
    assert nan_guess.status == "error" and "Invalid_Number_Detected" in nan_guess.message
    timed = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=cost, rho_min=0.3,
                 rho_weight=0.0, time_limit=1e-9)  # fmt: skip
    assert timed.status in ("time_limit", "feasible") and "WallTime" in timed.message
    for failed in (limit, short, nan_guess):
        assert np.isnan(failed.rho_check)


def test_bad_input_raises():
    with pytest.raises(DataError, match="unknown option"):
        plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", sharpness=3)
    with pytest.raises(DataError, match="IPOPT"):
        plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", solver="gurobi")
    with pytest.raises(DataError, match="initial guess u has shape"):
        plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", guess={"u": np.zeros(5)})
    with pytest.raises(DataError, match="n_states and n_inputs"):
        NonlinearSystem(lambda x, u: x, lambda x, u: x)
    with pytest.raises(DataError, match="f returns 1 values for 2 states"):
        NonlinearSystem(lambda x, u: x[0], lambda x, u: x, n_states=2, n_inputs=1)


def test_k_is_a_parameter_of_the_built_problem():
    problem = plan_problem(REACH, DOUBLE, [0.0, 0.0], 20, cost=Cost(weight=0.01), k=10.0)
    planner = SmoothPlanner(problem)
    sharp = planner.solve(k=40.0)
    fresh = plan(REACH, DOUBLE, [0.0, 0.0], 20, backend="smooth", cost=Cost(weight=0.01),
                 k=40.0)  # fmt: skip
    assert sharp.info["k"] == 40.0
    assert [s["k"] for s in sharp.info["stages"]] == [1.0, 40.0]
    np.testing.assert_allclose(sharp.x, fresh.x, atol=1e-5)
    assert sharp.rho == pytest.approx(smooth_rho(REACH, sharp.y, k=40.0), abs=1e-9)
    once = planner.solve(guess=sharp)  # a guess: no continuation unless asked for
    assert [s["k"] for s in once.info["stages"]] == [10.0]


# ---------------------------------------------------------------- the benchmark scenarios

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"


@pytest.mark.parametrize("name", ["reach_avoid", "either_or"])
@pytest.mark.parametrize("method", ["lse", "sound"])
def test_benchmark_scenarios_solve_from_the_default_guess(name, method):
    scenario = load_scenario(BENCH / f"{name}.toml")
    result = scenario.plan("smooth", method=method)
    assert result.status == "optimal", result.message
    assert result.rho_check > 0
    # Never above the exact optimum (the MIP's, by hand: 0.5 for both, the goal's half-width).
    assert result.rho_check <= 0.5 + 1e-9


def test_continuation_finds_the_basin_a_sharp_k_misses():
    # either_or at T = 10: from the zero input, IPOPT at k = 10 ends in a local optimum that
    # violates the spec; first solving at k = 1 leads it to a satisfying plan.
    scenario = load_scenario(BENCH / "either_or.toml")
    direct = scenario.plan("smooth", horizon=10, continuation=())
    staged = scenario.plan("smooth", horizon=10)
    assert direct.status == staged.status == "optimal"
    assert direct.rho_check < 0 < staged.rho_check


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_plan_and_compile(capsys):
    code, out, err = run(capsys, "plan", BENCH / "reach_avoid.toml", "--backend", "smooth",
                         "--json")  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert report["status"] == "optimal" and report["rho_check"] > 0
    code, out, err = run(capsys, "plan", BENCH / "either_or.toml", "--backend", "smooth",
                         "--option", "method=sound", "--option", "k=20")  # fmt: skip
    assert code == 0, err
    assert "rho_check" in out and "smooth/ipopt" in out
    params = ["--param", "K=30", "--param", "goal=7,8,8,9", "--param", "obstacle=3,5,4,6"]
    code, out, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *params, "--backend",
                         "smooth", "--horizon", "40", "--summary", "--json")  # fmt: skip
    assert code == 0, err
    summary = json.loads(out)
    assert summary["samples"] == 41 and summary["nodes"] > 0
    assert summary["build time [s]"] > 0 and summary["eval rho+gradient [s]"] > 0
    code, out, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *params, "--backend",
                         "smooth", "--option", "sharpness=3")  # fmt: skip
    assert code == 1 and "unknown option" in err
