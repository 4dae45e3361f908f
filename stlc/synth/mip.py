"""Trajectory planning as a mixed-integer program (``plan(..., backend="mip")``).

The spec is compiled by :func:`stlc.backends.mip.compile_mip` over the outputs of a
:class:`~stlc.synth.problem.LinearSystem`; the dynamics, bounds and cost are added here and the
program runs on HiGHS or SCIP (:mod:`stlc.synth.mip_solvers`).

**Strategies.** The LP bound of a robustness MILP is at (or near) its optimum at the root, so
the branch-and-bound is a search for good solutions; with rho free no node is ever
infeasible and nothing is pruned. ``strategy="satisfy"`` first requires rho >= 0 (or the
best known lower bound, see below) and falls back to the least-violating plan (rho free)
only when that is infeasible; ``"direct"`` solves the least-violating problem at once.
``"target"`` (max robustness, no cost and no satisfying incumbent; else it is
``"satisfy"``) first solves the LP relaxation and requires rho within the solvers' gap of its
bound, so that the first plan found is optimal and every node that cannot reach the bound is
pruned; where the bound is not tight that MILP is infeasible and satisfy-first follows.
``"auto"`` (the default) is the fastest one measured for the problem class (:data:`AUTO`).

**Branching.** ``branching="windows-first"`` (the default) has SCIP branch first on the
binaries of disjunctions among time windows (:meth:`stlc.backends.mip.MipEncoding.priorities`:
``eventually always[0, d]``, where to dwell, before each sample's side of an obstacle);
``"solver"`` leaves the order to SCIP. HiGHS takes no branching order.

**Incumbents.** ``warm_start`` (a Plan, ``{"u": inputs (T + 1, m)}`` or ``"smooth"``: the
smooth backend's plan of the same problem, solved first) is rolled out from x0 and handed to
the solver as a MIP start (its binaries from :meth:`stlc.backends.mip.MipEncoding.start`);
without a cost its robustness is also a lower bound on rho. ``info["path"]`` says what was
solved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import cvxpy as cp
import numpy as np

from stlc.backends.mip import ENCODINGS, compile_mip
from stlc.errors import DataError
from stlc.synth.mip_solvers import DEFAULT_ABS_GAP, DEFAULT_REL_GAP, SOLVERS, SolveOutcome, run
from stlc.synth.problem import Cost, LinearSystem, Plan, PlanProblem

_INF = float("inf")

#: Options of the mip backend accepted by ``stlc.plan(..., **options)``.
PLAN_OPTIONS = ("encoding", "big_m", "linearize_at", "verbose", "solver_options", "strategy",
                "warm_start", "branching")  # fmt: skip

#: The strategies (module docstring).
STRATEGIES = ("auto", "target", "satisfy", "direct")

#: The branching orders (module docstring); the first is the default.
BRANCHINGS = ("windows-first", "solver")

#: Problem class (the cost: "none", "l1", "quadratic") -> (solver, strategy) of ``"auto"``,
#: from the measurements of docs/mip.md (bench/mip.py, bench/stlpy_compare.py): SCIP (without
#: separation rounds, mip_solvers.SCIP_PARAMS) took 1.7-8x less CPU than HiGHS on every
#: benchmark MILP with and without the L1 cost, satisfy-first a little less than direct with
#: it; without a cost the LP bound's target took 1.7-4.6x less than satisfy-first on the
#: benchmark MILPs at T >= 20 (7-15 % more on stlpy's two, where both need one node). A MIQP
#: only SCIP solves; its strategy is unmeasured and stays direct.
AUTO: dict[str, tuple[str, str]] = {
    "none": ("SCIP", "target"),
    "l1": ("SCIP", "satisfy"),
    "quadratic": ("SCIP", "direct"),
}

#: Slack below a known lower bound of rho when it is imposed (rounding in the solver's rows).
BOUND_SLACK = 1e-9


def _target_gap(bound: float) -> float:
    """How far below the LP bound ``strategy="target"`` asks rho to be: the solvers'
    optimality gap, so that the first plan found is optimal."""
    return max(DEFAULT_ABS_GAP, DEFAULT_REL_GAP * abs(bound))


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


def cost_class(cost: Cost | None) -> str:
    """The problem class a cost makes: "none", "l1" (a MILP) or "quadratic" (a MIQP)."""
    if cost is None or not (cost.weight or cost.state_weight):
        return "none"
    if cost.norm not in ("l1", "quadratic"):
        raise DataError(f"unknown cost norm {cost.norm!r}; choose 'l1' or 'quadratic'")
    return cost.norm


def _options(opts: dict[str, Any]) -> dict[str, Any]:
    """The mip backend's options, checked (a clear error for a value of the wrong kind)."""
    unknown = sorted(set(opts) - set(PLAN_OPTIONS))
    if unknown:
        raise DataError(
            f"unknown option(s) for the mip backend: {', '.join(unknown)} "
            f"(known: {', '.join(PLAN_OPTIONS)})"
        )
    out = {"encoding": ENCODINGS[0], "big_m": None, "linearize_at": None, "verbose": False,
           "solver_options": {}, "strategy": "auto", "warm_start": None,
           "branching": BRANCHINGS[0], **opts}  # fmt: skip
    if out["encoding"] not in ENCODINGS:
        raise DataError(f"unknown encoding {out['encoding']!r}; choose one of "
                        f"{', '.join(ENCODINGS)}")  # fmt: skip
    big_m = out["big_m"]
    if big_m is not None and (isinstance(big_m, bool) or not isinstance(big_m, int | float)
                              or not (math.isfinite(big_m) and big_m >= 0)):  # fmt: skip
        raise DataError(f"option big_m must be a finite number >= 0, got {big_m!r}")
    if not isinstance(out["verbose"], bool):
        raise DataError(f"option verbose must be true or false, got {out['verbose']!r}")
    for name in ("solver_options", "linearize_at"):
        if out[name] is not None and not isinstance(out[name], Mapping):
            raise DataError(f"option {name} must be a mapping (name -> value), "
                            f"got {out[name]!r}")  # fmt: skip
    if out["strategy"] not in STRATEGIES:
        raise DataError(f"option strategy must be one of {', '.join(STRATEGIES)}, "
                        f"got {out['strategy']!r}")  # fmt: skip
    if out["branching"] not in BRANCHINGS:
        raise DataError(f"option branching must be one of {', '.join(BRANCHINGS)}, "
                        f"got {out['branching']!r}")  # fmt: skip
    ws = out["warm_start"]
    if not (ws is None or ws == "smooth" or isinstance(ws, Plan | Mapping)):
        raise DataError(f"option warm_start must be a Plan, {{'u': inputs}} or 'smooth', "
                        f"got {ws!r}")  # fmt: skip
    return out


def _solver(problem: PlanProblem, kind: str) -> str:
    solver = "AUTO" if problem.solver is None else str(problem.solver).upper()
    if solver == "AUTO":
        return AUTO[kind][0]
    if solver not in SOLVERS:
        raise DataError(
            f"unknown MIP solver {problem.solver!r}; choose one of auto, {', '.join(SOLVERS)}"
        )
    if kind == "quadratic" and not SOLVERS[solver]:
        raise DataError(
            f"a quadratic cost makes the plan a MIQP, which {solver} cannot solve: use "
            "solver='SCIP' or an L1 cost (Cost(norm='l1'))"
        )
    return solver


def _incumbent(problem: PlanProblem, warm_start: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """(x, u, note) of the warm start rolled out from x0: its inputs, clipped into the input
    bounds, drive the system from x0 (so the dynamics hold exactly)."""
    sys_, T = problem.system, problem.horizon
    note = "warm start"
    if isinstance(warm_start, str):  # "smooth": the smooth backend's plan of this problem
        from stlc.synth import smooth

        smooth_plan = smooth.solve(problem.__class__(**{**problem.__dict__, "options": {},
                                                         "solver": None}))  # fmt: skip
        if smooth_plan.u is None:
            raise _NoIncumbent(f"the smooth plan failed ({smooth_plan.status}: "
                               f"{smooth_plan.message})")  # fmt: skip
        warm_start, note = smooth_plan, "smooth plan"
    if isinstance(warm_start, Plan):
        if warm_start.u is None:
            raise DataError(f"warm_start: the plan has no solution ({warm_start.status})")
        u = warm_start.u
    else:
        unknown = sorted(set(warm_start) - {"u"})
        if unknown or "u" not in warm_start:
            raise DataError("warm_start as a mapping needs exactly the key 'u' (inputs "
                            f"(T + 1, m)), got keys {sorted(warm_start)}")  # fmt: skip
        u = warm_start["u"]
    try:
        u = np.array(u, dtype=float)
    except (TypeError, ValueError):
        raise DataError("warm_start: the inputs are not numbers") from None
    shape = (T + 1, sys_.n_inputs)
    if u.shape == (T + 1,) and shape[1] == 1:
        u = u[:, None]
    if u.shape != shape:
        raise DataError(f"warm_start: inputs of shape {u.shape}, expected {shape}")
    if not np.all(np.isfinite(u)):
        raise DataError("warm_start: the inputs contain NaN or inf")
    if sys_.u_bounds is not None:
        u = np.clip(u, *sys_.u_bounds)
    x = np.empty((T + 1, sys_.n_states))
    x[0] = problem.x0
    for k in range(T):
        x[k + 1] = sys_.A @ x[k] + sys_.B @ u[k]
    if sys_.x_bounds is not None:
        lo, hi = sys_.x_bounds
        bad = np.flatnonzero(np.any((x < lo - 1e-9) | (x > hi + 1e-9), axis=1))
        if bad.size:
            raise _NoIncumbent(f"the {note} leaves the state bounds at t = {bad[0]}")
    return x, u, note


class _NoIncumbent(Exception):
    """The warm start gives no feasible incumbent (a note in the plan's info, not an error)."""


def solve(problem: PlanProblem) -> Plan:
    """The planner's MIP (stlc.synth module docstring) for a validated PlanProblem.

    Solver and strategy ``"auto"``: see :data:`AUTO`. Signal bounds for big-M come from the
    system's state and input bounds propagated from x0 (:func:`reachable_bounds`).
    """
    if not isinstance(problem.system, LinearSystem):
        raise DataError(
            f"the mip backend needs a LinearSystem (linear dynamics), got "
            f"{type(problem.system).__name__}; use backend='smooth' for nonlinear dynamics"
        )
    opts = _options(dict(problem.options))
    cost = problem.cost
    kind = cost_class(cost)
    solver = _solver(problem, kind)
    strategy = AUTO[kind][1] if opts["strategy"] == "auto" else opts["strategy"]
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
        encoding=opts["encoding"],
        big_m=opts["big_m"],
        bounds=bounds,
        linearize_at=opts["linearize_at"],
    )
    info: dict[str, Any] = {
        "encoding": enc.encoding,
        "encode_time": enc.build_time,
        "big_m": enc.big_m,
        "warnings": list(enc.warnings),
        "strategy": strategy,
        "path": [],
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
    # the incumbent: a MIP start, and without a cost a lower bound on rho
    mip_start: dict[cp.Variable, Any] = {}
    rho_start = -_INF
    if opts["warm_start"] is not None:
        t0 = time.perf_counter()
        try:
            xs, us, note = _incumbent(problem, opts["warm_start"])
        except _NoIncumbent as err:
            info["path"].append(f"no incumbent: {err}")
        else:
            ys = xs @ sys_.C.T + us @ sys_.D.T
            st = enc.start({name: ys[:, i] for i, name in enumerate(problem.outputs)})
            mip_start = {x: xs.T, u: us.T, **st.values}
            rho_start = st.rho
            info["path"].append(f"incumbent: the {note}, rho {rho_start:.6g}")
        info["incumbent_time"] = time.perf_counter() - t0
    penalty = _cost(cost, x, u)
    floor = -_INF if problem.rho_min is None else float(problem.rho_min)
    if kind == "none" and rho_start > floor:
        floor = rho_start - BOUND_SLACK * (1.0 + abs(rho_start))
    verbose = opts["verbose"]
    ranks = {}  # SCIP's branching order (HiGHS takes none: not computed for it)
    if opts["branching"] == "windows-first" and solver == "SCIP" and enc.binaries is not None:
        ranks = {enc.binaries: enc.priorities()}

    def attempt(rho_lb: float, label: str, time_limit: float | None) -> tuple[SolveOutcome, float]:
        if enc.static:  # trivially true: only the cost matters
            objective, cons = cp.Minimize(penalty), constraints
        else:
            objective = cp.Maximize(enc.rho - penalty)
            cons = constraints + enc.constraints
            if rho_lb > -_INF:
                cons = [*cons, enc.rho >= rho_lb]
        prob = cp.Problem(objective, cons)
        usable = mip_start if rho_start >= rho_lb else {}
        built = time.perf_counter()
        out = run(prob, solver, time_limit, verbose, opts["solver_options"], start=usable,
                  priorities=ranks)  # fmt: skip
        bound = "" if rho_lb == -_INF else f" (rho >= {rho_lb:.6g})"
        info["path"].append(f"{label}{bound}: {out.status}")
        return out, built

    # the lower bounds on rho to try in turn, each only while the ones before are infeasible
    chain: list[tuple[float, str]] = []
    solve_time = compile_time = cpu_time = 0.0
    bound = None
    if strategy == "target" and kind == "none" and not enc.static and floor < 0:
        relaxed = run(cp.Problem(cp.Maximize(enc.rho), constraints + enc.constraints), "HIGHS",
                      problem.time_limit, verbose, relax=True)  # fmt: skip
        solve_time, compile_time = relaxed.solve_time, relaxed.compile_time
        cpu_time = relaxed.info.get("solve_cpu_time", 0.0)
        bound = float(enc.rho.value) if relaxed.status == "optimal" else None
        info["lp_bound"] = bound
        info["path"].append(f"LP relaxation: {relaxed.status}"
                            + ("" if bound is None else f", rho <= {bound:.6g}"))  # fmt: skip
        if bound is not None and bound - _target_gap(bound) > max(floor, 0.0):
            chain.append((bound - _target_gap(bound), "target"))
    if (strategy in ("satisfy", "target") and not enc.static and floor < 0
            and (bound is None or bound >= 0)):  # fmt: skip
        chain.append((0.0, "satisfy"))
    unsatisfiable = bound is not None and bound < 0  # the LP says no plan satisfies the spec
    chain.append((floor, "least-violating" if chain or unsatisfiable else "solve"))
    limit = problem.time_limit
    why = f"its LP relaxation reaches rho <= {bound:.6g}" if unsatisfiable else ""
    for rho_lb, label in chain:
        remaining = None if limit is None else max(limit - solve_time, 1e-3)
        out, built = attempt(rho_lb, label, remaining)
        solve_time += out.solve_time
        compile_time += out.compile_time
        cpu_time += out.info.get("solve_cpu_time", 0.0)
        if label == "satisfy":
            why = out.message
        if out.status != "infeasible":
            break
    message = out.message
    if label == "least-violating":
        message = f"no plan satisfies the spec ({why}); least-violating plan: {message}"
    info.update(out.info)
    info["solve_cpu_time"] = cpu_time  # every solve of the chain, as solve_time
    info["cvxpy_compile_time"] = compile_time
    plan = Plan(
        status=out.status,
        message=message,
        solver=solver,
        sizes=sizes,
        info=info,
        build_time=built - start + compile_time,
        solve_time=solve_time,
    )
    if out.status in ("optimal", "feasible") and x.value is not None:
        plan.x, plan.u = np.asarray(x.value).T, np.asarray(u.value).T
        plan.y = plan.x @ sys_.C.T + plan.u @ sys_.D.T
        plan.rho = float(enc.rho.value)
    return plan
