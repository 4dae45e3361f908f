"""Trajectory planning as a mixed-integer program (``plan(..., backend="mip")``).

The spec is compiled by :func:`stlc.backends.mip.compile_mip` over the outputs of a
:class:`~stlc.synth.problem.LinearSystem`; the dynamics, bounds and cost are added here and the
program runs on HiGHS or SCIP (:mod:`stlc.synth.mip_solvers`).
"""

from __future__ import annotations

import time
from typing import Any

import cvxpy as cp
import numpy as np

from stlc.backends.mip import ENCODINGS, compile_mip
from stlc.errors import DataError
from stlc.synth.mip_solvers import SOLVERS, run
from stlc.synth.problem import Cost, LinearSystem, Plan, PlanProblem

_INF = float("inf")

#: Options of the mip backend accepted by ``stlc.plan(..., **options)``.
PLAN_OPTIONS = ("encoding", "big_m", "linearize_at", "verbose", "solver_options")


def reachable_bounds(
    system: LinearSystem, x0: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """Interval bounds (T + 1, p) on the outputs y_k, k = 0..T, of a :class:`LinearSystem`
    started at x0: [x_0] = x0, [x_{k+1}] = (A [x_k] + B [u]) intersected with the state
    bounds, [y_k] = C [x_k] + D [u] (interval arithmetic; +/-inf where nothing bounds them).
    """
    # Infinite bounds become a huge finite number so that 0 * bound is 0 in the products.
    big = 1e30

    def image(mat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, neg = np.clip(mat, 0, None), np.clip(mat, None, 0)
        return pos @ lo + neg @ hi, pos @ hi + neg @ lo

    def finite(v: Any, size: int, sign: float) -> np.ndarray:
        v = np.full(size, sign * big) if v is None else np.asarray(v, float)
        return np.clip(v, -big, big)

    n, m = system.n_states, system.n_inputs
    xb, ub = system.x_bounds or (None, None), system.u_bounds or (None, None)
    x_lo, x_hi = finite(xb[0], n, -1), finite(xb[1], n, 1)
    u_lo, u_hi = finite(ub[0], m, -1), finite(ub[1], m, 1)
    du_lo, du_hi = image(system.D, u_lo, u_hi)
    bu_lo, bu_hi = image(system.B, u_lo, u_hi)
    lo, hi = np.asarray(x0, float).copy(), np.asarray(x0, float).copy()
    y_lo = np.empty((horizon + 1, system.n_outputs))
    y_hi = np.empty_like(y_lo)
    for k in range(horizon + 1):
        c_lo, c_hi = image(system.C, lo, hi)
        y_lo[k], y_hi[k] = c_lo + du_lo, c_hi + du_hi
        a_lo, a_hi = image(system.A, lo, hi)
        lo = np.clip(np.maximum(a_lo + bu_lo, x_lo), -big, big)
        hi = np.clip(np.minimum(a_hi + bu_hi, x_hi), -big, big)
    y_lo[y_lo <= -big / 10] = -_INF
    y_hi[y_hi >= big / 10] = _INF
    return y_lo, y_hi


def _cost(cost: Cost | None, x: cp.Variable, u: cp.Variable) -> cp.Expression | float:
    if cost is None:
        return 0.0
    if cost.norm not in ("l1", "quadratic"):
        raise DataError(f"unknown cost norm {cost.norm!r}; choose 'l1' or 'quadratic'")
    norm = (lambda v: cp.sum(cp.abs(v))) if cost.norm == "l1" else cp.sum_squares
    out: cp.Expression | float = 0.0
    if cost.weight:
        out = out + cost.weight * norm(u)
    if cost.state_weight:
        out = out + cost.state_weight * norm(x)
    return out


def solve(problem: PlanProblem) -> Plan:
    """The planner's MIP (stlc.synth module docstring) for a validated PlanProblem.

    Solver defaults: HiGHS for a linear objective (no cost or an L1 cost: a MILP), SCIP for a
    quadratic one (a MIQP). Signal bounds for big-M come from the system's state and input
    bounds propagated from x0 (:func:`reachable_bounds`).
    """
    if not isinstance(problem.system, LinearSystem):
        raise DataError(
            f"the mip backend needs a LinearSystem (linear dynamics), got "
            f"{type(problem.system).__name__}; use backend='smooth' for nonlinear dynamics"
        )
    opts = dict(problem.options)
    unknown = sorted(set(opts) - set(PLAN_OPTIONS))
    if unknown:
        raise DataError(
            f"unknown option(s) for the mip backend: {', '.join(unknown)} "
            f"(known: {', '.join(PLAN_OPTIONS)})"
        )
    cost = problem.cost
    quadratic = cost is not None and cost.norm == "quadratic" and bool(
        cost.weight or cost.state_weight
    )
    solver = str(problem.solver or ("SCIP" if quadratic else "HIGHS")).upper()
    if solver not in SOLVERS:
        raise DataError(f"unknown MIP solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if quadratic and not SOLVERS[solver]:
        raise DataError(
            f"a quadratic cost makes the plan a MIQP, which {solver} cannot solve: use "
            "solver='SCIP' or an L1 cost (Cost(norm='l1'))"
        )
    start = time.perf_counter()
    sys_, T = problem.system, problem.horizon
    shape_x, shape_u = (sys_.n_states, T + 1), (sys_.n_inputs, T + 1)

    def var(shape: tuple[int, int], bounds: Any, name: str) -> cp.Variable:
        if bounds is None:
            return cp.Variable(shape, name=name)
        lo, hi = (np.repeat(np.asarray(b, float)[:, None], shape[1], axis=1) for b in bounds)
        return cp.Variable(shape, name=name, bounds=[lo, hi])

    x, u = var(shape_x, sys_.x_bounds, "x"), var(shape_u, sys_.u_bounds, "u")
    constraints = [x[:, 0] == problem.x0]
    if T > 0:
        constraints.append(x[:, 1:] == sys_.A @ x[:, :-1] + sys_.B @ u[:, :-1])
    y = sys_.C @ x + sys_.D @ u
    y_lo, y_hi = reachable_bounds(sys_, problem.x0, T)
    signals = {name: y[i] for i, name in enumerate(problem.outputs)}
    bounds = {
        name: (y_lo[:, i], y_hi[:, i])
        for i, name in enumerate(problem.outputs)
        if np.all(np.isfinite(y_lo[:, i])) and np.all(np.isfinite(y_hi[:, i]))
    }
    enc = compile_mip(
        problem.formula,
        signals,
        dt=problem.dt,
        encoding=opts.get("encoding", ENCODINGS[0]),
        big_m=opts.get("big_m"),
        bounds=bounds,
        linearize_at=opts.get("linearize_at"),
    )
    info: dict[str, Any] = {
        "encoding": enc.encoding,
        "encode_time": enc.build_time,
        "big_m": enc.big_m,
        "warnings": list(enc.warnings),
    }
    sizes = enc.sizes()
    if enc.static and float(enc.rho.value) < 0:
        message = (
            f"spec '{problem.formula.name}' is false whatever the signals (robustness -inf at "
            "t = 0)"
        )
        build_time = time.perf_counter() - start
        return Plan(
            "infeasible", message, solver=solver, sizes=sizes, info=info, build_time=build_time
        )
    penalty = _cost(cost, x, u)
    if enc.static:  # trivially true: only the cost matters
        objective = cp.Minimize(penalty)
    else:
        objective = cp.Maximize(enc.rho - penalty)
        constraints += enc.constraints
        if problem.rho_min is not None:
            constraints.append(enc.rho >= problem.rho_min)
    prob = cp.Problem(objective, constraints)
    built = time.perf_counter()
    verbose = bool(opts.get("verbose", False))
    out = run(prob, solver, problem.time_limit, verbose, opts.get("solver_options"))
    info.update(out.info)
    info["cvxpy_compile_time"] = out.compile_time
    metrics = prob.size_metrics
    sizes["variables"] = int(metrics.num_scalar_variables)
    sizes["rows"] = int(metrics.num_scalar_eq_constr + metrics.num_scalar_leq_constr)
    plan = Plan(
        status=out.status,
        message=out.message,
        solver=solver,
        sizes=sizes,
        info=info,
        build_time=built - start + out.compile_time,
        solve_time=out.solve_time,
    )
    if out.status in ("optimal", "feasible") and x.value is not None:
        plan.x, plan.u = np.asarray(x.value).T, np.asarray(u.value).T
        plan.y = plan.x @ sys_.C.T + plan.u @ sys_.D.T
        plan.rho = float(enc.rho.value)
    return plan
