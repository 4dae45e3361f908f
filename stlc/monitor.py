"""The exact monitor: robustness of a core formula on sampled numpy signals.

Costs, for a signal of T samples: predicates and boolean operators O(T); ``always`` and
``eventually`` O(T log w) for a window of w samples, in ceil(log2 w) vectorised passes (a
doubling sliding-window min/max: measured faster than scipy's O(T) ring-buffer filter at every
window up to T = 1e6), an unbounded window in one pass; ``until`` O(T), through the identity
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

Where the time goes at small T is numpy's per-call overhead and fresh memory (page faults),
not arithmetic, so: predicates are compiled once per formula into straight-line numpy calls
that write into their own temporaries (:func:`compile_pred`); ``and``/``or`` fold their
children in one at a time (:meth:`NumpyAlgebra.fold`), a run of predicates in cache-sized
blocks and checked for NaN once, on the folded value (min and max propagate NaN); operations
overwrite their operands.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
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
#: Samples per block when folding a run of predicates (the temporaries then fit in L2).
CHUNK = 16384


def has_nan(v: np.ndarray) -> bool:
    """Whether the float array ``v`` holds a NaN: one reduction (min propagates NaN), no
    boolean array. (Not BLAS's v @ v: OpenBLAS threads it, slow on a busy machine.)"""
    return math.isnan(v.min())


#: A compiled expression: a function of the signal slices {name: array}.
Program = Callable[[Mapping[str, np.ndarray]], Any]
#: A predicate with its program and whether that reads a signal (see :func:`compile_pred`).
CompiledPred = tuple[Pred, Program, bool]


def compile_pred(node: Pred) -> tuple[Program, bool]:
    """The predicate's robustness (``>=``: lhs - rhs, ``<=``: rhs - lhs, ``==``: -|lhs - rhs|,
    ``!=``: |lhs - rhs|) as a function of the signal slices, and whether it reads a signal
    (its value is then an array, else a scalar).

    The function is generated Python: straight-line calls, the very calls of
    :func:`stlc.core.eval_expr` with :data:`NUMPY_FUNCTIONS` on the same operands (so the same
    values), but with no tree to walk and each call writing into the temporary of an earlier
    one where there is one. Constants, signal names and functions reach it as bound names,
    never as text.
    """
    gen = _Codegen()
    lhs, rhs = gen.expr(node.lhs), gen.expr(node.rhs)
    if node.op in ("<=", "<"):
        lhs, rhs = rhs, lhs
    d = gen.call(np.subtract, [lhs, rhs])
    if node.op == "==":
        d = gen.call(np.negative, [gen.call(np.absolute, [d])])
    elif node.op == "!=":
        d = gen.call(np.absolute, [d])
    return gen.function(d), d.is_array


@dataclass(frozen=True)
class _Operand:
    text: str  # a name, or env[name]
    is_array: bool
    temp: bool  # an array of the function's own, free to overwrite


class _Codegen:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.names: dict[str, Any] = {}

    def bind(self, obj: Any) -> str:
        name = f"k{len(self.names)}"
        self.names[name] = obj
        return name

    def expr(self, e: Expr) -> _Operand:
        if isinstance(e, Signal):
            return _Operand(f"env[{self.bind(e.name)}]", True, False)
        if isinstance(e, Num):
            return _Operand(self.bind(e.value), False, False)
        if not isinstance(e, Apply):
            raise TypeError(f"not an expression node: {e!r}")
        return self.call(NUMPY_FUNCTIONS[e.fn], [self.expr(a) for a in e.args])

    def call(self, fn: Callable[..., Any], args: list[_Operand]) -> _Operand:
        call = f"{self.bind(fn)}({', '.join(a.text for a in args)}"
        temp = next((a for a in args if a.temp), None)
        if temp is not None and isinstance(fn, np.ufunc):
            self.lines.append(f"{call}, out={temp.text})")
            return temp
        is_array = any(a.is_array for a in args)
        out = _Operand(f"t{len(self.lines)}", is_array, is_array)
        self.lines.append(f"{out.text} = {call})")
        return out

    def function(self, result: _Operand) -> Program:
        body = "".join(f"    {line}\n" for line in [*self.lines, f"return {result.text}"])
        exec(f"def program(env):\n{body}", self.names)
        return self.names["program"]


def _forward_window(v: np.ndarray, w: int | None, extreme: str) -> np.ndarray:
    """out[i] = min/max of v[i : i + w] (cut at the end); w None: to the end. Overwrites v.

    By doubling: with cur[i] the extremum of v[i : i + k], that of v[i : i + k + s] for s <= k
    is ext(cur[i], cur[i + s]) (cur[i] alone past len - s), so ceil(log2 w) passes, back and
    forth between v and one more array.
    """
    ext = np.minimum if extreme == "min" else np.maximum
    if w is None or w >= len(v):
        return ext.accumulate(v[::-1])[::-1]
    cur, spare, k = v, None, 1
    while k < w:
        s = min(k, w - k)
        nxt = np.empty(len(v)) if spare is None else spare
        ext(cur[:-s], cur[s:], out=nxt[:-s])
        nxt[-s:] = cur[-s:]
        cur, spare, k = nxt, cur, k + s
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
        x_vec = np.minimum(np.maximum(x_vec, lo_b[j], out=out[j]), hi_b[j], out=out[j])
    return out.T.reshape(-1)[:n]


class NumpyAlgebra:
    """The exact algebra of the monitor (values: float arrays over t = lo..hi).

    A predicate that is NaN somewhere (``sqrt(x)`` at x < 0, inf - inf, ...) is a DataError
    naming ``spec`` and the first such sample: min and max would otherwise drop or spread it.

    Every value is an array of its own (never a view of a signal) that only the parent node
    reads, once: operations overwrite their operands instead of allocating, since fresh
    memory (page faults) costs more than the arithmetic.
    """

    def __init__(self, signals: Mapping[str, np.ndarray], length: int, spec: str = "main",
                 programs: dict[int, CompiledPred] | None = None) -> None:  # fmt: skip
        self.signals = signals
        self.length = length
        self.spec = spec
        #: compiled predicates by id (with the node, which keeps the id taken); pass the same
        #: dict to later algebras for the same formula to compile each predicate once
        self.programs = {} if programs is None else programs

    def _env(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        return {k: v[lo : hi + 1] for k, v in self.signals.items()}

    def _pred(self, node: Pred, env: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        """The predicate's values (n of them) on the slices ``env``, not checked for NaN."""
        entry = self.programs.get(id(node))
        if entry is None:
            entry = self.programs[id(node)] = (node, *compile_pred(node))
        out = entry[1](env)
        return out if entry[2] else np.full(n, float(out))

    def pred(self, node: Pred, lo: int, hi: int) -> np.ndarray:
        out = self._pred(node, self._env(lo, hi), hi - lo + 1)
        if has_nan(out):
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
        return np.negative(v, out=v)

    def fold(self, node: And | Or, lo: int, hi: int, child: Callable[[Node], np.ndarray]):
        """min (``and``) / max (``or``) of the children, folded in left to right as they are
        evaluated (``child`` evaluates one); runs of predicates directly below are done here."""
        ext = np.minimum if isinstance(node, And) else np.maximum
        acc: np.ndarray | None = None
        for is_pred, group in itertools.groupby(node.args, key=lambda c: isinstance(c, Pred)):
            if is_pred:
                acc = self._fold_preds(list(group), lo, hi, ext, acc)  # type: ignore[arg-type]
                continue
            for c in group:
                v = child(c)
                acc = v if acc is None else ext(acc, v, out=acc)
        return acc

    def _fold_preds(self, preds: list[Pred], lo: int, hi: int, ext: np.ufunc,
                    acc: np.ndarray | None) -> np.ndarray:  # fmt: skip
        """``acc`` (None: nothing yet) folded with the predicates, CHUNK samples at a time so
        that the temporaries stay in cache, then one NaN check for all of them (the fold
        propagates NaN; the rest of ``acc`` is NaN-free), before any later child: the error
        is the one a check of each predicate in turn would give."""
        n = hi - lo + 1
        out = acc if acc is not None or n <= CHUNK else np.empty(n)
        for s in range(0, n, CHUNK):
            e = min(s + CHUNK, n)
            env = self._env(lo + s, lo + e - 1)
            part = None if acc is None else out[s:e]  # type: ignore[index]
            for p in preds:
                v = self._pred(p, env, e - s)
                part = v if part is None else ext(part, v, out=part)
            if acc is None:
                if out is None:
                    out = part
                else:
                    out[s:e] = part
        if has_nan(out):  # type: ignore[arg-type]
            for p in preds:
                self.pred(p, lo, hi)
        return out  # type: ignore[return-value]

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
        # The windows overwrite q and p: nothing reads them after.
        if b is not None:
            np.minimum(v, _forward_window(tail_q, b - a + 1, "max"), out=v)
        v = _pad_to(v, n, -INF)
        if a > 0:
            # min of p over [t, t + a): a forward window of length a, starting at t.
            v = np.minimum(v, _forward_window(p, a, "min")[:n])
        return v
