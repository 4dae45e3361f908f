"""Hypothesis strategies for core formulas and signals, shared by the property tests of every
backend (monitor, MIP, smooth)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from stlc.core import (
    Always,
    Apply,
    Const,
    Eventually,
    Iff,
    Node,
    Not,
    Num,
    Pred,
    Signal,
    Until,
    and_of,
    or_of,
)

SIGNALS = ("x", "y")


def numbers(lo: float = -5.0, hi: float = 5.0) -> st.SearchStrategy[float]:
    """Round-ish constants (multiples of 1/4) so that hand-checks and MIPs stay exact."""
    return st.integers(int(lo * 4), int(hi * 4)).map(lambda k: k / 4)


@st.composite
def linear_exprs(draw, signals=SIGNALS):
    """c * s + d, or a sum of two such terms."""
    def term():
        s = Signal(draw(st.sampled_from(signals)))
        c = draw(st.sampled_from([1.0, -1.0, 2.0, 0.5]))
        return s if c == 1.0 else Apply("*", (Num(c), s))

    e = term()
    if draw(st.booleans()):
        e = Apply("+", (e, term()))
    return e


@st.composite
def piecewise_exprs(draw, signals=SIGNALS, depth: int = 2):
    """Linear expressions under abs, min, max, negation and constant factors: piecewise
    linear, with the kinks a smooth backend has to smooth."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        return draw(linear_exprs(signals))
    fn = draw(st.sampled_from(["abs", "min", "max", "neg", "*", "-"]))
    sub = piecewise_exprs(signals, depth - 1)
    if fn in ("abs", "neg"):
        return Apply(fn, (draw(sub),))
    if fn == "*":
        return Apply("*", (Num(draw(st.sampled_from([-2.0, -0.5, 0.5, 3.0]))), draw(sub)))
    return Apply(fn, (draw(sub), draw(sub)))


@st.composite
def predicates(draw, signals=SIGNALS, ops=(">=", "<=", ">", "<"), exprs=linear_exprs):
    return Pred(draw(exprs(signals)), draw(st.sampled_from(ops)), Num(draw(numbers())))


@st.composite
def windows(draw, max_bound: int = 4, unbounded: bool = True):
    """(a, b) in samples; b None (to the end) only with a = 0."""
    if unbounded and draw(st.integers(0, 5)) == 0:
        return 0.0, None
    a = draw(st.integers(0, max_bound))
    return float(a), float(a + draw(st.integers(0, max_bound)))


def formulas(
    signals=SIGNALS,
    max_depth: int = 4,
    ops=("not", "and", "or", "iff", "always", "eventually", "until"),
    pred_ops=(">=", "<=", ">", "<"),
    max_bound: int = 4,
    constants: bool = True,
    exprs=linear_exprs,
) -> st.SearchStrategy[Node]:
    """Random core formulas (respecting the core invariants) built from ``ops``.

    Leave ``"not"``/``"iff"`` out of ``ops`` for formulas in negation normal form.
    ``exprs`` draws the predicates' left-hand sides (e.g. :func:`piecewise_exprs`).
    """
    leaf = predicates(signals, pred_ops, exprs)
    if constants:
        leaf = st.one_of(leaf, leaf, leaf, st.booleans().map(Const))

    def extend(sub):
        options = []
        if "not" in ops:
            options.append(sub.map(Not))
        if "and" in ops:
            options.append(st.lists(sub, min_size=2, max_size=3).map(and_of))
        if "or" in ops:
            options.append(st.lists(sub, min_size=2, max_size=3).map(or_of))
        if "iff" in ops:
            options.append(st.tuples(sub, sub).map(lambda lr: Iff(*lr)))
        w = windows(max_bound)
        if "always" in ops:
            options.append(st.tuples(w, sub).map(lambda t: Always(*t[0], t[1])))
        if "eventually" in ops:
            options.append(st.tuples(w, sub).map(lambda t: Eventually(*t[0], t[1])))
        if "until" in ops:
            options.append(st.tuples(w, sub, sub).map(lambda t: Until(*t[0], t[1], t[2])))
        return st.one_of(options)

    return st.recursive(leaf, extend, max_leaves=2 ** max_depth)


@st.composite
def signal_arrays(draw, min_length: int = 1, max_length: int = 25, signals=SIGNALS):
    """{name: float array (T,)} with values in [-5, 5] on a grid of 1/8."""
    n = draw(st.integers(min_length, max_length))
    return {
        s: np.array(draw(st.lists(st.integers(-40, 40), min_size=n, max_size=n)), float) / 8
        for s in signals
    }
