"""The planning problem: systems, costs, the validated :class:`PlanProblem` and the :class:`Plan`.

:func:`plan_problem` validates the user's input once; a planner (:mod:`stlc.synth.mip`,
:mod:`stlc.synth.smooth`) takes the :class:`PlanProblem` and returns a :class:`Plan`, which
:func:`check` completes with the exact monitor's robustness.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from stlc.core import formula_signals
from stlc.errors import DataError
from stlc.formula import Formula, check_build_size


@dataclass
class LinearSystem:
    """x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k, sampled with period ``dt``.

    The rows of y are the spec's signals in declaration order unless ``outputs`` names them.
    Bounds are ``(lo, hi)`` arrays (or scalars) per state / input; use +/-inf for none.
    ``dt`` converts the spec's time bounds to samples (language.md); 1.0: time = sample index.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x_bounds: tuple[Any, Any] | None = None
    u_bounds: tuple[Any, Any] | None = None
    outputs: Sequence[str] | None = None
    dt: float = 1.0

    def __post_init__(self) -> None:
        self.A, self.B, self.C, self.D = (np.atleast_2d(_array(m, f"LinearSystem: {name}"))
                                          for m, name in zip((self.A, self.B, self.C, self.D),
                                                             "ABCD", strict=True))  # fmt: skip
        for name in "ABCD":
            if not np.all(np.isfinite(getattr(self, name))):
                raise DataError(f"LinearSystem: {name} must be finite (no NaN or inf)")
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        expected = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise DataError(
                    f"LinearSystem: {name} has shape {getattr(self, name).shape}, expected "
                    f"{shape} (from A {self.A.shape}, B {self.B.shape}, C {self.C.shape})"
                )
        if self.outputs is not None and len(self.outputs) != p:
            raise DataError(f"LinearSystem: {len(self.outputs)} output names for {p} outputs")
        self.dt = _positive_dt(self.dt, "LinearSystem")
        self.x_bounds = _bounds(self.x_bounds, n, "x_bounds", "LinearSystem")
        self.u_bounds = _bounds(self.u_bounds, m, "u_bounds", "LinearSystem")

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]


def _array(value: Any, what: str) -> np.ndarray:
    """``value`` as a float array, or a DataError naming ``what`` (ragged rows, non-numbers)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{what} must be a (rectangular) array of numbers, got {value!r}") \
            from None


def _positive_dt(dt: Any, owner: str) -> float:
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise DataError(f"{owner}: dt must be a positive number, got {dt}")
    return dt


def _bounds(
    bounds: Any, n: int, name: str, owner: str
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lo, hi)`` with scalars or sequences broadcast to arrays (n,), checked."""
    if bounds is None:
        return None
    try:
        lo, hi = bounds
        lo = np.broadcast_to(np.asarray(lo, dtype=float), (n,)).copy()
        hi = np.broadcast_to(np.asarray(hi, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise DataError(
            f"{owner}: {name} must be a pair (lo, hi) of scalars or arrays of {n} entries"
        ) from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise DataError(f"{owner}: {name} needs lo <= hi (no NaN), got {lo} and {hi}")
    return lo, hi


@dataclass
class NonlinearSystem:
    """x_{k+1} = f(x_k, u_k), y_k = g(x_k, u_k), for the smooth backend (IPOPT).

    ``f`` and ``g`` are CasADi Functions of (x, u) (column vectors), or Python callables of
    CasADi symbols, in which case ``n_states`` and ``n_inputs`` must be given. Outputs,
    bounds and ``dt`` as for :class:`LinearSystem` (a continuous model is discretised by the
    caller, e.g. with a Runge-Kutta step written in CasADi).
    """

    f: Any
    g: Any
    n_states: int | None = None
    n_inputs: int | None = None
    x_bounds: tuple[Any, Any] | None = None
    u_bounds: tuple[Any, Any] | None = None
    outputs: Sequence[str] | None = None
    dt: float = 1.0

    def __post_init__(self) -> None:
        import casadi as ca

        if isinstance(self.f, ca.Function):
            self.n_states, self.n_inputs = self.f.numel_in(0), self.f.numel_in(1)
        elif self.n_states is None or self.n_inputs is None:
            raise DataError("NonlinearSystem: give n_states and n_inputs when f is not a "
                            "casadi.Function")
        x, u = ca.SX.sym("x", self.n_states), ca.SX.sym("u", self.n_inputs)
        for name in ("f", "g"):
            fn = getattr(self, name)
            if not isinstance(fn, ca.Function):
                try:
                    fn = ca.Function(name, [x, u], [ca.vec(ca.SX(fn(x, u)))])
                except Exception as err:  # a callable that does not take CasADi symbols
                    raise DataError(f"NonlinearSystem: {name}(x, u) failed on CasADi "
                                    f"symbols: {err}") from err
                setattr(self, name, fn)
            ins = [fn.size_in(i) for i in range(fn.n_in())]
            if (fn.n_in() != 2 or fn.numel_in(0) != self.n_states
                    or fn.numel_in(1) != self.n_inputs or fn.n_out() != 1):
                raise DataError(f"NonlinearSystem: {name} must map (x: {self.n_states}, u: "
                                f"{self.n_inputs}) to one vector; got inputs {ins} and "
                                f"{fn.n_out()} output(s)")
        if self.f.numel_out(0) != self.n_states:
            raise DataError(f"NonlinearSystem: f returns {self.f.numel_out(0)} values for "
                            f"{self.n_states} states")
        if self.outputs is not None and len(self.outputs) != self.n_outputs:
            raise DataError(f"NonlinearSystem: {len(self.outputs)} output names for "
                            f"{self.n_outputs} outputs")
        self.dt = _positive_dt(self.dt, "NonlinearSystem")
        self.x_bounds = _bounds(self.x_bounds, self.n_states, "x_bounds", "NonlinearSystem")
        self.u_bounds = _bounds(self.u_bounds, self.n_inputs, "u_bounds", "NonlinearSystem")

    @property
    def n_outputs(self) -> int:
        return self.g.numel_out(0)


@dataclass
class Cost:
    """The cost subtracted from robustness: ``weight * sum_k ||u_k||`` in the chosen norm,
    plus ``state_weight * sum_k ||x_k||`` likewise. ``"l1"`` keeps the MIP a MILP (HiGHS);
    ``"quadratic"`` (squared 2-norm) makes it a MIQP (SCIP)."""

    norm: Literal["l1", "quadratic"] = "quadratic"
    weight: float = 1.0
    state_weight: float = 0.0


@dataclass
class PlanProblem:
    """A validated planning problem, as handed to a backend's ``solve``."""

    formula: Formula
    system: Any
    x0: np.ndarray
    horizon: int
    outputs: tuple[str, ...]
    cost: Cost | None = None
    rho_min: float | None = None
    time_limit: float | None = None
    solver: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    dt: float = 1.0


@dataclass
class Plan:
    """A solved (or failed) plan. Arrays have T + 1 rows, t = 0..T.

    ``status`` is ``"optimal"``, ``"feasible"`` (a solution that is not proven optimal, e.g.
    at a time limit), ``"infeasible"``, ``"time_limit"`` (no solution in time),
    ``"iteration_limit"`` (no feasible point within the solver's iteration limit) or ``"error"``;
    ``message`` says why in the solver's words. Without a solution, x/u/y are None and
    rho/rho_check are nan.
    """

    status: str
    message: str = ""
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    y: np.ndarray | None = None
    rho: float = float("nan")
    rho_check: float = float("nan")
    backend: str = ""
    solver: str = ""
    build_time: float = 0.0
    solve_time: float = 0.0
    sizes: dict[str, int] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """A solution exists (optimal or feasible)."""
        return self.status in ("optimal", "feasible")

    def signals(self, outputs: Sequence[str]) -> dict[str, np.ndarray]:
        """The outputs as {signal name: array (T + 1,)}."""
        if self.y is None:
            raise DataError(f"the plan has no solution ({self.status}: {self.message})")
        return {name: self.y[:, i] for i, name in enumerate(outputs)}


def output_names(formula: Formula, system: Any) -> tuple[str, ...]:
    """Names of the system's outputs: ``system.outputs`` or the spec's signals in order."""
    names = tuple(system.outputs) if system.outputs is not None else formula.signals
    if len(names) != system.n_outputs:
        raise DataError(
            f"the system has {system.n_outputs} outputs but spec '{formula.name}' declares "
            f"{len(formula.signals)} signals ({', '.join(formula.signals)}); give "
            "LinearSystem(outputs=[...]) to name the outputs"
        )
    missing = sorted(formula_signals(formula.node) - set(names))
    if missing:
        raise DataError(
            f"spec '{formula.name}' reads signal(s) {', '.join(missing)} that are not among "
            f"the system's outputs ({', '.join(names)})"
        )
    return names


def plan_problem(
    formula: Formula,
    system: Any,
    x0: Any,
    horizon: int,
    solver: str | None = None,
    cost: Cost | None = None,
    rho_min: float | None = None,
    time_limit: float | None = None,
    **options: Any,
) -> PlanProblem:
    """The validated :class:`PlanProblem` that :func:`plan` hands to a backend.

    Useful on its own to build a backend's solver once and re-solve it (see
    :class:`stlc.synth.smooth.SmoothPlanner`). Bad input raises a
    :class:`~stlc.errors.StlcError`.
    """
    x0 = _array(x0, "x0").reshape(-1)
    if x0.shape != (system.n_states,):
        raise DataError(f"x0 has {x0.size} entries, the system has {system.n_states} states")
    if not np.all(np.isfinite(x0)):
        raise DataError(f"x0 must be finite, got {x0}")
    if system.x_bounds is not None:
        lo, hi = system.x_bounds
        bad = np.flatnonzero((x0 < lo) | (x0 > hi))
        if bad.size:
            raise DataError(
                f"x0 violates the state bounds at entr{'y' if bad.size == 1 else 'ies'} "
                f"{', '.join(map(str, bad))}: x0 = {x0[bad]}, bounds [{lo[bad]}, {hi[bad]}]"
            )
    if rho_min is not None and not np.isfinite(rho_min):
        raise DataError(f"rho_min must be a finite number, got {rho_min}")
    if time_limit is not None and not (np.isfinite(time_limit) and time_limit > 0):
        raise DataError(f"time_limit must be a positive number of seconds, got {time_limit}")
    try:
        whole = float(horizon).is_integer() and horizon >= 0
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise DataError(f"the planning horizon must be a whole number >= 0, got {horizon!r}")
    horizon = int(horizon)
    dt = float(getattr(system, "dt", 1.0))
    need = formula.horizon(dt)
    if horizon < need:
        raise DataError(
            f"planning horizon {horizon} is shorter than the horizon of spec "
            f"'{formula.name}' ({need} samples): use horizon >= {need}"
        )
    check_build_size(formula, horizon + 1)
    return PlanProblem(
        formula=formula,
        system=system,
        x0=x0,
        horizon=horizon,
        outputs=output_names(formula, system),
        dt=dt,
        cost=cost,
        rho_min=rho_min,
        time_limit=time_limit,
        solver=solver,
        options=dict(options),
    )


def check(result: Plan, problem: PlanProblem) -> Plan:
    """Fill ``rho_check``: the exact monitor's robustness of the plan's outputs."""
    if result.y is not None:
        signals = result.signals(problem.outputs)
        result.rho_check = problem.formula.robustness(signals, dt=problem.dt)
    return result
