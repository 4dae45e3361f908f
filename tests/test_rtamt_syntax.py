"""RTAMT's syntax, construct by construct (docs/language.md, "RTAMT's syntax"): what is accepted
is checked against robustness computed by hand; what is not is refused with "not supported".

The signals (t = 0..4): x = 3 1 4 1 5, y = 2 7 1 8 2.
"""

import math

import cvxpy as cp
import numpy as np
import pytest

import stlc
from stlc.backends.mip import compile_mip
from stlc.errors import SpecError
from stlc.synth.mip_solvers import run

SIG = {"x": np.array([3.0, 1, 4, 1, 5]), "y": np.array([2.0, 7, 1, 8, 2])}


def formula(text: str) -> stlc.Formula:
    """The formula as a spec file holds it (``stlc eval --formula`` takes the same text)."""
    return stlc.parse(f"signal x, y\nspec main := {text}\n").formula()


def rho(text: str, dt: float = 1.0, t: int = 0) -> float:
    return formula(text).robustness_trace(SIG, dt=dt)[t]


ACCEPTED = [
    # temporal operators, both interval spellings, the one-letter names
    ("always[0:2](x >= 1)", 0.0),           # min(3, 1, 4) - 1
    ("G[0,2] (x >= 1)", 0.0),
    ("eventually[1:3](x > 4)", 0.0),        # max(1, 4, 1) - 4
    ("F[1:3] x > 4", 0.0),
    # until: t'=1 gives min(q(1) = 0, p(0) = 1) = 0, the best of t' = 0, 1, 2 (-5, 0, -6)
    ("(x >= 2) until[0:2] (y >= 7)", 0.0),
    ("(x >= 2) U[0:2] (y >= 7)", 0.0),
    ("always (x >= 1)", 0.0),               # no interval: the whole signal
    # boolean operators and their RTAMT spellings
    ("not (x >= 4)", 1.0),
    ("!(x >= 4)", 1.0),
    ("x >= 2 and y <= 2", 0.0),             # min(1, 0)
    ("x >= 2 & y <= 2", 0.0),
    ("x >= 5 or y >= 1", 1.0),              # max(-2, 1)
    ("x >= 5 | y >= 1", 1.0),
    ("x >= 5 implies y >= 1", 2.0),         # max(-(-2), 1)
    ("x >= 5 -> y >= 1", 2.0),
    ("x >= 5 iff y >= 1", -3.0),            # -|-2 - 1|
    ("x >= 5 <-> y >= 1", -3.0),
    ("x >= 5 xor y >= 1", 3.0),             # RTAMT: |-2 - 1|
    # comparisons, RTAMT's !== included
    ("x == 3", 0.0), ("x !== 1", 2.0), ("x < 4", 1.0), ("x <= 4", 1.0), ("x > 2", 1.0),
    # arithmetic and functions
    ("abs(x - 5) >= 1", 1.0), ("sqrt(x) >= 1", math.sqrt(3) - 1), ("exp(x) >= 1", math.e**3 - 1),
    ("pow(x, 2) >= 9", 0.0), ("ln(x) >= 0", math.log(3)), ("x * 2 - y / 2 >= 0", 5.0),
    ("-x <= 0", 3.0),
    # literals
    ("true", math.inf), ("TRUE", math.inf), ("false", -math.inf), ("FALSE", -math.inf),
    ("x >= 2.5e0", 0.5),
    # unbounded intervals (an extension: RTAMT has none)
    ("always[0:inf](x >= 1)", 0.0),         # min of all - 1
    ("always[2:inf](x >= 2)", -1.0),        # min(4, 1, 5) - 2
    ("eventually[3, inf] (x >= 5)", 0.0),   # max(1, 5) - 5
    # t' >= 1: min(q(1), p(0)) = -1, then -7, min(q(3) = 0, p(0..2) = 2, 0, 3) = 0, then -6
    ("(x >= 1) until[1, inf] (y >= 8)", 0.0),
]  # fmt: skip


@pytest.mark.parametrize("text, want", ACCEPTED)
def test_accepted_formulas_and_their_robustness(text, want):
    assert rho(text) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("text", ["always[0:1 ms](x >= 1)", "always[0:1000 us](x >= 1)",
                                  "always[0:1000000 ns](x >= 1)", "always[0:0.001 s](x >= 1)"])
def test_time_units(text):
    """RTAMT's units s, ms, us, ns: at dt = 0.5 ms, 1 ms is two samples (min(3, 1, 4) - 1)."""
    assert rho(text, dt=0.0005) == 0.0


def test_unbounded_interval_at_every_time():
    phi = formula("always[2:inf](x >= 2)")
    # t = 0: min(4, 1, 5) - 2; t = 1: min(1, 5) - 2; t = 2: 5 - 2; then empty windows
    assert phi.robustness_trace(SIG).tolist() == [-1, -1, 3, math.inf, math.inf]
    assert phi.horizon() == 2  # [2, inf] needs the samples up to t + 2, like always[2, 2]
    assert stlc.parse(str(phi)).formula() == phi  # the printer writes [2, inf]
    assert "[2, inf]" in str(phi)


@pytest.mark.parametrize("text", ["always[2:inf](x >= 2)", "eventually[3, inf] (x >= 5)",
                                  "(x >= 1) until[1, inf] (y >= 8)"])
def test_unbounded_intervals_compile_to_the_monitors_value(text):
    """The MIP backend reads [a, inf] as the monitor does (signals as constants)."""
    phi = formula(text)
    enc = compile_mip(phi, SIG)
    if enc.static:
        value = float(enc.rho.value)
    else:
        out = run(cp.Problem(cp.Maximize(enc.rho), enc.constraints), "HIGHS")
        assert out.status == "optimal"
        value = float(enc.rho.value)
    assert value == pytest.approx(phi.robustness(SIG), abs=1e-9)


def test_rtamt_declarations_and_comments():
    spec = stlc.parse(
        "input float x;  // a signal\n"
        "output float y\n"
        "int k\n"
        "/* a constant,\n   over two lines */ const float c = 2;\n"
        "const int n = 1\n"
        "spec main := always[0:n + 1](x >= c - 1) and y <= 8\n"
    )
    assert spec.signals == ("x", "y", "k") and spec.params["c"].kind == "real"
    assert spec.params["n"].kind == "int"
    assert spec.formula().robustness({**SIG, "k": np.zeros(5)}) == 0.0


NOT_SUPPORTED = [
    ("historically[0:2](x >= 1)", "not supported: 'historically' (a past-time operator)"),
    ("once[0:2](x >= 1)", "not supported: 'once' (a past-time operator)"),
    ("(x >= 1) since[0:2] (y >= 2)", "not supported: 'since' (a past-time operator)"),
    ("prev (x >= 1)", "not supported: 'prev' (the previous sample"),
    ("s_prev (x >= 1)", "not supported: 's_prev'"),
    ("next (x >= 1)", "not supported: 'next' (the next sample); with sampling period DT "
                      "write at[DT] phi"),
    ("s_next (x >= 1)", "not supported: 's_next'"),
    ("rise(x >= 1)", "not supported: 'rise'"),
    ("fall(x >= 1)", "not supported: 'fall'"),
    ("(x >= 1) unless[0:2] (y >= 2)", "not supported: 'unless' (weak until)"),
]  # fmt: skip


@pytest.mark.parametrize("text, message", NOT_SUPPORTED)
def test_unsupported_operators_say_so_where_they_are(text, message):
    with pytest.raises(SpecError) as err:
        formula(text)
    assert err.value.message.startswith(message), err.value.message
    word = message.split("'")[1]
    assert (err.value.line, err.value.col) == (2, len("spec main := ") + text.index(word) + 1)


@pytest.mark.parametrize("text, hint", [
    ("H[0:2](x >= 1)", "RTAMT's 'H' is 'historically'"),
    ("O (x >= 1)", "RTAMT's 'O' is 'once'"),
    ("(x >= 1) S (y >= 2)", "RTAMT's 'S' is 'since'"),
    ("X (x >= 1)", "RTAMT's 'X' is 'next'"),
    ("Y (x >= 1)", "RTAMT's 'Y' is 'prev'"),
    ("(x >= 1) W (y >= 2)", "RTAMT's 'W' is 'unless'"),
])  # fmt: skip
def test_rtamt_one_letter_operators_get_a_hint(text, hint):
    """H, O, S, X, Y, W stay free as signal names; an error next to one names the operator."""
    with pytest.raises(SpecError, match="which stlc does not support; here it is a name") as err:
        formula(text)
    assert hint in err.value.message
    assert stlc.parse("signal H, S\nspec main := H >= S").formula().robustness(
        {"H": [2.0], "S": [1.0]}) == 1.0


@pytest.mark.parametrize("text, message", [
    ("input complex z\nspec main := true", "not supported: complex signals"),
    ("input float z = 3\nspec main := true", "not supported: a variable with a value"),
    ("specification s\nsignal x", "RTAMT's 'specification NAME' header is not supported"),
    ("from a import b\nsignal x", "RTAMT's imports are not supported"),
    ("@ topic(x, y)\nsignal x", "RTAMT's annotations (@topic) are not supported"),
    ("signal x\nout = always (x >= 1)", "an RTAMT assertion 'NAME = phi' is written 'spec NAME := phi'"),
    ("signal next", "'next' is a reserved word; it cannot be used as a name"),
])  # fmt: skip
def test_rtamt_file_structure_that_is_refused(text, message):
    with pytest.raises(SpecError) as err:
        stlc.parse(text).formula()
    assert message in err.value.message
