"""The exact monitor: robustness of a core formula on sampled numpy signals.

Costs, for a signal of T samples: predicates and boolean operators O(T); ``always`` and
``eventually`` O(T log w) for a window of w samples, in ceil(log2 w) vectorised passes (a
doubling sliding-window min/max, faster here than an O(T) ring buffer up to any window a signal
of memory size has); unbounded windows one pass; ``until`` O(T) as well, through the identity
(discrete time, RTAMT's convention, windows cut at the signal's end)::

    rho(p U[a,b] q, t) = min( min over [t, t+a) of p,                     # a window min
                              rho(F[0,b-a] q, t+a),                       # a window max
                              rho(p U q, t+a) )                           # unbounded until

where the unbounded until obeys the backward recurrence
``U(s) = max(q(s), min(p(s), U(s+1)))``, ``U(end) = -inf``. Each step of the recurrence is a
clip ``x -> clip(x, q(s), max(p(s), q(s)))`` and clips compose into clips, so the scan runs in
blocks of sqrt(T): O(T) work in O(sqrt(T)) vectorised numpy calls.

Proof of the identity's third term (so nobody has to trust it): if the right side exceeded
the left side by c, some t1 <= t+b would have q(t1) > c and some t2 > t+b would have
q(t2) > c with p > c on [t, t2) ⊇ [t, t1), making the t1 term of the left side exceed c.

Where the time goes at small T is numpy's per-call overhead and fresh memory, not arithmetic,
so: ``and``/``or`` fold their children one at a time (:meth:`NumpyAlgebra.fold`; n children
held at once would each be new, page-faulting memory), a predicate's arithmetic writes into
its own temporaries (:func:`_values`), and a run of predicates under one ``and``/``or`` is
checked for NaN once, on the folded value (min and max propagate NaN), not once each.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from stlc.core import (
    NUMPY_FUNCTIONS,
    And,
    Apply,
    Expr,
    Node,
    Num,
    Or,
    Pred,
    Signal,
    formula_signals,
)
from stlc.errors import DataError

INF = np.inf


#: A compiled expression: a function of the signal slices {name: array}.
Program = Callable[[Mapping[str, np.ndarray]], Any]
#: A predicate with its program and whether that reads a signal (see :func:`compile_pred`).
CompiledPred = tuple[Pred, Program, bool]


def compile_pred(node: Pred) -> tuple[Program, bool]:
    """The predicate's robustness (``>=``: lhs - rhs, ``<=``: rhs - lhs, ``==``: -|lhs - rhs|,
    ``!=``: |lhs - rhs|) as a function of the signal slices, and whether it reads a signal
    (its value is then an array, else a scalar).

    The calls are those of :func:`stlc.core.eval_expr` with :data:`NUMPY_FUNCTIONS`, on the
    same operands, so the values are the same; but the tree is walked once, here, and each call
    writes into the temporary of an earlier one where there is one.
    """
    lhs, rhs = _compile(node.lhs), _compile(node.rhs)
    if node.op in ("<=", "<"):
        lhs, rhs = rhs, lhs
    d = _apply(np.subtract, [lhs, rhs])
    if node.op == "==":
        d = _apply(np.negative, [_apply(np.absolute, [d])])
    elif node.op == "!=":
        d = _apply(np.absolute, [d])
    return d[0], d[1]


#: (program, whether its value is an array, whether that array is a temporary to overwrite)
_Compiled = tuple[Program, bool, bool]


def _compile(expr: Expr) -> _Compiled:
    if isinstance(expr, Signal):
        return operator.itemgetter(expr.name), True, False
    if isinstance(expr, Num):
        value = expr.value
        return (lambda env: value), False, False
    if not isinstance(expr, Apply):
        raise TypeError(f"not an expression node: {expr!r}")
    return _apply(NUMPY_FUNCTIONS[expr.fn], [_compile(a) for a in expr.args])


def _apply(fn: Callable[..., Any], args: list[_Compiled]) -> _Compiled:
    progs = [p for p, _, _ in args]
    is_array = any(arr for _, arr, _ in args)
    own = next((i for i, (_, _, tmp) in enumerate(args) if tmp), None)
    if len(progs) > 2:
        return (lambda env: fn(*(p(env) for p in progs))), is_array, is_array
    if own is None or not isinstance(fn, np.ufunc):
        if len(progs) == 1:
            (a,) = progs
            return (lambda env: fn(a(env))), is_array, is_array
        a, b = progs
        return (lambda env: fn(a(env), b(env))), is_array, is_array
    if len(progs) == 1:
        (a,) = progs

        def unary(env: Mapping[str, np.ndarray]) -> Any:
            v = a(env)
            return fn(v, out=v)

        return unary, True, True
    a, b = progs
    if own == 0:

        def left(env: Mapping[str, np.ndarray]) -> Any:
            v = a(env)
            return fn(v, b(env), out=v)

        return left, True, True

    def right(env: Mapping[str, np.ndarray]) -> Any:
        v = b(env)
        return fn(a(env), v, out=v)

    return right, True, True


def _forward_window(v: np.ndarray, w: int | None, extreme: str) -> np.ndarray:
    """out[i] = min/max of v[i : i + w] (cut at the end); w None: to the end.

    By doubling: with cur[i] the extremum of v[i : i + k], that of v[i : i + k + s] for s <= k
    is ext(cur[i], cur[i + s]) (cur[i] alone past len - s), so ceil(log2 w) passes.
    """
    ext = np.minimum if extreme == "min" else np.maximum
    if w is None or w >= len(v):
        return ext.accumulate(v[::-1])[::-1]
    cur, k = v, 1
    while k < w:
        s = min(k, w - k)
        nxt = np.empty(len(cur))
        ext(cur[:-s], cur[s:], out=nxt[:-s])
        nxt[-s:] = cur[-s:]
        cur, k = nxt, k + s
    return cur


def _pad_to(v: np.ndarray, n: int, fill: float) -> np.ndarray:
    if len(v) >= n:
        return v[:n]
    return np.concatenate([v, np.full(n - len(v), fill)])


def until_unbounded(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """U(s) = max(q(s), min(p(s), U(s+1))) with U(len) = -inf, in blocks of sqrt(len)."""
    n = len(p)
    lo = np.asarray(q, dtype=float)
    hi = np.maximum(p, q)
    block = max(1, int(np.sqrt(n)))
    nb = -(-n // block)
    pad = nb * block - n
    # Padding with the identity clip (-inf, +inf) at the end leaves the scan unchanged.
    lo_b = np.concatenate([lo, np.full(pad, -INF)]).reshape(nb, block).T.copy()
    hi_b = np.concatenate([hi, np.full(pad, INF)]).reshape(nb, block).T.copy()
    # 1. The composition of each block's clips: F = f_first o ... o f_last = clip(., L, H).
    big_l = np.full(nb, -INF)
    big_h = np.full(nb, INF)
    for j in range(block - 1, -1, -1):
        np.minimum(np.maximum(big_l, lo_b[j], out=big_l), hi_b[j], out=big_l)
        np.minimum(np.maximum(big_h, lo_b[j], out=big_h), hi_b[j], out=big_h)
    # 2. The value entering each block from its right, sequentially over the blocks.
    entering = np.empty(nb)
    x = -INF
    for k, (lk, hk) in enumerate(zip(big_l[::-1].tolist(), big_h[::-1].tolist(), strict=True)):
        entering[nb - 1 - k] = x
        x = min(max(x, lk), hk)
    # 3. The scan inside every block at once.
    out = np.empty((block, nb))
    x_vec = entering
    for j in range(block - 1, -1, -1):
        x_vec = np.minimum(np.maximum(x_vec, lo_b[j]), hi_b[j])
        out[j] = x_vec
    return out.T.reshape(-1)[:n]


class NumpyAlgebra:
    """The exact algebra of the monitor (values: float arrays over t = lo..hi).

    A predicate that is NaN somewhere (``sqrt(x)`` at x < 0, inf - inf, ...) is a DataError
    naming ``spec`` and the first such sample: min and max would otherwise drop or spread it.
    """

    def __init__(self, signals: Mapping[str, np.ndarray], length: int, spec: str = "main",
                 programs: dict[int, CompiledPred] | None = None) -> None:  # fmt: skip
        self.signals = signals
        self.length = length
        self.spec = spec
        #: compiled predicates by id (with the node, which keeps the id taken); pass the same
        #: dict to later algebras for the same formula to compile each predicate once
        self.programs = {} if programs is None else programs
        self._envs: dict[tuple[int, int], dict[str, np.ndarray]] = {}

    def _env(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        env = self._envs.get((lo, hi))
        if env is None:
            env = self._envs[lo, hi] = {k: v[lo : hi + 1] for k, v in self.signals.items()}
        return env

    def _pred(self, node: Pred, lo: int, hi: int) -> np.ndarray:
        entry = self.programs.get(id(node))
        if entry is None:
            entry = self.programs[id(node)] = (node, *compile_pred(node))
        out = entry[1](self._env(lo, hi))
        return out if entry[2] else np.full(hi - lo + 1, float(out))

    def pred(self, node: Pred, lo: int, hi: int) -> np.ndarray:
        out = self._pred(node, lo, hi)
        if np.isnan(out.min()):
            k = lo + int(np.flatnonzero(np.isnan(out))[0])
            used = sorted(formula_signals(node))
            values = ", ".join(f"{s} = {self.signals[s][k]:g}" for s in used)
            where = f"{node.span}: " if node.span is not None else ""
            raise DataError(
                f"{where}predicate '{node}' of spec '{self.spec}' is not a number at "
                f"sample {k} ({values or 'no signal'}): its robustness is undefined there"
            )
        return out

    def const(self, value: bool, lo: int, hi: int) -> np.ndarray:
        return np.full(hi - lo + 1, INF if value else -INF)

    def neg(self, v: np.ndarray) -> np.ndarray:
        return -v

    def fold(self, node: And | Or, lo: int, hi: int, child: Callable[[Node], np.ndarray]):
        """min (``and``) / max (``or``) of the children, folded left to right as they are
        evaluated (``child`` evaluates one); predicates directly below are evaluated here."""
        ext = np.minimum if isinstance(node, And) else np.maximum
        acc: np.ndarray | None = None
        run: list[Pred] = []  # predicates folded in since the last NaN check
        for i, c in enumerate(node.args):
            if isinstance(c, Pred):
                v = self._pred(c, lo, hi)
                run.append(c)
            else:
                self._check(run, acc, lo, hi)  # before c: the same error as child by child
                run = []
                v = child(c)
            acc = v if acc is None else ext(acc, v) if i == 1 else ext(acc, v, out=acc)
        self._check(run, acc, lo, hi)
        return acc

    def _check(self, run: list[Pred], acc: np.ndarray | None, lo: int, hi: int) -> None:
        """The error of the first predicate of ``run`` that is NaN, if the fold ``acc`` (which
        they are folded into, NaN-free otherwise) shows one."""
        if run and np.isnan(acc.min()):  # type: ignore[union-attr]
            for p in run:
                self.pred(p, lo, hi)

    def iff(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            d = -np.abs(left - right)
        # inf - inf: both sides equally (un)satisfied, the robustness is 0 (RTAMT: nan).
        return np.where(np.isnan(d), 0.0, d)

    def _window(self, v: np.ndarray, a: int, b: int | None, lo: int, hi: int, ext: str):
        w = None if b is None else b - a + 1
        fill = INF if ext == "min" else -INF
        return _pad_to(_forward_window(v, w, ext), hi - lo + 1, fill)

    def window_min(self, v: np.ndarray, a: int, b: int | None, lo: int, hi: int) -> np.ndarray:
        return self._window(v, a, b, lo, hi, "min")

    def window_max(self, v: np.ndarray, a: int, b: int | None, lo: int, hi: int) -> np.ndarray:
        return self._window(v, a, b, lo, hi, "max")

    def until(
        self, p: np.ndarray, q: np.ndarray, a: int, b: int | None, lo: int, hi: int
    ) -> np.ndarray:
        n = hi - lo + 1
        # Values at s = t + a for t = lo..hi, i.e. offsets a..a+n-1 into p and q.
        tail_p, tail_q = p[a:], q[a:]
        v = until_unbounded(tail_p, tail_q)
        if b is not None:
            np.minimum(v, _forward_window(tail_q, b - a + 1, "max"), out=v)
        v = _pad_to(v, n, -INF)
        if a > 0:
            # min of p over [t, t + a): a forward window of length a, starting at t.
            v = np.minimum(v, _forward_window(p, a, "min")[:n])
        return v
