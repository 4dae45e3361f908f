"""The LIPM + swing ROM: exact flow against an ODE solver, the Taylor knots against the exact
flow, the reset map, the lateral mirror and the nominal periodic gait."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlc.errors import DataError
from stlc.loco.rom import (
    GaitParams,
    NominalGait,
    Stance,
    discrete_matrices,
    flow,
    mirror,
    reset,
    switch,
    taylor_step,
)

GAIT = GaitParams()
NOM = NominalGait.of(GAIT)


def _ode(x0, u, t, accel=(0.0, 0.0)):
    """Independent reference: integrate the ROM's ODE with a high-accuracy solver."""
    w2 = GAIT.g / GAIT.h

    def rhs(_, s):
        return [s[3], s[4], s[5], w2 * s[0] + accel[0], w2 * s[1] + accel[1], 0.0, *u]

    sol = solve_ivp(rhs, (0, t), x0, rtol=1e-12, atol=1e-13, method="DOP853")
    return sol.y[:, -1]


def _random_states(rng, n, dv=0.1):
    """States around the nominal gait: CoM moved by up to 2 cm, velocities by up to dv."""
    base = NOM.state(Stance.LEFT, 0.0)
    x = np.tile(base, (n, 1))
    x[:, 0:2] += rng.uniform(-0.02, 0.02, (n, 2))
    x[:, 3:5] += rng.uniform(-dv, dv, (n, 2))
    x[:, 6:9] += rng.uniform(-0.1, 0.1, (n, 3))
    return x


def test_exact_flow_matches_ode_solver_with_and_without_push():
    rng = np.random.default_rng(0)
    for x0 in _random_states(rng, 5, dv=1.0):
        u = rng.uniform(-1, 1, 3)
        for accel in ((0.0, 0.0), (6.0, -9.0)):
            got = flow(x0, u, 0.37, GAIT, accel=accel)
            np.testing.assert_allclose(got, _ode(x0, u, 0.37, accel), atol=1e-9)


@pytest.mark.parametrize("T", [GAIT.T_min, 0.3, GAIT.T_nom])
def test_taylor_knots_stay_within_1mm_of_exact_flow_over_a_step(T):
    rng = np.random.default_rng(1)
    x0 = np.vstack([NOM.state(Stance.LEFT, 0.0), NOM.state(Stance.RIGHT, 0.0),
                    _random_states(rng, 50)])
    u = rng.uniform(-1, 1, (len(x0), 3))
    x = x0.copy()
    worst = 0.0
    for k in range(1, GAIT.knots + 1):
        x = taylor_step(x, u, T, GAIT)
        exact = flow(x0, u, k * T / GAIT.knots, GAIT)
        worst = max(worst, np.abs(x[:, :3] - exact[:, :3]).max())
        np.testing.assert_allclose(x[:, 6:], exact[:, 6:], atol=1e-12)  # swing foot: exact
    assert worst < 1e-3


def test_taylor_is_second_order():
    """Halving dt divides the one-knot error by ~8 (local error O(dt^3))."""
    x0 = NOM.state(Stance.LEFT, 0.0)
    errs = [np.abs(taylor_step(x0, np.zeros(3), T, GAIT) - flow(x0, np.zeros(3), T / 10, GAIT))
            .max() for T in (0.4, 0.2)]
    assert 7.0 < errs[0] / errs[1] < 9.0


def test_casadi_and_numpy_give_the_same_dynamics():
    X, U, T = ca.SX.sym("x", 9), ca.SX.sym("u", 3), ca.SX.sym("T")
    f_taylor = ca.Function("f", [X, U, T], [taylor_step(X, U, T, GAIT)])
    f_flow = ca.Function("g", [X, U, T], [flow(X, U, T, GAIT, accel=(1.0, -2.0))])
    f_reset = ca.Function("r", [X], [reset(X)])
    rng = np.random.default_rng(2)
    x, u = rng.normal(size=9), rng.normal(size=3)
    np.testing.assert_allclose(f_taylor(x, u, 0.33).full().ravel(), taylor_step(x, u, 0.33, GAIT))
    np.testing.assert_allclose(f_flow(x, u, 0.33).full().ravel(),
                               flow(x, u, 0.33, GAIT, accel=(1.0, -2.0)))
    np.testing.assert_allclose(f_reset(x).full().ravel(), reset(x))


def test_discrete_matrices_reproduce_the_taylor_step():
    A, B = discrete_matrices(0.35, GAIT)
    rng = np.random.default_rng(3)
    x, u = rng.normal(size=9), rng.normal(size=3)
    np.testing.assert_allclose(A @ x + B @ u, taylor_step(x, u, 0.35, GAIT), atol=1e-14)


def test_reset_map_round_trip_and_world_positions():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(20, 9))
    np.testing.assert_allclose(reset(reset(x)), x, atol=1e-15)
    foot = rng.normal(size=(20, 3))  # world position of the stance foot
    x_new, _ = switch(x, Stance.LEFT)
    new_foot = foot + x[:, 6:9]  # the swing foot becomes the stance foot
    np.testing.assert_allclose(new_foot + x_new[:, 0:3], foot + x[:, 0:3])  # CoM unchanged
    np.testing.assert_allclose(new_foot + x_new[:, 6:9], foot)  # old stance foot now swings
    np.testing.assert_array_equal(x_new[:, 3:6], x[:, 3:6])
    assert switch(x[0], Stance.RIGHT)[1] is Stance.LEFT


def test_nominal_gait_is_periodic_through_the_reset_map():
    for stance in Stance:
        end = flow(NOM.state(stance, 0.0), np.zeros(3), GAIT.T_nom, GAIT)
        np.testing.assert_allclose(end[:6], NOM.state(stance, GAIT.T_nom)[:6], atol=1e-12)
        x_new, other = switch(NOM.state(stance, GAIT.T_nom), stance)
        np.testing.assert_allclose(x_new, NOM.state(other, 0.0), atol=1e-12)
    # mean speed over a step and the lateral crossing at touchdown (hand derivation)
    x0, x1 = NOM.state(Stance.LEFT, 0.0), NOM.state(Stance.LEFT, GAIT.T_nom)
    assert (x1[0] - x0[0]) / GAIT.T_nom == pytest.approx(GAIT.v_nom)
    assert x1[1] == pytest.approx(-GAIT.step_width / 2)  # CoM midway between the feet
    assert NOM.keyframe(Stance.LEFT)[[0, 4]] == pytest.approx([0.0, 0.0], abs=1e-15)


def test_mirror_commutes_with_the_dynamics_and_maps_the_stances():
    rng = np.random.default_rng(5)
    x, u = rng.normal(size=9), rng.normal(size=3)
    um = mirror(np.concatenate([x, u]))[9:]
    np.testing.assert_allclose(mirror(flow(x, u, 0.3, GAIT)), flow(mirror(x), um, 0.3, GAIT))
    np.testing.assert_allclose(mirror(taylor_step(x, u, 0.3, GAIT)),
                               taylor_step(mirror(x), um, 0.3, GAIT))
    np.testing.assert_allclose(mirror(reset(x)), reset(mirror(x)))
    np.testing.assert_allclose(mirror(NOM.state(Stance.LEFT, 0.13)), NOM.state(Stance.RIGHT, 0.13))
    with pytest.raises(DataError):
        mirror(np.zeros(5))


def test_gait_params_reject_inconsistent_values():
    with pytest.raises(DataError, match="T_min <= T_nom <= T_max"):
        GaitParams(T_min=0.5)
    with pytest.raises(DataError, match="leg_length_max"):
        GaitParams(leg_length_max=0.7)
    assert GAIT.reach == pytest.approx(np.sqrt(0.98**2 - 0.8**2))
    assert Stance.LEFT.other is Stance.RIGHT and Stance.RIGHT.sign == -1
