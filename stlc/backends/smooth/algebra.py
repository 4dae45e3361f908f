"""The smooth algebra of the robustness recursion (:func:`stlc.robustness.evaluate`).

Every min and max of the semantics is one smooth operator of :mod:`.operators` over all its
operands; predicates are CasADi expressions of the signals, with ``abs``, ``min`` and ``max``
smoothed (directed by the predicate's monotonicity under ``"sound"``).
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca
import numpy as np

from stlc.backends.smooth.operators import (
    INF,
    PAD,
    Lifter,
    SmoothMax,
    column_of,
    items_of,
    status_of,
)
from stlc.core import Apply, Expr, Num, Pred, Signal

#: Function symbols of predicate expressions for CasADi (the counterpart of NUMPY_FUNCTIONS).
CASADI_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv,
    "^": ca.power, "neg": operator.neg, "abs": ca.fabs, "sqrt": ca.sqrt, "exp": ca.exp,
    "ln": ca.log, "log": lambda a, b: ca.log(a) / ca.log(b), "pow": ca.power,
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "tanh": ca.tanh,
    "min": ca.fmin, "max": ca.fmax,
}  # fmt: skip


#: Functions increasing in every argument: a known direction passes through them.
_INCREASING = frozenset({"+", "min", "max", "sqrt", "exp", "ln", "tanh"})


def _sign(e: Expr) -> int:
    """The sign of a constant factor; 0 (unknown) for anything else."""
    return int(np.sign(e.value)) if isinstance(e, Num) else 0


class SmoothAlgebra:
    """The smooth algebra of the robustness recursion: values are lists (t = lo..hi) of SX
    scalars or float constants (+/-inf for true, false and empty windows)."""

    def __init__(
        self,
        signals: Mapping[str, ca.SX],
        length: int,
        k: Any,
        method: str,
        scale_of: Callable[[Pred], Any],
        lifter: Lifter | None = None,
    ) -> None:
        self.signals = signals
        self.length = length
        self.scale_of = scale_of
        self.method = method
        self.min = SmoothMax(k, -1, boltzmann=False, lifter=lifter)
        self.max = SmoothMax(k, +1, boltzmann=method == "sound", lifter=lifter)
        self.lse_max = SmoothMax(k, +1, boltzmann=False)
        self.boltzmann_min = SmoothMax(k, -1, boltzmann=True)

    def pred(self, node: Pred, lo: int, hi: int) -> list[Any]:
        env = {name: v[lo : hi + 1] for name, v in self.signals.items()}
        # -|d| and |d| are not monotone in d: no direction for what lies inside (polarity 0).
        d = self._expr(node.margin, env, 0 if node.op in ("==", "!=") else 1)
        if node.op == "==":
            d = self.min.pair(d, -d)
        elif node.op == "!=":
            d = self.max.pair(d, -d)
        unit = self.scale_of(node)
        if not (isinstance(unit, float) and unit == 1.0):
            d = d / unit
        n = hi - lo + 1
        if isinstance(d, float | int):
            return [float(d)] * n
        return [d] * n if d.numel() == 1 else ca.vertsplit(d)

    def _expr(self, e: Expr, env: Mapping[str, Any], polarity: int) -> Any:
        """A predicate expression with abs, min and max smoothed.

        ``polarity`` is the sign of d(margin)/d(e) where known (+1, -1), else 0. Under "lse"
        the smooth forms are max~/min~ (abs(a) = max~(a, -a)). Under "sound" they must not
        raise the margin: where it increases in e, an under-approximation (maxB, min~), where
        it decreases, an over-approximation (max~, the Boltzmann min), where the direction is
        unknown the exact function.
        """
        if isinstance(e, Num):
            return e.value
        if isinstance(e, Signal):
            return env[e.name]
        if not isinstance(e, Apply):
            raise TypeError(f"not an expression node: {e!r}")
        fn, args = e.fn, e.args
        if fn in _INCREASING:
            pols = [polarity] * len(args)
        elif fn in ("-", "neg"):
            pols = {"-": [polarity, -polarity], "neg": [-polarity]}[fn]
        elif fn == "*":
            pols = [_sign(other) * polarity for other in reversed(args)]
        elif fn == "/":
            pols = [_sign(args[1]) * polarity, 0]
        else:
            pols = [0] * len(args)
        vals = [self._expr(a, env, p) for a, p in zip(args, pols, strict=True)]
        if fn not in ("abs", "min", "max"):
            return CASADI_FUNCTIONS[fn](*vals)
        if self.method == "lse":
            op = self.min if fn == "min" else self.max
        elif polarity == 0:
            return CASADI_FUNCTIONS[fn](*vals)
        elif fn == "min":
            op = self.min if polarity > 0 else self.boltzmann_min
        else:
            op = self.max if polarity > 0 else self.lse_max
        return op.pair(vals[0], -vals[0]) if fn == "abs" else op.pair(*vals)

    def const(self, value: bool, lo: int, hi: int) -> list[Any]:
        return [INF if value else -INF] * (hi - lo + 1)

    def neg(self, v: list[Any]) -> list[Any]:
        return [-x for x in v]

    def conj(self, vs: list[list[Any]]) -> list[Any]:
        return self.min.rows(vs)

    def disj(self, vs: list[list[Any]]) -> list[Any]:
        return self.max.rows(vs)

    def iff(self, left: list[Any], right: list[Any]) -> list[Any]:
        ls, rs = status_of(left), status_of(right)
        lv, rv = column_of(left), column_of(right)
        d = self.min.pair(lv - rv, rv - lv)
        # Both sides equally (un)satisfied: 0, as in the monitor; one side infinite: -inf.
        same = (ls != 0) & (ls == rs)
        status = np.where(same, 0, np.where((ls != 0) | (rs != 0), -1, 0)).astype(np.int8)
        out = items_of(d, status)
        return [0.0 if eq else x for x, eq in zip(out, same.tolist(), strict=True)]

    def _spans(self, a: int, b: int | None, lo: int, hi: int) -> list[tuple[int, int]]:
        """Child indices (the child starts at lo + a) of the window of each t = lo..hi."""
        last = self.length - 1
        return [
            (t - lo, (last if b is None else min(t + b, last)) - lo - a) for t in range(lo, hi + 1)
        ]

    def window_min(self, v: list[Any], a: int, b: int | None, lo: int, hi: int) -> list[Any]:
        return self.min.spans(v, self._spans(a, b, lo, hi))

    def window_max(self, v: list[Any], a: int, b: int | None, lo: int, hi: int) -> list[Any]:
        return self.max.spans(v, self._spans(a, b, lo, hi))

    def until(
        self, p: list[Any], q: list[Any], a: int, b: int | None, lo: int, hi: int
    ) -> list[Any]:
        """max~ over t' in [t+a, t+b] of min~({q(t')} and p on [t, t')), flat in both.

        Vectorised over t: step j adds p(t + j) to the running min-aggregate of every t and
        forms the term of t' = t + j; the terms are one flat max~ at the end.
        """
        n, nc = hi - lo + 1, len(p)
        mn, mx = self.min, self.max
        ps, qs = status_of(p), status_of(q)
        last_j = nc - 1 if b is None else b
        pad = ca.DM.ones(last_j + 1) * -PAD
        pv = ca.vertcat(mn.oriented(column_of(p), ps), pad)
        qv = ca.vertcat(mn.oriented(column_of(q), qs), pad)
        ps, qs = (np.concatenate([x, np.ones(last_j + 1, np.int8)]) for x in (ps, qs))
        acc = None
        acc_absorbed = np.zeros(n, bool)  # some p(t'') = -inf so far: the term is -inf
        acc_value = np.zeros(n, bool)  # some finite p(t'') so far
        terms = []
        for j in range(last_j + 1):
            pos = np.arange(n) + j
            exists = pos <= nc - 1
            if not exists.any():
                break
            if j >= a:
                term = mn.value(mn.combine(acc, mn.leaf(qv[j : j + n])))
                absorbed = acc_absorbed | (qs[pos] == -1)
                valued = acc_value | (qs[pos] == 0)
                status = np.where(~exists | absorbed, -1, np.where(valued, 0, 1))
                terms.append((term, status.astype(np.int8)))
            acc = mn.combine(acc, mn.leaf(pv[j : j + n]))
            acc_absorbed |= ps[pos] == -1
            acc_value |= ps[pos] == 0
        if not terms:
            return [-INF] * n
        return items_of(*mx.across(terms))
