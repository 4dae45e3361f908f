"""First-order Taylor expansion of a core expression around given signal values.

For an expression e(s_1, ..., s_n) evaluated at sample t around the values s0_i(t)::

    e(s) ~= e(s0) + sum_i de/ds_i (s0) * (s_i - s0_i)
          =  sum_i c_i(t) * s_i + c0(t)

The derivatives are exact (forward-mode dual numbers over the function table of
:data:`stlc.core.FUNCTIONS`), not finite differences. ``min``, ``max`` and ``abs`` use the
derivative of the active branch (a subgradient at ties). Used by the MIP backend to accept
nonlinear predicates when the caller names a linearisation point.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc.core import Expr, eval_expr


@dataclass(frozen=True)
class Dual:
    """A value (T,) together with its gradient (n_signals, T) with respect to the signals."""

    val: np.ndarray
    grad: np.ndarray


def _lift(x: Any, like: Dual) -> Dual:
    if isinstance(x, Dual):
        return x
    return Dual(np.full_like(like.val, float(x)), np.zeros_like(like.grad))


def _binary(f: Callable[[Dual, Dual], Dual], plain: Callable[[Any, Any], Any]):
    """f on dual numbers; ``plain`` when neither argument depends on a signal."""

    def wrapped(a: Any, b: Any) -> Any:
        if not isinstance(a, Dual) and not isinstance(b, Dual):
            return plain(a, b)
        like = a if isinstance(a, Dual) else b
        return f(_lift(a, like), _lift(b, like))

    return wrapped


def _chain(f: Callable[[Any], Any], df: Callable[[np.ndarray], np.ndarray]):
    """A unary function f with derivative df, lifted to dual numbers."""
    return lambda a: Dual(f(a.val), df(a.val) * a.grad) if isinstance(a, Dual) else f(a)


def _pow(a: Dual, b: Dual) -> Dual:
    val = a.val**b.val
    grad = b.val * a.val ** (b.val - 1.0) * a.grad
    if np.any(b.grad):  # a variable exponent: d(a^b) also has a^b ln(a) db
        grad = grad + val * np.log(a.val) * b.grad
    return Dual(val, grad)


def _select(take_a: Callable[[np.ndarray, np.ndarray], np.ndarray]):
    def f(a: Dual, b: Dual) -> Dual:
        m = take_a(a.val, b.val)
        return Dual(np.where(m, a.val, b.val), np.where(m, a.grad, b.grad))

    return f


_div = _binary(
    lambda a, b: Dual(a.val / b.val, (a.grad * b.val - a.val * b.grad) / b.val**2), np.divide
)
_ln = _chain(np.log, lambda v: 1.0 / v)

#: The function table of :func:`stlc.core.eval_expr` for dual numbers.
DUAL_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "+": _binary(lambda a, b: Dual(a.val + b.val, a.grad + b.grad), np.add),
    "-": _binary(lambda a, b: Dual(a.val - b.val, a.grad - b.grad), np.subtract),
    "*": _binary(lambda a, b: Dual(a.val * b.val, a.grad * b.val + b.grad * a.val), np.multiply),
    "/": _div,
    "^": _binary(_pow, np.power),
    "pow": _binary(_pow, np.power),
    "neg": lambda a: Dual(-a.val, -a.grad) if isinstance(a, Dual) else -a,
    "abs": _chain(np.abs, np.sign),
    "sqrt": _chain(np.sqrt, lambda v: 0.5 / np.sqrt(v)),
    "exp": _chain(np.exp, np.exp),
    "ln": _ln,
    "log": lambda a, b: _div(_ln(a), _ln(b)),
    "sin": _chain(np.sin, np.cos),
    "cos": _chain(np.cos, lambda v: -np.sin(v)),
    "tan": _chain(np.tan, lambda v: 1.0 / np.cos(v) ** 2),
    "tanh": _chain(np.tanh, lambda v: 1.0 - np.tanh(v) ** 2),
    "min": _binary(_select(lambda a, b: a <= b), np.minimum),
    "max": _binary(_select(lambda a, b: a >= b), np.maximum),
}


def linearize(
    expr: Expr, at: Mapping[str, np.ndarray], names: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``c`` (len(names), T) and constant ``c0`` (T,) of the expansion of ``expr``
    around ``at`` (a value array (T,) per name), so that ``e(s) ~= c @ s + c0``."""
    n = len(names)
    length = len(next(iter(at.values())))
    env = {}
    for i, name in enumerate(names):
        grad = np.zeros((n, length))
        grad[i] = 1.0
        env[name] = Dual(np.asarray(at[name], dtype=float), grad)
    with np.errstate(all="ignore"):
        out = eval_expr(expr, env, DUAL_FUNCTIONS)
        if not isinstance(out, Dual):  # a constant expression
            return np.zeros((n, length)), np.full(length, float(out))
        point = np.stack([env[name].val for name in names]) if n else np.zeros((0, length))
        c0 = out.val - np.sum(out.grad * point, axis=0)
    return out.grad, c0
