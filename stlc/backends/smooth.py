"""The smooth backend: robustness as a CasADi expression, and trajectory planning with IPOPT.

``compile_smooth(formula, signals)`` replaces every min and max of the robustness semantics
(:mod:`stlc.robustness`, the same recursion as the monitor) by a smooth operator. For values
a_1..a_m and a sharpness k > 0 (locomotion.md section 4)::

    max~(a) = (1/k) ln sum_i exp(k a_i)                     max <= max~ <= max + ln(m)/k
    min~(a) = -(1/k) ln sum_i exp(-k a_i)                   min - ln(m)/k <= min~ <= min
    maxB(a) = sum_i a_i exp(k a_i) / sum_i exp(k a_i)       min <= maxB <= max

- ``method="lse"`` (Pant, Abbas, Mangharam 2017) uses min~ and max~. Each min/max of the
  semantics is ONE flat smooth operator over all its operands (``always[a,b]`` at t is one
  min~ over the window; ``p until[a,b] q`` one max~ over t' of one min~ over {q(t'), p on
  [t, t')}), and min/max are 1-Lipschitz, so |rho~ - rho| <= the sum of ln(m)/k over the
  nested operators (along the worst path; ``iff`` adds both operands' errors).
- ``method="sound"`` (Gilpin, Kurtz, Lin 2021) uses min~ and maxB. Both lie below the exact
  operator, so after the formula is put in negation normal form rho~ <= rho: rho~ >= 0
  implies satisfaction. The formula is rewritten to negation normal form first
  (:func:`stlc.core.negation_normal_form`); ``iff`` and negated ``until`` are refused.

``true``, ``false`` and empty windows are +/-inf: they are dropped from a smooth min/max
(the identity) or make it +/-inf (absorbing), the limit of the smooth operator; infinities are
never exponentiated. Predicates may be nonlinear. ``==`` and ``!=`` use the smooth operator
on {d, -d}, and so do ``abs``, ``min`` and ``max`` inside a predicate (a square written as
``abs(x - c) <= r`` would otherwise put a kink at the optimum, where IPOPT stalls). Under
``"sound"`` these are directed by the predicate's monotonicity in them (an under-approximation
where the margin increases in the function, an over-approximation where it decreases, the
exact function where the direction is unknown, e.g. inside ``abs`` or a product of signals).

Every smooth operator is evaluated through its exact aggregate (shift m = the largest value,
s = sum exp(k (a - m)), and for maxB n = sum a exp(k (a - m))), which is overflow-free for any
k and combines exactly over a union of sets. A window is then the union of a block suffix and
a block prefix (van Herk / Gil-Werman), so ``always``/``eventually`` cost O(T) expression
nodes whatever their window length; ``until`` costs O(T * window) (the flat form has that many
terms). The shift is not smooth, but the aggregate's value does not depend on it, so the
derivatives of every order are those of the smooth operator.

Planning (``plan(..., backend="smooth")``, :class:`SmoothPlanner`): see its docstring.
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from stlc.core import (
    NEGATED_COMPARISON,
    Apply,
    Expr,
    Node,
    Num,
    Pred,
    Signal,
    formula_signals,
    signals_needed,
)
from stlc.core import negation_normal_form as nnf
from stlc.errors import DataError
from stlc.formula import Formula
from stlc.robustness import evaluate

INF = math.inf

#: The smooth semantics offered, see the module docstring.
METHODS = ("lse", "sound")

#: Windows of up to this many samples are aggregated directly (fewer nodes than the block
#: decomposition, which costs about three combinations per output).
DIRECT_WINDOW = 8

#: Per-predicate scaling as accepted by :func:`compile_smooth`.
Scale = float | Mapping[Pred, Any] | Callable[[Pred], Any] | ca.SX | ca.MX | None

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


# ------------------------------------------------------------------------ smooth operators

#: Stands for an infinity inside vector expressions, which never hold one: the identity of
#: a smooth max is -PAD (after orientation), whose weight exp(k (-PAD - m)) is exactly 0.
#: Entries that are truly +/-inf are tracked beside the expressions (a status per entry:
#: +1 for +inf, -1 for -inf, 0 for a value) and put back as floats in the results.
PAD = 1e30


def _status(items: list[Any]) -> np.ndarray:
    return np.array([(1 if x > 0 else -1) if isinstance(x, float) and math.isinf(x) else 0
                     for x in items], dtype=np.int8)  # fmt: skip


def _items(values: Any, status: np.ndarray) -> list[Any]:
    """A list of values at each time: SX scalars, +/-inf floats where the status says so."""
    parts = ca.vertsplit(values) if status.size > 1 else [values]
    return [float(s) * INF if s else x for x, s in zip(parts, status.tolist(), strict=True)]


class _SmoothMax:
    """One smooth extremum (``sign = +1``: max, ``-1``: min), on vectors of values.

    Values are oriented (times ``sign``) so that every operator is a max. An aggregate of a
    set of oriented values is ``(m, s, n)`` with m the largest, s = sum exp(k (a - m)) and,
    for the Boltzmann mean, n = sum a exp(k (a - m)); aggregates of disjoint sets combine
    exactly, and all of it works elementwise on SX vectors.
    """

    def __init__(self, k: Any, sign: int, boltzmann: bool, lifter: Lifter | None = None) -> None:
        self.k = k
        self.sign = sign
        self.boltzmann = boltzmann
        self.lifter = None if boltzmann else lifter  # only log-sum-exp operators are lifted
        self.absorbing = sign  # the status that decides the extremum: +inf for a max
        self.identity = -sign  # the status that drops out: -inf for a max

    # ------------------------------------------------------------- aggregates
    def leaf(self, a: Any) -> tuple[Any, Any, Any]:
        return (a, 1.0, a if self.boltzmann else None)

    def combine(self, x: Any, y: Any) -> tuple[Any, Any, Any]:
        if x is None or y is None:  # the empty set
            return y if x is None else x
        (m1, s1, n1), (m2, s2, n2) = x, y
        m = ca.fmax(m1, m2)
        e1, e2 = ca.exp(self.k * (m1 - m)), ca.exp(self.k * (m2 - m))
        n = n1 * e1 + n2 * e2 if self.boltzmann else None
        return (m, s1 * e1 + s2 * e2, n)

    def value(self, agg: tuple[Any, Any, Any]) -> Any:
        """The smooth extremum of an aggregate, back in value space."""
        m, s, n = agg
        r = n / s if self.boltzmann else m + ca.log(s) / self.k
        return r if self.sign > 0 else -r

    def _oriented(self, v: Any, status: np.ndarray) -> Any:
        """v oriented, with -PAD wherever the status is not a value."""
        bad = np.flatnonzero(status)
        if bad.size:
            index = np.arange(status.size)
            index[bad] = status.size
            v = ca.vertcat(v, 0.0)[index.tolist()] - ca.DM(np.where(status, self.sign * PAD, 0))
        return v if self.sign > 0 else -v

    def _reduce(self, v: Any) -> Any:
        """The smooth extremum of all entries of an oriented vector, in value space."""
        m = ca.mmax(v)
        e = ca.exp(self.k * (v - m))
        return self.value((m, ca.sum1(e), ca.dot(v, e) if self.boltzmann else None))

    # -------------------------------------------------------------- operators
    def across(self, cols: list[tuple[Any, np.ndarray]]) -> tuple[Any, np.ndarray]:
        """The extremum across columns (value vector, status) at each row."""
        st = np.stack([s for _, s in cols])
        status = np.where((st == self.absorbing).any(0), self.absorbing,
                          np.where((st == self.identity).all(0), self.identity, 0))
        agg = None
        for v, s in cols:
            agg = self.combine(agg, self.leaf(self._oriented(v, s)))
        return self.value(agg), status.astype(np.int8)

    def rows(self, columns: list[list[Any]]) -> list[Any]:
        """The extremum across lists of values (one per operand) at each time."""
        if len(columns) == 1:
            return list(columns[0])
        return _items(*self.across([(_column(c), _status(c)) for c in columns]))

    def spans(self, items: list[Any], spans: list[tuple[int, int]]) -> list[Any]:
        """The extremum of ``items[s..f]`` for each (s, f) in ``spans`` (s > f: empty).

        The spans are windows of one length, cut at the end of ``items``. One span is a
        single reduction; short windows are aggregated directly, column j holding the j-th
        item of every window; longer ones in blocks of the window length w (van Herk /
        Gil-Werman): a window is a block suffix, a block prefix, or the union of a suffix
        and the next block's prefix, so the cost is O(len(items)) whatever w.
        """
        n = len(items)
        st_items = _status(items)
        ext = np.concatenate([st_items, [self.identity]])  # index n: past the end
        col = _column(items)
        v = ca.vertcat(self._oriented(col, st_items), -PAD)
        # Static status of each window: decided by an absorbing entry, empty if no value.
        s_idx = np.array([s for s, _ in spans])
        f_idx = np.array([f for _, f in spans])
        count = {c: np.concatenate([[0], np.cumsum(ext[:n] == c)]) for c in (0, self.absorbing)}
        lo, hi = np.minimum(s_idx, n), np.clip(f_idx + 1, 0, n)
        has = {c: np.where(hi > lo, count[c][hi] - count[c][np.minimum(lo, hi)], 0)
               for c in count}  # fmt: skip
        status = np.where(has[self.absorbing] > 0, self.absorbing,
                          np.where(has[0] > 0, 0, self.identity)).astype(np.int8)
        w = int(max(f_idx - s_idx + 1, default=0))
        if len(spans) == 1:
            s, f = spans[0]
            if status[0] != 0:
                value = ca.SX(0.0)
            elif self.lifter is not None and f - s + 1 >= self.lifter.min_terms:
                value = self.lifter.lift(self, v[s : f + 1])
            else:
                value = self._reduce(v[s : f + 1])
            return _items(value, status)
        if w <= DIRECT_WINDOW:
            agg = None
            for j in range(w):
                index = np.where(s_idx + j <= f_idx, s_idx + j, n)
                agg = self.combine(agg, self.leaf(v[index.tolist()]))
            return _items(self.value(agg), status)
        blocks = -(-n // w)
        padded = ca.vertcat(v[:n], ca.DM.ones(blocks * w - n) * -PAD)
        rows_ = [ca.reshape(padded, w, blocks)[r, :] for r in range(w)]
        pre, suf = [None] * w, [None] * w
        for r in range(w):
            pre[r] = self.combine(pre[r - 1] if r else None, self.leaf(rows_[r]))
            back = w - 1 - r
            suf[back] = self.combine(self.leaf(rows_[back]), suf[back + 1] if r else None)

        def flat(aggs: list[Any], part: int, empty: float) -> Any:
            rows = [ca.DM.ones(1, blocks) * a[part] if isinstance(a[part], float) else a[part]
                    for a in aggs]  # fmt: skip
            return ca.vertcat(ca.vec(ca.vertcat(*rows)), empty)

        parts = (0, 1, 2) if self.boltzmann else (0, 1)
        empty = {0: -PAD, 1: 0.0, 2: 0.0}  # the aggregate of the empty set (index blocks * w)
        pre_flat = [flat(pre, p, empty[p]) for p in parts]
        suf_flat = [flat(suf, p, empty[p]) for p in parts]
        none = blocks * w
        same = s_idx // w == f_idx // w
        suffix_only = same & ((f_idx == n - 1) | (f_idx % w == w - 1))
        s_pick = np.where(same & ~suffix_only, none, s_idx)  # same block, aligned: a prefix
        f_pick = np.where(suffix_only, none, f_idx)
        # Windows decided by their status take any finite aggregate (the result is unused).
        s_pick, f_pick = np.where(status == 0, s_pick, 0), np.where(status == 0, f_pick, none)
        a = [x[s_pick.tolist()] for x in suf_flat]
        b = [x[f_pick.tolist()] for x in pre_flat]
        if not self.boltzmann:
            a.append(None)
            b.append(None)
        agg = self.combine(tuple(a), tuple(b))
        return _items(self.value(agg), status)

    def pair(self, a: Any, b: Any) -> Any:
        """The smooth extremum of a and b, elementwise (SX vectors or numbers)."""
        a, b = (a, b) if self.sign > 0 else (-a, -b)
        return self.value(self.combine(self.leaf(a), self.leaf(b)))


def _column(items: list[Any]) -> Any:
    """The items as an SX column (infinities as 0: their status tells)."""
    return ca.SX(ca.vertcat(*[0.0 if _infinite(x) else x for x in items]))


def _infinite(x: Any) -> bool:
    return isinstance(x, float) and math.isinf(x)


#: Above this exponent a lifted constraint continues exp linearly (see _capped_exp).
EXPONENT_CAP = 10.0


def _capped_exp(z: ca.SX) -> ca.SX:
    """exp(z) up to EXPONENT_CAP, then its tangent line there (C1, increasing).

    Feasible points of a lifted constraint have every exponent <= 0; trial points far from
    them (a solver's long step in r) keep finite values and derivatives of moderate size
    (plain exp overflowed there; a cap at 50 left 1e21-sized Jacobian entries, and IPOPT met
    25 NaN trial points in 8 pushed ROM episodes, against 1 with this form)."""
    top = math.exp(EXPONENT_CAP)
    return ca.if_else(z <= EXPONENT_CAP, ca.exp(ca.fmin(z, EXPONENT_CAP)),
                      top * (1.0 + z - EXPONENT_CAP))  # fmt: skip


class Lifter:
    """Lifting of long log-sum-exp reductions (:func:`compile_smooth_lifted`).

    The Hessian of max~(a_1..a_m) is dense in the variables of all m operands (its rank-one
    part), so a max~ over a whole horizon makes the KKT matrix of an NLP dense in all knots.
    Lifted, the reduction becomes a variable r with the equality constraint
    ``sum_i exp(k (a_i - r)) - 1 = 0`` (oriented values; r = max~(a) exactly), whose Hessian
    has one block per operand: sparse. ``values`` holds each r as the smooth expression of
    the signals (earlier lifted variables substituted), to start a solver consistently.
    """

    def __init__(self, min_terms: int) -> None:
        self.min_terms = min_terms
        self.variables: list[ca.SX] = []
        self.constraints: list[ca.SX] = []
        self.values: list[ca.SX] = []

    def lift(self, op: _SmoothMax, v: ca.SX) -> ca.SX:
        """The lifted smooth extremum of the oriented vector ``v``, in value space."""
        exact = op.sign * op._reduce(v)  # oriented, in terms of earlier lifted variables
        if self.variables:
            exact = ca.substitute(exact, ca.vertcat(*self.variables), ca.vertcat(*self.values))
        r = ca.SX.sym(f"lift_{len(self.variables)}")
        self.variables.append(r)
        self.constraints.append(ca.sum1(_capped_exp(op.k * (v - r))) - 1.0)
        self.values.append(exact)
        return r if op.sign > 0 else -r


# ----------------------------------------------------------------------------- the algebra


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
        self.min = _SmoothMax(k, -1, boltzmann=False, lifter=lifter)
        self.max = _SmoothMax(k, +1, boltzmann=method == "sound", lifter=lifter)
        self.lse_max = _SmoothMax(k, +1, boltzmann=False)
        self.boltzmann_min = _SmoothMax(k, -1, boltzmann=True)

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
        ls, rs = _status(left), _status(right)
        lv, rv = _column(left), _column(right)
        d = self.min.pair(lv - rv, rv - lv)
        # Both sides equally (un)satisfied: 0, as in the monitor; one side infinite: -inf.
        same = (ls != 0) & (ls == rs)
        status = np.where(same, 0, np.where((ls != 0) | (rs != 0), -1, 0)).astype(np.int8)
        out = _items(d, status)
        return [0.0 if eq else x for x, eq in zip(out, same.tolist(), strict=True)]

    def _spans(self, a: int, b: int | None, lo: int, hi: int) -> list[tuple[int, int]]:
        """Child indices (the child starts at lo + a) of the window of each t = lo..hi."""
        last = self.length - 1
        return [(t - lo, (last if b is None else min(t + b, last)) - lo - a)
                for t in range(lo, hi + 1)]  # fmt: skip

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
        ps, qs = _status(p), _status(q)
        last_j = nc - 1 if b is None else b
        pad = ca.DM.ones(last_j + 1) * -PAD
        pv = ca.vertcat(mn._oriented(_column(p), ps), pad)
        qv = ca.vertcat(mn._oriented(_column(q), qs), pad)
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
        return _items(*mx.across(terms))


# ------------------------------------------------------------------------ compile_smooth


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


def _positive(value: Any, what: str, inputs: _Inputs) -> Any:
    """A positive number, or a CasADi scalar (taken on trust)."""
    sym = inputs(value, what)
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
            cache[p] = _positive(lookup(p), f"scale of predicate '{p}'", inputs)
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


def _compile(formula: Formula | Node, signals: Mapping[str, Any], dt: float, method: str,
             k: Any, scale: Scale, lifter: Lifter | None) -> Any:  # fmt: skip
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
    alg = SmoothAlgebra(env, length, _positive(k, "k", inputs), method, _scaler(scale, inputs),
                        lifter)  # fmt: skip
    rho = evaluate(node, alg, 0, 0, dt)[0]
    # lifted variables are symbols even where no signal is (a formula of constants)
    return ca.SX(rho) if lifter is not None else inputs.result(rho)


# ------------------------------------------------------------------------------ planning

#: Options of ``plan(..., backend="smooth")`` with their defaults.
OPTIONS: dict[str, Any] = {
    "method": "lse",      # smooth semantics, see METHODS
    "k": 10.0,            # sharpness of the smooth operators
    "scale": None,        # per-predicate units, see compile_smooth
    "rho_weight": 1.0,    # objective cost - rho_weight * rho~; 0 with rho_min: a constraint only
    "guess": None,        # initial guess: {"x": (T+1, n), "u": (T+1, m)} (either), or a Plan
    "continuation": "auto",  # k values solved first, each warm-starting the next (see solve)
    "max_iter": 3000,     # IPOPT's iteration limit
    "ipopt": {},          # further IPOPT options, e.g. {"hessian_approximation": "limited-memory"}
}  # fmt: skip

#: The k of the first stage of the default continuation (from the zero-input guess).
CONTINUATION_K = 1.0

#: IPOPT return statuses that stop at a limit: a feasible last iterate is kept as "feasible".
_LIMITS = {
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
}

#: Largest constraint violation of a point taken as feasible (IPOPT's constr_viol_tol).
FEASIBILITY_TOL = 1e-4


def _plan_status(ipopt_status: str, feasible: bool) -> str:
    if ipopt_status == "Solve_Succeeded":
        return "optimal"
    if ipopt_status in ("Solved_To_Acceptable_Level", "Feasible_Point_Found"):
        return "feasible"
    if ipopt_status in _LIMITS:
        return "feasible" if feasible else _LIMITS[ipopt_status]
    if ipopt_status == "Infeasible_Problem_Detected":
        return "infeasible"
    return "feasible" if feasible and ipopt_status == "Search_Direction_Becomes_Too_Small" else (
        "error")


def _bounds(bounds: tuple[np.ndarray, np.ndarray] | None, size: int, rows: int):
    """The system's (lo, hi) per component as arrays (rows, size); None: unbounded."""
    lo, hi = (np.full(size, -INF), np.full(size, INF)) if bounds is None else bounds
    return np.tile(lo, (rows, 1)), np.tile(hi, (rows, 1))


def _options(options: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise DataError(f"unknown option(s) {', '.join(unknown)} for the smooth backend; "
                        f"valid: {', '.join(OPTIONS)}")
    return {**OPTIONS, **options}


def _vec(a: np.ndarray) -> np.ndarray:
    """Column-major flattening, as casadi.vec."""
    return np.asarray(a, dtype=float).reshape(-1, order="F")


class SmoothPlanner:
    """IPOPT on smooth robustness, built once and re-solved without rebuilding.

    Solves, over x (T+1, n) and u (T+1, m) ::

        minimise    cost(x, u) - rho_weight * rho~(phi, y)
        subject to  x_0 = x0,  x_{k+1} = A x_k + B u_k  (or f(x_k, u_k)),  k = 0..T-1
                    y_k = C x_k + D u_k  (or g(x_k, u_k)),  k = 0..T
                    state and input bounds,  rho~ >= rho_min (if given)

    (the paper's form, eq. 4: robustness in the objective allows minimally violating plans;
    ``rho_weight=0`` with ``rho_min`` keeps it as a constraint only). An l1 cost is written
    with slack variables s >= |u| so that the problem stays smooth. x0 and k are parameters
    of the NLP: :meth:`solve` with a new x0 (or k) and a warm start (e.g. the previous plan
    shifted) reuses the expression, its derivatives and the IPOPT instance.
    """

    def __init__(self, problem: Any) -> None:
        from stlc.synth import LinearSystem, NonlinearSystem

        self.problem = problem
        self.opts = opts = _options(problem.options)
        if problem.solver not in (None, "ipopt"):
            raise DataError(f"the smooth backend solves with IPOPT, not {problem.solver!r}")
        system = problem.system
        if not isinstance(system, LinearSystem | NonlinearSystem):
            raise DataError(f"the smooth backend needs a LinearSystem or NonlinearSystem, got "
                            f"{type(system).__name__}")
        start = time.perf_counter()
        steps, n, m = problem.horizon, system.n_states, system.n_inputs
        rows = steps + 1
        self.X, self.U = ca.SX.sym("x", rows, n), ca.SX.sym("u", rows, m)
        x0, k = ca.SX.sym("x0", n), ca.SX.sym("k")
        self.k = _positive(opts["k"], "k", _Inputs())
        x_next, y = self._model(self.X, self.U)
        t = time.perf_counter()
        rho = compile_smooth(
            problem.formula, {name: y[:, i] for i, name in enumerate(problem.outputs)},
            dt=problem.dt, method=opts["method"], k=k, scale=opts["scale"],
        )  # fmt: skip
        self.compile_time = time.perf_counter() - t
        self.rho_constant = float(rho) if rho.is_constant() else None
        cost, slacks, slack_g = self._cost(problem.cost)
        w = ca.vertcat(ca.vec(self.X), ca.vec(self.U), *[ca.vec(s) for s in slacks])
        g = [self.X[0, :].T - x0, ca.vec(self.X[1:, :] - x_next), *slack_g]
        lbg = [np.zeros(n + steps * n), np.zeros(sum(e.numel() for e in slack_g))]
        ubg = [np.zeros(n + steps * n), np.full(sum(e.numel() for e in slack_g), INF)]
        objective = cost
        if self.rho_constant is None:
            objective = objective - opts["rho_weight"] * rho
            if problem.rho_min is not None:
                g.append(rho)
                lbg.append(np.array([float(problem.rho_min)]))
                ubg.append(np.array([INF]))
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        xlo, xhi = _bounds(system.x_bounds, n, rows)
        ulo, uhi = _bounds(system.u_bounds, m, rows)
        self.u_bounds = (ulo, uhi)
        n_slack = sum(s.numel() for s in slacks)
        self.lbx = np.concatenate([_vec(xlo), _vec(ulo), np.zeros(n_slack)])
        self.ubx = np.concatenate([_vec(xhi), _vec(uhi), np.full(n_slack, INF)])
        ipopt = {"print_level": 0, "sb": "yes", "max_iter": int(opts["max_iter"])}
        if problem.time_limit is not None:
            ipopt["max_wall_time"] = float(problem.time_limit)
        ipopt.update(opts["ipopt"])
        g_all = ca.vertcat(*g)
        nlp = {"x": w, "p": ca.vertcat(x0, k), "f": objective, "g": g_all}
        try:
            self.solver = ca.nlpsol("plan", "ipopt", nlp, {
                "print_time": False, "error_on_fail": False, "show_eval_warnings": False,
                **{f"ipopt.{key}": value for key, value in ipopt.items()},
            })  # fmt: skip
        except RuntimeError as err:
            raise DataError(f"cannot build the IPOPT problem: {err}") from None
        self.outputs = ca.Function("outputs", [w, ca.vertcat(x0, k)],
                                   [self.X, self.U, y, rho, g_all])  # fmt: skip
        self.sizes = {"variables": w.numel(), "constraints": g_all.numel(),
                      "rho_nodes": ca.n_nodes(rho)}  # fmt: skip
        self.build_time = time.perf_counter() - start

    # ------------------------------------------------------------------ the model
    def _model(self, X: ca.SX, U: ca.SX) -> tuple[ca.SX, ca.SX]:
        """x_{k+1} for k = 0..T-1 and y_k for k = 0..T, as SX matrices (rows = time)."""
        system = self.problem.system
        steps = X.shape[0] - 1
        if hasattr(system, "A"):
            x_next = ca.mtimes(X[:-1, :], system.A.T) + ca.mtimes(U[:-1, :], system.B.T)
            return x_next, ca.mtimes(X, system.C.T) + ca.mtimes(U, system.D.T)
        x_next = system.f.map(steps)(X[:-1, :].T, U[:-1, :].T).T if steps else X[:0, :]
        return x_next, system.g.map(steps + 1)(X.T, U.T).T

    def _cost(self, cost: Any) -> tuple[Any, list[ca.SX], list[ca.SX]]:
        """The cost, slack variables and their constraints (s - v >= 0, s + v >= 0)."""
        if cost is None:
            return 0, [], []
        terms = [(cost.weight, self.U), (cost.state_weight, self.X)]
        if cost.norm == "quadratic":
            return sum(wt * ca.sumsqr(v) for wt, v in terms if wt), [], []
        if cost.norm != "l1":
            raise DataError(f"unknown cost norm {cost.norm!r}; choose 'l1' or 'quadratic'")
        total, slacks, g = 0, [], []
        for i, (wt, v) in enumerate(terms):
            if wt:
                s = ca.SX.sym(f"s{i}", *v.shape)
                total += wt * ca.sum1(ca.vec(s))
                slacks.append(s)
                g += [ca.vec(s - v), ca.vec(s + v)]
        return total, slacks, g

    def _rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        system = self.problem.system
        x = np.empty((u.shape[0], x0.size))
        x[0] = x0
        for i in range(u.shape[0] - 1):
            if hasattr(system, "A"):
                x[i + 1] = system.A @ x[i] + system.B @ u[i]
            else:
                x[i + 1] = np.asarray(system.f(x[i], u[i])).reshape(-1)
        return x

    def _guess(self, x0: np.ndarray, guess: Any) -> tuple[np.ndarray, np.ndarray, Any]:
        """Initial states and inputs, and the multipliers of a previous plan if given.

        The default guess is the zero input (clipped into the input bounds) and the states it
        gives from x0.
        """
        rows = self.problem.horizon + 1
        n, m = self.X.shape[1], self.U.shape[1]
        lam = None
        if guess is not None and hasattr(guess, "status"):  # a Plan
            lam = guess.info.get("multipliers")
            guess = {"x": guess.x, "u": guess.u} if guess.x is not None else None
        guess = {} if guess is None else dict(guess)
        unknown = sorted(set(guess) - {"x", "u"})
        if unknown:
            raise DataError(f"initial guess: unknown key(s) {', '.join(unknown)}; give x, u")
        for key, shape in {"x": (rows, n), "u": (rows, m)}.items():
            if guess.get(key) is None:
                continue
            arr = np.asarray(guess[key], dtype=float)
            if arr.shape == (rows,) and shape[1] == 1:
                arr = arr[:, None]
            if arr.shape != shape:
                raise DataError(f"initial guess {key} has shape {arr.shape}, expected {shape}")
            guess[key] = arr
        u = guess.get("u")
        if u is None:
            u = np.clip(np.zeros((rows, m)), *self.u_bounds)
        x = guess.get("x")
        if x is None:
            x = self._rollout(x0, u)
        return x, u, lam

    # ------------------------------------------------------------------ solving
    def solve(self, x0: Any = None, guess: Any = None, k: float | None = None) -> Any:
        """Solve from ``x0`` (default: the problem's) and ``guess`` (default: the ``guess``
        option, else the zero input) with sharpness ``k`` (default: the ``k`` option).

        Continuation: the NLP is first solved at the smaller k of the ``continuation`` option,
        each stage warm-starting the next; at small k the smooth operators average more and
        IPOPT finds the basin of a good plan that a sharp k can hide (a local optimum).
        ``"auto"`` is one stage at CONTINUATION_K from the default guess and none when a guess
        is given (a warm start is already in its basin); ``()`` turns it off. Returns a
        :class:`~stlc.synth.Plan` checked by the monitor; ``info["stages"]`` lists each stage.
        """
        from stlc.synth import Plan, check

        problem = self.problem
        x0 = problem.x0 if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != problem.x0.shape:
            raise DataError(f"x0 has {x0.size} entries, the system has {problem.x0.size} "
                            "states")
        k = self.k if k is None else _positive(k, "k", _Inputs())
        guess = self.opts["guess"] if guess is None else guess
        stages = self.opts["continuation"]
        if stages == "auto":
            stages = (CONTINUATION_K,) if guess is None else ()
        stages = [_positive(s, "continuation k", _Inputs()) for s in stages]
        stages = [s for s in stages if s < k] + [k]
        x_guess, u_guess, lam = self._guess(x0, guess)
        base = {"backend": "smooth", "solver": "ipopt", "build_time": self.build_time,
                "sizes": dict(self.sizes)}  # fmt: skip
        info: dict[str, Any] = {"method": self.opts["method"], "k": k,
                                "compile_time": self.compile_time}  # fmt: skip
        rho_min = problem.rho_min
        if self.rho_constant is not None and rho_min is not None and self.rho_constant < rho_min:
            return Plan(status="infeasible", rho=self.rho_constant, info=info, **base,
                        message=f"the formula's robustness is the constant {self.rho_constant}"
                        f" < rho_min = {rho_min}")  # fmt: skip
        w0 = [_vec(x_guess), _vec(u_guess)]
        if problem.cost is not None and problem.cost.norm == "l1":
            w0 += [_vec(np.abs(v)) for wt, v in ((problem.cost.weight, u_guess),
                                                 (problem.cost.state_weight, x_guess)) if wt]
        first = {"x0": np.concatenate(w0)}
        if lam is not None and lam[0].size == self.lbx.size and lam[1].size == self.lbg.size:
            first["lam_x0"], first["lam_g0"] = lam
        start, start_args, runs = time.perf_counter(), first, []
        for stage_k in stages:
            run = self._run(np.concatenate([x0, [stage_k]]), start_args)
            runs.append(run)
            if run["status"] in ("optimal", "feasible"):  # warm-start the next stage
                start_args = {"x0": run["w"], "lam_x0": run["lam"][0], "lam_g0": run["lam"][1]}
        solve_time = time.perf_counter() - start
        run = runs[-1]
        info.update({
            "ipopt_status": run["ipopt_status"], "iterations": sum(r["iterations"] for r in runs),
            "objective": run["objective"], "constraint_violation": run["violation"],
            "multipliers": run["lam"],
            "stages": [{"k": s, "status": r["status"], "iterations": r["iterations"]}
                       for s, r in zip(stages, runs, strict=True)],
        })  # fmt: skip
        if run["status"] not in ("optimal", "feasible"):
            if run["x"] is not None:
                info["last_iterate"] = {"x": run["x"], "u": run["u"]}
            return Plan(status=run["status"], message=run["message"], info=info,
                        solve_time=solve_time, **base)  # fmt: skip
        result = Plan(status=run["status"], message=run["message"], x=run["x"], u=run["u"],
                      y=run["y"], rho=run["rho"], solve_time=solve_time, info=info, **base)
        return check(result, problem)

    def _run(self, p: np.ndarray, start: dict[str, Any]) -> dict[str, Any]:
        """One IPOPT solve with parameters p = (x0, k) from a start point."""
        args = {"p": p, "lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": self.ubg,
                **start}  # fmt: skip
        try:
            sol = self.solver(**args)
        except RuntimeError as err:
            return {"status": "error", "message": f"IPOPT: {err}", "ipopt_status": "exception",
                    "iterations": 0, "objective": float("nan"), "violation": INF,
                    "lam": None, "x": None}  # fmt: skip
        stats = self.solver.stats()
        ipopt_status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", 0))
        w = np.asarray(sol["x"], dtype=float).reshape(-1)
        x, u, y, rho, g = (np.asarray(v, dtype=float) for v in self.outputs(w, p))
        g = g.reshape(-1)
        violation = float(max(
            np.max(self.lbx - w, initial=0.0), np.max(w - self.ubx, initial=0.0),
            np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0),
        ))  # fmt: skip
        if np.isnan(violation) or not np.all(np.isfinite(w)):
            violation = INF
        message = f"IPOPT: {ipopt_status} after {iterations} iterations"
        if ipopt_status == "Invalid_Number_Detected":
            message += (" (NaN or inf in an evaluation: check the system data, bounds and "
                        "initial guess for NaN, and the dynamics for overflow)")
        return {
            "status": _plan_status(ipopt_status, violation <= FEASIBILITY_TOL),
            "message": message, "ipopt_status": ipopt_status, "iterations": iterations,
            "objective": float(sol["f"]), "violation": violation, "w": w,
            "lam": (np.asarray(sol["lam_x"]).reshape(-1), np.asarray(sol["lam_g"]).reshape(-1)),
            "x": x, "u": u, "y": y, "rho": float(rho.item()),
        }  # fmt: skip


def solve(problem: Any) -> Any:
    """The smooth backend's entry point for :func:`stlc.synth.plan`."""
    return SmoothPlanner(problem).solve()


# ------------------------------------------------------------------------ stlc compile

#: Options of :func:`summary` (those of :func:`compile_smooth`).
SUMMARY_OPTIONS = ("method", "k", "repeat")


def summary(formula: Formula, samples: int, dt: float = 1.0, **options: Any) -> dict[str, Any]:
    """Size and timings of rho~ over free signals of ``samples`` samples (the
    ``stlc compile --backend smooth --summary`` report): expression nodes, build time, and
    the time of one evaluation of rho~ and of rho~ with its gradient (best of ``repeat``)."""
    unknown = sorted(set(options) - set(SUMMARY_OPTIONS))
    if unknown:
        raise DataError(f"unknown option(s) for compiling with the smooth backend: "
                        f"{', '.join(unknown)} (known: {', '.join(SUMMARY_OPTIONS)})")
    method, k = options.get("method", OPTIONS["method"]), options.get("k", OPTIONS["k"])
    repeat = int(options.get("repeat", 200))
    signals = {s: ca.SX.sym(s, samples) for s in formula.signals}
    start = time.perf_counter()
    rho = compile_smooth(formula, signals, dt=dt, method=method, k=k)
    build = time.perf_counter() - start
    z = ca.vertcat(*signals.values())
    value = ca.Function("rho", [z], [rho])
    start = time.perf_counter()
    both = ca.Function("rho_grad", [z], [rho, ca.gradient(rho, z)])
    gradient_build = time.perf_counter() - start
    point = np.random.default_rng(0).normal(size=z.numel())

    def best(fn: ca.Function) -> float:
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn(point)
            times.append(time.perf_counter() - t)
        return min(times)

    return {
        "method": method, "k": k, "nodes": ca.n_nodes(rho),
        "gradient instructions": both.n_instructions(),
        "build time [s]": build, "gradient build time [s]": gradient_build,
        "eval rho [s]": best(value), "eval rho+gradient [s]": best(both),
    }  # fmt: skip
