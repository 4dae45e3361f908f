"""The smooth extrema of the smooth backend, on vectors of CasADi SX values.

:class:`SmoothMax` is one smooth max or min (log-sum-exp or the Boltzmann mean) evaluated
through its exact aggregate, across operands, over windows (van Herk / Gil-Werman blocks) and
pairwise; :class:`Lifter` turns long log-sum-exp reductions into a variable and an equality
constraint (:func:`~stlc.backends.smooth.compile.compile_smooth_lifted`). Values that are
+/-inf (true, false, empty windows) are tracked beside the expressions as a status per entry.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

INF = math.inf

#: Windows of up to this many samples are aggregated directly (fewer nodes than the block
#: decomposition, which costs about three combinations per output).
DIRECT_WINDOW = 8

#: Stands for an infinity inside vector expressions, which never hold one: the identity of
#: a smooth max is -PAD (after orientation), whose weight exp(k (-PAD - m)) is exactly 0.
#: Entries that are truly +/-inf are tracked beside the expressions (a status per entry:
#: +1 for +inf, -1 for -inf, 0 for a value) and put back as floats in the results.
PAD = 1e30


def status_of(items: list[Any]) -> np.ndarray:
    return np.array(
        [(1 if x > 0 else -1) if isinstance(x, float) and math.isinf(x) else 0 for x in items],
        dtype=np.int8,
    )


def items_of(values: Any, status: np.ndarray) -> list[Any]:
    """A list of values at each time: SX scalars, +/-inf floats where the status says so."""
    parts = ca.vertsplit(values) if status.size > 1 else [values]
    return [float(s) * INF if s else x for x, s in zip(parts, status.tolist(), strict=True)]


class SmoothMax:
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

    def oriented(self, v: Any, status: np.ndarray) -> Any:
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
            agg = self.combine(agg, self.leaf(self.oriented(v, s)))
        return self.value(agg), status.astype(np.int8)

    def rows(self, columns: list[list[Any]]) -> list[Any]:
        """The extremum across lists of values (one per operand) at each time."""
        if len(columns) == 1:
            return list(columns[0])
        return items_of(*self.across([(column_of(c), status_of(c)) for c in columns]))

    def spans(self, items: list[Any], spans: list[tuple[int, int]]) -> list[Any]:
        """The extremum of ``items[s..f]`` for each (s, f) in ``spans`` (s > f: empty).

        The spans are windows of one length, cut at the end of ``items``. One span is a
        single reduction; short windows are aggregated directly, column j holding the j-th
        item of every window; longer ones in blocks of the window length w (van Herk /
        Gil-Werman): a window is a block suffix, a block prefix, or the union of a suffix
        and the next block's prefix, so the cost is O(len(items)) whatever w.
        """
        n = len(items)
        st_items = status_of(items)
        ext = np.concatenate([st_items, [self.identity]])  # index n: past the end
        col = column_of(items)
        v = ca.vertcat(self.oriented(col, st_items), -PAD)
        # Static status of each window: decided by an absorbing entry, empty if no value.
        s_idx = np.array([s for s, _ in spans])
        f_idx = np.array([f for _, f in spans])
        count = {c: np.concatenate([[0], np.cumsum(ext[:n] == c)]) for c in (0, self.absorbing)}
        lo, hi = np.minimum(s_idx, n), np.clip(f_idx + 1, 0, n)
        has = {
            c: np.where(hi > lo, count[c][hi] - count[c][np.minimum(lo, hi)], 0) for c in count
        }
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
            return items_of(value, status)
        if w <= DIRECT_WINDOW:
            agg = None
            for j in range(w):
                index = np.where(s_idx + j <= f_idx, s_idx + j, n)
                agg = self.combine(agg, self.leaf(v[index.tolist()]))
            return items_of(self.value(agg), status)
        blocks = -(-n // w)
        padded = ca.vertcat(v[:n], ca.DM.ones(blocks * w - n) * -PAD)
        rows_ = [ca.reshape(padded, w, blocks)[r, :] for r in range(w)]
        pre, suf = [None] * w, [None] * w
        for r in range(w):
            pre[r] = self.combine(pre[r - 1] if r else None, self.leaf(rows_[r]))
            back = w - 1 - r
            suf[back] = self.combine(self.leaf(rows_[back]), suf[back + 1] if r else None)

        def flat(aggs: list[Any], part: int, empty: float) -> Any:
            rows = [
                ca.DM.ones(1, blocks) * a[part] if isinstance(a[part], float) else a[part]
                for a in aggs
            ]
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
        return items_of(self.value(agg), status)

    def pair(self, a: Any, b: Any) -> Any:
        """The smooth extremum of a and b, elementwise (SX vectors or numbers)."""
        a, b = (a, b) if self.sign > 0 else (-a, -b)
        return self.value(self.combine(self.leaf(a), self.leaf(b)))


def column_of(items: list[Any]) -> Any:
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
    return ca.if_else(
        z <= EXPONENT_CAP, ca.exp(ca.fmin(z, EXPONENT_CAP)), top * (1.0 + z - EXPONENT_CAP)
    )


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

    def lift(self, op: SmoothMax, v: ca.SX) -> ca.SX:
        """The lifted smooth extremum of the oriented vector ``v``, in value space."""
        exact = op.sign * op._reduce(v)  # oriented, in terms of earlier lifted variables
        if self.variables:
            exact = ca.substitute(exact, ca.vertcat(*self.variables), ca.vertcat(*self.values))
        r = ca.SX.sym(f"lift_{len(self.variables)}")
        self.variables.append(r)
        self.constraints.append(ca.sum1(_capped_exp(op.k * (v - r))) - 1.0)
        self.values.append(exact)
        return r if op.sign > 0 else -r
