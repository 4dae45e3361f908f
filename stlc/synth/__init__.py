"""The planner front: a spec, a system and a horizon in, a :class:`Plan` out, either backend.

Given a bound formula phi over the system's outputs, ``plan`` solves ::

    maximise    rho(phi, y, 0) - cost(x, u)
    subject to  x_{k+1} = A x_k + B u_k,  y_k = C x_k + D u_k,   k = 0..T
                x_0 = x0,  state and input bounds,  rho >= rho_min (if given)

or, for a :class:`NonlinearSystem` (smooth backend only), x_{k+1} = f(x_k, u_k) and
y_k = g(x_k, u_k).

with the MIP backend (exact robustness, mixed-integer, cvxpy) or the smooth backend (smooth
robustness, IPOPT through CasADi). The plan has T + 1 samples, t = 0..T (T = ``horizon``).
Whatever the backend, the returned plan is checked by the exact monitor: ``rho_check`` is the
monitor's robustness of the plan's outputs, next to the optimiser's own ``rho``.

The package is the planning layer over the spec compilers of :mod:`stlc.backends`:
:mod:`~stlc.synth.problem` (the problem and plan types), one planner module per backend
(:mod:`~stlc.synth.mip`, :mod:`~stlc.synth.smooth`; each exposes ``solve(problem:
PlanProblem) -> Plan`` and never needs to validate the problem again) and the solver glue they
share with the locomotion MPC (:mod:`~stlc.synth.mip_solvers`, :mod:`~stlc.synth.ipopt`).
"""

from __future__ import annotations

import importlib
from typing import Any

from stlc.errors import DataError
from stlc.formula import Formula
from stlc.synth.problem import (
    Cost,
    LinearSystem,
    NonlinearSystem,
    Plan,
    PlanProblem,
    check,
    output_names,
    plan_problem,
)

__all__ = [
    "BACKENDS",
    "Cost",
    "LinearSystem",
    "NonlinearSystem",
    "Plan",
    "PlanProblem",
    "check",
    "output_names",
    "plan",
    "plan_problem",
]

#: Backend name -> planner module exposing ``solve(problem) -> Plan``.
BACKENDS = {"mip": "stlc.synth.mip", "smooth": "stlc.synth.smooth"}


def plan(
    formula: Formula,
    system: Any,
    x0: Any,
    horizon: int,
    backend: str = "mip",
    solver: str | None = None,
    cost: Cost | None = None,
    rho_min: float | None = None,
    time_limit: float | None = None,
    **options: Any,
) -> Plan:
    """Plan a trajectory of ``horizon + 1`` samples maximising robustness minus cost.

    See the module docstring for the problem solved; ``options`` are the backend's own
    (:data:`stlc.synth.smooth.OPTIONS` for the smooth backend). Bad input raises a
    :class:`~stlc.errors.StlcError`; a solver that fails returns a Plan with that status.
    """
    if backend not in BACKENDS:
        raise DataError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    problem = plan_problem(
        formula, system, x0, horizon, solver, cost, rho_min, time_limit, **options
    )
    result: Plan = importlib.import_module(BACKENDS[backend]).solve(problem)
    result.backend = backend
    return check(result, problem)
