"""Running a cvxpy mixed-integer problem on HiGHS or SCIP and reading the outcome.

cvxpy's ``Problem.solve`` raises on a solver failure and folds "time limit, no solution" into
an error; the planner wants a status and the solver's own words instead. So the problem is
canonicalised with ``get_problem_data`` (timed: part of the build), handed to the solver
interface directly (timed: the solve), and the raw result is read before cvxpy unpacks it.

Statuses (those of :class:`stlc.synth.Plan`): ``optimal``, ``feasible`` (a solution, not
proven optimal: a time limit), ``infeasible``, ``time_limit`` (no solution in time), ``error``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp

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


def _options(solver: str, time_limit: float | None, extra: dict[str, Any]) -> dict[str, Any]:
    if solver == "HIGHS":
        opts: dict[str, Any] = {
            "mip_rel_gap": DEFAULT_REL_GAP, "mip_abs_gap": DEFAULT_ABS_GAP,
            "mip_feasibility_tolerance": DEFAULT_FEAS_TOL,
            "primal_feasibility_tolerance": DEFAULT_FEAS_TOL,
        }  # fmt: skip
        if time_limit is not None:
            opts["time_limit"] = float(time_limit)
        opts.update(extra)
        return opts
    params: dict[str, Any] = {
        "limits/gap": DEFAULT_REL_GAP,
        "limits/absgap": DEFAULT_ABS_GAP,
        "numerics/feastol": DEFAULT_FEAS_TOL,
    }
    if time_limit is not None:
        params["limits/time"] = float(time_limit)
    params.update(extra)
    return {"scip_params": params}


#: Each solver's statuses that have a name here (any other is an ``error``): optimal (SCIP's
#: ``gaplimit`` is optimal within the requested gap), infeasible, stopped by the time limit.
_STATUSES = {
    "HIGHS": {"kOptimal": "optimal", "kInfeasible": "infeasible",
              "kUnboundedOrInfeasible": "infeasible", "kTimeLimit": "time_limit"},
    "SCIP": {"optimal": "optimal", "gaplimit": "optimal", "infeasible": "infeasible",
             "inforunbd": "infeasible", "timelimit": "time_limit"},
}  # fmt: skip


def _read_highs(raw: dict[str, Any]) -> tuple[str, bool, dict[str, Any]]:
    """(status, has a solution, statistics) of a HiGHS run."""
    status = raw["model_status"]
    info = raw["info"]
    stats = {
        "mip_gap": float(info.mip_gap),
        "solver_time": float(raw["run_time"]),
        "nodes": int(info.mip_node_count),
        "solver_status": status,
    }
    return status, info.primal_solution_status == 2, stats  # kSolutionStatusFeasible


def _read_scip(raw: dict[str, Any]) -> tuple[str, bool, dict[str, Any]]:
    """(status, has a solution, statistics) of a SCIP run."""
    status = raw["scip_status"]
    model = raw.get("model")
    stats = {"solver_time": float(raw.get(cp.settings.SOLVE_TIME, 0.0)), "solver_status": status}
    if model is not None:
        with contextlib.suppress(Exception):
            stats["mip_gap"] = float(model.getGap())
            stats["nodes"] = int(model.getNNodes())
    return status, "primal" in raw, stats


def _outcome(solver: str, raw: dict[str, Any]) -> tuple[str, str, bool, dict[str, Any]]:
    """(status, message, has a solution, statistics) of a run, in the planner's words."""
    if solver == "HIGHS":
        status, has_solution, stats = _read_highs(raw)
        message = f"HiGHS model status {status}"
    else:
        status, has_solution, stats = _read_scip(raw)
        message = f"SCIP status '{status}'"
    kind = _STATUSES[solver].get(status, "error")
    if kind == "time_limit":  # with or without a solution
        detail = "best solution so far" if has_solution else "no feasible solution found"
        kind = "feasible" if has_solution else "time_limit"
        return kind, f"{message} (time limit reached, {detail})", has_solution, stats
    return kind, message, has_solution and kind == "optimal", stats


def run(
    problem: cp.Problem,
    solver: str,
    time_limit: float | None = None,
    verbose: bool = False,
    solver_options: dict[str, Any] | None = None,
) -> SolveOutcome:
    """Solve ``problem`` with ``solver`` ("HIGHS" or "SCIP"); variable values are set when a
    solution exists. Never raises for a solver failure: the outcome's status says it."""
    start = time.perf_counter()
    try:
        data, chain, inverse = problem.get_problem_data(solver, ignore_dpp=True)
    except cp.error.SolverError as err:
        return SolveOutcome("error", f"{solver} cannot take this problem: {err}")
    compiled = time.perf_counter()
    opts = _options(solver, time_limit, dict(solver_options or {}))
    try:
        with _quiet(not verbose):
            raw = chain.solver.solve_via_data(data, False, verbose, opts)
    except Exception as err:  # a solver crash or a rejected option: report, do not raise
        message = f"{solver} failed: {type(err).__name__}: {err}"
        return SolveOutcome("error", message, compiled - start, time.perf_counter() - compiled)
    solved = time.perf_counter()
    status, message, has_solution, info = _outcome(solver, raw)
    if has_solution:
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says it already
                warnings.simplefilter("ignore", UserWarning)
                problem.unpack_results(raw, chain, inverse)
        except Exception as err:
            status, message = "error", f"{message}; reading the solution failed: {err}"
    return SolveOutcome(status, message, compiled - start, solved - compiled, info)
