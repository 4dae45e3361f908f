"""negation_normal_form keeps the exact robustness and removes every negation."""

from __future__ import annotations

import pytest
from hypothesis import assume, given, settings

from stlc.core import Iff, Node, Not, Num, Pred, Signal, Until, children, negation_normal_form
from stlc.errors import SpecError
from stlc.formula import Formula
from stlc.robustness import horizon
from tests.strategies import SIGNALS, formulas, signal_arrays


def has_not(node: Node) -> bool:
    return isinstance(node, Not) or any(has_not(c) for c in children(node))


@settings(max_examples=150, deadline=None)
@given(formulas(ops=("not", "and", "or", "always", "eventually", "until"),
                pred_ops=(">=", "<=", ">", "<", "==", "!=")), signal_arrays(max_length=40))
def test_nnf_keeps_robustness(node, sig):
    assume(len(sig["x"]) >= horizon(node) + 1)
    try:
        positive = negation_normal_form(node)
    except SpecError:
        assume(False)  # a negated until
    assert not has_not(positive)
    want = Formula(node, SIGNALS).robustness_trace(sig)
    got = Formula(positive, SIGNALS).robustness_trace(sig)
    assert list(got) == list(want)


def test_nnf_refuses_iff_and_negated_until():
    p = Pred(Signal("x"), ">=", Num(0.0))
    with pytest.raises(SpecError, match="'iff' has no negation normal form"):
        negation_normal_form(Iff(p, p))
    with pytest.raises(SpecError, match="negated 'until'"):
        negation_normal_form(Not(Until(0, 2, p, p)))
