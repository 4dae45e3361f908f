"""compile_mip: exactness against the monitor, binary counts, big-M, linearisation, errors."""

from __future__ import annotations

import math
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stlc
from stlc.backends.mip import BigMWarning, compile_mip
from stlc.core import Always, Const, Eventually, Not, Num, Pred, Signal, Until, and_of, or_of
from stlc.errors import DataError, NonlinearPredicateError
from stlc.formula import Formula
from stlc.synth.mip_solvers import run
from tests.strategies import SIGNALS, formulas, signal_arrays

X, Y = Signal("x"), Signal("y")
ALL_OPS = (">=", "<=", ">", "<", "==", "!=")


def maximise(enc, solver="HIGHS", extra=()):
    """Solve with the planner's solver settings (stlc.synth.mip_solvers)."""
    prob = cp.Problem(cp.Maximize(enc.rho), list(enc.constraints) + list(extra))
    out = run(prob, solver)
    assert out.status == "optimal", out.message
    return float(enc.rho.value)


def check_exact(node, sig, encoding, solver):
    phi = Formula(node, SIGNALS)
    want = phi.robustness(sig)
    enc = compile_mip(phi, sig, encoding=encoding)
    if enc.static:  # +/-inf whatever the signal: nothing to solve
        assert float(enc.rho.value) == want
        return
    assert math.isfinite(want)
    assert maximise(enc, solver) == pytest.approx(want, abs=1e-6)


@st.composite
def formula_and_signal(draw, pred_ops=(">=", "<=", ">", "<")):
    node = draw(formulas(pred_ops=pred_ops))
    need = Formula(node, SIGNALS).horizon() + 1
    return node, draw(signal_arrays(min_length=need, max_length=need + 3))


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
@pytest.mark.parametrize("encoding", ["standard", "reduced"])
@settings(max_examples=35, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=formula_and_signal())
def test_max_rho_is_the_monitor_robustness(case, encoding, solver):
    """Acceptance 1: every operator (not, and, or, iff, always, eventually, until, true,
    false), windows cut at the end, signals given as constants."""
    check_exact(*case, encoding, solver)


@pytest.mark.parametrize("encoding", ["standard", "reduced"])
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=formula_and_signal(ALL_OPS))
def test_exact_with_equalities(case, encoding):
    """== and != predicates (-|m| and |m|) as well."""
    check_exact(*case, encoding, "HIGHS")


@pytest.mark.parametrize("encoding", ["standard", "reduced"])
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=formula_and_signal())
def test_exact_on_variables_with_declared_bounds(case, encoding):
    """Signals as decision variables pinned by constraints, big-M from declared bounds."""
    node, sig = case
    phi = Formula(node, SIGNALS)
    want = phi.robustness(sig)
    T = len(sig["x"])
    vars_ = {s: cp.Variable(T) for s in SIGNALS}
    bounds = {s: (float(v.min()) - 1.0, float(v.max()) + 0.5) for s, v in sig.items()}
    enc = compile_mip(phi, vars_, encoding=encoding, bounds=bounds)
    if enc.static:
        assert float(enc.rho.value) == want
        return
    pins = [vars_[s] == sig[s] for s in SIGNALS]
    assert maximise(enc, extra=pins) == pytest.approx(want, abs=1e-6)


# ----------------------------------------------------------------------- binary counts
def binaries(node, T, encoding):
    sig = {"x": np.zeros(T), "y": np.zeros(T)}
    return compile_mip(Formula(node, SIGNALS), sig, encoding=encoding).n_binary


def log_count(k):
    """ceil(log2(k + 1)): binaries of a k-way disjunction in the reduced encoding."""
    return math.ceil(math.log2(k + 1))


P, Q, R, S = (Pred(X, ">=", Num(1.0)), Pred(Y, "<=", Num(0.0)), Pred(X, "<", Num(3.0)),
              Pred(Y, ">", Num(-2.0)))  # fmt: skip


@pytest.mark.parametrize("T", range(1, 12))
def test_eventually_counts(T):
    """eventually[0, T] p: T + 1 binaries (standard) vs ceil(log2(T + 2)) (reduced)."""
    f = Eventually(0.0, float(T), P)
    assert binaries(f, T + 1, "standard") == T + 1
    assert binaries(f, T + 1, "reduced") == log_count(T + 1) == math.ceil(math.log2(T + 2))


@pytest.mark.parametrize(
    ("node", "T", "standard", "reduced"),
    [
        (Always(0.0, 5.0, and_of([P, Q])), 6, 0, 0),  # conjunctions: no binaries
        (or_of([P, Q, R]), 1, 3, log_count(3)),
        (Not(and_of([P, Q])), 1, 2, log_count(2)),  # not(and) is a disjunction
        (Pred(X, "==", Num(1.0)), 1, 0, 0),  # -|x - 1| = min(x - 1, 1 - x)
        (Pred(X, "!=", Num(1.0)), 1, 2, log_count(2)),  # |x - 1| = max(...)
        (and_of([or_of([P, Q]), or_of([R, S])]), 1, 4, 2 * log_count(2)),
        # nested disjunctions with one parent are flattened: one 8-way choice
        (Eventually(0.0, 3.0, or_of([P, Q])), 4, 8, log_count(8)),
        # (p or q) at t = 0..3 is shared by the always windows: 4 two-way choices, plus the
        # 3-way choice of eventually (15 binaries standard without sharing)
        (Eventually(0.0, 2.0, Always(0.0, 1.0, or_of([P, Q]))), 4, 4 * 2 + 3,
         4 * log_count(2) + log_count(3)),
        # until[0,2] at t = 0: U_2(0) = max(q0, min(p0, U_1(1))), U_1(1) = max(q1, min(p1, q2))
        (Until(0.0, 2.0, P, Q), 3, 2 * 2, 2 * log_count(2)),
        # true/false fold away: (p or false) is p, (q or true) is +inf
        (and_of([or_of([P, Const(False)]), Eventually(0.0, 2.0, Q)]), 3, 3,
         log_count(3)),
    ],
)
def test_binary_counts_match_the_formula(node, T, standard, reduced):
    assert binaries(node, T, "standard") == standard
    assert binaries(node, T, "reduced") == reduced


@pytest.mark.parametrize("encoding", ["standard", "reduced"])
def test_branching_priorities_are_the_choices_time_windows(encoding):
    """(eventually[0, 2] always[0, 2] p) and (eventually[0, 3] q) and always[0, 1] (q or r)
    over 5 samples: the choice among 3 windows of 3 samples has priority 2 (samples - 1),
    the choice among 4 single samples and each sample's (q or r) priority 0."""
    f = Formula(and_of([Eventually(0.0, 2.0, Always(0.0, 2.0, P)), Eventually(0.0, 3.0, Q),
                        Always(0.0, 1.0, or_of([Q, R]))]), SIGNALS)  # fmt: skip
    enc = compile_mip(f, {"x": np.zeros(5), "y": np.zeros(5)}, encoding=encoding)
    width = {"standard": lambda k: k, "reduced": log_count}[encoding]
    ranks = enc.priorities()
    assert ranks.shape == (enc.n_binary,)
    assert sorted(ranks) == sorted([0] * (width(4) + 2 * width(2)) + [2] * width(3))
    assert compile_mip(Formula(P, SIGNALS), {"x": np.zeros(1), "y": np.zeros(1)}
                       ).priorities().size == 0  # fmt: skip


def test_not_eventually_needs_no_binaries():
    """not eventually p = always not p: a conjunction of the negated predicates."""
    f = Not(Eventually(0.0, 4.0, or_of([P, Q])))
    assert binaries(f, 5, "standard") == binaries(f, 5, "reduced") == 0


# ------------------------------------------------------------------------------- big-M
def test_big_m_too_small_cuts_solutions():
    """eventually[0,1] x >= 0 on x = (-10, 5): robustness 5, reached at t = 1. Choosing t = 1
    leaves the row at t = 0 inactive: it needs M >= rho - m(0) = 5 - (-10) = 15."""
    f = Formula(Eventually(0.0, 1.0, Pred(X, ">=", Num(0.0))), ("x",))
    sig = {"x": np.array([-10.0, 5.0])}
    assert f.robustness(sig) == 5.0
    enc = compile_mip(f, sig)
    assert enc.big_m == 15.0  # derived from the values: exactly what is needed
    assert maximise(enc) == pytest.approx(5.0)
    assert maximise(compile_mip(f, sig, big_m=15.0)) == pytest.approx(5.0)
    # M = 10: choosing t = 1 gives rho <= m(0) + M = 0; the MIP silently returns 0, not 5
    assert maximise(compile_mip(f, sig, big_m=10.0)) == pytest.approx(0.0)
    # declared bounds that the signal leaves: M = 5 - (-1) = 6, rho <= -10 + 6 = -4 at t = 1,
    # so the best choice is t = 0 (rho <= -10)... the optimum drops to max(-10, -4) = -4
    x = cp.Variable(2)
    enc = compile_mip(f, {"x": x}, bounds={"x": (-1.0, 5.0)})
    assert maximise(enc, extra=[x == sig["x"]]) == pytest.approx(-4.0)


def test_rho_never_exceeds_the_robustness_whatever_m():
    """Soundness: a wrong M only cuts; over random choices of M the optimum is <= rho."""
    rng = np.random.default_rng(3)
    node = and_of([Eventually(0.0, 4.0, and_of([P, Q])), Always(0.0, 4.0, or_of([R, S]))])
    phi = Formula(node, SIGNALS)
    for _ in range(10):
        sig = {s: rng.uniform(-4, 4, 5) for s in SIGNALS}
        want = phi.robustness(sig)
        for m in (0.0, 0.5, 2.0, 100.0):
            enc = compile_mip(phi, sig, big_m=m)
            out = run(cp.Problem(cp.Maximize(enc.rho), enc.constraints), "HIGHS")
            if out.status == "optimal":
                assert enc.rho.value <= want + 1e-8


def test_default_bounds_warn_and_name_the_signal():
    f = Formula(Eventually(0.0, 2.0, Pred(X, ">=", Num(0.0))), ("x",))
    with pytest.warns(BigMWarning, match=r"signal\(s\) x.*1000"):
        enc = compile_mip(f, {"x": cp.Variable(3)})
    assert enc.warnings and enc.big_m == pytest.approx(1000.0 + 1000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compile_mip(f, {"x": cp.Variable(3)}, bounds={"x": (-1, 1)})  # no warning


# --------------------------------------------------------------------------- nonlinear
SPEC = """signal x, y
spec ring := always[0, 2] (x^2 + y^2 >= 1)
spec lin := eventually[0, 2] (x + 2 * y >= 1)
"""


def test_nonlinear_predicate_is_a_located_error():
    phi = stlc.parse(SPEC, filename="ring.stl").formula("ring")
    sig = {"x": cp.Variable(3), "y": cp.Variable(3)}
    with pytest.raises(NonlinearPredicateError) as info:
        compile_mip(phi, sig, bounds={"x": (-2, 2), "y": (-2, 2)})
    err = info.value
    assert (err.filename, err.line) == ("ring.stl", 2)
    assert "x ^ 2 + y ^ 2 >= 1" in str(err) and "linearize_at" in str(err)
    assert str(err).startswith("ring.stl:2:")
    with pytest.raises(NonlinearPredicateError, match="no values for y"):
        compile_mip(phi, sig, linearize_at={"x": np.ones(3)})


def test_linearisation_is_the_tangent_plane():
    """Linearised at (x0, y0), x^2 + y^2 - 1 becomes 2 x0 x + 2 y0 y - x0^2 - y0^2 - 1: the
    MIP's robustness at a pinned signal is the min of the tangent values there."""
    phi = stlc.parse(SPEC).formula("ring")
    x0, y0 = np.array([1.0, 0.5, -2.0]), np.array([0.0, 1.5, 1.0])
    xs, ys = np.array([1.2, 0.4, -1.0]), np.array([0.3, 1.0, 0.5])
    x, y = cp.Variable(3), cp.Variable(3)
    enc = compile_mip(phi, {"x": x, "y": y}, bounds={"x": (-3, 3), "y": (-3, 3)},
                      linearize_at={"x": x0, "y": y0})  # fmt: skip
    tangent = 2 * x0 * xs + 2 * y0 * ys - x0**2 - y0**2 - 1
    assert maximise(enc, extra=[x == xs, y == ys]) == pytest.approx(tangent.min())
    # at the expansion point the linearisation is exact: the monitor's robustness
    enc = compile_mip(phi, {"x": x, "y": y}, bounds={"x": (-3, 3), "y": (-3, 3)},
                      linearize_at={"x": x0, "y": y0})  # fmt: skip
    got = maximise(enc, extra=[x == x0, y == y0])
    assert got == pytest.approx(phi.robustness({"x": x0, "y": y0}))


def test_affine_predicates_need_no_linearisation():
    phi = stlc.parse(SPEC).formula("lin")
    sig = {"x": np.array([0.0, 1.0, 3.0]), "y": np.array([0.0, 0.5, -1.0])}
    enc = compile_mip(phi, sig, linearize_at={"x": np.zeros(3), "y": np.zeros(3)})
    assert maximise(enc) == pytest.approx(phi.robustness(sig))


# ------------------------------------------------------------------------------ errors
def test_missing_signal_and_short_horizon():
    phi = Formula(Eventually(0.0, 4.0, and_of([P, Q])), SIGNALS)
    with pytest.raises(DataError, match=r"missing signal\(s\) y"):
        compile_mip(phi, {"x": np.zeros(5)})
    with pytest.raises(DataError, match=r"too short.*needs 5"):
        compile_mip(phi, {"x": np.zeros(4), "y": np.zeros(4)})
    with pytest.raises(DataError, match="unknown encoding"):
        compile_mip(phi, {"x": np.zeros(5), "y": np.zeros(5)}, encoding="sos2")
    with pytest.raises(DataError, match="common length"):
        compile_mip(phi, {"x": np.zeros(5), "y": np.zeros(6)})


def test_bound_not_a_multiple_of_dt_is_located():
    phi = stlc.parse("signal x\nspec s := eventually[0, 0.75] x >= 1\n", "dt.stl").formula()
    with pytest.raises(stlc.SpecError, match=r"dt.stl:2:.*multiple of dt"):
        compile_mip(phi, {"x": np.zeros(5)}, dt=0.5)


def test_static_formulas_have_no_constraints():
    sig = {"x": np.zeros(3), "y": np.zeros(3)}
    enc = compile_mip(Formula(or_of([P, Not(Const(False))]), SIGNALS), sig)
    assert enc.static and enc.rho.value == math.inf and not enc.constraints
    enc = compile_mip(Formula(and_of([Eventually(0.0, 2.0, P), Const(False)]), SIGNALS), sig)
    assert enc.static and enc.rho.value == -math.inf


def test_pair_bound_is_the_lp_optimum():
    """_pair_sup (closed form over the mixing weight) against scipy's LP for
    max_{s in box} min(a1 s + c1, a2 s + c2) on random pairs."""
    from scipy.optimize import linprog

    from stlc.backends.mip.expand import pair_sup as _pair_sup

    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(1, 4))
        a1, a2 = rng.integers(-3, 4, n).astype(float), rng.integers(-3, 4, n).astype(float)
        c1, c2 = rng.normal(), rng.normal()
        lo = rng.uniform(-5, 0, n)
        hi = lo + rng.uniform(0, 5, n)
        # variables (s, r): maximise r with r <= a_i s + c_i
        res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.array([np.r_[-a1, 1.0], np.r_[-a2, 1.0]]),
                      b_ub=[c1, c2], bounds=[*zip(lo, hi, strict=True), (None, None)])  # fmt: skip
        got = _pair_sup(a1.tolist(), c1, a2.tolist(), c2, lo.tolist(), hi.tolist())
        assert got == pytest.approx(-res.fun, abs=1e-9)


def test_box_robustness_bound_tightens_big_m():
    """inside [0,1]^2 with |x|, |y| <= 10: rho <= 0.5 (the half-width), not 10 as intervals of
    single predicates say; so the largest M is 0.5 - (0 - 10) = 10.5 instead of 20."""
    box = and_of([Pred(X, ">=", Num(0.0)), Pred(X, "<=", Num(1.0)), Pred(Y, ">=", Num(0.0)),
                  Pred(Y, "<=", Num(1.0))])  # fmt: skip
    phi = Formula(Eventually(0.0, 1.0, box), SIGNALS)
    sig = {s: cp.Variable(2) for s in SIGNALS}
    enc = compile_mip(phi, sig, bounds={s: (-10, 10) for s in SIGNALS})
    assert enc.big_m == pytest.approx(10.5)
    assert maximise(enc) == pytest.approx(0.5)  # signals free within their bounds


# ------------------------------------------------------------------------------ MIP starts
@pytest.mark.parametrize("encoding", ["standard", "reduced"])
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=formula_and_signal(ALL_OPS))
def test_mip_start_satisfies_every_row_with_the_monitor_rho(case, encoding):
    """The start of .start (stlc.backends.mip.start) at signal values y: rho is the monitor's
    robustness at y, and with the signal variables fixed at y every row of the encoding holds
    at the start's values (checked by cvxpy's own constraint residuals)."""
    node, sig = case
    phi = Formula(node, SIGNALS)
    T = len(sig["x"])
    vars_ = {s: cp.Variable(T) for s in SIGNALS}
    bounds = {s: (float(v.min()) - 1.0, float(v.max()) + 0.5) for s, v in sig.items()}
    enc = compile_mip(phi, vars_, encoding=encoding, bounds=bounds)
    start = enc.start(sig)
    assert start.rho == pytest.approx(phi.robustness(sig), abs=1e-9)
    if enc.static:
        return
    for s in SIGNALS:
        vars_[s].value = sig[s]
    for var, value in start.values.items():
        var.value = value
    if enc.binaries is not None:
        assert set(np.unique(enc.binaries.value)) <= {0.0, 1.0}
    lo, hi = enc.aux.attributes["bounds"]
    assert np.all(enc.aux.value >= lo - 1e-9) and np.all(enc.aux.value <= hi + 1e-9)
    for con in enc.constraints:
        assert np.max(con.violation()) <= 1e-9, con


def test_mip_start_rejects_bad_signals():
    phi = Formula(Eventually(0, 2, Pred(X, ">=", Num(1.0))), ("x",))
    enc = compile_mip(phi, {"x": cp.Variable(4)}, bounds={"x": (-5, 5)})
    with pytest.raises(DataError, match="no values for signal 'x'"):
        enc.start({"y": np.zeros(4)})
    with pytest.raises(DataError, match=r"shape \(3,\), expected \(4,\)"):
        enc.start({"x": np.zeros(3)})
    with pytest.raises(DataError, match="not finite"):
        enc.start({"x": np.array([0.0, np.nan, 0.0, 0.0])})


def _knapsack() -> tuple[cp.Problem, cp.Variable]:
    """max value of picked items (binaries z) under a weight cap, with an L1 cost on a
    continuous y tied to the picks (cvxpy adds auxiliary columns for |y|)."""
    z, y = cp.Variable(6, boolean=True), cp.Variable(6)
    w, v = np.array([3.0, 4, 5, 6, 2, 7]), np.array([4.0, 5, 7, 8, 3, 9])
    problem = cp.Problem(cp.Maximize(v @ z - 0.1 * cp.norm1(y)),
                         [w @ z <= 12, y >= z - 0.5, y <= 2])  # fmt: skip
    return problem, z


def test_a_start_of_the_integers_is_completed_by_the_lp_over_the_rest():
    from stlc.synth.mip_solvers import _columns, _completed, _highs_model, _Standard

    problem, z = _knapsack()
    data = problem.get_problem_data("SCIP")[0]
    form = _Standard.of(data)
    picks = np.array([1.0, 1, 1, 0, 0, 0])  # weight 12: feasible, not optimal
    partial = _columns(data, {z: picks})
    assert partial[0].size < form.c.size  # y and cvxpy's columns for |y| are left out
    cols, x = _completed(form, partial, _highs_model(form, False))
    assert cols.size == form.c.size
    rows = form.n_eq + form.n_leq
    ax = form.A[:rows] @ x
    assert np.allclose(ax[: form.n_eq], form.b[: form.n_eq], atol=1e-7)
    assert np.all(ax[form.n_eq :] <= form.b[form.n_eq : rows] + 1e-7)
    assert set(partial[0]) == set(form.integer) and np.array_equal(x[partial[0]], picks)
    # the LP's continuous part is the best one for those picks: y = z - 0.5 where z = 1
    # (|y| = 0.5), y = 0 where z = 0; the objective (minimised: -value + cost) says so
    assert float(form.c @ x) == pytest.approx(-(4 + 5 + 7) + 0.1 * 3 * 0.5, abs=1e-7)
    # an infeasible pick (weight 25) has no completion: no start is handed over
    heavy = _columns(data, {z: np.ones(6)})
    assert _completed(form, heavy, _highs_model(form, False))[0].size == 0


def test_scip_meta_settings_keep_the_optimum_and_a_bad_one_is_an_error():
    problem, z = _knapsack()
    base = run(problem, "SCIP")
    best = problem.value
    fast = run(problem, "SCIP", solver_options={"emphasis": "easycip", "heuristics": "off"},
               start={z: np.array([1.0, 1, 1, 0, 0, 0])})  # fmt: skip
    assert base.status == fast.status == "optimal"
    assert problem.value == pytest.approx(best, abs=1e-6)
    bad = run(problem, "SCIP", solver_options={"heuristics": "sometimes"})
    assert bad.status == "error" and "no heuristics setting 'sometimes'" in bad.message


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_a_completed_start_gives_scip_the_same_optimum(seed):
    """Random small MILPs with an L1 cost (cvxpy's auxiliary columns are not in the start):
    SCIP from the completed start reaches the optimum of SCIP without a start, and the start
    handed over is feasible with the given integers."""
    from stlc.synth.mip_solvers import _columns, _completed, _highs_model, _Standard

    rng = np.random.default_rng(seed)
    z, y = cp.Variable(5, boolean=True), cp.Variable(4)
    A, b = rng.normal(size=(3, 4)), rng.normal(size=3)
    cost = rng.uniform(0.1, 1.0, 5) @ z + cp.norm1(A @ y - b)
    constraints = [cp.sum(z) >= 2, y <= 3 * z[:4], y >= -3 * z[:4]]
    problem = cp.Problem(cp.Minimize(cost), constraints)
    assert run(problem, "SCIP").status == "optimal"
    best = problem.value
    picks = np.ones(5)  # always feasible: every y free within +/- 3
    data = problem.get_problem_data("SCIP")[0]
    form = _Standard.of(data)
    cols, x = _completed(form, _columns(data, {z: picks}), _highs_model(form, False))
    assert cols.size == form.c.size
    rows = form.n_eq + form.n_leq
    ax = form.A[:rows] @ x
    assert np.allclose(ax[: form.n_eq], form.b[: form.n_eq], atol=1e-7)
    assert np.all(ax[form.n_eq :] <= form.b[form.n_eq : rows] + 1e-7)
    out = run(problem, "SCIP", start={z: picks},
              solver_options={"emphasis": "easycip", "heuristics": "off"})  # fmt: skip
    assert out.status == "optimal" and out.info["start_given"]
    assert problem.value == pytest.approx(best, rel=1e-4, abs=1e-6)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_a_kept_scip_model_solves_each_parameter_value_as_a_fresh_one(seed):
    """A parametrised MILP (coefficients, equality and inequality right-hand sides, costs as
    cvxpy Parameters) re-solved on one KeptModel: each optimum is that of the same MILP
    written with the values as constants and solved from scratch; the model is built once,
    and a problem of another structure is built afresh in its place."""
    from stlc.synth.mip_solvers import KeptModel

    rng = np.random.default_rng(seed)
    z, y = cp.Variable(4, boolean=True), cp.Variable(3)
    P, q = cp.Parameter((2, 3)), cp.Parameter(2)
    e, w = cp.Parameter(), cp.Parameter(4, nonneg=True)

    def problem(P, q, e, w):
        return cp.Problem(cp.Minimize(w @ z + cp.norm1(y)),
                          [P @ y <= q + 2 * z[:2], cp.sum(y) == e, y <= 4 * z[1:], y >= -4 * z[1:],
                           cp.sum(z) >= 1])  # fmt: skip

    kept_problem, keep = problem(P, q, e, w), KeptModel()
    for _ in range(4):
        # feasible by construction (z = 1, y = y0), so that every round has an optimum
        y0 = rng.uniform(-1, 1, 3)
        P.value = rng.normal(size=(2, 3))
        q.value = P.value @ y0 - 2 + rng.uniform(0, 1, 2)
        e.value, w.value = float(y0.sum()), rng.uniform(0.1, 2.0, 4)
        out = run(kept_problem, "SCIP", keep=keep, start={z: np.ones(4)})
        fresh = problem(P.value, q.value, e.value, w.value)
        assert run(fresh, "SCIP").status == out.status == "optimal"
        assert kept_problem.value == pytest.approx(fresh.value, rel=1e-6, abs=1e-7)
    assert keep.builds == 1
    other = cp.Problem(cp.Minimize(cp.sum(z)), [cp.sum(z) >= 2])
    assert run(other, "SCIP", keep=keep).status == "optimal" and other.value == pytest.approx(2)
    assert keep.builds == 2


def test_partial_starts_on_a_kept_model_and_a_start_with_no_feasible_completion():
    """SCIP keeps partial MIP starts across solves and refuses an eleventh: a kept model that
    took one is built afresh for the next solve, so a dozen re-solves with a start that
    misses an integer all reach the fresh optimum; a start whose integers admit no feasible
    completion leaves the optimum as it is."""
    from stlc.synth.mip_solvers import KeptModel

    a, z, y = cp.Variable(boolean=True), cp.Variable(2, boolean=True), cp.Variable(2)
    q = cp.Parameter(2)

    def problem(q):
        return cp.Problem(cp.Minimize(a + cp.sum(z) + cp.norm1(y)),
                          [y >= q - 2 * cp.hstack([a, z[0]]), y <= 1, a + cp.sum(z) >= 1])  # fmt: skip

    kept_problem, keep = problem(q), KeptModel()
    for i in range(12):
        q.value = np.array([0.1 * i, 3.0 - 0.2 * i])
        out = run(kept_problem, "SCIP", keep=keep, start={z: np.ones(2)})  # a left out
        fresh = problem(q.value)
        assert out.status == run(fresh, "SCIP").status == "optimal", out.message
        assert kept_problem.value == pytest.approx(fresh.value, abs=1e-7)
    assert keep.builds == 12
    q.value = np.array([0.5, 2.5])  # z[0] = 0 leaves y[1] >= 2.5 > 1: no completion
    out = run(kept_problem, "SCIP", keep=keep, start={a: 1.0, z: np.zeros(2)})
    assert out.status == "optimal" and out.info["start_given"]
    assert kept_problem.value == pytest.approx(2.0)  # z[0] = 1, y = (0.5, 0.5)


def test_a_kept_model_that_fails_to_update_is_built_afresh():
    """A kept SCIP model whose update raises is replaced by a new build: the solve still
    reaches the optimum of the new parameter values."""
    from stlc.synth.mip_solvers import KeptModel

    z, y = cp.Variable(3, boolean=True), cp.Variable(2)
    q = cp.Parameter(2)
    problem = cp.Problem(cp.Minimize(cp.sum(z) + cp.norm1(y)), [y >= q - 2 * z[:2], cp.sum(z) >= 1])
    keep = KeptModel()
    q.value = np.array([0.5, 0.5])
    assert run(problem, "SCIP", keep=keep).status == "optimal"

    def broken(form):
        raise RuntimeError("SCIP refused the change")

    keep._update = broken
    q.value = np.array([3.0, -1.0])
    out = run(problem, "SCIP", keep=keep)
    fresh = cp.Problem(cp.Minimize(cp.sum(z) + cp.norm1(y)),
                       [y >= np.array([3.0, -1.0]) - 2 * z[:2], cp.sum(z) >= 1])
    assert run(fresh, "SCIP").status == out.status == "optimal"
    assert problem.value == pytest.approx(fresh.value, abs=1e-7) and keep.builds == 2


def test_assign_sets_parameters_as_their_value_setter_does_and_checks_the_shape():
    """``assign`` gives the problem data of ``Parameter.value = `` (no projection: plain
    parameters only); a wrong shape or a parameter with attributes is a clear error."""
    from stlc.synth.mip_solvers import assign

    y = cp.Variable(3)
    P, q, s = cp.Parameter((2, 3)), cp.Parameter(2), cp.Parameter()
    problem = cp.Problem(cp.Minimize(s * cp.sum(y)), [P @ y <= q, y >= -1])
    rng = np.random.default_rng(7)
    values = {P: rng.normal(size=(2, 3)), q: rng.normal(size=2), s: 0.5}
    for p, v in values.items():
        p.value = v
    by_setter = problem.get_problem_data("SCIP")[0]
    for p in values:
        p.value = np.zeros(p.shape)
    assign(values)
    by_assign = problem.get_problem_data("SCIP")[0]
    for key in ("c", "b"):
        np.testing.assert_array_equal(by_assign[key], by_setter[key])
    assert (by_assign["A"] != by_setter["A"]).nnz == 0
    with pytest.raises(ValueError, match="shape"):
        assign({q: np.zeros(3)})
    with pytest.raises(ValueError, match="attributes"):
        assign({cp.Parameter(nonneg=True): 1.0})
