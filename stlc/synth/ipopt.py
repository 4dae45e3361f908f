"""IPOPT through CasADi: building a solver and reading the outcome of a solve.

Shared by the smooth planner (:mod:`stlc.synth.smooth`) and the smooth STL-MPC
(:mod:`stlc.loco.mpc_smooth`). Each keeps its own policy on top of the outcome (which IPOPT
statuses it accepts, which feasibility tolerance makes a last iterate usable): the planner
reports every status to the user, the MPC keeps any feasible iterate and otherwise falls back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


def nlpsol(name: str, nlp: dict[str, Any], ipopt: dict[str, Any]) -> ca.Function:
    """A CasADi IPOPT solver for ``nlp`` (x, p, f, g) with the IPOPT options ``ipopt``.

    A failed solve returns its status instead of raising (``error_on_fail`` off), and IPOPT
    cuts back a step whose trial point fails to evaluate (a NaN), so those warnings are off.
    """
    options = {"print_time": False, "error_on_fail": False, "show_eval_warnings": False}
    options.update({f"ipopt.{key}": value for key, value in ipopt.items()})
    return ca.nlpsol(name, "ipopt", nlp, options)


#: IPOPT return statuses that stop at a limit: a feasible last iterate is kept as "feasible".
LIMITS = {
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
}


@dataclass(frozen=True)
class Outcome:
    """What an IPOPT call ended with."""

    status: str
    """IPOPT's return status (``"Solve_Succeeded"``, ``"Maximum_Iterations_Exceeded"``, ...)."""
    iterations: int
    violation: float
    """Largest violation of the bounds checked at the returned point (inf where a value is
    NaN or the point is not finite)."""

    @property
    def message(self) -> str:
        return f"IPOPT: {self.status} after {self.iterations} iterations"

    def feasible(self, tol: float) -> bool:
        """Whether the returned point satisfies the checked bounds to ``tol``."""
        return self.violation <= tol

    def plan_status(self, tol: float) -> str:
        """The status in the words of :class:`stlc.synth.Plan`: ``"optimal"``, ``"feasible"``
        (converged to IPOPT's acceptable level, or stopped at a limit or on a too small search
        direction at a point feasible to ``tol``), ``"iteration_limit"``, ``"time_limit"``,
        ``"infeasible"`` or ``"error"``."""
        status, feasible = self.status, self.feasible(tol)
        if status == "Solve_Succeeded":
            return "optimal"
        if status in ("Solved_To_Acceptable_Level", "Feasible_Point_Found"):
            return "feasible"
        if status in LIMITS:
            return "feasible" if feasible else LIMITS[status]
        if status == "Infeasible_Problem_Detected":
            return "infeasible"
        if status == "Search_Direction_Becomes_Too_Small" and feasible:
            return "feasible"
        return "error"


def outcome(solver: ca.Function, bounds: list[tuple[Any, Any, Any]]) -> Outcome:
    """The outcome of the last call of ``solver``; ``bounds`` lists (lo, value, hi) triples of
    equal-length arrays (constraints, variables) whose largest violation is measured."""
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    iterations = int(stats.get("iter_count", 0))
    violation = 0.0
    for lo, value, hi in bounds:
        v = np.asarray(value, dtype=float).reshape(-1)
        excess = np.concatenate([lo - v, v - hi])
        if np.isnan(excess).any():
            return Outcome(status, iterations, math.inf)
        violation = max(violation, float(np.max(excess, initial=0.0)))
    return Outcome(status, iterations, violation)


def primal(sol: dict[str, Any]) -> np.ndarray:
    """The primal solution of an IPOPT call as a flat array."""
    return np.asarray(sol["x"], dtype=float).reshape(-1)
