"""The one robustness recursion, shared by the exact monitor and the smooth backend.

``evaluate(node, algebra, lo, hi)`` returns the robustness of ``node`` at every sample time
t in ``lo..hi`` as a value of the algebra (a numpy array for the monitor, CasADi expressions for
the smooth backend). The recursion fixes the semantics of language.md once: which times each
subformula is needed at, windows cut at the signal's end, empty windows, and the conversion
of bounds from time units to samples. An :class:`Algebra` supplies only the operations:

==================  ===============================================================
``pred``            rho of a predicate at t = lo..hi
``const``           +inf (true) / -inf (false) at t = lo..hi
``neg``             -v
``conj`` / ``disj`` elementwise min / max of several values over the same times
``fold``            optional, used instead of conj / disj: ``fold(node, lo, hi, child)`` of an
                    and/or node, ``child(c)`` evaluating a child (the monitor folds the
                    children in one at a time instead of holding them all)
``iff``             -abs(l - r)
``window_min/max``  out[t] = min/max of v over t' in [t+a, t+b], cut at the signal's end
``until``           out[t] = max over t' in [t+a, t+b] of min(q(t'), min over [t, t') of p)
==================  ===============================================================

Only the times a parent needs are computed: robustness at t = 0 of ``always[0, 10] p`` asks
for p on 0..10, not on the whole signal.
"""

from __future__ import annotations

from typing import Generic, Protocol, TypeVar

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
    Span,
    Until,
    spec_error,
)

V = TypeVar("V")

#: Tolerance when checking that a bound is a whole number of samples (language.md).
SAMPLE_TOL = 1e-9


class Algebra(Protocol, Generic[V]):
    """The operations the robustness recursion needs; see the module docstring.

    ``length`` is the number of samples T of the signal. For the window operations, ``v``
    holds the child's values at t' = lo + a .. min(hi + b, T - 1) (``b is None``: T - 1); for
    ``until``, ``p`` and ``q`` hold values at t' = lo .. min(hi + b, T - 1). The result holds
    values at t = lo .. hi. ``a`` and ``b`` are in samples.
    """

    length: int

    def pred(self, node: Pred, lo: int, hi: int) -> V: ...
    def const(self, value: bool, lo: int, hi: int) -> V: ...
    def neg(self, v: V) -> V: ...
    def conj(self, vs: list[V]) -> V: ...
    def disj(self, vs: list[V]) -> V: ...
    def iff(self, left: V, right: V) -> V: ...
    def window_min(self, v: V, a: int, b: int | None, lo: int, hi: int) -> V: ...
    def window_max(self, v: V, a: int, b: int | None, lo: int, hi: int) -> V: ...
    def until(self, p: V, q: V, a: int, b: int | None, lo: int, hi: int) -> V: ...


def to_samples(value: float, dt: float, span: Span | None) -> int:
    """A bound in time units as a whole number of samples, or a located error."""
    k = value / dt
    n = round(k)
    if abs(k - n) > SAMPLE_TOL * max(1.0, abs(k)):
        raise spec_error(
            f"bound {value:g} is not a multiple of dt = {dt:g} ({k:.6g} samples); "
            "change the bound or the sampling period",
            span,
        )
    return int(n)


def window(node: Always | Eventually | Until, dt: float) -> tuple[int, int | None]:
    """The node's bounds [a, b] in samples (``b is None``: to the end of the signal)."""
    a = to_samples(node.a, dt, node.span)
    b = None if node.b is None else to_samples(node.b, dt, node.span)
    return a, b


def horizon(node: Node, dt: float = 1.0) -> int:
    """Samples after t that rho(node, t) depends on.

    An unbounded window runs to the end of the signal and counts only its lower bound; for
    until, the usual b + max(horizon(left), horizon(right)).
    """
    if isinstance(node, Pred | Const):
        return 0
    if isinstance(node, Not):
        return horizon(node.arg, dt)
    if isinstance(node, And | Or):
        return max(horizon(c, dt) for c in node.args)
    if isinstance(node, Iff):
        return max(horizon(node.left, dt), horizon(node.right, dt))
    if isinstance(node, Always | Eventually):
        a, b = window(node, dt)
        return (a if b is None else b) + horizon(node.arg, dt)
    if isinstance(node, Until):
        a, b = window(node, dt)
        return (a if b is None else b) + max(horizon(node.left, dt), horizon(node.right, dt))
    raise TypeError(f"not a formula node: {node!r}")


def evaluate(node: Node, alg: Algebra[V], lo: int, hi: int, dt: float = 1.0) -> V:
    """Robustness of ``node`` at t = lo..hi (0 <= lo <= hi < alg.length) in the algebra."""
    last = alg.length - 1
    if isinstance(node, Pred):
        return alg.pred(node, lo, hi)
    if isinstance(node, Const):
        return alg.const(node.value, lo, hi)
    if isinstance(node, Not):
        return alg.neg(evaluate(node.arg, alg, lo, hi, dt))
    if isinstance(node, And | Or):
        fold = getattr(alg, "fold", None)
        if fold is not None:
            return fold(node, lo, hi, lambda c: evaluate(c, alg, lo, hi, dt))
        op = alg.conj if isinstance(node, And) else alg.disj
        return op([evaluate(c, alg, lo, hi, dt) for c in node.args])
    if isinstance(node, Iff):
        return alg.iff(evaluate(node.left, alg, lo, hi, dt), evaluate(node.right, alg, lo, hi, dt))
    if isinstance(node, Always | Eventually):
        a, b = window(node, dt)
        clo, chi = lo + a, last if b is None else min(hi + b, last)
        empty_value = isinstance(node, Always)  # an empty window: +inf / -inf
        if clo > chi:
            return alg.const(empty_value, lo, hi)
        v = evaluate(node.arg, alg, clo, chi, dt)
        op = alg.window_min if isinstance(node, Always) else alg.window_max
        return op(v, a, b, lo, hi)
    if isinstance(node, Until):
        a, b = window(node, dt)
        chi = last if b is None else min(hi + b, last)
        if lo + a > chi:
            return alg.const(False, lo, hi)
        p = evaluate(node.left, alg, lo, chi, dt)
        q = evaluate(node.right, alg, lo, chi, dt)
        return alg.until(p, q, a, b, lo, hi)
    raise TypeError(f"not a formula node: {node!r}")
