"""LocoPlan (the planners' common output) and the ALIP baseline planner on the ROM."""

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.alip import RomAlipPlanner
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import Y_NAMES, GaitParams, NominalGait, Stance, reset, taylor_step

GAIT = GaitParams()
NOM = NominalGait.of(GAIT)
K = GAIT.knots


def _plan(elapsed=0.1, stance=Stance.LEFT, x=None):
    x = NOM.state(stance, elapsed) if x is None else x
    return RomAlipPlanner(GAIT).solve(x, stance, elapsed)


def test_plan_layout_as_a_spec_signal():
    p = _plan()
    assert p.n_segments == 3 and p.knots == K and p.stance == (Stance.LEFT, Stance.RIGHT,
                                                                  Stance.LEFT)
    np.testing.assert_allclose(p.T, [GAIT.T_nom - 0.1, GAIT.T_nom, GAIT.T_nom])
    y = p.y()
    assert y.shape == (3 * K + 1, len(Y_NAMES))
    np.testing.assert_array_equal(y[K, :9], p.x[1, 0])  # touchdown row holds the post-reset state
    np.testing.assert_array_equal(y[-1, :9], p.x[-1, K])
    np.testing.assert_array_equal(y[-1, 9:], 0.0)
    np.testing.assert_array_equal(p.signals()["p_sw_z"], y[:, 8])
    t = p.times()
    assert t[K] == pytest.approx(p.T[0]) and t[-1] == pytest.approx(p.T.sum())
    assert np.all(np.diff(t) > 0)


def test_alip_plan_is_consistent_with_the_rom():
    p = _plan(elapsed=0.17)
    for j in range(p.n_segments):
        # segments are joined by the reset map, the swing foot lands at height 0
        if j + 1 < p.n_segments:
            np.testing.assert_allclose(p.x[j + 1, 0], reset(p.x[j, K]), atol=1e-15)
        assert p.x[j, K, 8] == 0.0
        for k in range(K):
            # knots follow the MPC's Taylor dynamics within 1 mm (the plan uses the exact flow)
            step = taylor_step(p.x[j, k], p.u[j, k], p.T[j], GAIT)
            np.testing.assert_allclose(step[6:], p.x[j, k + 1, 6:], atol=1e-12)
            assert np.abs(step[:3] - p.x[j, k + 1, :3]).max() < 1e-3


def test_alip_plan_from_the_nominal_state_walks_the_nominal_gait():
    p = _plan(elapsed=0.0)
    L, W = NOM.step_length, GAIT.step_width
    np.testing.assert_allclose(p.footholds[:, :2], [[0, 0], [L, -W], [2 * L, 0]], atol=1e-12)
    for j, stance in enumerate(p.stance):
        t = np.arange(K + 1) * GAIT.T_nom / K
        nominal = np.array([NOM.state(stance, ti) for ti in t])
        np.testing.assert_allclose(p.x[j], nominal, atol=1e-12)
    com = p.com_path()  # continuous in the common frame across touchdowns
    assert np.abs(np.diff(com[:, 0])).max() < 0.02


def test_plan_validation():
    p = _plan()
    with pytest.raises(DataError, match="shape"):
        LocoPlan(x=p.x[:, :, :8], u=p.u, T=p.T, stance=p.stance)
    with pytest.raises(DataError, match="alternate"):
        LocoPlan(x=p.x, u=p.u, T=p.T, stance=(Stance.LEFT,) * 3)
    with pytest.raises(DataError, match="positive"):
        LocoPlan(x=p.x, u=p.u, T=-p.T, stance=p.stance)
    with pytest.raises(DataError, match="elapsed"):
        RomAlipPlanner(GAIT).solve(NOM.state(Stance.LEFT, 0.0), Stance.LEFT, GAIT.T_nom)
    assert p.ok and p.rho is None and p.planner == "alip"


def test_signals_and_robustness_are_computed_once_per_plan_and_anew_after_replace():
    """A plan's signals and its robustness of a spec are memoised: the same values as the
    monitor on freshly computed signals, a caller's changes to the returned dict do not reach
    the memo, and a replaced plan (other knots) is evaluated afresh."""
    import dataclasses

    from stlc.loco.riemannian import RiemannianBox
    from stlc.loco.specs import bind_spec

    p = _plan(elapsed=0.05)
    phi = bind_spec("mpc", GAIT, RiemannianBox.of(GAIT), p.n_segments - 1)
    fresh = p.grid.signals(p.x.reshape(-1, 9), p.u.reshape(-1, 3), p.stance, p.origin)
    assert p.robustness(phi) == float(phi.robustness(fresh))
    p.signals()["p_com_x"] = np.zeros(1)  # a caller's own copy
    np.testing.assert_array_equal(p.signals()["p_com_x"], fresh["p_com_x"])
    moved = p.x.copy()
    moved[1:, :, 1] += 0.2  # the CoM 20 cm to the left from the first touchdown on
    q = dataclasses.replace(p, x=moved)
    q_fresh = q.grid.signals(moved.reshape(-1, 9), q.u.reshape(-1, 3), q.stance, q.origin)
    assert q.robustness(phi) == float(phi.robustness(q_fresh)) != p.robustness(phi)
    import copy
    import pickle

    for twin in (copy.deepcopy(p), pickle.loads(pickle.dumps(p))):  # the memo is not carried
        assert twin._memo == {} and twin.robustness(phi) == p.robustness(phi)
        np.testing.assert_array_equal(twin.x, p.x)
