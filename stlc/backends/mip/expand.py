"""Pass 1 of the MIP encoder: the formula expanded into a DAG of instances.

The bound formula is first interned into a node table (structurally equal subformulas share
one id; time bounds become sample windows). :class:`Expansion` then expands it: an *instance*
is a subformula at a sample t in a polarity (+: rho(psi, t), -: -rho(psi, t); negations are
pushed to the predicates) within a scope (the formula, or one side of an ``iff`` operand's
exact value), and is a leaf (:class:`PredLeaf`, :class:`IffLeaf`, :class:`ConstLeaf`), a
conjunction (``MIN``) or a disjunction (``MAX``) of other instances. Static +/-inf values are
folded away, identical instances are shared, and every instance carries interval bounds on its
value (from the signal bounds), from which pass 2 (:mod:`.emit`) derives big-M.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from stlc.backends.linearize import linearize
from stlc.core import (
    Always,
    And,
    Const,
    Eventually,
    Iff,
    Node,
    Not,
    Or,
    Pred,
    Until,
    affine_form,
    signals_of,
    spec_error,
)
from stlc.errors import DataError, NonlinearPredicateError
from stlc.robustness import window

#: Instance kinds, after polarity: a leaf, a conjunction (min), a disjunction (max).
LEAF, MIN, MAX = 0, 1, 2
INF = math.inf
_ORDER_OPS = (">=", ">", "<=", "<")


@dataclass
class Margin:
    """A predicate's margin m(t) = sum_j coef[j][t] s_sig[j](t) + const[t] over the signals
    ``sig`` (positions in the stacked signal vector), with bounds lo[t] <= m(t) <= hi[t].
    Plain lists: the emitter reads them one sample at a time."""

    sig: list[int]
    coef: list[list[float]]
    const: list[float]
    lo: list[float]
    hi: list[float]
    op: str


# ------------------------------------------------------------------------ the node table
@dataclass(frozen=True, slots=True)
class PredNode:
    pred: Pred


@dataclass(frozen=True, slots=True)
class ConstNode:
    value: bool


@dataclass(frozen=True, slots=True)
class NotNode:
    arg: int


@dataclass(frozen=True, slots=True)
class JunctionNode:
    """``and`` (conj) or ``or`` of the child node ids."""

    conj: bool
    args: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class IffNode:
    left: int
    right: int


@dataclass(frozen=True, slots=True)
class WindowNode:
    """``always`` or ``eventually`` over the sample window [t + a, t + b] (b None: the end)."""

    always: bool
    a: int
    b: int | None
    arg: int


@dataclass(frozen=True, slots=True)
class UntilNode:
    a: int
    b: int | None
    left: int
    right: int


class UntilTail(NamedTuple):
    """U_k(s) of the until node ``until`` (the recurrence of the package docstring). A tuple
    (cheap to make and hash: it keys the memo of every tail); node ids are ints, so it never
    equals one."""

    until: int
    k: int


# ------------------------------------------------------------------------------ instances
# Leaf payloads are tuples (one per leaf: cheap to make), told apart by their class.
class PredLeaf(NamedTuple):
    """The margin of predicate node ``node`` at sample ``t``, times ``sign``."""

    node: int
    t: int
    sign: float


class IffLeaf(NamedTuple):
    """``sign * (v_left - v_right)`` of two exact values (indices into Expansion.exact)."""

    left: int
    right: int
    sign: float


class ConstLeaf(NamedTuple):
    value: float


@dataclass(slots=True)
class Instance:
    """A node of the instance DAG: ``data`` is a leaf payload or the child instances."""

    kind: int
    data: Any
    lo: float
    hi: float
    scope: int
    indeg: int = 0


class Exact(NamedTuple):
    """The instances of an exact value v = rho(psi, t) (for iff): "v <= rho(psi)" (``up``) and
    "-v <= rho(not psi)" (``down``)."""

    up: int
    down: int


@dataclass(slots=True)
class Scope:
    """Where a leaf's row bounds from: scope 0 is the formula (``bound`` None: rho itself);
    the others bound an exact value, ``bound`` = (exact index, sign). ``root`` is the scope's
    top instance (its sup bounds big-M)."""

    root: int
    bound: tuple[int, float] | None = None


class Expansion:
    """Pass 1 (see the module docstring): the node table, then the instances on demand
    (:meth:`expand`). Internal to :func:`stlc.backends.mip.compile_mip`."""

    def __init__(
        self,
        node: Node,
        names: list[str],
        length: int,
        dt: float,
        lo: np.ndarray,
        hi: np.ndarray,
        linearize_at: Mapping[str, Any] | None,
    ) -> None:
        self.names = names
        self.pos = {s: i for i, s in enumerate(names)}
        self.T = length
        self.last = length - 1
        self.dt = dt
        self.sig_lo, self.sig_hi = lo, hi  # (n_signals, T)
        self.box_lo, self.box_hi = lo.tolist(), hi.tolist()
        self.linearize_at = linearize_at
        self.nodes: list[Any] = []
        self.ids: dict[Any, int] = {}
        self.margins: dict[int, Margin] = {}
        self.instances: list[Instance] = []
        self.memo: dict[tuple, Any] = {}
        self.exact: list[Exact] = []
        self.exact_memo: dict[tuple, Any] = {}
        self.scopes = [Scope(root=-1)]
        self.root = self._intern(node)

    # ------------------------------------------------------------------ node table
    def _intern(self, node: Node) -> int:
        key: Any
        if isinstance(node, Pred):
            key = PredNode(node)
        elif isinstance(node, Const):
            key = ConstNode(node.value)
        elif isinstance(node, Not):
            key = NotNode(self._intern(node.arg))
        elif isinstance(node, And | Or):
            args = tuple(self._intern(c) for c in node.args)
            key = JunctionNode(isinstance(node, And), args)
        elif isinstance(node, Iff):
            key = IffNode(self._intern(node.left), self._intern(node.right))
        elif isinstance(node, Always | Eventually):
            a, b = window(node, self.dt)
            key = WindowNode(isinstance(node, Always), a, b, self._intern(node.arg))
        elif isinstance(node, Until):
            a, b = window(node, self.dt)
            key = UntilNode(a, b, self._intern(node.left), self._intern(node.right))
        else:
            raise TypeError(f"not a formula node: {node!r}")
        nid = self.ids.get(key)
        if nid is None:
            nid = self.ids[key] = len(self.nodes)
            self.nodes.append(key)
            if isinstance(key, PredNode):
                self.margins[nid] = self._margin(key.pred)
        return nid

    def _margin(self, pred: Pred) -> Margin:
        expr = pred.margin
        used = sorted(signals_of(expr))
        form = affine_form(expr)
        T = self.T
        if form is not None:
            coefs, k = form
            used = [s for s in used if coefs.get(s, 0.0) != 0.0]
            coef = np.array([[coefs[s]] * T for s in used], dtype=float).reshape(len(used), T)
            const = np.full(T, float(k))
        else:
            at = self.linearize_at
            missing = [s for s in used if at is None or s not in at]
            if missing:
                hint = (
                    "give linearize_at={signal: values} to linearise it"
                    if at is None
                    else f"linearize_at has no values for {', '.join(missing)}"
                )
                err = spec_error(
                    f"predicate '{pred}' is not linear in the signals; the MIP backend needs "
                    f"linear predicates ({hint})",
                    pred.span,
                )
                raise NonlinearPredicateError(
                    err.message, err.filename, err.line, err.col, err.source
                )
            point = {s: as_samples(at[s], T, f"linearize_at['{s}']") for s in used}
            coef, const = linearize(expr, point, tuple(used))
            if not (np.all(np.isfinite(coef)) and np.all(np.isfinite(const))):
                raise spec_error(
                    f"the linearisation of predicate '{pred}' at the given values is not "
                    "finite (a derivative is infinite or undefined there)",
                    pred.span,
                )
        sig = [self.pos[s] for s in used]
        lo_s, hi_s = self.sig_lo[sig], self.sig_hi[sig]
        lo = const + np.sum(np.where(coef > 0, coef * lo_s, coef * hi_s), axis=0)
        hi = const + np.sum(np.where(coef > 0, coef * hi_s, coef * lo_s), axis=0)
        return Margin(sig, coef.tolist(), const.tolist(), lo.tolist(), hi.tolist(), pred.op)

    # ------------------------------------------------------------------ instances
    def _new(self, kind: int, data: Any, lo: float, hi: float, scope: int) -> int:
        i = len(self.instances)
        self.instances.append(Instance(kind, data, lo, hi, scope))
        if kind != LEAF:
            for c in data:
                self.instances[c].indeg += 1
        return i

    def _combine(self, kind: int, items: list, scope: int) -> Any:
        """min (kind MIN) or max of instance results, folding the static ones."""
        absorbing = -INF if kind == MIN else INF
        kids: list[int] = []
        seen: set[int] = set()
        for r in items:
            if type(r) is float:
                if r == absorbing:
                    return absorbing
                continue
            if r not in seen:
                seen.add(r)
                kids.append(r)
        if not kids:
            return -absorbing
        if len(kids) == 1:
            return kids[0]
        pick = min if kind == MIN else max
        lo = pick(self.instances[k].lo for k in kids)
        hi = pick(self.instances[k].hi for k in kids)
        if kind == MIN:
            hi = min(hi, self._joint_sup(kids))
        return self._new(kind, kids, lo, hi, scope)

    def _joint_sup(self, kids: list[int]) -> float:
        """A tighter sup of min(kids) where two or more are predicates at one sample.

        Intervals bound each predicate alone (inside a box [7, 8]: px - 7 <= 3); the
        predicates share the signal values, and min(m_i, m_j) <= l m_i + (1 - l) m_j for
        every l in [0, 1], whose sup over the signal box is exact in closed form (for the box:
        l = 1/2 gives the half-width 0.5). The bound is the least over pairs: by LP duality it
        is the exact sup whenever two predicates are active at the optimum (boxes, bands)."""
        groups: dict[int, list[PredLeaf]] = {}
        for k in kids:
            inst = self.instances[k]
            leaf = inst.data
            if inst.kind == LEAF and isinstance(leaf, PredLeaf) and self.margins[leaf.node].sig:
                groups.setdefault(leaf.t, []).append(leaf)
        best = INF
        for t, leaves in groups.items():
            if len(leaves) < 2:
                continue
            sig = sorted({p for leaf in leaves for p in self.margins[leaf.node].sig})
            col = {p: j for j, p in enumerate(sig)}
            lo = [self.box_lo[p][t] for p in sig]
            hi = [self.box_hi[p][t] for p in sig]
            dense = []
            for leaf in leaves:
                m = self.margins[leaf.node]
                a = [0.0] * len(sig)
                for p, c in zip(m.sig, m.coef, strict=True):
                    a[col[p]] = leaf.sign * c[t]
                dense.append((a, leaf.sign * m.const[t]))
            for i in range(len(dense)):
                for j in range(i + 1, len(dense)):
                    best = min(best, pair_sup(*dense[i], *dense[j], lo, hi))
        return best

    def _leaf(self, payload: Any, lo: float, hi: float, scope: int) -> int:
        return self._new(LEAF, payload, lo, hi, scope)

    def expand(self, nid: Any, t: int, pol: int, scope: int) -> Any:
        """The instance (an int) for subformula ``nid`` at ``t`` in polarity ``pol``, or its
        static value +/-inf (a float). ``nid`` is a node id or an :class:`UntilTail`."""
        key = (nid, t, pol, scope)
        r = self.memo.get(key)
        if r is None:
            r = self._expand(nid, t, pol, scope)
            self.memo[key] = r
        return r

    def _expand(self, nid: Any, t: int, pol: int, scope: int) -> Any:
        node = self.nodes[nid] if type(nid) is int else nid
        last = self.last
        conj = MIN if pol > 0 else MAX  # an 'and' in this polarity
        disj = MAX if pol > 0 else MIN
        if isinstance(node, PredNode):
            m = self.margins[nid]
            if m.op in _ORDER_OPS:
                return self._pred_leaf(nid, m, t, float(pol), scope)
            plus = self._pred_leaf(nid, m, t, 1.0, scope)
            minus = self._pred_leaf(nid, m, t, -1.0, scope)
            # ==: -|m| = min(m, -m);  !=: |m| = max(m, -m)
            return self._combine(conj if m.op == "==" else disj, [plus, minus], scope)
        if isinstance(node, ConstNode):
            return pol * (INF if node.value else -INF)
        if isinstance(node, NotNode):
            return self.expand(node.arg, t, -pol, scope)
        if isinstance(node, JunctionNode):
            items = [self.expand(c, t, pol, scope) for c in node.args]
            return self._combine(conj if node.conj else disj, items, scope)
        if isinstance(node, WindowNode):
            lo_t, hi_t = t + node.a, last if node.b is None else min(t + node.b, last)
            if lo_t > hi_t:  # empty window: always +inf, eventually -inf
                return pol * (INF if node.always else -INF)
            items = [self.expand(node.arg, s, pol, scope) for s in range(lo_t, hi_t + 1)]
            return self._combine(conj if node.always else disj, items, scope)
        if isinstance(node, UntilNode):
            start = t + node.a
            if start > last:
                return pol * -INF
            w = last - start if node.b is None else node.b - node.a
            # Warm the tails from the deepest one so that recursion depth stays small.
            for j in range(min(w, last - start), -1, -1):
                self.expand(UntilTail(nid, w - j), start + j, pol, scope)
            items = [self.expand(node.left, s, pol, scope) for s in range(t, start)]
            items.append(self.expand(UntilTail(nid, w), start, pol, scope))
            return self._combine(conj, items, scope)
        if isinstance(node, UntilTail):
            u, k = node.until, node.k
            kc = min(k, last - t)
            if kc != k:
                return self.expand(UntilTail(u, kc), t, pol, scope)
            until = self.nodes[u]
            q = self.expand(until.right, t, pol, scope)
            if k == 0:
                return q
            hold = self.expand(until.left, t, pol, scope)
            rest = self.expand(UntilTail(u, k - 1), t + 1, pol, scope)
            return self._combine(disj, [q, self._combine(conj, [hold, rest], scope)], scope)
        if isinstance(node, IffNode):
            el, er = self._exact(node.left, t), self._exact(node.right, t)
            if type(el) is float or type(er) is float or el == er:
                if el == er:  # equal values (both the same static infinity, or one instance)
                    return self._leaf(ConstLeaf(0.0), 0.0, 0.0, scope)
                return pol * -INF
            (ul, hl), (ur, hr) = self._exact_interval(el), self._exact_interval(er)
            d_lo, d_hi = ul - hr, hl - ur
            plus = self._leaf(IffLeaf(el, er, 1.0), d_lo, d_hi, scope)
            minus = self._leaf(IffLeaf(el, er, -1.0), -d_hi, -d_lo, scope)
            return self._combine(conj, [plus, minus], scope)  # -|d| = min(d, -d)
        raise TypeError(f"unknown node {node!r}")

    def _pred_leaf(self, nid: int, m: Margin, t: int, sign: float, scope: int) -> int:
        lo, hi = (m.lo[t], m.hi[t]) if sign > 0 else (-m.hi[t], -m.lo[t])
        return self._leaf(PredLeaf(nid, t, sign), lo, hi, scope)

    def _exact(self, nid: int, t: int) -> Any:
        """An exact value for rho(nid, t) (an index into :attr:`exact`) or its static value."""
        key = (nid, t)
        e = self.exact_memo.get(key)
        if e is not None:
            return e
        s_up, s_dn = len(self.scopes), len(self.scopes) + 1
        self.scopes += [Scope(root=-1), Scope(root=-1)]
        up = self.expand(nid, t, 1, s_up)
        dn = self.expand(nid, t, -1, s_dn)
        if type(up) is float:
            e = up
        else:
            e = len(self.exact)
            self.exact.append(Exact(up, dn))
            self.scopes[s_up] = Scope(root=up, bound=(e, 1.0))
            self.scopes[s_dn] = Scope(root=dn, bound=(e, -1.0))
            self.instances[up].indeg += 1
            self.instances[dn].indeg += 1
        self.exact_memo[key] = e
        return e

    def _exact_interval(self, e: int) -> tuple[float, float]:
        up = self.instances[self.exact[e].up]
        return up.lo, up.hi


def pair_sup(
    a1: list[float], c1: float, a2: list[float], c2: float, lo: list[float], hi: list[float]
) -> float:
    """min over l in [0, 1] of sup over the box lo <= s <= hi of l m1(s) + (1 - l) m2(s), with
    m(s) = a @ s + c. The sup is convex piecewise linear in l with kinks where a coefficient
    l a1_k + (1 - l) a2_k changes sign, so the minimum is at an end or at a kink."""
    cands = [0.0, 1.0]
    for x, y in zip(a1, a2, strict=True):
        if (x > 0 > y) or (x < 0 < y):
            cands.append(y / (y - x))
    best = INF
    for lam in cands:
        v = lam * c1 + (1.0 - lam) * c2
        for x, y, s_lo, s_hi in zip(a1, a2, lo, hi, strict=True):
            c = lam * x + (1.0 - lam) * y
            if c > 0:
                v += c * s_hi
            elif c < 0:
                v += c * s_lo
        best = min(best, v)
    return best


def as_samples(values: Any, length: int, what: str) -> np.ndarray:
    """``values`` (a scalar or (length,)) as an array of ``length`` samples, without NaN."""
    arr = np.asarray(values, dtype=float)
    try:
        arr = np.broadcast_to(arr, (length,))
    except ValueError:
        raise DataError(f"{what} has shape {arr.shape}, expected a scalar or ({length},)") from None
    if np.any(np.isnan(arr)):
        raise DataError(f"{what} contains NaN")
    return arr
