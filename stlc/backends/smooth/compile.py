"""``compile_smooth`` and ``compile_smooth_lifted``: a bound formula to smooth robustness.

The package docstring (:mod:`stlc.backends.smooth`) describes the semantics and their bounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from stlc.backends.smooth.algebra import SmoothAlgebra
from stlc.backends.smooth.operators import Lifter
from stlc.core import NEGATED_COMPARISON, Node, Pred, formula_signals, signals_needed
from stlc.core import negation_normal_form as nnf
from stlc.errors import DataError
from stlc.formula import Formula
from stlc.robustness import evaluate

#: The smooth semantics offered, see the package docstring.
METHODS = ("lse", "sound")

#: Per-predicate scaling as accepted by :func:`compile_smooth`.
Scale = float | Mapping[Pred, Any] | Callable[[Pred], Any] | ca.SX | ca.MX | None


class _Inputs:
    """Brings user inputs (SX, MX, numbers) to SX for building.

    An MX input becomes an SX placeholder; the built SX expression is then wrapped in a
    ``casadi.Function`` and called on the MX inputs, which gives one MX call node.
    """

    def __init__(self) -> None:
        self.placeholders: list[ca.SX] = []
        self.values: list[ca.MX] = []
        self.kinds: set[str] = set()

    def __call__(self, value: Any, name: str) -> Any:
        if isinstance(value, ca.MX):
            self.kinds.add("MX")
            sym = ca.SX.sym(name, *value.shape)
            self.placeholders.append(sym)
            self.values.append(value)
            return sym
        if isinstance(value, ca.SX):
            self.kinds.add("SX")
            return value
        return None

    def result(self, rho: Any) -> Any:
        if self.kinds == {"SX", "MX"}:
            raise DataError("compile_smooth: inputs mix CasADi SX and MX; use one of them")
        if "MX" in self.kinds:
            return ca.Function("rho", self.placeholders, [ca.SX(rho)])(*self.values)
        if "SX" in self.kinds:
            return ca.SX(rho)
        return float(rho)


def _vector(value: Any, name: str, inputs: _Inputs) -> Any:
    sym = inputs(value, name)
    if sym is not None:
        if not sym.is_vector():
            raise DataError(f"signal '{name}' must be a vector (T,), got shape {sym.shape}")
        return ca.vec(sym)
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 2 or (arr.ndim == 2 and min(arr.shape) != 1):
        raise DataError(f"signal '{name}' must be a vector (T,), got shape {arr.shape}")
    arr = arr.reshape(-1)
    bad = np.flatnonzero(np.isnan(arr))
    if bad.size:
        raise DataError(f"signal '{name}' is NaN at sample {bad[0]} ({bad.size} NaN in all)")
    return ca.SX(ca.DM(arr))


def positive(value: Any, what: str, inputs: _Inputs | None = None) -> Any:
    """A positive number, or a CasADi scalar (taken on trust; ``inputs`` brings MX to SX)."""
    sym = (inputs or _Inputs())(value, what)
    if sym is not None:
        if sym.numel() != 1:
            raise DataError(f"{what} must be a scalar, got shape {sym.shape}")
        return sym
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise DataError(f"{what} must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise DataError(f"{what} must be a positive finite number, got {value!r}")
    return x


def _scaler(scale: Scale, inputs: _Inputs) -> Callable[[Pred], Any]:
    """Each predicate's unit: its robustness is divided by it (1 when not given)."""
    cache: dict[Pred, Any] = {}

    def lookup(p: Pred) -> Any:
        if scale is None:
            return 1.0
        if isinstance(scale, Mapping):
            flipped = Pred(p.lhs, NEGATED_COMPARISON[p.op], p.rhs)
            return scale.get(p, scale.get(flipped, 1.0))
        if callable(scale) and not isinstance(scale, ca.SX | ca.MX):
            value = scale(p)
            return 1.0 if value is None else value
        return scale

    def scale_of(p: Pred) -> Any:
        if p not in cache:
            cache[p] = positive(lookup(p), f"scale of predicate '{p}'", inputs)
        return cache[p]

    return scale_of


def compile_smooth(
    formula: Formula | Node,
    signals: Mapping[str, Any],
    dt: float = 1.0,
    method: str = "lse",
    k: Any = 10.0,
    scale: Scale = None,
) -> Any:
    """Smooth robustness rho~ of ``formula`` at t = 0, as a CasADi expression.

    ``signals`` maps signal names to CasADi SX or MX vectors (T,) (numbers are accepted too
    and give a float). The result is SX for SX input and MX for MX input; ``k`` and the scales
    may be CasADi symbols (parameters of a problem built once). ``method`` is ``"lse"`` or
    ``"sound"`` (module docstring). ``scale`` gives predicates a unit that their robustness
    is divided by, so that one k fits metres and manifold units alike: a number for all, a
    mapping {predicate: unit} (a predicate flipped by negation normal form is found under
    its original), or a callable predicate -> unit (None: 1). Scaling changes rho but not
    its sign. The signals must cover the formula's horizon (T >= horizon + 1).
    """
    return _compile(formula, signals, dt, method, k, scale, None)


#: Window reductions of at least this many operands are lifted by compile_smooth_lifted.
LIFT_MIN_TERMS = 12


@dataclass(frozen=True)
class LiftedRobustness:
    """Smooth robustness with its long reductions lifted (:func:`compile_smooth_lifted`).

    ``rho`` depends on the signals and on ``variables``; it equals compile_smooth's rho~
    wherever ``constraints == 0``, and ``values`` (the variables as functions of the signals)
    satisfy them. An NLP adds ``variables`` to its decision variables, ``constraints == 0``
    to its constraints, and starts the variables at ``values`` of its initial guess.
    """

    rho: ca.SX
    variables: ca.SX
    constraints: ca.SX
    values: ca.SX


def compile_smooth_lifted(
    formula: Formula | Node,
    signals: Mapping[str, Any],
    dt: float = 1.0,
    method: str = "lse",
    k: Any = 10.0,
    scale: Scale = None,
    min_terms: int = LIFT_MIN_TERMS,
) -> LiftedRobustness:
    """:func:`compile_smooth` for NLPs over long horizons: every log-sum-exp window reduction
    of at least ``min_terms`` operands at one time (``always`` / ``eventually`` evaluated at
    a single t, such as the whole-horizon windows at t = 0) becomes a variable and an equality
    constraint (:class:`Lifter`), so the Hessian stays sparse. Boltzmann means (the max of
    ``"sound"``) are not lifted. SX signals only."""
    if any(isinstance(v, ca.MX) for v in signals.values()):
        raise DataError("compile_smooth_lifted takes SX signals (MX: use compile_smooth)")
    lifter = Lifter(min_terms)
    rho = _compile(formula, signals, dt, method, k, scale, lifter)
    parts = (lifter.variables, lifter.constraints, lifter.values)
    return LiftedRobustness(ca.SX(rho), *(ca.SX(ca.vertcat(*x)) for x in parts))


def _compile(
    formula: Formula | Node,
    signals: Mapping[str, Any],
    dt: float,
    method: str,
    k: Any,
    scale: Scale,
    lifter: Lifter | None,
) -> Any:
    phi = formula if isinstance(formula, Formula) else Formula(
        formula, tuple(sorted(formula_signals(formula))))
    if method not in METHODS:
        raise DataError(f"unknown smooth method {method!r}; choose one of {', '.join(METHODS)}")
    need = phi.horizon(dt) + 1
    node = nnf(phi.node) if method == "sound" else phi.node
    inputs = _Inputs()
    used = signals_needed(node, signals, f"spec '{phi.name}'")
    env = {s: _vector(signals[s], s, inputs) for s in used}
    lengths = {s: v.numel() for s, v in env.items()}
    if len(set(lengths.values())) > 1:
        raise DataError(f"signals must have equal length, got {lengths}")
    length = next(iter(lengths.values())) if lengths else need
    if length < need:
        raise DataError(
            f"signal too short: robustness at t = 0 of spec '{phi.name}' needs {need} "
            f"samples (horizon + 1), got {length}"
        )
    sharpness, scale_of = positive(k, "k", inputs), _scaler(scale, inputs)
    alg = SmoothAlgebra(env, length, sharpness, method, scale_of, lifter)
    rho = evaluate(node, alg, 0, 0, dt)[0]
    # lifted variables are symbols even where no signal is (a formula of constants)
    return ca.SX(rho) if lifter is not None else inputs.result(rho)
