"""Bad specs: every error is a SpecError at the right place with a useful message."""

import re
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stlc
from stlc.errors import SpecError

BASE = "signal x, y\nparam K: int\nparam c[] = [1, 2]\nparam a = 0.5\n"


def error_of(body: str, name: str | None = None, **params) -> SpecError:
    with pytest.raises(SpecError) as err:
        stlc.parse(BASE + body).formula(name, **params)
    return err.value


# (body, params, expected message (regex), line, column); lines count from the BASE header
SEMANTIC = [
    ("spec main := w >= 1", {}, r"unknown name 'w'", 5, 14),
    ("spec main := x >= 1 and nope", {}, r"unknown spec 'nope'", 5, 25),
    ("spec t(p, q) := x >= p + q\nspec main := t(1)", {}, r"template 't' takes 2 argument\(s\) \(p, q\), got 1", 6, 14),
    ("spec main := eventually[0, K] x >= 0", {}, r"parameter 'K' has no value", 5, 28),
    ("spec main := x >= c[2]", {}, r"index 2 is out of range for 'c' of length 2", 5, 21),
    ("spec main := x >= c[0.5]", {}, r"an array index must be an integer, got 0.5", 5, 21),
    ("spec main := b\nspec b := main", {}, r"definition cycle: spec main -> spec b -> spec main", 6, 11),
    ("let u := v + 1\nlet v := u\nspec main := u >= 0", {}, r"definition cycle: let u -> let v -> let u", 6, 10),
    ("spec main := always[3, 2] x >= 0", {}, r"empty interval \[3, 2\]", 5, 20),
    ("spec main := always[0 - 1, 2] x >= 0", {}, r"time bound -1 is negative", 5, 21),
    ("param x = 1\nspec main := true", {}, r"'x' is already declared \(as a signal at <string>:1:8\)", 5, 1),
    ("spec main := x >= 0", {"Q": 1}, r"unknown parameter\(s\) Q given for spec 'main'", 5, 1),
    ("spec main := always[0, K] x >= 0", {"K": 2.5}, r"parameter 'K' is an int, got 2.5", 2, 1),
    ("spec main := x >= c", {}, r"array parameter 'c' needs an index: c\[i\]", 5, 19),
    ("spec main := x >= a[0]", {}, r"parameter 'a' is not an array", 5, 19),
    ("spec main := always[0, x] x >= 0", {}, r"a time bound must be a constant; this one depends on x", 5, 24),
    ("spec main := x + 1", {}, r"expected a formula, found an expression", 5, 16),
    ("spec main := x >= (y >= 1)", {}, r"expected an expression \(a value\), found a formula", 5, 22),
    ("spec main := x", {}, r"'x' is a signal, not a formula", 5, 14),
    ("spec t(p) := x >= p\nspec main := t", {}, r"template 't' takes 1 argument\(s\): t\(p\)", 6, 14),
    ("spec b := x >= 0\nspec main := b(1)", {}, r"spec 'b' takes no arguments", 6, 14),
    ("spec main := x >= 1 / 0", {}, r"is not a finite real number", 5, 21),
    ("spec main := foo(x) >= 0", {}, r"unknown function 'foo'", 5, 14),
    ("spec main := abs(x, y) >= 0", {}, r"abs takes 1 argument\(s\), got 2", 5, 14),
    ("spec main := x >= len(a)", {}, r"len\(\) takes an array parameter", 5, 23),
    ("spec main := and i in 0..a: x >= 0", {}, r"comprehension bound must be an integer, got 0.5", 5, 26),
    ("spec main := and i in 0..10000000: x >= i", {}, r"would expand to 10000001 formulas", 5, 14),
    ("spec main := x >= xx", {}, r"unknown name 'xx' \(did you mean 'x'\?\)", 5, 19),
    ("spec main := x >= 1\nspec main := y >= 1", {}, r"'main' is already declared", 6, 1),
    ("spec main := c[0] >= 0 and x >= main2\nspec main2 := true", {}, r"'main2' is a spec \(a formula\), not a value", 5, 33),
]


@pytest.mark.parametrize("body, params, message, line, col", SEMANTIC)
def test_semantic_error(body, params, message, line, col):
    e = error_of(body, **params)
    assert re.search(message, e.message), e.message
    assert (e.line, e.col) == (line, col), str(e)
    assert str(e).startswith(f"<string>:{line}:{col}: error: ")


def _raise_site(err: BaseException) -> tuple[str, int]:
    """File and line of the raise statement that threw ``err`` (its innermost frame)."""
    tb = err.__traceback__
    while tb.tb_next is not None:
        tb = tb.tb_next
    return tb.tb_frame.f_code.co_filename, tb.tb_lineno


def test_at_least_fifteen_distinct_semantic_errors():
    """The table exercises at least 15 different checks of the binder, counted by where the
    errors are raised (distinct raise statements), not by the table's own messages."""
    sites = set()
    for body, params, _, _, _ in SEMANTIC:
        with pytest.raises(SpecError) as err:
            stlc.parse(BASE + body).formula(None, **params)
        sites.add(_raise_site(err.value))
    assert all(site[0].endswith(("bind.py", "spec.py", "grammar.py")) for site in sites), sites
    assert len(sites) >= 15, sorted(sites)


def test_unknown_spec_name_and_template_as_main():
    with pytest.raises(SpecError, match=r"no spec named 'zz' \(specs: main\)"):
        stlc.parse(BASE + "spec main := true").formula("zz")
    with pytest.raises(SpecError, match=r"spec 't' is a template with arguments \(p\)"):
        stlc.parse(BASE + "spec t(p) := x >= p").formula("t")
    with pytest.raises(SpecError, match="declares no spec"):
        stlc.parse(BASE).formula()


def test_bound_not_multiple_of_dt_is_located_at_the_interval():
    phi = stlc.parse(BASE + "spec main := x >= 0 until[0, 0.75] y >= 0").formula()
    with pytest.raises(SpecError, match=r"bound 0.75 is not a multiple of dt = 0.5") as err:
        phi.robustness({"x": np.zeros(5), "y": np.zeros(5)}, dt=0.5)
    assert (err.value.line, err.value.col) == (5, 26)


def test_include_cycle_and_missing_include(tmp_path):
    (tmp_path / "a.stl").write_text('signal x\ninclude "b.stl"\n')
    (tmp_path / "b.stl").write_text('include "a.stl"\n')
    with pytest.raises(SpecError, match=r"include cycle: a.stl -> b.stl -> a.stl") as err:
        stlc.load(tmp_path / "a.stl")
    assert err.value.filename.endswith("b.stl") and (err.value.line, err.value.col) == (1, 1)
    (tmp_path / "c.stl").write_text('signal x\n\n  include "nothere.stl"\n')
    with pytest.raises(SpecError, match=r"cannot include 'nothere.stl'") as err:
        stlc.load(tmp_path / "c.stl")
    assert (err.value.line, err.value.col) == (3, 3)
    with pytest.raises(SpecError, match="cannot read spec file"):
        stlc.load(tmp_path / "missing.stl")


def test_syntax_errors_are_located_with_a_caret():
    with pytest.raises(SpecError) as err:
        stlc.parse("signal x\nspec main := always[0, ] x >= 1", filename="f.stl")
    assert str(err.value) == (
        "f.stl:2:24: error: syntax error: expected expression, found ']'\n"
        "  spec main := always[0, ] x >= 1\n"
        "                         ^"
    )


def test_deep_nesting_is_an_error_not_a_crash():
    for text in ("(" * 5000 + "x >= 1" + ")" * 5000, "not " * 5000 + "x >= 1",
                 "-" * 5000 + "x >= 1"):
        with pytest.raises(SpecError, match="nested"):
            stlc.parse("signal x\nspec main := " + text).formula()


# ------------------------------------------------------------------------------------ fuzz

VALID = [
    BASE + "spec main := always[0, 3] (x >= a or eventually[0:K] y <= c[1])",
    BASE + "spec t(p, q) := x - p <= q\nspec main := (and i in 0..1: t(c[i], 0.1)) until y > 0",
    BASE + "let s := sqrt(x^2 + 0.1)\nspec main := G[0:2](s < 3 -> F[1, 2] !(y == 0)) <-> true",
    BASE + "spec main := at[2 s] x >= 1 && (or j in 0..K: y >= j) || false",
]
ALPHABET = string.ascii_letters[:8] + string.digits[:4] + " \n()[]{},:;.+-*/^<>=!&|#\"'_" + "□◇¬∧∨→"


def _check(text: str) -> None:
    try:
        spec = stlc.parse(text)
        for name in spec.specs:
            spec.formula(name, K=2)
    except SpecError as err:
        assert err.line >= 1 and err.col >= 1
        assert re.match(r"<string>:\d+:\d+: error: ", str(err))


FUZZ = settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(st.text(alphabet=ALPHABET, max_size=80))
def test_garbage_only_raises_spec_errors(text):
    _check(text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(VALID))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "swap"]))
        ch = draw(st.sampled_from(ALPHABET))
        if op == "insert":
            text = text[:i] + ch + text[i:]
        elif op == "delete":
            text = text[:i] + text[i + 1:]
        elif op == "replace":
            text = text[:i] + ch + text[i + 1:]
        else:
            j = draw(st.integers(0, len(text)))
            i, j = sorted((i, j))
            text = text[:i] + text[j:j + 5] + text[i:j] + text[j + 5:]
    return text


@FUZZ
@given(mutated())
def test_mutated_valid_specs_only_raise_spec_errors(text):
    _check(text)
