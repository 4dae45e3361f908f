"""Running a cvxpy mixed-integer problem on HiGHS or SCIP and reading the outcome.

cvxpy canonicalises the problem (``get_problem_data``, timed: part of the build; a problem
with Parameters keeps cvxpy's DPP cache, so a re-solve with new parameter values only
re-applies them); the solver model is then built here from that standard form, with the
solver's own API, so that a *MIP start* can be handed over (HiGHS ``setSolution``, SCIP
``addSol``: any subset of the variables, which the solver completes; for SCIP a subset that
fixes every integer is completed here first, by an LP, :func:`_completed`) and the raw status read
before cvxpy unpacks the solution. cvxpy's own ``Problem.solve`` raises on a solver failure,
folds "time limit, no solution" into an error and cannot pass a MIP start to either solver.

Statuses (those of :class:`stlc.synth.Plan`): ``optimal``, ``feasible`` (a solution, not
proven optimal: a time limit), ``infeasible``, ``time_limit`` (no solution in time), ``error``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy import settings as s

#: Solver names accepted by the planner, and whether each can take a quadratic objective.
SOLVERS = {"HIGHS": False, "SCIP": True}

#: Optimality gaps, the same for both solvers (HiGHS's defaults; SCIP's default is 0). The
#: encoding keeps rho <= rho_check at every feasible point, and at a solution within the gap
#: rho_check - rho is at most the objective's gap (measured 0 to 1e-6 in bench/mip.py).
DEFAULT_REL_GAP = 1e-4
DEFAULT_ABS_GAP = 1e-6
#: Feasibility (row and integrality) tolerance. The solvers' default 1e-6 lets a row
#: rho - m <= 0 hold with rho = m + 1e-6, a visible error at the 1e-6 level of the exactness
#: checks; 1e-9 costs no measurable solve time on the benchmarks (docs/mip.md).
DEFAULT_FEAS_TOL = 1e-9
#: SCIP's parameters for these MILPs, measured (docs/mip.md): no cutting planes. The LP bound
#: of a robustness MILP is at or near the optimum at the root, so the search is for solutions
#: and SCIP's separation rounds only cost time (e.g. stlpy's NarrowPassage: 2.1 s -> 0.4 s).
#: ``misc/catchctrlc`` off: SCIP's own SIGINT handler would replace Python's during a solve,
#: so Ctrl-C would stop the solve as "userinterrupt" instead of ending stlc at once
#: (stlc.commands.solving).
SCIP_PARAMS: dict[str, Any] = {"separating/maxrounds": 0, "separating/maxroundsroot": 0,
                               "misc/catchctrlc": False}  # fmt: skip
#: SCIP's meta-settings, accepted among SCIP's ``solver_options`` by these keys: ``emphasis``
#: (a ``SCIP_PARAMEMPHASIS`` name, e.g. ``"easycip"``) and ``heuristics``, ``presolving``,
#: ``separating`` (a ``SCIP_PARAMSETTING`` name: ``"default"``, ``"aggressive"``, ``"fast"``,
#: ``"off"``). They are applied before the other parameters, so a parameter given by name
#: overrides what a meta-setting chose.
SCIP_META = ("emphasis", "heuristics", "presolving", "separating")


@dataclass
class SolveOutcome:
    status: str
    message: str
    compile_time: float = 0.0
    solve_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


@contextlib.contextmanager
def _quiet(enabled: bool):
    """Silence C-level stdout (HiGHS prints a banner whatever its options say)."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


#: Each solver's statuses that have a name here (any other is an ``error``): optimal (SCIP's
#: ``gaplimit`` is optimal within the requested gap), infeasible, stopped by the time limit.
_STATUSES = {
    "HIGHS": {"kOptimal": "optimal", "kInfeasible": "infeasible",
              "kUnboundedOrInfeasible": "infeasible", "kTimeLimit": "time_limit"},
    "SCIP": {"optimal": "optimal", "gaplimit": "optimal", "infeasible": "infeasible",
             "inforunbd": "infeasible", "timelimit": "time_limit"},
}  # fmt: skip


@dataclass
class _Standard:
    """The canonical form cvxpy hands a conic solver: minimise c x subject to A x = b on the
    first ``n_eq`` rows, A x <= b on the next ``n_leq``, second-order cones on the rest
    (``soc``: their sizes), lb <= x <= ub, x integral at ``integer``."""

    c: np.ndarray
    A: sp.csr_matrix
    b: np.ndarray
    n_eq: int
    n_leq: int
    soc: list[int]
    lb: np.ndarray
    ub: np.ndarray
    integer: np.ndarray

    @classmethod
    def of(cls, data: dict[str, Any]) -> _Standard:
        dims = data[s.DIMS]
        n = data[s.C].size
        lb, ub = data.get(s.LOWER_BOUNDS), data.get(s.UPPER_BOUNDS)
        lb = np.full(n, -np.inf) if lb is None else np.array(lb, dtype=float)
        ub = np.full(n, np.inf) if ub is None else np.array(ub, dtype=float)
        integer = np.array(
            sorted({int(t) for key in (s.BOOL_IDX, s.INT_IDX) for t in data.get(key, ())}),
            dtype=int,
        )
        boolean = np.array(sorted(int(t) for t in data.get(s.BOOL_IDX, ())), dtype=int)
        if boolean.size:
            lb[boolean], ub[boolean] = np.maximum(lb[boolean], 0), np.minimum(ub[boolean], 1)
        return cls(
            c=np.asarray(data[s.C], dtype=float),
            A=sp.csr_matrix(data[s.A]),
            b=np.asarray(data[s.B], dtype=float),
            n_eq=int(dims.zero),
            n_leq=int(dims.nonneg),
            soc=[int(k) for k in dims.soc],
            lb=lb,
            ub=ub,
            integer=integer,
        )


def _columns(data: dict[str, Any], values: Mapping[cp.Variable, Any]) -> tuple:
    """(columns, values) of values given per cvxpy variable (a MIP start, branching
    priorities), for the variables cvxpy kept as columns (one it eliminated is left out: the
    solver completes a start without it)."""
    offsets = data[s.PARAM_PROB].var_id_to_col
    cols, vals = [], []
    for var, value in values.items():
        col = offsets.get(var.id)
        if col is None or value is None:
            continue
        v = np.asarray(value, dtype=float).reshape(-1, order="F")
        cols.append(np.arange(col, col + v.size))
        vals.append(v)
    if not cols:
        return np.zeros(0, dtype=np.int32), np.zeros(0)
    return np.concatenate(cols).astype(np.int32), np.concatenate(vals)


def _highs_model(form: _Standard, verbose: bool) -> Any:
    """A HiGHS instance holding the linear part of ``form`` (rows, bounds, integrality)."""
    import highspy as hp

    h = hp.Highs()
    h.setOptionValue("output_flag", bool(verbose))
    inf = h.getInfinity()
    n = form.c.size
    rows = form.n_eq + form.n_leq
    A = form.A[:rows].tocsc()
    lower = np.concatenate([form.b[: form.n_eq], np.full(form.n_leq, -inf)])
    lp = hp.HighsLp()
    lp.num_col_, lp.num_row_ = n, rows
    lp.col_cost_ = form.c
    lp.col_lower_ = np.where(np.isinf(form.lb), -inf, form.lb)
    lp.col_upper_ = np.where(np.isinf(form.ub), inf, form.ub)
    lp.row_lower_, lp.row_upper_ = lower, form.b[:rows]
    lp.a_matrix_.format_ = hp.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = A.indptr, A.indices, A.data
    if form.integer.size:
        integrality = np.full(n, hp.HighsVarType.kContinuous)
        integrality[form.integer] = hp.HighsVarType.kInteger
        lp.integrality_ = list(integrality)
    h.passModel(lp)
    return h


def _highs_solve(
    form: _Standard, opts: dict[str, Any], start: tuple, verbose: bool
) -> dict[str, Any]:
    import highspy as hp

    h = _highs_model(form, verbose)
    for name, value in opts.items():
        if h.setOptionValue(name, value) != hp.HighsStatus.kOk:
            raise ValueError(f"HiGHS rejected option {name} = {value!r}")
    cols, vals = start
    if cols.size:
        h.setSolution(int(cols.size), cols, vals)
    h.run()
    info = h.getInfo()
    status = h.getModelStatus().name
    has_solution = info.primal_solution_status == 2  # kSolutionStatusFeasible
    x = np.array(h.getSolution().col_value) if has_solution else None
    stats = {
        "mip_gap": float(info.mip_gap),
        "solver_time": float(h.getRunTime()),
        "nodes": int(info.mip_node_count),
        "lp_iterations": int(info.simplex_iteration_count),
        "solver_status": status,
    }
    return {"status": status, "x": x, "objective": float(info.objective_function_value),
            "stats": stats}  # fmt: skip


def _completed(form: _Standard, start: tuple, h: Any) -> tuple:
    """A MIP start completed to every column: when ``start`` (columns, values) fixes each
    integer column but leaves others out (cvxpy's auxiliary variables), the LP over the rest
    with the integers fixed fills them in, solved on ``h``, the HiGHS instance of ``form``
    (:func:`_highs_model`, changed here: its integers become fixed continuous columns). SCIP
    would complete it with a sub-MIP (its ``completesol`` heuristic: 110 of 147 ms of a MIP MPC
    MILP, docs/locomotion-mpc.md); the LP takes ~15 ms. The start as given when it is complete
    or misses an integer (the solver then completes or rejects it); no start (empty) when its
    LP has no optimum: no completion of those integers is feasible, and SCIP's sub-MIP would
    only prove that again."""
    cols, vals = start
    n = form.c.size
    given = np.full(n, np.nan)
    given[cols] = vals
    fixed = given[form.integer]
    if cols.size == n or not cols.size or np.isnan(fixed).any():
        return start
    import highspy as hp

    fixed = np.clip(np.round(fixed), form.lb[form.integer], form.ub[form.integer])
    k, idx = form.integer.size, form.integer.astype(np.int32)
    h.changeColsIntegrality(k, idx, np.full(k, hp.HighsVarType.kContinuous))
    h.changeColsBounds(k, idx, fixed, fixed)
    h.setOptionValue("primal_feasibility_tolerance", DEFAULT_FEAS_TOL)
    with _quiet(True):
        h.run()
    if h.getModelStatus() != hp.HighsModelStatus.kOptimal:
        return cols[:0], vals[:0]
    return np.arange(n, dtype=np.int32), np.array(h.getSolution().col_value)


def _finite(v: float) -> float | None:
    """A bound for SCIP: None for an infinite one."""
    return None if np.isinf(v) else float(v)


def _scip_columns(model: Any, form: _Standard) -> list:
    kinds = np.full(form.c.size, "C")
    kinds[form.integer] = "I"
    return [model.addVar(lb=_finite(form.lb[j]), ub=_finite(form.ub[j]), obj=float(form.c[j]),
                         vtype=kinds[j]) for j in range(form.c.size)]  # fmt: skip


def _scip_rows(model: Any, form: _Standard, xs: list) -> None:
    """The rows and second-order cones of ``form`` as SCIP constraints (one at a time)."""
    from pyscipopt import quicksum

    A, b = form.A, form.b

    def row(i: int) -> Any:
        lo, hi = A.indptr[i], A.indptr[i + 1]
        return quicksum(float(v) * xs[j] for j, v in zip(A.indices[lo:hi], A.data[lo:hi],
                                                          strict=True))  # fmt: skip

    for i in range(form.n_eq):
        if A.indptr[i + 1] > A.indptr[i]:
            model.addCons(row(i) == float(b[i]))
    for i in range(form.n_eq, form.n_eq + form.n_leq):
        if A.indptr[i + 1] > A.indptr[i]:
            model.addCons(row(i) <= float(b[i]))
    first = form.n_eq + form.n_leq
    for size in form.soc:  # b - A x in the cone: ||z[1:]|| <= z[0]
        z = [float(b[i]) - row(i) for i in range(first, first + size)]
        model.addCons(z[0] >= 0)
        model.addCons(quicksum(e * e for e in z[1:]) <= z[0] * z[0])
        first += size


def _scip_milp(form: _Standard, verbose: bool) -> tuple[Any, Any, list]:
    """SCIP's model of a MILP ``form``, the HiGHS instance it was written from (it completes
    MIP starts, :func:`_completed`) and SCIP's variables in ``form``'s column order: HiGHS
    writes the model as MPS (vectorised), SCIP reads it."""
    from pyscipopt import Model

    model = Model()
    model.hideOutput(not verbose)
    h = _highs_model(form, verbose)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "model.mps")
        h.writeModel(path)
        model.readProblem(path)
    named = {v.name: v for v in model.getVars()}  # SCIP orders them by type
    n = form.c.size
    if len(named) != n:
        raise RuntimeError(f"SCIP read {len(named)} of the model's {n} columns")
    return model, h, [named[f"c{j}"] for j in range(n)]


class KeptModel:
    """The SCIP model of one parametrised MILP kept between its solves (``run(...,
    keep=)``): while cvxpy's standard form keeps its structure (sizes, sparsity pattern,
    integer columns), a re-solve writes only the coefficients, right-hand sides, costs and
    bounds that changed into the kept SCIP model and into the HiGHS LP that completes its MIP
    starts, instead of building both again (an MPS round trip). A form of another structure
    is built afresh and kept in its place; problems with cones are never kept. The optimum is
    the fresh model's (to the gap), but of several equally good solutions a kept model may
    return another one than a fresh build: whatever must replay bit for bit (a snapshot's
    restored planner) starts both from a fresh model."""

    def __init__(self) -> None:
        self._form: _Standard | None = None
        self._parts: tuple[Any, Any, list, list, np.ndarray] | None = None
        self.builds = 0

    def milp(self, form: _Standard, verbose: bool) -> tuple[Any, Any, list]:
        """(SCIP model, HiGHS instance, SCIP variables) of ``form`` (:func:`_scip_milp`)."""
        parts = self._parts
        if parts is not None and self._same(form):
            try:
                self._update(form)
            except Exception:  # a model that will not take the change: built afresh below
                parts = None
        else:
            parts = None
        if parts is None:
            model, h, xs = _scip_milp(form, verbose)
            named = {c.name: c for c in model.getConss()}
            rows = [named.get(f"r{i}") for i in range(form.A.shape[0])]
            row_of = np.repeat(np.arange(form.A.shape[0]), np.diff(form.A.indptr))
            parts = (model, h, xs, rows, row_of)
            self.builds += 1
            if any(c is None for c in rows):  # SCIP did not name every row as HiGHS did
                self._parts = self._form = None
                return model, h, xs
        self._parts, self._form = parts, form
        return parts[0], parts[1], parts[2]

    def forget(self) -> None:
        """Build the next solve's model afresh (this one holds a partial MIP start, which
        SCIP keeps for later solves)."""
        self._form = self._parts = None

    def _same(self, form: _Standard) -> bool:
        old = self._form
        return (old is not None and old.A.shape == form.A.shape and old.n_eq == form.n_eq
                and old.n_leq == form.n_leq and not form.soc
                and np.array_equal(old.A.indptr, form.A.indptr)
                and np.array_equal(old.A.indices, form.A.indices)
                and np.array_equal(old.integer, form.integer))  # fmt: skip

    def _update(self, form: _Standard) -> None:
        old = self._form
        model, h, xs, rows, row_of = self._parts
        model.freeTransform()
        A = form.A
        k = np.flatnonzero(old.A.data != A.data)
        for i, j, v in zip(row_of[k].tolist(), A.indices[k].tolist(), A.data[k].tolist(),
                           strict=True):  # fmt: skip
            model.chgCoefLinear(rows[i], xs[j], v)
            h.changeCoeff(i, j, v)
        changed = np.flatnonzero(old.b != form.b)
        for i, v, was in zip(changed.tolist(), form.b[changed].tolist(), old.b[changed].tolist(),
                             strict=True):  # fmt: skip
            row = rows[i]
            if i < form.n_eq:  # lhs = rhs = v, in the order that keeps lhs <= rhs
                first, second = ((model.chgRhs, model.chgLhs) if v >= was
                                 else (model.chgLhs, model.chgRhs))  # fmt: skip
                first(row, v)
                second(row, v)
            else:
                model.chgRhs(row, v)
        if changed.size:
            inf = h.getInfinity()
            lower = np.where(changed < form.n_eq, form.b[changed], -inf)
            h.changeRowsBounds(int(changed.size), changed.astype(np.int32), lower, form.b[changed])
        costs = np.flatnonzero(old.c != form.c)
        if costs.size:  # SCIP changes an objective as a whole
            from pyscipopt import quicksum

            model.setObjective(quicksum(float(form.c[j]) * xs[j] for j in np.flatnonzero(form.c)),
                               "minimize")  # fmt: skip
            h.changeColsCost(int(costs.size), costs.astype(np.int32), form.c[costs])
        for j in np.flatnonzero((old.lb != form.lb) | (old.ub != form.ub)):
            model.chgVarLb(xs[j], _finite(form.lb[j]))
            model.chgVarUb(xs[j], _finite(form.ub[j]))
            h.changeColBounds(int(j), float(form.lb[j]), float(form.ub[j]))


def _scip_solve(
    form: _Standard, opts: dict[str, Any], start: tuple, verbose: bool,
    keep: KeptModel | None = None, ranks: tuple | None = None,
) -> dict[str, Any]:
    from pyscipopt import Model

    n = form.c.size
    if not form.soc:  # a MILP
        model, h, xs = (keep.milp if keep is not None else _scip_milp)(form, verbose)
        model.resetParams()  # a kept model: the last solve's settings go
        model.hideOutput(not verbose)
        _scip_settings(model, opts)
        start = _completed(form, start, h)
    else:
        model = Model()
        model.hideOutput(not verbose)
        _scip_settings(model, opts)
        xs = _scip_columns(model, form)
        _scip_rows(model, form, xs)

    if ranks is not None:
        for j, rank in zip(*ranks, strict=True):
            model.chgVarBranchPriority(xs[j], int(rank))
    cols, vals = start
    if cols.size:
        sol = model.createPartialSol() if cols.size < n else model.createSol()
        for j, v in zip(cols, vals, strict=True):
            model.setSolVal(sol, xs[j], float(v))
        if cols.size < n:
            model.addSol(sol)
            if keep is not None:  # SCIP keeps partial solutions across solves (at most 10)
                keep.forget()
        else:
            model.addSol(sol, free=True)
    model.optimizeNogil()  # other threads run meanwhile (Ctrl-C: stlc.commands.solving)
    status = model.getStatus()
    has_solution = model.getNSols() > 0
    x = None
    if has_solution:
        best = model.getBestSol()
        x = np.array([best[v] for v in xs])
    stats: dict[str, Any] = {"solver_time": float(model.getSolvingTime()),
                             "solver_status": status}  # fmt: skip
    with contextlib.suppress(Exception):
        stats["mip_gap"] = float(model.getGap())
        stats["nodes"] = int(model.getNNodes())
        stats["lp_iterations"] = int(model.getNLPIterations())
    objective = float(model.getObjVal()) if has_solution else float("nan")
    return {"status": status, "x": x, "objective": objective, "stats": stats}


def _scip_settings(model: Any, opts: dict[str, Any]) -> None:
    """Apply SCIP's meta-settings (:data:`SCIP_META`) of ``opts``, then its parameters."""
    import pyscipopt

    params = dict(opts)
    for key in SCIP_META:
        if key not in params:
            continue
        value = str(params.pop(key))
        kind = pyscipopt.SCIP_PARAMEMPHASIS if key == "emphasis" else pyscipopt.SCIP_PARAMSETTING
        setting = getattr(kind, value.upper(), None)
        if setting is None:
            raise ValueError(f"SCIP has no {key} setting {value!r}")
        if key == "emphasis":
            model.setEmphasis(setting)
        else:
            getattr(model, {"heuristics": "setHeuristics", "presolving": "setPresolve",
                            "separating": "setSeparating"}[key])(setting)  # fmt: skip
    model.setParams(params)


def _options(solver: str, time_limit: float | None, extra: dict[str, Any]) -> dict[str, Any]:
    if solver == "HIGHS":
        opts: dict[str, Any] = {
            "mip_rel_gap": DEFAULT_REL_GAP, "mip_abs_gap": DEFAULT_ABS_GAP,
            "mip_feasibility_tolerance": DEFAULT_FEAS_TOL,
            "primal_feasibility_tolerance": DEFAULT_FEAS_TOL,
        }  # fmt: skip
        if time_limit is not None:
            opts["time_limit"] = float(time_limit)
    else:
        opts = {
            "limits/gap": DEFAULT_REL_GAP,
            "limits/absgap": DEFAULT_ABS_GAP,
            "numerics/feastol": DEFAULT_FEAS_TOL,
            **SCIP_PARAMS,
        }
        if time_limit is not None:
            opts["limits/time"] = float(time_limit)
    opts.update(extra)
    return opts


def assign(values: Mapping[cp.Parameter, Any]) -> None:
    """Set the values of cvxpy Parameters for a re-solve: each value's shape checked, without
    cvxpy's projection of it onto the parameter's attributes (``Parameter.value = ``: ~0.1 ms
    a parameter, ~3 ms of a MIP MPC re-solve's ~30), so only for parameters that have none."""
    for param, value in values.items():
        v = np.asarray(value, dtype=float)
        if v.shape != param.shape or any(param.attributes.values()):
            raise ValueError(f"assign: {param.name()} takes a value of shape {param.shape} "
                             f"and no attributes, got {v.shape}")  # fmt: skip
        param.save_value(v)


def run(
    problem: cp.Problem,
    solver: str,
    time_limit: float | None = None,
    verbose: bool = False,
    solver_options: Mapping[str, Any] | None = None,
    start: Mapping[cp.Variable, Any] | None = None,
    relax: bool = False,
    keep: KeptModel | None = None,
    priorities: Mapping[cp.Variable, Any] | None = None,
) -> SolveOutcome:
    """Solve ``problem`` with ``solver`` ("HIGHS" or "SCIP"); variable values are set when a
    solution exists. ``start`` maps variables to values of a MIP start (any subset: the
    solver completes or rejects it). ``priorities`` maps integer variables to branching
    priorities (integers, higher first; SCIP only: HiGHS has no such setting and ignores
    them). ``relax`` solves the LP relaxation (integrality
    dropped). ``keep`` (SCIP) holds the solver model between solves of this problem
    (:class:`KeptModel`). Never raises for a solver failure: the outcome's status says it."""
    start_t = time.perf_counter()
    try:
        data, chain, inverse = problem.get_problem_data(
            solver, ignore_dpp=not problem.parameters()
        )
        form = _Standard.of(data)
        if relax:
            form.integer = form.integer[:0]
        columns = _columns(data, start or {})
        ranks = _columns(data, priorities or {})
    except cp.error.SolverError as err:
        return SolveOutcome("error", f"{solver} cannot take this problem: {err}")
    compiled, cpu = time.perf_counter(), time.process_time()
    opts = _options(solver, time_limit, dict(solver_options or {}))
    try:
        with _quiet(not verbose):
            if solver == "HIGHS":
                raw = _highs_solve(form, opts, columns, verbose)
            else:
                raw = _scip_solve(form, opts, columns, verbose, keep, ranks)
    except Exception as err:  # a solver crash or a rejected option: report, do not raise
        message = f"{solver} failed: {type(err).__name__}: {err}"
        return SolveOutcome("error", message, compiled - start_t, time.perf_counter() - compiled)
    solved = time.perf_counter()
    status, message, has_solution = _outcome(solver, raw)
    info = dict(raw["stats"])
    info["solve_cpu_time"] = time.process_time() - cpu  # the process's CPU: less load-bound
    info["start_given"] = bool(columns[0].size)
    if has_solution:
        try:
            _unpack(problem, raw, chain, inverse)
        except Exception as err:
            status, message = "error", f"{message}; reading the solution failed: {err}"
    return SolveOutcome(status, message, compiled - start_t, solved - compiled, info)


def _outcome(solver: str, raw: dict[str, Any]) -> tuple[str, str, bool]:
    """(status, message, has a solution to read) of a run, in the planner's words."""
    status = raw["status"]
    message = f"HiGHS model status {status}" if solver == "HIGHS" else f"SCIP status '{status}'"
    has_solution = raw["x"] is not None
    kind = _STATUSES[solver].get(status, "error")
    if kind == "time_limit":  # with or without a solution
        detail = "best solution so far" if has_solution else "no feasible solution found"
        kind = "feasible" if has_solution else "time_limit"
        return kind, f"{message} (time limit reached, {detail})", has_solution
    return kind, message, has_solution and kind == "optimal"


def _unpack(problem: cp.Problem, raw: dict[str, Any], chain: Any, inverse: Any) -> None:
    """Set the variables' values from the solver's columns (cvxpy's own inversion)."""
    from cvxpy.reductions.solution import Solution

    solver_inverse = inverse[-1]
    primal = {chain.solver.VAR_ID: raw["x"]}
    offset = solver_inverse[s.OFFSET]
    solution = Solution(s.OPTIMAL, raw["objective"] + offset, primal, {}, {})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.unpack(chain.invert(solution, inverse[:-1]))
