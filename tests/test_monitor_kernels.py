"""The monitor's fast paths against straightforward computations of the same thing.

- compiled predicates (generated straight-line numpy, writing into their own temporaries)
  against :func:`stlc.core.eval_expr` on whole arrays, bit for bit (signed zeros, NaN, inf);
- the doubling sliding-window min/max against a loop over the windows;
- and/or folding runs of predicates in chunks (CHUNK made tiny) against the naive reference,
  and at the real CHUNK on a signal longer than it;
- the NaN error: one check per run of predicates gives the error a check of each predicate in
  turn gives (the first NaN predicate in child order, its first NaN sample).
"""

from __future__ import annotations

import pickle
import re
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from reference import trace
from strategies import SIGNALS, formulas, numbers, piecewise_exprs, signal_arrays

import stlc
import stlc.monitor
from stlc.core import FUNCTIONS, NUMPY_FUNCTIONS, Apply, Num, Pred, Signal, eval_expr
from stlc.errors import DataError
from stlc.formula import Formula
from stlc.monitor import _forward_window, compile_pred

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 3.0, np.inf, -np.inf, 1e300, -1e300, 1e-300]


@st.composite
def any_exprs(draw, depth: int = 3):
    """Expressions over every function of the language (transcendental ones too)."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        if draw(st.booleans()):
            return Signal(draw(st.sampled_from(SIGNALS)))
        return Num(draw(st.sampled_from([0.0, -0.0, 2.0, -0.5, 3.25, 1e308])))
    fn = draw(st.sampled_from(sorted(FUNCTIONS)))
    args = [draw(any_exprs(depth - 1)) for _ in range(FUNCTIONS[fn])]
    if all(isinstance(a, Num) for a in args):  # the core's invariant: constants are folded
        args[draw(st.integers(0, len(args) - 1))] = Signal(draw(st.sampled_from(SIGNALS)))
    return Apply(fn, tuple(args))


@st.composite
def special_signals(draw, max_length: int = 12):
    n = draw(st.integers(1, max_length))
    values = st.one_of(st.sampled_from(SPECIAL), st.floats(-1e3, 1e3))
    return {s: np.array(draw(st.lists(values, min_size=n, max_size=n)), float) for s in SIGNALS}


def reference_pred(node: Pred, env: dict[str, np.ndarray]) -> np.ndarray:
    """The predicate as the monitor computed it before compilation: eval_expr on each side."""
    lhs = eval_expr(node.lhs, env, NUMPY_FUNCTIONS)
    rhs = eval_expr(node.rhs, env, NUMPY_FUNCTIONS)
    d = {">=": lambda: lhs - rhs, ">": lambda: lhs - rhs, "<=": lambda: rhs - lhs,
         "<": lambda: rhs - lhs, "==": lambda: -np.abs(lhs - rhs),
         "!=": lambda: np.abs(lhs - rhs)}[node.op]()  # fmt: skip
    return np.broadcast_to(np.asarray(d, dtype=float), next(iter(env.values())).shape)


def bits(v: np.ndarray) -> np.ndarray:
    """The bit patterns, every NaN as one (IEEE leaves a NaN result's sign and payload to the
    operation: cos(inf) ** 1 came out as -nan one way and nan the other)."""
    v = np.ascontiguousarray(v, dtype=float)
    return np.where(np.isnan(v), np.nan, v).view(np.int64)


_X = Signal("x")
_NAN_SIGN = Apply("^", (Apply("cos", (Apply("^", (_X, Num(-0.5))),)), Apply("^", (_X, Num(0.0)))))


@SETTINGS
@given(any_exprs(), st.sampled_from([">=", ">", "<=", "<", "==", "!="]),
       st.one_of(any_exprs(), numbers().map(Num)), special_signals())  # fmt: skip
@example(_NAN_SIGN, ">=", Num(0.25), {"x": np.array([0.0]), "y": np.array([0.0])})  # -nan, nan
def test_compiled_predicate_equals_eval_expr_bit_for_bit(lhs, op, rhs, sig):
    node = Pred(lhs, op, rhs)
    program, is_array = compile_pred(node)
    with np.errstate(all="ignore"):
        expected = reference_pred(node, sig)
        got = program({k: v.copy() for k, v in sig.items()})
    if is_array:
        assert got.shape == expected.shape
    np.testing.assert_array_equal(bits(np.broadcast_to(got, expected.shape)), bits(expected))


@SETTINGS
@given(special_signals())
def test_compiled_predicate_leaves_the_signals_alone(sig):
    # every call writes into a temporary of the program's own, never into a signal
    node = Pred(Apply("-", (Signal("x"), Apply("abs", (Signal("y"),)))), "<=", Signal("y"))
    before = {k: bits(v).copy() for k, v in sig.items()}
    with np.errstate(all="ignore"):
        compile_pred(node)[0](sig)
    for k, v in sig.items():
        np.testing.assert_array_equal(bits(v), before[k])


def test_a_predicate_without_signals_is_a_scalar():
    program, is_array = compile_pred(Pred(Num(1.0), "<=", Num(3.5)))
    assert not is_array and program({}) == 2.5


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(SPECIAL) | st.floats(-10, 10), min_size=1, max_size=80),
       st.one_of(st.none(), st.integers(1, 90)), st.sampled_from(["min", "max"]))  # fmt: skip
def test_doubling_window_equals_a_loop_over_the_windows(values, w, extreme):
    v = np.array(values, float)
    ext = min if extreme == "min" else max
    expected = [ext(values[i:] if w is None else values[i : i + w]) for i in range(len(v))]
    np.testing.assert_array_equal(_forward_window(v.copy(), w, extreme), expected)


@SETTINGS
@given(formulas(ops=("not", "and", "or", "always", "eventually", "until"),
                exprs=piecewise_exprs), signal_arrays(), st.integers(1, 6))  # fmt: skip
def test_folding_predicates_in_chunks_equals_the_reference(node, sig, chunk):
    with mock.patch.object(stlc.monitor, "CHUNK", chunk):
        got = Formula(node, SIGNALS).robustness_trace(sig)
    np.testing.assert_array_equal(got, trace(node, sig))


def test_long_signal_crosses_chunks():
    # F3 of bench/monitor.py on more samples than one chunk, against plain numpy: every
    # predicate on the whole signal, the min over them, the min over each window of 11
    T = 3 * stlc.monitor.CHUNK + 17
    rng = np.random.default_rng(1)
    sig = {"x": rng.normal(size=T).cumsum() * 0.01, "y": rng.normal(size=T)}
    phi = stlc.parse("signal x, y\nspec f := always[0, 10] (and i in 0..19: "
                     "x - 0.1 * i * y >= -3 + 0.1 * i)").formula("f")  # fmt: skip
    preds = [reference_pred(p, sig) for p in phi.node.arg.args]
    conj = np.minimum.reduce(np.stack(preds), axis=0)
    padded = np.concatenate([conj, np.full(10, np.inf)])
    expected = np.lib.stride_tricks.sliding_window_view(padded, 11).min(axis=1)
    np.testing.assert_array_equal(phi.robustness_trace(sig), expected)


SQRT_SIG = {"x": np.array([1.0, -1.0, 4.0, 9.0, 1.0]), "y": np.array([1.0, 1.0, 4.0, -4.0, 1.0])}


@pytest.mark.parametrize("formula, pred, sample", [
    # the first NaN predicate in child order, though y's NaN comes later in time than x's
    ("sqrt(y) >= 0 and sqrt(x) >= 0", "sqrt(y) >= 0", 3),
    ("x >= 0 or sqrt(y) >= 0 or sqrt(x) >= 0", "sqrt(y) >= 0", 3),
    # a temporal child before the run: evaluated (and failing) first
    ("(always[0, 1] sqrt(x) >= 0) and sqrt(y) >= 0", "sqrt(x) >= 0", 1),
    # a run before a temporal child: checked before the child is evaluated
    ("sqrt(y) >= 0 and (always[0, 1] sqrt(x) >= 0)", "sqrt(y) >= 0", 3),
])  # fmt: skip
def test_nan_error_is_that_of_the_first_nan_predicate(formula, pred, sample):
    phi = stlc.parse(f"signal x, y\nspec main := {formula}").formula()
    with pytest.raises(DataError, match=rf"predicate '{re.escape(pred)}' .* at sample {sample} "):
        phi.robustness_trace(SQRT_SIG)


def test_nan_in_a_later_chunk_is_found():
    T = 2 * stlc.monitor.CHUNK + 5
    x = np.ones(T)
    x[T - 3] = -1.0
    phi = stlc.parse("signal x\nspec main := x >= -5 and sqrt(x) >= 0").formula()
    with pytest.raises(DataError, match=rf"'sqrt\(x\) >= 0' .* at sample {T - 3} \(x = -1\)"):
        phi.robustness_trace({"x": x})


def test_an_evaluated_formula_still_pickles():
    # the compiled predicates it keeps are generated functions, left out of its state
    phi = stlc.parse("signal x, y\nspec main := x - 2 * y >= 1 or abs(y) <= 3").formula()
    rho = phi.robustness_trace(SQRT_SIG)
    back = pickle.loads(pickle.dumps(phi))
    assert back == phi and "_programs" not in vars(back)
    np.testing.assert_array_equal(back.robustness_trace(SQRT_SIG), rho)
