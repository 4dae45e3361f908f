"""The smooth robustness of the CasADi backend against the exact monitor, its documented error
bound, its soundness, and finite differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from stlc.backends.smooth import compile_smooth, compile_smooth_lifted
from stlc.core import (
    Always,
    And,
    Apply,
    Const,
    Eventually,
    Iff,
    Node,
    Not,
    Num,
    Or,
    Pred,
    Signal,
    Until,
)
from stlc.errors import DataError, SpecError
from stlc.formula import Formula
from stlc.robustness import horizon
from tests.strategies import (
    SIGNALS,
    formulas,
    linear_exprs,
    piecewise_exprs,
    predicates,
    signal_arrays,
)

SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


def smooth_function(node: Node, length: int, method: str = "lse") -> ca.Function:
    """rho~ as a function of (x, y, k), compiled once over symbols."""
    syms = {s: ca.SX.sym(s, length) for s in SIGNALS}
    k = ca.SX.sym("k")
    rho = compile_smooth(Formula(node, SIGNALS), syms, method=method, k=k)
    return ca.Function("rho", [*syms.values(), k], [rho])


def log_levels(node: Node, length: int) -> float:
    """sum of ln(m) over nested smooth operators along the worst path (locomotion.md s. 4).

    min/max are 1-Lipschitz, so errors add along a path; -abs(l - r) of iff adds the errors
    of both operands. m is the number of operands (a window cut at the end has fewer).
    """
    if isinstance(node, Pred):
        return expr_levels(node.margin) + (math.log(2) if node.op in ("==", "!=") else 0.0)
    if isinstance(node, Const):
        return 0.0
    if isinstance(node, Not):
        return log_levels(node.arg, length)
    if isinstance(node, And | Or):
        return math.log(len(node.args)) + max(log_levels(c, length) for c in node.args)
    if isinstance(node, Iff):
        return math.log(2) + log_levels(node.left, length) + log_levels(node.right, length)
    width = length if node.b is None else min(int(node.b - node.a) + 1, length)
    if isinstance(node, Always | Eventually):
        return math.log(width) + log_levels(node.arg, length)
    inner = length if node.b is None else min(int(node.b) + 1, length)
    sub = max(log_levels(node.left, length), log_levels(node.right, length))
    return math.log(width) + math.log(inner) + sub


def expr_levels(e) -> float:
    """The same for a predicate's margin: abs(a) = max~(a, -a), min, max are smooth too;
    a constant factor scales the error of its operand."""
    if isinstance(e, Apply):
        sub = [expr_levels(a) for a in e.args]
        if e.fn in ("+", "-"):
            return sub[0] + sub[1]
        if e.fn == "neg":
            return sub[0]
        if e.fn == "*":
            c, a = (e.args[0].value, sub[1]) if isinstance(e.args[0], Num) else (
                e.args[1].value, sub[0])
            return abs(c) * a
        if e.fn in ("abs", "min", "max"):
            return max(sub) + math.log(2)
        raise AssertionError(f"no bound for {e.fn}")
    return 0.0


ALL_OPS = ("not", "and", "or", "iff", "always", "eventually", "until")


@st.composite
def cases(draw, max_bound: int = 4, ops=ALL_OPS, exprs=linear_exprs,
          pred_ops=(">=", "<=", ">", "<")):  # fmt: skip
    node = draw(formulas(max_bound=max_bound, ops=ops, exprs=exprs, pred_ops=pred_ops))
    need = horizon(node) + 1
    return node, draw(signal_arrays(min_length=need, max_length=need + 8))


def check_bound(node: Node, sig: dict[str, np.ndarray]) -> None:
    length = len(sig["x"])
    exact = Formula(node, SIGNALS).robustness(sig)
    fn = smooth_function(node, length)
    levels = log_levels(node, length)
    for k in (1.0, 10.0, 100.0, 1000.0):
        approx = float(fn(sig["x"], sig["y"], k))
        if math.isinf(exact):
            assert approx == exact
        else:
            assert abs(approx - exact) <= levels / k + 1e-9 * (1 + abs(exact))


@SETTINGS
@given(cases())
def test_lse_within_bound_and_converges(case):
    check_bound(*case)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(max_bound=12))
def test_lse_bound_with_long_windows(case):
    # Windows longer than DIRECT_WINDOW go through the block prefix/suffix decomposition.
    check_bound(*case)


PIECEWISE = {"exprs": piecewise_exprs, "pred_ops": (">=", "<=", "==", "!=")}


@SETTINGS
@given(cases(**PIECEWISE))
def test_lse_bound_with_smoothed_abs_min_max(case):
    check_bound(*case)


def test_lse_error_shrinks_to_zero():
    x, y = Signal("x"), Signal("y")
    node = And((
        Eventually(0, 10, Pred(x, ">=", Num(1.0))),
        Always(0, 20, Pred(y, "<=", Num(2.0))),
        Until(0, 15, Pred(y, ">=", Num(-2.0)), Pred(x, ">=", Num(0.5))),
    ))  # fmt: skip
    rng = np.random.default_rng(1)
    sig = {"x": rng.uniform(-1, 2, 30), "y": rng.uniform(-3, 3, 30)}
    exact = Formula(node, SIGNALS).robustness(sig)
    fn = smooth_function(node, 30)
    errors = [abs(float(fn(sig["x"], sig["y"], k)) - exact) for k in (1, 10, 100, 1000)]
    assert errors[-1] < 1e-2 < errors[0]
    assert errors[-1] <= log_levels(node, 30) / 1000


def below(approx: float, exact: float) -> bool:
    return approx == exact or approx <= exact + 1e-9 * (1 + abs(exact))


NNF_OPS = ("and", "or", "always", "eventually", "until")


@SETTINGS
@given(cases(ops=NNF_OPS))
def test_sound_under_approximates_on_nnf(case):
    node, sig = case
    exact = Formula(node, SIGNALS).robustness(sig)
    fn = smooth_function(node, len(sig["x"]), method="sound")
    for k in (1.0, 10.0, 100.0):
        approx = float(fn(sig["x"], sig["y"], k))
        assert below(approx, exact)


@SETTINGS
@given(cases(ops=NNF_OPS, **PIECEWISE))
def test_sound_under_approximates_with_abs_min_max(case):
    node, sig = case
    exact = Formula(node, SIGNALS).robustness(sig)
    fn = smooth_function(node, len(sig["x"]), method="sound")
    for k in (1.0, 10.0, 100.0):
        assert below(float(fn(sig["x"], sig["y"], k)), exact)


@settings(max_examples=300, deadline=None)
@given(predicates(exprs=piecewise_exprs, ops=(">=", "<=", "==", "!=")),
       signal_arrays(max_length=1), st.sampled_from([1.0, 10.0]))  # fmt: skip
def test_sound_predicates_under_approximate(pred, sig, k):
    # Alone, a predicate's directed smoothing is not masked by the formula's own slack.
    approx = compile_smooth(Formula(pred, SIGNALS), sig, method="sound", k=k)
    assert below(approx, Formula(pred, SIGNALS).robustness(sig))


@SETTINGS
@given(cases(ops=("not", *NNF_OPS)))
def test_sound_rewrites_negations(case):
    node, sig = case
    try:
        fn = smooth_function(node, len(sig["x"]), method="sound")
    except SpecError:
        assume(False)  # a negated until has no negation normal form
    exact = Formula(node, SIGNALS).robustness(sig)
    approx = float(fn(sig["x"], sig["y"], 10.0))
    assert below(approx, exact)


def test_sound_converges():
    x = Signal("x")
    node = Eventually(0, 10, Pred(x, ">=", Num(1.0)))
    sig = {"x": np.linspace(-1, 2, 12), "y": np.zeros(12)}
    exact = Formula(node, SIGNALS).robustness(sig)
    fn = smooth_function(node, 12, method="sound")
    errors = [exact - float(fn(sig["x"], sig["y"], k)) for k in (1, 10, 100, 1000)]
    assert all(e >= 0 for e in errors)
    assert errors[-1] < 1e-6 and errors == sorted(errors, reverse=True)


@SETTINGS
@given(st.one_of(cases(), cases(**PIECEWISE)), st.sampled_from(["lse", "sound"]))
def test_gradient_matches_central_differences(case, method):
    node, sig = case
    if method == "sound":
        try:
            smooth_function(node, len(sig["x"]), method="sound")
        except SpecError:
            assume(False)
    length = len(sig["x"])
    z = ca.SX.sym("z", 2 * length)
    rho = compile_smooth(Formula(node, SIGNALS), {"x": z[:length], "y": z[length:]},
                         method=method, k=10.0)  # fmt: skip
    assume(not ca.SX(rho).is_constant())
    f = ca.Function("f", [z], [rho])
    grad = ca.Function("g", [z], [ca.gradient(rho, z)])
    z0 = np.concatenate([sig["x"], sig["y"]]) + 0.01  # off the 1/8 grid of ties
    g = np.asarray(grad(z0)).reshape(-1)
    h = 1e-6
    fd = np.empty_like(g)
    for i in range(len(z0)):
        e = np.zeros_like(z0)
        e[i] = h
        fd[i] = (float(f(z0 + e)) - float(f(z0 - e))) / (2 * h)
    assert np.max(np.abs(g - fd)) <= 1e-5 * max(np.max(np.abs(g)), 1e-3)


# ------------------------------------------------------------------------------ details

X, Y = Signal("x"), Signal("y")
P = Pred(X, ">=", Num(1.0))


def values(node: Node, n: int = 12, **kw) -> float:
    sig = {"x": np.linspace(-2, 3, n), "y": np.cos(np.arange(n))}
    return compile_smooth(Formula(node, SIGNALS), sig, **kw)


def test_constants_are_dropped_or_absorb():
    assert values(Always(0, 3, Const(True))) == math.inf
    assert values(Or((Const(True), P))) == math.inf
    assert values(And((Const(False), P))) == -math.inf
    assert values(Or((Const(False), P))) == pytest.approx(values(P))
    assert values(Eventually(0, 5, Or((P, Const(False))))) == pytest.approx(
        values(Eventually(0, 5, P))
    )
    assert values(Iff(Const(True), Const(True))) == 0.0
    assert values(Iff(Const(True), P)) == -math.inf


def test_equality_predicates():
    # x == c has robustness -|x - c|: its smooth form is min~(d, -d), within ln(2)/k.
    node = Pred(X, "==", Num(0.3))
    sig = {"x": np.array([0.0, 1.0]), "y": np.zeros(2)}
    for k in (10.0, 100.0):
        got = compile_smooth(Formula(node, SIGNALS), sig, k=k)
        assert -0.3 - math.log(2) / k <= got <= -0.3
        ne = compile_smooth(Formula(Pred(X, "!=", Num(0.3)), SIGNALS), sig, k=k, method="sound")
        assert 0.3 * math.tanh(0.3 * k) == pytest.approx(ne)  # d tanh(k d): Boltzmann of d, -d


def test_scale_divides_predicate_robustness():
    q = Pred(Y, "<=", Num(0.5))
    node = Always(0, 6, And((P, q)))
    by_hand = Always(0, 6, And((Pred(Apply("/", (Apply("-", (X, Num(1.0))), Num(4.0))), ">=",
                                     Num(0.0)), q)))  # fmt: skip
    for method in ("lse", "sound"):
        want = values(by_hand, method=method)
        assert values(node, method=method, scale={P: 4.0}) == pytest.approx(want)
        assert values(node, method=method, scale=lambda p: 4.0 if p == P else None) == (
            pytest.approx(want)
        )
    # Under "sound", not (x >= 1) becomes x < 1; the mapping still finds its unit.
    neg = Not(Eventually(0, 6, P))
    flipped = Always(0, 6, Pred(Apply("/", (Apply("-", (Num(1.0), X)), Num(4.0))), ">=", Num(0.0)))
    assert values(neg, method="sound", scale={P: 4.0}) == pytest.approx(values(flipped))


def test_mx_and_symbolic_parameters():
    node = Until(0, 5, Pred(X, "<=", Num(2.0)), Pred(Y, ">=", Num(0.5)))
    n = 12
    sig = {"x": np.linspace(-2, 3, n), "y": np.cos(np.arange(n))}
    xm, ym, km, sm = ca.MX.sym("x", n), ca.MX.sym("y", n), ca.MX.sym("k"), ca.MX.sym("s")
    rho = compile_smooth(Formula(node, SIGNALS), {"x": xm, "y": ym}, k=km, scale=sm)
    assert isinstance(rho, ca.MX)
    f = ca.Function("f", [xm, ym, km, sm], [rho])
    assert float(f(sig["x"], sig["y"], 7.0, 2.0)) == pytest.approx(
        values(node, k=7.0, scale=2.0)
    )


def test_bad_input():
    sig = {"x": np.zeros(5), "y": np.zeros(5)}
    phi = Formula(Always(0, 6, P), SIGNALS)
    with pytest.raises(DataError, match="needs 7 samples"):
        compile_smooth(phi, sig)
    with pytest.raises(DataError, match="unknown smooth method"):
        compile_smooth(Formula(P, SIGNALS), sig, method="exact")
    with pytest.raises(DataError, match="k must be a positive"):
        compile_smooth(Formula(P, SIGNALS), sig, k=0.0)
    with pytest.raises(DataError, match="scale of predicate"):
        compile_smooth(Formula(P, SIGNALS), sig, scale=-1.0)
    with pytest.raises(DataError, match="signal 'x' is NaN at sample 2"):
        compile_smooth(Formula(P, SIGNALS), {"x": [0.0, 1.0, np.nan], "y": np.zeros(3)})
    with pytest.raises(DataError, match="missing signal"):
        compile_smooth(Formula(P, SIGNALS), {"y": np.zeros(5)})
    with pytest.raises(DataError, match="mix"):
        compile_smooth(Formula(And((P, Pred(Y, ">=", Num(0.0)))), SIGNALS),
                       {"x": ca.SX.sym("x", 5), "y": ca.MX.sym("y", 5)})  # fmt: skip
    with pytest.raises(SpecError, match="negation normal form"):
        compile_smooth(Formula(Iff(P, P), SIGNALS), sig, method="sound")


@pytest.mark.parametrize("method", ["lse", "sound"])
def test_block_windows_equal_direct_sums(method):
    # Nested long windows need the inner window at many times: the block decomposition must
    # give the same flat smooth operator as summing each window directly.
    from stlc.backends.smooth import operators as smooth

    node = Always(0, 20, Eventually(3, 15, Or((Pred(X, ">=", Num(1.0)), Pred(Y, "<=", Num(
        -0.5))))))  # fmt: skip
    rng = np.random.default_rng(3)
    sig = {"x": rng.uniform(-2, 2, 40), "y": rng.uniform(-2, 2, 40)}
    blocks = compile_smooth(Formula(node, SIGNALS), sig, k=3.0, method=method)
    old = smooth.DIRECT_WINDOW
    try:
        smooth.DIRECT_WINDOW = 1000
        direct = compile_smooth(Formula(node, SIGNALS), sig, k=3.0, method=method)
    finally:
        smooth.DIRECT_WINDOW = old
    assert blocks == pytest.approx(direct, rel=1e-12)
    assert blocks != pytest.approx(Formula(node, SIGNALS).robustness(sig), abs=1e-3)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.tuples(cases(max_bound=8), st.just("lse")),
                 st.tuples(cases(max_bound=8, ops=NNF_OPS), st.just("sound"))),
       st.sampled_from([2, 5]))  # fmt: skip
@example(((Always(0, 1, Iff(Const(False), Const(False))), {"x": np.zeros(2), "y": np.zeros(2)}),
          "lse"), 2)  # a lifted window over constants: rho is a symbol though no signal is
def test_lifted_equals_compile_smooth_at_its_values(case_method, min_terms):
    # At the lifted variables' values the constraints hold and rho is compile_smooth's rho~;
    # the constraints' Jacobian is non-singular in the lifted variables (each r_j enters its
    # own constraint with a non-zero derivative and later ones only through their operands).
    (node, sig), method = case_method
    length = len(sig["x"])
    syms = {s: ca.SX.sym(s, length) for s in SIGNALS}
    phi = Formula(node, SIGNALS)
    lifted = compile_smooth_lifted(phi, syms, method=method, k=4.0, min_terms=min_terms)
    fn = ca.Function("f", [*syms.values(), lifted.variables],
                     [lifted.rho, lifted.constraints])  # fmt: skip
    values = ca.Function("v", [*syms.values()], [lifted.values])(sig["x"], sig["y"])
    rho, g = fn(sig["x"], sig["y"], values)
    expected = compile_smooth(phi, sig, method=method, k=4.0)
    assert float(rho) == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if lifted.variables.numel():
        assert float(ca.mmax(ca.fabs(g))) < 1e-9
        jac = ca.Function("j", [*syms.values(), lifted.variables],
                          [ca.jacobian(lifted.constraints, lifted.variables)])  # fmt: skip
        J = np.array(jac(sig["x"], sig["y"], values))
        assert np.all(np.abs(np.diag(J)) > 0) and np.allclose(np.triu(J, 1), 0)


def test_lifting_makes_the_hessian_sparse():
    # always over the whole horizon at t = 0: one min~ over T terms has a dense T x T Hessian;
    # lifted, the Hessian of the Lagrangian has one entry per operand plus the r row/column.
    T = 60
    x = ca.SX.sym("x", T)
    phi = Formula(Always(0, None, Pred(Apply("*", (X, X)), "<=", Num(4.0))), SIGNALS)
    dense = compile_smooth(phi, {"x": x, "y": ca.SX.zeros(T)}, k=10.0)
    lifted = compile_smooth_lifted(phi, {"x": x, "y": ca.SX.zeros(T)}, k=10.0)
    assert lifted.variables.numel() == 1
    w = ca.vertcat(x, lifted.variables)
    lam = ca.SX.sym("lam", lifted.constraints.numel())
    lagrangian = lifted.rho + ca.dot(lam, lifted.constraints)
    assert ca.hessian(dense, x)[0].nnz() == T * T
    assert ca.hessian(lagrangian, w)[0].nnz() <= 3 * T + 1
