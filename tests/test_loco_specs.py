"""specs/loco.stl and specs/stones.stl against independent computations (stlc.loco numpy code,
hand formulas), and the spec signals of LocoPlan."""

import numpy as np
import pytest

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.riemannian import Margins, RiemannianBox
from stlc.loco.rom import Y_NAMES, GaitParams, NominalGait, Stance
from stlc.loco.specs import bind_spec, load_specs, spec_params
from stlc.loco.stones import Stones

GAIT = GaitParams()
BOX = RiemannianBox.of(GAIT)
NOM = NominalGait.of(GAIT)
K = GAIT.knots
N = 2
ROWS = (N + 1) * K + 1


def _bind(name, stones=None):
    return bind_spec(name, GAIT, BOX, N, stones)


def _signals(x, side):
    """Signals from states (T, 9) and a per-row stance sign (inputs zero)."""
    y = np.hstack([x, np.zeros((len(x), 3))])
    out = {name: y[:, i] for i, name in enumerate(Y_NAMES)}
    out["side"] = np.asarray(side, dtype=float)
    return out


def test_every_named_spec_binds():
    spec = load_specs()
    names = ["keyframe", "riem", "stable", "foot", "loco", "in_reach", "mpc", "stable_each",
             "mpc_each", "stones", "loco_stones", "mpc_stones", "mpc_each_stones", "on_stones"]
    stones = Stones.scenario(seed=1, n=4)
    params = spec_params(GAIT, BOX, N, stones)
    for name in names:
        phi = spec.formula(name, **params)
        assert phi.horizon() <= ROWS - 1
    assert _bind("stable").horizon() == ROWS - 1


def test_riem_is_the_riemannian_box_rho():
    rng = np.random.default_rng(0)
    for stance in Stance:
        x = np.tile(NOM.keyframe(stance), (4000, 1))
        x[:, [0, 1]] += rng.normal(0, 0.02, (4000, 2))
        x[:, [3, 4]] += rng.normal(0, 0.05, (4000, 2))
        trace = _bind("riem").robustness_trace(_signals(x, np.full(4000, stance.sign)))
        np.testing.assert_allclose(trace, BOX.rho(x, stance), rtol=1e-12, atol=1e-12)
        assert 0.2 < np.mean(trace > 0) < 0.8  # both signs are exercised


def test_keyframe_is_the_tolerance_band():
    p = np.linspace(-0.05, 0.05, 201)
    x = np.zeros((p.size, 9))
    x[:, 0] = p
    trace = _bind("keyframe").robustness_trace(_signals(x, np.ones(p.size)))
    np.testing.assert_allclose(trace, 1 - np.abs(p) / BOX.keyframe_tol, atol=1e-12)
    knot_travel = NOM.v_apex * GAIT.T_nom / K  # the CoM's travel in one nominal knot
    assert BOX.keyframe_tol == pytest.approx(Margins().keyframe * knot_travel)


def test_stable_is_the_best_keyframe_of_the_last_step():
    """eventually[N K, (N+1) K] (keyframe and riem), by hand with RiemannianBox."""
    rng = np.random.default_rng(1)
    x = np.tile(NOM.keyframe(Stance.LEFT), (ROWS, 1))
    x[:, 0] = rng.uniform(-0.03, 0.03, ROWS)
    x[:, 3] += rng.normal(0, 0.05, ROWS)
    sig = _signals(x, np.ones(ROWS))
    per_row = np.minimum(1 - np.abs(x[:, 0]) / BOX.keyframe_tol, BOX.rho(x, Stance.LEFT))
    assert _bind("stable").robustness(sig) == pytest.approx(per_row[N * K:].max(), abs=1e-12)
    # keyframes before the last step do not count
    x2 = x.copy()
    x2[N * K:, 0] = 0.2
    assert per_row[:N * K].max() > 0 > _bind("stable").robustness(_signals(x2, np.ones(ROWS)))


def test_stable_each_does_not_count_the_next_touchdown_row():
    """Row (j+1) K is the first knot of step j+1: it must not serve as step j's keyframe."""
    x = np.tile(NOM.keyframe(Stance.LEFT), (ROWS, 1))
    x[:, 0] = 0.2  # no keyframe anywhere ...
    x[2 * K, 0] = 0.0  # ... except on the touchdown row of step 2
    sig = _signals(x, np.ones(ROWS))
    assert _bind("stable").robustness(sig) > 0  # step 2 has it
    assert _bind("stable_each").robustness(sig) < 0  # step 1 does not
    x[K + 3, 0] = 0.0
    assert _bind("stable_each").robustness(_signals(x, np.ones(ROWS))) > 0


def test_foot_and_reach_by_hand():
    x = np.zeros((5, 9))
    x[:, 0] = [0.0, 0.3, 0.5, 0.6, 0.1]
    x[:, 1] = [0.1, 0.2, 0.2, 0.3, -0.5]
    x[:, 7] = [-0.3, 1.4, -1.6, 0.0, 0.2]
    sig = _signals(x, np.ones(5))
    reach = GAIT.reach
    expect = (reach**2 - x[:, 0] ** 2 - x[:, 1] ** 2) / (2 * reach * 0.1)
    np.testing.assert_allclose(_bind("in_reach").robustness_trace(sig), expect, atol=1e-12)
    assert np.array_equal(_bind("in_reach").robustness_trace(sig) > 0, np.hypot(x[:, 0], x[:, 1]) < reach)
    foot = np.minimum(1.5 - x[:, 7], x[:, 7] + 1.5) / 0.1
    np.testing.assert_allclose(_bind("foot").robustness_trace(sig), foot, atol=1e-12)


def test_stones_spec_matches_the_rotated_rectangles():
    stones = Stones.scenario(seed=3, n=6, yaw=0.6)
    rng = np.random.default_rng(3)
    pts = np.vstack([np.column_stack([stones.x, stones.y]) + rng.normal(0, 0.06, (7, 2))
                     for _ in range(40)])
    phi = load_specs().formula("on_stones", **stones.spec_params())
    sig = {"foot_x": pts[:, 0], "foot_y": pts[:, 1]}
    # the trace of `always` at the last sample is the margin of the last point alone
    margins = stones.margin(pts)
    assert phi.robustness(sig) == pytest.approx(margins.min(), abs=1e-12)
    assert phi.robustness_trace(sig)[-1] == pytest.approx(margins[-1], abs=1e-12)
    inside = np.array([np.any((np.abs(loc[:, 0]) < stones.hx) & (np.abs(loc[:, 1]) < stones.hy))
                       for loc in stones.local(pts)])
    assert np.array_equal(margins > 0, inside) and 0.2 < inside.mean() < 0.9


def test_plan_signals_side_and_world_feet():
    origin = np.array([1.0, -0.15, 0.0])
    plan = RomAlipPlanner(GAIT).solve(NOM.state(Stance.RIGHT, 0.1), Stance.RIGHT, 0.1, foot=origin)
    sig = plan.signals()
    assert set(Y_NAMES) | {"side", "foot_x", "foot_y"} == set(sig)
    np.testing.assert_array_equal(sig["side"][[0, K - 1, K, 2 * K, -1]], [-1, -1, 1, -1, -1])
    for j in range(plan.n_segments):
        world = origin + plan.footholds[j]
        assert sig["foot_x"][j * K] == world[0] and sig["foot_y"][j * K + K // 2] == world[1]
    # the world position of a touchdown equals the CoM minus its position in the new frame
    com0 = origin[:2] + plan.x[0, K, :2]
    np.testing.assert_allclose(com0 - plan.x[1, 0, :2], [sig["foot_x"][K], sig["foot_y"][K]])
