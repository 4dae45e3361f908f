"""specs/loco.stl and specs/stones.stl against independent computations (stlc.loco numpy code,
hand formulas), and the spec signals of LocoPlan."""

import numpy as np
import pytest
from scipy.optimize import brentq

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.riemannian import Margins, RiemannianBox
from stlc.loco.rom import Y_NAMES, GaitParams, NominalGait, Stance, flow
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


def apex_state(x):
    """The state the exact LIPM flow (stlc.loco.rom.flow, no input) reaches where p_com_x = 0,
    forward or backward in time; None when the sagittal motion has no apex (sigma_x <= 0)."""

    def px(t):
        return flow(x, np.zeros(3), t, GAIT)[0]

    if px(-2.0) * px(2.0) > 0:
        return None
    return flow(x, np.zeros(3), brentq(px, -2.0, 2.0, xtol=1e-15), GAIT)


def riem_by_hand(x, stance):
    """phi_riem of one knot state, by RiemannianBox: its 8 distances and 2 branches, but the
    zeta_y band judged at the state's apex (apex_state), scaled by sigma_x / sigma_nom_x as the
    spec writes it. Without an apex the spec's polynomial is all there is: written out here."""
    d, b = BOX.distances(x), BOX.branches(x, stance)
    sigma_x = BOX.manifold(x)[0]
    apex = apex_state(x)
    if apex is not None:
        d[6:8] = BOX.distances(apex)[6:8] * sigma_x / BOX.sigma_nom[0]
    else:
        qx, qy, sx, sy = x[0], x[1], x[3] / GAIT.omega, x[4] / GAIT.omega
        z = (qy * sx - sy * qx) * (sy * sx - qy * qx)
        lo, hi = BOX.zeta_nom[1] - BOX.dzeta[1], BOX.zeta_nom[1] + BOX.dzeta[1]
        d[6:8] = np.array([z - lo * sigma_x, hi * sigma_x - z]) / (BOX.dzeta[1] * BOX.sigma_nom[0])
    return min(d.min(), b.min())


def key_by_hand(x, stance):
    """phi_keyframe and phi_riem of one knot state, by hand."""
    return min(1 - abs(x[0]) / BOX.keyframe_tol, riem_by_hand(x, stance))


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


def test_riem_is_the_riemannian_box_rho_with_zeta_y_at_the_apex():
    rng = np.random.default_rng(0)
    for stance in Stance:
        x = np.tile(NOM.keyframe(stance), (1500, 1))
        x[:, [0, 1]] += rng.normal(0, 0.02, (1500, 2))
        x[:, [3, 4]] += rng.normal(0, 0.05, (1500, 2))
        trace = _bind("riem").robustness_trace(_signals(x, np.full(1500, stance.sign)))
        np.testing.assert_allclose(trace, [riem_by_hand(xi, stance) for xi in x], atol=1e-9)
        assert 0.2 < np.mean(trace > 0) < 0.8  # both signs are exercised
        # at exact apexes its sign is RiemannianBox's (what both loops' verdicts judge): the
        # zeta_y terms are the box's scaled by sigma_x / sigma_nom_x > 0; 1 at the nominal one
        apex = np.array([a for a in map(apex_state, x[:200]) if a is not None])
        at_apex = _bind("riem").robustness_trace(_signals(apex, np.full(len(apex), stance.sign)))
        assert np.array_equal(at_apex > 0, BOX.rho(apex, stance) > 0)
        nominal = _signals(NOM.keyframe(stance)[None], [stance.sign])
        assert _bind("riem").robustness(nominal) == pytest.approx(1.0, abs=1e-9)


def test_keyframe_is_the_tolerance_band():
    p = np.linspace(-0.05, 0.05, 201)
    x = np.zeros((p.size, 9))
    x[:, 0] = p
    trace = _bind("keyframe").robustness_trace(_signals(x, np.ones(p.size)))
    np.testing.assert_allclose(trace, 1 - np.abs(p) / BOX.keyframe_tol, atol=1e-12)
    knot_travel = NOM.v_apex * GAIT.T_nom / K  # the CoM's travel in one nominal knot
    assert BOX.keyframe_tol == pytest.approx(Margins().keyframe * knot_travel)


def _walk_rows(p0=-0.05, dp=0.01):
    """Knot states of a plan (ROWS, 9): the nominal keyframe with p_com_x = p0 + k dp at knot k of
    every step, so that knot 5 of each step is its exact keyframe."""
    x = np.tile(NOM.keyframe(Stance.LEFT), (ROWS, 1))
    x[:, 0] = p0 + dp * (np.arange(ROWS) % K)
    x[-1, 0] = p0 + dp * K
    return x


def test_stable_is_the_best_keyframe_of_the_last_step_which_owns_its_apex():
    """eventually[N K + 1, (N+1) K] (keyframe and riem) and apex_in(N K, (N+1) K), by hand."""
    rng = np.random.default_rng(1)
    x = _walk_rows()
    x[:, 3] += rng.normal(0, 0.05, ROWS)
    sig = _signals(x, np.ones(ROWS))
    per_row = np.array([key_by_hand(xi, Stance.LEFT) for xi in x])
    apex_in = min(-x[N * K, 0], x[-1, 0]) / BOX.knot_travel
    expect = min(per_row[N * K + 1:].max(), apex_in)
    assert _bind("stable").robustness(sig) == pytest.approx(expect, abs=1e-9)
    assert 0 < expect < 1
    # keyframes before the last step do not count
    x2 = x.copy()
    x2[N * K + 1:, 0] = 0.2
    assert per_row[:N * K].max() > 0 > _bind("stable").robustness(_signals(x2, np.ones(ROWS)))


def test_a_step_owns_its_apex():
    """A step's keyframe is a knot strictly inside it (not its touchdown row, the state it
    starts from), and the CoM starts the step behind its foot and ends it ahead."""
    x = _walk_rows()
    assert _bind("stable_each").robustness(_signals(x, np.ones(ROWS))) == pytest.approx(1.0)
    # step 1's only keyframe on its touchdown row: none inside the step
    x1 = x.copy()
    x1[K + 1:2 * K, 0] = 0.2
    x1[K, 0] = -0.01
    assert key_by_hand(x1[K], Stance.LEFT) > 0.5
    assert _bind("stable").robustness(_signals(x1, np.ones(ROWS))) > 0  # step 2 has it
    assert _bind("stable_each").robustness(_signals(x1, np.ones(ROWS))) < 0  # step 1 does not
    x1[K + 3, 0] = 0.0
    assert _bind("stable_each").robustness(_signals(x1, np.ones(ROWS))) > 0
    # step 1 inside the keyframe band throughout, but the CoM never passes its foot
    x2 = x.copy()
    x2[K:2 * K, 0] = np.linspace(-0.02, -0.005, K)
    assert min(key_by_hand(xi, Stance.LEFT) for xi in x2[K + 1:2 * K]) > 0.2
    assert _bind("stable_each").robustness(_signals(x2, np.ones(ROWS))) == pytest.approx(
        -0.005 / BOX.knot_travel, abs=1e-12)
    assert BOX.knot_travel == pytest.approx(NOM.v_apex * GAIT.T_nom / K)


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
