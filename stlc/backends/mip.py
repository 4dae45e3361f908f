"""The MIP backend: a bound formula to a mixed-integer linear program in cvxpy.

``compile_mip(formula, signals)`` returns the robustness at t = 0 as a cvxpy variable ``rho``
and linear constraints over the signal expressions and auxiliary variables such that

- (soundness)  rho <= rho(phi, y, 0) at every feasible point, whatever M;
- (exactness)  max over the auxiliary variables of rho = rho(phi, y, 0) for M large enough.

So a problem that maximises rho (or constrains rho >= r) gets the exact robustness; a problem
that minimises it does not (negate the formula instead).

**The encoding** (lean robustness-based big-M; see docs/mip.md and locomotion.md section 5).
An *instance* is a subformula at a sample t in a polarity (+: rho(psi, t), -: -rho(psi, t);
negations are pushed to the predicates). Every instance carries an indicator g in [0, 1]
meaning "g = 1 implies rho <= the instance's value"; the root has g = 1.

- predicate with margin m(y_t) (lhs - rhs or rhs - lhs): ``rho - m(y_t) <= M (1 - g)``;
- conjunction (and, always; or and eventually in polarity -): the children carry the parent's
  indicator g — no variable, no binary;
- disjunction of k children (or, eventually, until's choice of time): indicators g_1..g_k with
  sum g_i = g. ``"standard"``: the g_i are binary (k binaries). ``"reduced"`` (Kurtz & Lin
  2022): the g_i are continuous and (1 - g, g_1, .., g_k) is a logarithmic SOS1 (Vielma &
  Nemhauser 2011) with L = ceil(log2(k + 1)) binaries w and codes code(i) = i, for every bit l:
  ``sum_{i: bit l of i = 1} g_i <= w_l`` and ``sum_{i >= 1: bit l of i = 0} g_i <= g - w_l``;
- ``p iff q`` = -|rho(p) - rho(q)| needs exact operand values: each operand gets a variable v
  with the encodings of "v <= rho(p)" and "-v <= rho(not p)" (both with g = 1), so v = rho(p),
  and iff becomes the leaves v_p - v_q and v_q - v_p;
- ``p until[a,b] q`` at t = min(min_{s in [t, t+a)} p(s), U_{b-a}(t + a)) with the recurrence
  U_k(s) = max(q(s), min(p(s), U_{k-1}(s + 1))), U_0(s) = q(s) (windows cut at the end):
  linear in the window, and the U_k(s) are shared between times;
- +/-inf (true, false, empty windows) is propagated statically and never reaches the program.

Identical instances (same subformula, time, polarity) are encoded once; an instance with
several parents gets its own indicator g >= each parent's. A disjunction whose child is a
disjunction with no other parent is flattened (eventually[0,3](p or q) is one 8-way choice).

**Big-M** per predicate row: M = sup(rho) - inf(m(y_t)), both by interval arithmetic over the
signal bounds (declared, or the values of constant signals; missing bounds default to
+/-:data:`DEFAULT_SIGNAL_BOUND` with a :class:`BigMWarning`). A bound that is too small never
makes rho exceed the robustness; it silently cuts solutions (rho below the true maximum).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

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
    signals_needed,
    signals_of,
    spec_error,
)
from stlc.errors import DataError, NonlinearPredicateError
from stlc.formula import Formula
from stlc.robustness import horizon, window

#: The encodings of :func:`compile_mip`; the first is the default (measured: docs/mip.md).
ENCODINGS = ("standard", "reduced")

#: Bound assumed for a signal with no declared bound (|s| <= this), with a warning.
DEFAULT_SIGNAL_BOUND = 1e3


class BigMWarning(UserWarning):
    """Big-M was derived from a default signal bound, not a declared one."""


@dataclass
class MipEncoding:
    """A formula compiled to mixed-integer linear constraints (see the module docstring).

    ``rho`` is the robustness at t = 0 (a cvxpy expression; a constant +/-inf when the formula
    is trivially true or false whatever the signals, and then there are no constraints).
    Sizes count the auxiliary variables and the scalar constraint rows of the encoding (not
    the caller's signal variables; variable bounds are not rows).
    """

    rho: cp.Expression
    constraints: list[cp.Constraint]
    n_binary: int
    n_continuous: int
    n_constraints: int
    encoding: str = ENCODINGS[0]
    build_time: float = 0.0
    big_m: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def static(self) -> bool:
        """Whether the robustness does not depend on the signals (+/-inf)."""
        return not self.constraints and isinstance(self.rho, cp.Constant)

    def sizes(self) -> dict[str, int]:
        return {
            "binary": self.n_binary,
            "continuous": self.n_continuous,
            "constraints": self.n_constraints,
        }


# Instance kinds, after polarity: a leaf, a conjunction (min), a disjunction (max).
_LEAF, _MIN, _MAX = 0, 1, 2
_INF = math.inf
_ORDER_OPS = (">=", ">", "<=", "<")
_CONSUMED: tuple = ()  # guards of a disjunction flattened into its parent (immutable)


@dataclass
class _Margin:
    """A predicate's margin m(t) = sum_j coef[j][t] s_sig[j](t) + const[t] over the signals
    ``sig`` (positions in the stacked signal vector), with bounds lo[t] <= m(t) <= hi[t].
    Plain lists: the emitter reads them one sample at a time."""

    sig: list[int]
    coef: list[list[float]]
    const: list[float]
    lo: list[float]
    hi: list[float]
    op: str


class _Compiler:
    """Two passes: expand the formula into a DAG of instances (with static +/-inf and
    intervals), then emit indicator rows top-down. Internal; see :func:`compile_mip`."""

    def __init__(self, node: Node, names: list[str], length: int, dt: float,
                 lo: np.ndarray, hi: np.ndarray, linearize_at: Mapping[str, Any] | None,
                 encoding: str, big_m: float | None) -> None:  # fmt: skip
        self.names = names
        self.pos = {s: i for i, s in enumerate(names)}
        self.T = length
        self.last = length - 1
        self.dt = dt
        self.sig_lo, self.sig_hi = lo, hi  # (n_signals, T)
        self.box_lo, self.box_hi = lo.tolist(), hi.tolist()
        self.linearize_at = linearize_at
        self.encoding = encoding
        self.big_m = big_m
        # node table
        self.info: list[tuple] = []
        self.intern_ids: dict[tuple, int] = {}
        self.margins: dict[int, _Margin] = {}
        # instances
        self.kind: list[int] = []
        self.data: list[Any] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.scope: list[int] = []
        self.indeg: list[int] = []
        self.memo: dict[tuple, Any] = {}
        # exact operand values for iff: [up instance, down instance, column]
        self.exact: list[list] = []
        self.exact_memo: dict[tuple, Any] = {}
        self.scope_bound: list[tuple[int, float] | None] = [None]  # scope -> (exact, sign)
        self.scope_root: list[int] = [-1]
        self.root = self._intern(node)

    # ------------------------------------------------------------------ node table
    def _intern(self, node: Node) -> int:
        if isinstance(node, Pred):
            key: tuple = ("P", node)
        elif isinstance(node, Const):
            key = ("C", node.value)
        elif isinstance(node, Not):
            key = ("N", self._intern(node.arg))
        elif isinstance(node, And | Or):
            key = ("A" if isinstance(node, And) else "O", tuple(self._intern(c) for c in node.args))
        elif isinstance(node, Iff):
            key = ("I", self._intern(node.left), self._intern(node.right))
        elif isinstance(node, Always | Eventually):
            a, b = window(node, self.dt)
            key = ("G" if isinstance(node, Always) else "F", a, b, self._intern(node.arg))
        elif isinstance(node, Until):
            a, b = window(node, self.dt)
            key = ("U", a, b, self._intern(node.left), self._intern(node.right))
        else:
            raise TypeError(f"not a formula node: {node!r}")
        nid = self.intern_ids.get(key)
        if nid is None:
            nid = self.intern_ids[key] = len(self.info)
            self.info.append(key)
            if key[0] == "P":
                self.margins[nid] = self._margin(node)  # type: ignore[arg-type]
        return nid

    def _margin(self, pred: Pred) -> _Margin:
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
                raise NonlinearPredicateError(err.message, err.filename, err.line, err.col,
                                              err.source)  # fmt: skip
            point = {s: _as_samples(at[s], T, f"linearize_at['{s}']") for s in used}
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
        return _Margin(sig, coef.tolist(), const.tolist(), lo.tolist(), hi.tolist(), pred.op)

    # ----------------------------------------------------------------- pass 1: expand
    def _new(self, kind: int, data: Any, lo: float, hi: float, scope: int) -> int:
        i = len(self.kind)
        self.kind.append(kind)
        self.data.append(data)
        self.lo.append(lo)
        self.hi.append(hi)
        self.scope.append(scope)
        self.indeg.append(0)
        if kind != _LEAF:
            for c in data:
                self.indeg[c] += 1
        return i

    def _combine(self, kind: int, items: list, scope: int) -> Any:
        """min (kind _MIN) or max of instance results, folding the static ones."""
        absorbing = -_INF if kind == _MIN else _INF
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
        pick = min if kind == _MIN else max
        lo = pick(self.lo[k] for k in kids)
        hi = pick(self.hi[k] for k in kids)
        if kind == _MIN:
            hi = min(hi, self._joint_sup(kids))
        return self._new(kind, kids, lo, hi, scope)

    def _joint_sup(self, kids: list[int]) -> float:
        """A tighter sup of min(kids) where two or more are predicates at one sample.

        Intervals bound each predicate alone (inside a box [7, 8]: px - 7 <= 3); the
        predicates share the signal values, and min(m_i, m_j) <= l m_i + (1 - l) m_j for
        every l in [0, 1], whose sup over the signal box is exact in closed form (for the box:
        l = 1/2 gives the half-width 0.5). The bound is the least over pairs: by LP duality it
        is the exact sup whenever two predicates are active at the optimum (boxes, bands)."""
        groups: dict[int, list[int]] = {}
        for k in kids:
            d = self.data[k]
            if self.kind[k] == _LEAF and d[0] == "p" and self.margins[d[1]].sig:
                groups.setdefault(d[2], []).append(k)
        best = _INF
        for t, leaves in groups.items():
            if len(leaves) < 2:
                continue
            sig = sorted({p for k in leaves for p in self.margins[self.data[k][1]].sig})
            col = {p: j for j, p in enumerate(sig)}
            lo = [self.box_lo[p][t] for p in sig]
            hi = [self.box_hi[p][t] for p in sig]
            dense = []
            for k in leaves:
                _, nid, _, sign = self.data[k]
                m = self.margins[nid]
                a = [0.0] * len(sig)
                for p, c in zip(m.sig, m.coef, strict=True):
                    a[col[p]] = sign * c[t]
                dense.append((a, sign * m.const[t]))
            for i in range(len(dense)):
                for j in range(i + 1, len(dense)):
                    best = min(best, _pair_sup(*dense[i], *dense[j], lo, hi))
        return best

    def _leaf(self, payload: tuple, lo: float, hi: float, scope: int) -> int:
        return self._new(_LEAF, payload, lo, hi, scope)

    def expand(self, nid: Any, t: int, pol: int, scope: int) -> Any:
        """The instance (an int) for subformula ``nid`` at ``t`` in polarity ``pol``, or its
        static value +/-inf (a float). ``nid`` is a node id or an until tail ('T', until, k)."""
        key = (nid, t, pol, scope)
        r = self.memo.get(key)
        if r is None:
            r = self._expand(nid, t, pol, scope)
            self.memo[key] = r
        return r

    def _expand(self, nid: Any, t: int, pol: int, scope: int) -> Any:
        info = self.info[nid] if type(nid) is int else nid
        tag = info[0]
        last = self.last
        conj = _MIN if pol > 0 else _MAX  # an 'and' in this polarity
        disj = _MAX if pol > 0 else _MIN
        if tag == "P":
            m = self.margins[nid]
            if m.op in _ORDER_OPS:
                return self._pred_leaf(nid, m, t, float(pol), scope)
            plus = self._pred_leaf(nid, m, t, 1.0, scope)
            minus = self._pred_leaf(nid, m, t, -1.0, scope)
            # ==: -|m| = min(m, -m);  !=: |m| = max(m, -m)
            return self._combine(conj if m.op == "==" else disj, [plus, minus], scope)
        if tag == "C":
            return pol * (_INF if info[1] else -_INF)
        if tag == "N":
            return self.expand(info[1], t, -pol, scope)
        if tag in ("A", "O"):
            kind = conj if tag == "A" else disj
            return self._combine(kind, [self.expand(c, t, pol, scope) for c in info[1]], scope)
        if tag in ("G", "F"):
            _, a, b, child = info
            lo_t, hi_t = t + a, last if b is None else min(t + b, last)
            always = tag == "G"
            if lo_t > hi_t:  # empty window: always +inf, eventually -inf
                return pol * (_INF if always else -_INF)
            items = [self.expand(child, s, pol, scope) for s in range(lo_t, hi_t + 1)]
            return self._combine(conj if always else disj, items, scope)
        if tag == "U":
            _, a, b, left, _right = info
            start = t + a
            if start > last:
                return pol * -_INF
            w = last - start if b is None else b - a
            # Warm the tails from the deepest one so that recursion depth stays small.
            for j in range(min(w, last - start), -1, -1):
                self.expand(("T", nid, w - j), start + j, pol, scope)
            items = [self.expand(left, s, pol, scope) for s in range(t, start)]
            items.append(self.expand(("T", nid, w), start, pol, scope))
            return self._combine(conj, items, scope)
        if tag == "T":  # U_k(s) of until node info[1]
            _, u, k = info
            kc = min(k, last - t)
            if kc != k:
                return self.expand(("T", u, kc), t, pol, scope)
            _, _, _, left, right = self.info[u]
            q = self.expand(right, t, pol, scope)
            if k == 0:
                return q
            cont = self._combine(
                conj, [self.expand(left, t, pol, scope), self.expand(("T", u, k - 1), t + 1, pol,
                                                                     scope)], scope
            )  # fmt: skip
            return self._combine(disj, [q, cont], scope)
        if tag == "I":
            el, er = self._exact(info[1], t), self._exact(info[2], t)
            if type(el) is float or type(er) is float or el == er:
                if el == er:  # equal values (both the same static infinity, or one instance)
                    return self._leaf(("c", 0.0), 0.0, 0.0, scope)
                return pol * -_INF
            (ul, hl), (ur, hr) = self._exact_interval(el), self._exact_interval(er)
            d_lo, d_hi = ul - hr, hl - ur
            plus = self._leaf(("i", el, er, 1.0), d_lo, d_hi, scope)
            minus = self._leaf(("i", el, er, -1.0), -d_hi, -d_lo, scope)
            return self._combine(conj, [plus, minus], scope)  # -|d| = min(d, -d)
        raise TypeError(f"unknown node tag {tag!r}")

    def _pred_leaf(self, nid: int, m: _Margin, t: int, sign: float, scope: int) -> int:
        lo, hi = (m.lo[t], m.hi[t]) if sign > 0 else (-m.hi[t], -m.lo[t])
        return self._leaf(("p", nid, t, sign), lo, hi, scope)

    def _exact(self, nid: int, t: int) -> Any:
        """An exact value variable for rho(nid, t) (an index into self.exact) or its static
        value."""
        key = (nid, t)
        e = self.exact_memo.get(key)
        if e is not None:
            return e
        s_up, s_dn = len(self.scope_bound), len(self.scope_bound) + 1
        self.scope_bound += [None, None]
        self.scope_root += [-1, -1]
        up = self.expand(nid, t, 1, s_up)
        dn = self.expand(nid, t, -1, s_dn)
        if type(up) is float:
            e = up
        else:
            e = len(self.exact)
            self.exact.append([up, dn, None])
            self.scope_bound[s_up], self.scope_bound[s_dn] = (e, 1.0), (e, -1.0)
            self.scope_root[s_up], self.scope_root[s_dn] = up, dn
            self.indeg[up] += 1
            self.indeg[dn] += 1
        self.exact_memo[key] = e
        return e

    def _exact_interval(self, e: int) -> tuple[float, float]:
        up = self.exact[e][0]
        return self.lo[up], self.hi[up]

    # ------------------------------------------------------------------- pass 2: emit
    def emit(self, root: int) -> None:
        self.aux_lb: list[float] = [-_INF]  # column 0: rho
        self.aux_ub: list[float] = [_INF]
        self.n_bin = 0
        self.rows: list[tuple[list, list, list, float]] = []  # (aux, bin, y terms, rhs) <=
        self.eqs: list[tuple[list, list, float]] = []  # (aux, bin terms, rhs) ==
        self.max_m = 0.0
        n = len(self.kind)
        guards: list[list] = [[] for _ in range(n)]
        self.guards = guards
        self.scope_root[0] = root
        self.indeg[root] += 1
        guards[root].append(None)
        # rho <= sup rho: valid (rho never exceeds the robustness), and it gives the LP
        # relaxation the bound that the big-M rows alone leave loose.
        self.aux_ub[0] = self.hi[root]
        for i in range(n - 1, -1, -1):
            gl = guards[i]
            if not gl or gl is _CONSUMED:
                continue
            if self.kind[i] == _LEAF:
                self._emit_leaf(i, [None] if None in gl else list(dict.fromkeys(gl)))
                continue
            g = self._merge(gl)
            if self.kind[i] == _MIN:
                for c in self.data[i]:
                    guards[c].append(g)
            else:
                self._select(g, self._flatten(i))

    def _new_aux(self, lb: float, ub: float) -> int:
        self.aux_lb.append(lb)
        self.aux_ub.append(ub)
        return len(self.aux_lb) - 1

    def _merge(self, gl: list) -> Any:
        """One indicator for an instance required by several parents: g >= each parent's."""
        if None in gl:
            return None
        distinct = list(dict.fromkeys(gl))
        if len(distinct) == 1:
            return distinct[0]
        z = self._new_aux(0.0, 1.0)
        for g in distinct:
            self._row([(z, -1.0)], [], [], 0.0, g, 1.0)
        return (0, z)

    def _row(self, aux: list, bins: list, ys: list, rhs: float, g: Any = None,
             coef: float = 0.0) -> None:  # fmt: skip
        """aux + bins + ys + coef * g <= rhs (g an indicator or None)."""
        if g is not None and coef != 0.0:
            (aux if g[0] == 0 else bins).append((g[1], coef))
        self.rows.append((aux, bins, ys, rhs))

    def _exact_col(self, e: int) -> int:
        rec = self.exact[e]
        if rec[2] is None:
            rec[2] = self._new_aux(-_INF, _INF)
            self.guards[rec[0]].append(None)
            self.guards[rec[1]].append(None)
        return rec[2]

    def _emit_leaf(self, i: int, gl: list) -> None:
        scope = self.scope[i]
        bound = self.scope_bound[scope]
        b_col, b_sign = (0, 1.0) if bound is None else (self._exact_col(bound[0]), bound[1])
        sup_b = self.hi[self.scope_root[scope]]
        big_m = self.big_m if self.big_m is not None else max(0.0, sup_b - self.lo[i])
        if big_m > self.max_m:
            self.max_m = big_m
        payload = self.data[i]
        ys: list = []
        aux: list = [(b_col, b_sign)]
        if payload[0] == "p":
            _, nid, t, sign = payload
            m = self.margins[nid]
            T = self.T
            ys = [(p * T + t, -sign * c[t]) for p, c in zip(m.sig, m.coef, strict=True)]
            const = sign * m.const[t]
        elif payload[0] == "i":
            _, el, er, sign = payload
            aux += [(self._exact_col(el), -sign), (self._exact_col(er), sign)]
            const = 0.0
        else:
            const = payload[1]
        # b - m <= M (1 - g)  <=>  b - m + M g <= M
        rows = self.rows
        for g in gl:
            if g is None:
                rows.append((aux, [], ys, const))
            elif g[0] == 0:
                rows.append(([*aux, (g[1], big_m)], [], ys, const + big_m))
            else:
                rows.append((aux, [(g[1], big_m)], ys, const + big_m))

    def _flatten(self, i: int) -> list[int]:
        """Children of disjunction i, with single-parent child disjunctions inlined."""
        out: list[int] = []
        seen: set[int] = set()
        stack = list(reversed(self.data[i]))
        while stack:
            c = stack.pop()
            if self.kind[c] == _MAX and self.indeg[c] == 1:
                self.guards[c] = _CONSUMED
                stack.extend(reversed(self.data[c]))
            elif c not in seen:
                seen.add(c)
                out.append(c)
        return out

    def _select(self, g: Any, kids: list[int]) -> None:
        """Exactly one child indicator equals g (the others 0)."""
        k = len(kids)
        g_terms = [] if g is None else [(g[1], -1.0)]
        rhs = 1.0 if g is None else 0.0
        if self.encoding == "standard":
            cols = list(range(self.n_bin, self.n_bin + k))
            self.n_bin += k
            aux = g_terms if g is not None and g[0] == 0 else []
            bins = [(c, 1.0) for c in cols] + (g_terms if g is not None and g[0] == 1 else [])
            self.eqs.append((aux, bins, rhs))
            for c, b in zip(kids, cols, strict=True):
                self.guards[c].append((1, b))
            return
        lam = [self._new_aux(0.0, 1.0) for _ in kids]
        n_w = k.bit_length()  # ceil(log2(k + 1))
        w = list(range(self.n_bin, self.n_bin + n_w))
        self.n_bin += n_w
        aux = [(c, 1.0) for c in lam]
        bins: list = []
        (aux if g is None or g[0] == 0 else bins).extend(g_terms)
        self.eqs.append((aux, bins, rhs))
        for bit in range(n_w):
            ones = [(lam[i - 1], 1.0) for i in range(1, k + 1) if (i >> bit) & 1]
            zeros = [(lam[i - 1], 1.0) for i in range(1, k + 1) if not (i >> bit) & 1]
            self._row(ones, [(w[bit], -1.0)], [], 0.0)
            # sum zeros <= g - w  <=>  sum zeros + w - g <= 0
            self._row(zeros, [(w[bit], 1.0)], [], rhs, g, -1.0)
        for c, col in zip(kids, lam, strict=True):
            self.guards[c].append((0, col))


def _pair_sup(a1: list[float], c1: float, a2: list[float], c2: float, lo: list[float],
              hi: list[float]) -> float:  # fmt: skip
    """min over l in [0, 1] of sup over the box lo <= s <= hi of l m1(s) + (1 - l) m2(s), with
    m(s) = a @ s + c. The sup is convex piecewise linear in l with kinks where a coefficient
    l a1_k + (1 - l) a2_k changes sign, so the minimum is at an end or at a kink."""
    cands = [0.0, 1.0]
    for x, y in zip(a1, a2, strict=True):
        if (x > 0 > y) or (x < 0 < y):
            cands.append(y / (y - x))
    best = _INF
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


def _as_samples(values: Any, length: int, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    try:
        arr = np.broadcast_to(arr, (length,))
    except ValueError:
        raise DataError(f"{what} has shape {arr.shape}, expected a scalar or ({length},)") from None
    if np.any(np.isnan(arr)):
        raise DataError(f"{what} contains NaN")
    return arr


def _signal_expressions(node: Node, signals: Mapping[str, Any]) -> tuple[list[str], dict, int]:
    """The signals the formula reads as cvxpy expressions of one common shape (T,)."""
    if not isinstance(signals, Mapping):
        raise DataError("signals must map each signal name to a cvxpy expression of shape (T,)")
    used = signals_needed(node, signals, "compile_mip")
    exprs = {}
    for s in used:
        e = signals[s]
        if not isinstance(e, cp.Expression):
            e = cp.Constant(np.asarray(e, dtype=float))
        if len(e.shape) != 1:
            raise DataError(f"signal '{s}' has shape {e.shape}, expected a vector (T,)")
        exprs[s] = e
    lengths = {s: e.shape[0] for s, e in exprs.items()}
    if len(set(lengths.values())) > 1:
        raise DataError(f"signals must have one common length, got {lengths}")
    if not exprs:
        first = next(iter(signals.values()), None)  # a formula that reads no signal
        shape = getattr(first, "shape", None) if isinstance(first, cp.Expression) else None
        length = 0 if first is None else int(np.prod(shape or np.shape(first)))
    else:
        length = next(iter(lengths.values()))
    if length == 0:
        raise DataError("compile_mip needs signals of at least one sample (none given)")
    return used, exprs, length


def _signal_bounds(
    used: list[str], exprs: dict, length: int, bounds: Mapping[str, Any] | None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(lo, hi) arrays (n_signals, T): declared bounds, else a constant signal's own values,
    else the default bound (reported)."""
    bounds = dict(bounds or {})
    lo = np.empty((len(used), length))
    hi = np.empty((len(used), length))
    defaulted = []
    for i, s in enumerate(used):
        e = exprs[s]
        if s in bounds:
            try:
                b_lo, b_hi = bounds[s]
            except (TypeError, ValueError):
                raise DataError(
                    f"bounds['{s}'] must be a pair (lo, hi), got {bounds[s]!r}"
                ) from None
            lo[i] = _as_samples(b_lo, length, f"lower bound of '{s}'")
            hi[i] = _as_samples(b_hi, length, f"upper bound of '{s}'")
            if np.any(lo[i] > hi[i]):
                raise DataError(f"bounds['{s}']: lower bound above upper bound")
        elif not e.variables() and not e.parameters():
            lo[i] = hi[i] = np.asarray(e.value, dtype=float).reshape(length)
        else:
            lo[i], hi[i] = -DEFAULT_SIGNAL_BOUND, DEFAULT_SIGNAL_BOUND
            defaulted.append(s)
    return lo, hi, defaulted


def compile_mip(
    formula: Formula | Node,
    signals: Mapping[str, Any],
    dt: float = 1.0,
    encoding: str = ENCODINGS[0],
    big_m: float | None = None,
    bounds: Mapping[str, tuple[Any, Any]] | None = None,
    linearize_at: Mapping[str, Any] | None = None,
) -> MipEncoding:
    """Compile ``formula`` over ``signals`` (name -> cvxpy expression (T,)) to a MIP.

    ``encoding`` is ``"standard"`` or ``"reduced"`` (module docstring); ``big_m`` overrides the
    interval-derived M of every row; ``bounds`` maps signal names to (lo, hi) (scalars or (T,)
    arrays) for big-M; ``linearize_at`` maps signal names to values (T,) at which nonlinear
    predicates are linearised (without it they raise :class:`NonlinearPredicateError`).
    Maximise ``enc.rho`` subject to ``enc.constraints`` to get the robustness at t = 0.
    """
    start = time.perf_counter()
    node = formula.node if isinstance(formula, Formula) else formula
    if encoding not in ENCODINGS:
        raise DataError(f"unknown encoding {encoding!r}; choose one of {', '.join(ENCODINGS)}")
    if big_m is not None and not (math.isfinite(big_m) and big_m >= 0):
        raise DataError(f"big_m must be a finite number >= 0, got {big_m}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise DataError(f"dt must be a positive number, got {dt}")
    used, exprs, length = _signal_expressions(node, signals)
    need = horizon(node, dt) + 1
    if length < need:
        raise DataError(
            f"signals of {length} samples are too short: the robustness at t = 0 needs "
            f"{need} (the spec's horizon + 1)"
        )
    lo, hi, defaulted = _signal_bounds(used, exprs, length, bounds)
    comp = _Compiler(node, used, length, dt, lo, hi, linearize_at, encoding, big_m)
    notes = []
    if defaulted and big_m is None:
        notes.append(
            f"no bounds for signal(s) {', '.join(defaulted)}: big-M assumes |s| <= "
            f"{DEFAULT_SIGNAL_BOUND:g}; declare bounds={{name: (lo, hi)}} (values outside "
            "the bounds silently cut solutions)"
        )
        warnings.warn(notes[-1], BigMWarning, stacklevel=2)
    root = comp.expand(comp.root, 0, 1, 0)
    if type(root) is float:
        return MipEncoding(cp.Constant(root), [], 0, 0, 0, encoding,
                           time.perf_counter() - start, 0.0, notes)  # fmt: skip
    comp.emit(root)
    constraints, aux = _assemble(comp, used, exprs, length)
    n_rows = len(comp.rows) + len(comp.eqs)
    return MipEncoding(
        rho=aux[0], constraints=constraints, n_binary=comp.n_bin,
        n_continuous=len(comp.aux_lb), n_constraints=n_rows, encoding=encoding,
        build_time=time.perf_counter() - start, big_m=comp.max_m, warnings=notes,
    )  # fmt: skip


def _assemble(comp: _Compiler, used: list[str], exprs: dict, length: int):
    """The rows as two vectorised cvxpy constraints (inequalities, equalities)."""
    n_aux, n_bin = len(comp.aux_lb), comp.n_bin
    aux = cp.Variable(n_aux, name="mip_aux",
                      bounds=[np.array(comp.aux_lb), np.array(comp.aux_ub)])  # fmt: skip
    bins = cp.Variable(n_bin, boolean=True, name="mip_bin") if n_bin else None

    def matrices(rows, with_y):
        blocks = {"a": ([], [], []), "b": ([], [], []), "y": ([], [], [])}
        rhs = np.empty(len(rows))
        for r, row in enumerate(rows):
            names = ("a", "b", "y") if with_y else ("a", "b")
            for name, terms in zip(names, row[: len(names)], strict=True):
                rr, cc, vv = blocks[name]
                for c, v in terms:
                    rr.append(r)
                    cc.append(c)
                    vv.append(v)
            rhs[r] = row[-1]
        n = len(rows)
        shape = {"a": n_aux, "b": n_bin, "y": len(used) * length}
        mats = {k: sp.csr_matrix((v[2], (v[0], v[1])), shape=(n, shape[k]))
                for k, v in blocks.items() if v[0]}  # fmt: skip
        return mats, rhs

    def lhs(mats):
        out = mats["a"] @ aux if "a" in mats else 0
        if "b" in mats:
            out = out + mats["b"] @ bins
        if "y" in mats:
            y = cp.hstack([exprs[s] for s in used])
            out = out + mats["y"] @ y
        return out

    constraints = []
    if comp.rows:
        mats, rhs = matrices(comp.rows, True)
        constraints.append(lhs(mats) <= rhs)
    if comp.eqs:
        mats, rhs = matrices(comp.eqs, False)
        constraints.append(lhs(mats) == rhs)
    return constraints, aux


# --------------------------------------------------------------------------- the planner
#: Options of the mip backend accepted by ``stlc.plan(..., **options)``.
PLAN_OPTIONS = ("encoding", "big_m", "linearize_at", "verbose", "solver_options")


def reachable_bounds(system: Any, x0: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Interval bounds (T + 1, p) on the outputs y_k, k = 0..T, of a :class:`LinearSystem`
    started at x0: [x_0] = x0, [x_{k+1}] = (A [x_k] + B [u]) intersected with the state
    bounds, [y_k] = C [x_k] + D [u] (interval arithmetic; +/-inf where nothing bounds them).
    """
    # Infinite bounds become a huge finite number so that 0 * bound is 0 in the products.
    big = 1e30

    def image(mat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, neg = np.clip(mat, 0, None), np.clip(mat, None, 0)
        return pos @ lo + neg @ hi, pos @ hi + neg @ lo

    def finite(v: Any, size: int, sign: float) -> np.ndarray:
        v = np.full(size, sign * big) if v is None else np.asarray(v, float)
        return np.clip(v, -big, big)

    n, m = system.n_states, system.n_inputs
    xb, ub = system.x_bounds or (None, None), system.u_bounds or (None, None)
    x_lo, x_hi = finite(xb[0], n, -1), finite(xb[1], n, 1)
    u_lo, u_hi = finite(ub[0], m, -1), finite(ub[1], m, 1)
    du_lo, du_hi = image(system.D, u_lo, u_hi)
    bu_lo, bu_hi = image(system.B, u_lo, u_hi)
    lo, hi = np.asarray(x0, float).copy(), np.asarray(x0, float).copy()
    y_lo = np.empty((horizon + 1, system.n_outputs))
    y_hi = np.empty_like(y_lo)
    for k in range(horizon + 1):
        c_lo, c_hi = image(system.C, lo, hi)
        y_lo[k], y_hi[k] = c_lo + du_lo, c_hi + du_hi
        a_lo, a_hi = image(system.A, lo, hi)
        lo = np.clip(np.maximum(a_lo + bu_lo, x_lo), -big, big)
        hi = np.clip(np.minimum(a_hi + bu_hi, x_hi), -big, big)
    y_lo[y_lo <= -big / 10] = -_INF
    y_hi[y_hi >= big / 10] = _INF
    return y_lo, y_hi


def _cost(cost: Any, x: cp.Variable, u: cp.Variable) -> cp.Expression | float:
    if cost is None:
        return 0.0
    if cost.norm not in ("l1", "quadratic"):
        raise DataError(f"unknown cost norm {cost.norm!r}; choose 'l1' or 'quadratic'")
    norm = (lambda v: cp.sum(cp.abs(v))) if cost.norm == "l1" else cp.sum_squares
    out: cp.Expression | float = 0.0
    if cost.weight:
        out = out + cost.weight * norm(u)
    if cost.state_weight:
        out = out + cost.state_weight * norm(x)
    return out


def solve(problem: Any) -> Any:
    """The planner's MIP (stlc.synth module docstring) for a validated PlanProblem.

    Solver defaults: HiGHS for a linear objective (no cost or an L1 cost: a MILP), SCIP for a
    quadratic one (a MIQP). Signal bounds for big-M come from the system's state and input
    bounds propagated from x0 (:func:`reachable_bounds`).
    """
    from stlc.backends.mip_solvers import SOLVERS, run
    from stlc.synth import LinearSystem, Plan

    if not isinstance(problem.system, LinearSystem):
        raise DataError(
            f"the mip backend needs a LinearSystem (linear dynamics), got "
            f"{type(problem.system).__name__}; use backend='smooth' for nonlinear dynamics"
        )
    opts = dict(problem.options)
    unknown = sorted(set(opts) - set(PLAN_OPTIONS))
    if unknown:
        raise DataError(
            f"unknown option(s) for the mip backend: {', '.join(unknown)} "
            f"(known: {', '.join(PLAN_OPTIONS)})"
        )
    cost = problem.cost
    quadratic = cost is not None and cost.norm == "quadratic" and bool(
        cost.weight or cost.state_weight
    )
    solver = str(problem.solver or ("SCIP" if quadratic else "HIGHS")).upper()
    if solver not in SOLVERS:
        raise DataError(f"unknown MIP solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if quadratic and not SOLVERS[solver]:
        raise DataError(
            f"a quadratic cost makes the plan a MIQP, which {solver} cannot solve: use "
            "solver='SCIP' or an L1 cost (Cost(norm='l1'))"
        )
    start = time.perf_counter()
    sys_, T = problem.system, problem.horizon
    shape_x, shape_u = (sys_.n_states, T + 1), (sys_.n_inputs, T + 1)

    def var(shape: tuple[int, int], bounds: Any, name: str) -> cp.Variable:
        if bounds is None:
            return cp.Variable(shape, name=name)
        lo, hi = (np.repeat(np.asarray(b, float)[:, None], shape[1], axis=1) for b in bounds)
        return cp.Variable(shape, name=name, bounds=[lo, hi])

    x, u = var(shape_x, sys_.x_bounds, "x"), var(shape_u, sys_.u_bounds, "u")
    constraints = [x[:, 0] == problem.x0]
    if T > 0:
        constraints.append(x[:, 1:] == sys_.A @ x[:, :-1] + sys_.B @ u[:, :-1])
    y = sys_.C @ x + sys_.D @ u
    y_lo, y_hi = reachable_bounds(sys_, problem.x0, T)
    signals = {name: y[i] for i, name in enumerate(problem.outputs)}
    bounds = {name: (y_lo[:, i], y_hi[:, i]) for i, name in enumerate(problem.outputs)
              if np.all(np.isfinite(y_lo[:, i])) and np.all(np.isfinite(y_hi[:, i]))}  # fmt: skip
    enc = compile_mip(
        problem.formula, signals, dt=problem.dt, encoding=opts.get("encoding", ENCODINGS[0]),
        big_m=opts.get("big_m"), bounds=bounds, linearize_at=opts.get("linearize_at"),
    )  # fmt: skip
    info: dict[str, Any] = {"encoding": enc.encoding, "encode_time": enc.build_time,
                            "big_m": enc.big_m, "warnings": list(enc.warnings)}  # fmt: skip
    sizes = enc.sizes()
    if enc.static and float(enc.rho.value) < 0:
        return Plan("infeasible", f"spec '{problem.formula.name}' is false whatever the signals "
                    "(robustness -inf at t = 0)", solver=solver, sizes=sizes, info=info,
                    build_time=time.perf_counter() - start)  # fmt: skip
    penalty = _cost(cost, x, u)
    if enc.static:  # trivially true: only the cost matters
        objective = cp.Minimize(penalty)
    else:
        objective = cp.Maximize(enc.rho - penalty)
        constraints += enc.constraints
        if problem.rho_min is not None:
            constraints.append(enc.rho >= problem.rho_min)
    prob = cp.Problem(objective, constraints)
    built = time.perf_counter()
    out = run(prob, solver, problem.time_limit, bool(opts.get("verbose", False)),
              opts.get("solver_options"))  # fmt: skip
    info.update(out.info)
    info["cvxpy_compile_time"] = out.compile_time
    metrics = prob.size_metrics
    sizes["variables"] = int(metrics.num_scalar_variables)
    sizes["rows"] = int(metrics.num_scalar_eq_constr + metrics.num_scalar_leq_constr)
    plan = Plan(
        status=out.status, message=out.message, solver=solver, sizes=sizes, info=info,
        build_time=built - start + out.compile_time, solve_time=out.solve_time,
    )  # fmt: skip
    if out.status in ("optimal", "feasible") and x.value is not None:
        plan.x, plan.u = np.asarray(x.value).T, np.asarray(u.value).T
        plan.y = plan.x @ sys_.C.T + plan.u @ sys_.D.T
        plan.rho = float(enc.rho.value)
    return plan


# ------------------------------------------------------------------------ stlc compile
def summary(formula: Formula, samples: int, dt: float = 1.0, **options: Any) -> dict[str, Any]:
    """Sizes and build time of the encoding of ``formula`` over free signals of ``samples``
    samples (the ``stlc compile --summary`` report). Options: encoding, big_m, bounds."""
    unknown = sorted(set(options) - {"encoding", "big_m", "bounds"})
    if unknown:
        raise DataError(
            f"unknown option(s) for compiling with the mip backend: {', '.join(unknown)} "
            "(known: encoding, big_m, bounds)"
        )
    signals = {s: cp.Variable(samples, name=s) for s in formula.signals}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BigMWarning)  # reported in the summary instead
        enc = compile_mip(formula, signals, dt=dt, encoding=options.get("encoding", ENCODINGS[0]),
                          big_m=options.get("big_m"), bounds=options.get("bounds"))  # fmt: skip
    start = time.perf_counter()
    if not enc.static:  # cvxpy's own compilation to solver form, as plan() pays it
        cp.Problem(cp.Maximize(enc.rho), enc.constraints).get_problem_data("HIGHS",
                                                                           ignore_dpp=True)
    return {
        "encoding": enc.encoding, "binaries": enc.n_binary, "continuous": enc.n_continuous,
        "constraints": enc.n_constraints, "largest M": enc.big_m,
        "encode time [s]": enc.build_time, "cvxpy time [s]": time.perf_counter() - start,
        "warnings": enc.warnings,
    }  # fmt: skip
