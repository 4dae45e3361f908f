"""The STL-MPC's transcription (stlc.loco.transcription.Knots): the same knot signals, swing
pin and collision knots whether built on numpy arrays, CasADi symbols or cvxpy variables, each
evaluated by its own library at one plan, and the layout against a hand-written one."""

import casadi as ca
import cvxpy as cp
import numpy as np

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.rom import N_INPUT, N_STATE, GaitParams, NominalGait, Stance, swing_profile
from stlc.loco.transcription import Knots

GAIT = GaitParams()
K = GAIT.knots
ORIGIN = np.array([0.7, -0.2, 0.0])


def _plan():
    x = NominalGait.of(GAIT).state(Stance.RIGHT, 0.12)
    x[4] += 0.3  # off the nominal gait, so that every step differs
    return RomAlipPlanner(GAIT).solve(x, Stance.RIGHT, 0.12, foot=ORIGIN)


def test_the_layout_is_the_plans_rows():
    knots = Knots(3, K)
    hand = [(j, k) for j in range(3) for k in range(K)] + [(2, K)]
    assert knots.rows.tolist() == [j * (K + 1) + k for j, k in hand]
    assert knots.segment.tolist() == [j for j, _ in hand]
    assert knots.n_knots == 3 * (K + 1) and knots.index(2, K) == 3 * (K + 1) - 1


def test_casadi_and_cvxpy_signals_equal_the_numpy_ones():
    plan = _plan()
    knots = plan.grid
    x, u = plan.x.reshape(-1, N_STATE), plan.u.reshape(-1, N_INPUT)
    want = plan.signals()
    X, U, o = ca.SX.sym("x", N_STATE, knots.n_knots), ca.SX.sym("u", N_INPUT, 3 * K), ca.SX.sym("o", 2)
    sym = knots.signals(X.T, U.T, plan.stance, o)
    Xv, Uv = cp.Variable(x.shape), cp.Variable(u.shape)
    Xv.value, Uv.value = x, u
    lin = knots.signals(Xv, Uv, plan.stance, ORIGIN)
    assert set(sym) == set(lin) == set(want)
    for name, value in want.items():
        if name == "side":
            np.testing.assert_array_equal(sym[name], value)
            continue
        f = ca.Function("f", [X, U, o], [sym[name]])
        got = np.asarray(f(x.T, u.T, ORIGIN[:2])).ravel()
        np.testing.assert_allclose(got, value, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(lin[name].value, value, rtol=0, atol=1e-12, err_msg=name)
    # the stance foot of each row: the origin plus the touchdowns, and the feet change at them
    assert want["foot_x"][0] == ORIGIN[0] and np.ptp(want["foot_y"][K:2 * K]) == 0.0
    np.testing.assert_allclose(want["foot_x"][2 * K], ORIGIN[0] + plan.x[0, K, 6] + plan.x[1, K, 6])


def test_the_swing_pin_is_the_alip_profile_on_every_library():
    knots = Knots(3, K)
    elapsed, T0 = 0.1, 0.27
    k = np.array(knots.pinned)
    numeric = knots.swing_height(0, k, elapsed, T0, GAIT)
    np.testing.assert_allclose(numeric, GAIT.swing_height * swing_profile((elapsed + k * T0 / K) / (elapsed + T0)))
    e, t = ca.SX.sym("e"), ca.SX.sym("t")
    f = ca.Function("h", [e, t], [ca.vertcat(*[knots.swing_height(0, i, e, t, GAIT) for i in knots.pinned])])
    np.testing.assert_allclose(np.asarray(f(elapsed, T0)).ravel(), numeric, rtol=0, atol=1e-15)
    np.testing.assert_allclose(knots.swing_height(1, k, elapsed, T0, GAIT),
                               GAIT.swing_height * np.sin(np.pi * k / K) ** 2, atol=1e-15)
    assert knots.swing_height(1, K, elapsed, T0, GAIT) < 1e-15  # the guard: landing at 0


def test_collision_knots_skip_the_measured_state_and_mirror_right_stance():
    legs = (Stance.RIGHT, Stance.LEFT, Stance.RIGHT)
    knots = Knots(3, K).collision_knots(legs)
    assert len(knots) == 3 * (K + 1) - 1 and (0, 0, True) not in knots
    assert all(m == (legs[j] is Stance.RIGHT) for j, _, m in knots)


def test_collision_linearisation_is_the_mirrored_value_and_jacobian():
    """CollisionLinearisation at a plan: g of each constrained knot (mirrored in right stance)
    and its Jacobian with respect to the unmirrored knot state, by finite differences; the
    generic CasADi path and the numpy path of the MLPs agree."""
    from stlc.loco.collision import CollisionModel
    from stlc.loco.rom import mirror
    from stlc.loco.transcription import CollisionLinearisation

    plan = _plan()
    model = CollisionModel.load()
    knots = Knots(plan.n_segments, plan.knots)
    fast = CollisionLinearisation(model, knots, plan.stance)
    generic = CollisionLinearisation(model.casadi("left"), knots, plan.stance)
    v, J, xbar = fast(plan.x)
    v2, J2, _ = generic(plan.x)
    np.testing.assert_allclose(v, v2, atol=1e-12)
    np.testing.assert_allclose(J, J2, atol=1e-12)
    h = 1e-6
    for i in (0, 12, len(fast.at) - 1):
        j, k, mirrored = fast.at[i]
        np.testing.assert_allclose(xbar[i], plan.x[j, k])
        f = lambda s, m=mirrored: model(mirror(s) if m else s)  # noqa: E731
        np.testing.assert_allclose(v[i], f(plan.x[j, k]), atol=1e-6)
        fd = np.stack([(f(plan.x[j, k] + h * e) - f(plan.x[j, k] - h * e)) / (2 * h)
                       for e in np.eye(N_STATE)], axis=1)
        np.testing.assert_allclose(J[i], fd, atol=1e-5)
