"""The STL-MPC (stlc.loco.mpc) with both backends: plans obey the ROM (Taylor knots, resets,
guards, duration bounds), are checked by the exact monitor, walk periodically on the ROM,
degrade gracefully (least-violating plans, flagged fallbacks) and honour the collision hook."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from stlc.loco.alip import RomAlipPlanner
from stlc.loco.mpc import StlMpc
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams, NominalGait, Stance, flow, mirror, reset, taylor_step
from stlc.loco.romsim import simulate
from stlc.loco.specs import REACH_MARGIN, footholds_on_stones, load_specs, spec_params
from stlc.loco.stones import Stones, foothold_sequence
from stlc.loco.warm_start import first_step_bounds, rollout, shift_plan

GAIT = GaitParams()
NOM = NominalGait.of(GAIT)
BOX = RiemannianBox.of(GAIT)
K = GAIT.knots


@pytest.fixture(scope="module")
def smooth():
    return StlMpc(backend="smooth")


def _assert_rom_plan(plan, mpc, x0, elapsed):
    """The plan's knots follow eq. 5-6 and 9 and its durations eq. 8."""
    np.testing.assert_allclose(plan.x[0, 0], x0, atol=1e-6)
    for j in range(plan.n_segments):
        if j:
            np.testing.assert_allclose(plan.x[j, 0], reset(plan.x[j - 1, K]), atol=1e-6)
        assert abs(plan.x[j, K, 8]) < 1e-6  # the guard: the swing foot lands
        for k in range(K):
            step = taylor_step(plan.x[j, k], plan.u[j, k], plan.T[j], mpc.gait)
            np.testing.assert_allclose(plan.x[j, k + 1], step, atol=1e-6)
    lo, hi = first_step_bounds(elapsed, mpc.gait, mpc.T_bounds)
    assert lo - 1e-6 <= plan.T[0] <= hi + 1e-6
    assert np.all(plan.T[1:] >= mpc.T_bounds[0] - 1e-6)
    assert np.all(plan.T[1:] <= mpc.T_bounds[1] + 1e-6)


def _rho_by_hand(plan, spec):
    """The robustness of ``mpc`` or ``mpc_each`` (specs/loco.stl) on a plan, computed from its
    knot states with RiemannianBox and the specs' formulas written out here (not the monitor,
    not LocoPlan.signals): per knot row, the keyframe band and rho_riem; the best row of the
    last step (and, for mpc_each, of each full step before it, without its next touchdown
    row); the treadmill edges (the spec's defaults +/-1.5 m, unit 0.1 m) and the reach over
    every row."""
    N, Kp = plan.n_segments - 1, plan.knots
    rows = [(j, k) for j in range(N + 1) for k in range(Kp)] + [(N, Kp)]
    x = np.array([plan.x[j, k] for j, k in rows])
    legs = [plan.stance[j] for j, _ in rows]
    key = np.array([
        min(1 - abs(xi[0]) / BOX.keyframe_tol, BOX.rho(xi, leg))
        for xi, leg in zip(x, legs, strict=True)
    ])
    terms = [key[N * Kp:].max()]
    if spec == "mpc_each":
        terms += [key[j * Kp:(j + 1) * Kp].max() for j in range(1, N)]
    p_sw_y = x[:, 7]
    terms.append(np.minimum((1.5 - p_sw_y) / 0.1, (p_sw_y + 1.5) / 0.1).min())
    reach = GAIT.reach
    terms.append(((reach**2 - x[:, 0] ** 2 - x[:, 1] ** 2) / (2 * reach * REACH_MARGIN)).min())
    return min(terms)


def _last_keyframe_rho(plan):
    """rho_riem of the best knot of the last step, by RiemannianBox (not the spec)."""
    x = plan.x[-1]
    key = np.minimum(1 - np.abs(x[:, 0]) / BOX.keyframe_tol, BOX.rho(x, plan.stance[-1]))
    return key.max()


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_plan_from_the_nominal_keyframe_satisfies_the_spec(backend, smooth):
    """Acceptance 2: from the nominal keyframe both backends plan with rho_check > 0."""
    mpc = smooth if backend == "smooth" else StlMpc(backend="mip")
    mpc.reset()
    elapsed = GAIT.T_nom / 2
    x0 = NOM.keyframe(Stance.LEFT)
    plan = mpc.solve(x0, Stance.LEFT, elapsed)
    assert plan.status in ("optimal", "feasible"), plan.message
    assert plan.spec == mpc.specs[0] == "mpc_each" and plan.rho_check > 0.5
    assert plan.rho_check == pytest.approx(_rho_by_hand(plan, "mpc_each"), abs=1e-9)
    assert _last_keyframe_rho(plan) > 0.5
    assert plan.stance == (Stance.LEFT, Stance.RIGHT, Stance.LEFT)
    _assert_rom_plan(plan, mpc, x0, elapsed)
    if backend == "mip":  # exact robustness of the MILP (the predicates are nearly linear here)
        assert plan.rho == pytest.approx(plan.rho_check, abs=0.05)
        np.testing.assert_allclose(plan.T[1:], GAIT.T_nom)
    else:  # the smooth robustness under-approximates the min of many terms
        assert plan.rho < plan.rho_check


def test_smooth_mpc_walks_periodically_on_the_rom(smooth):
    """Acceptance 2: repeated re-solves in the closed ROM loop settle on a period-2 gait."""
    plans = []

    class Recorder:
        name, gait = "rec", smooth.gait

        def reset(self):
            smooth.reset()

        def solve(self, *args, **kwargs):
            plans.append(smooth.solve(*args, **kwargs))
            return plans[-1]

    ep = simulate(Recorder(), None, steps_after=6)
    assert ep.recovered and ep.fallbacks == 0, ep.reason
    assert min(p.rho_check for p in plans) > 0
    assert all(k.rho > 0.5 for k in ep.keyframes)
    _assert_periodic(ep, first=2)


def _assert_periodic(ep, first):
    """From step ``first`` on, each step repeats the one two steps before (same leg): step
    durations and step vectors within a few millimetres (the gait settles on a period of
    two steps; see docs/locomotion-mpc.md for the small left/right asymmetry)."""
    feet = foothold_sequence(ep)  # row 0: the warm-up step's foot (step -1)
    steps = np.diff(feet, axis=0)  # row j: the touchdown that starts step j
    starts = [ep.t[i] for i in range(1, len(ep.t)) if ep.step[i] != ep.step[i - 1]]
    durations = np.diff(starts)  # durations[j]: step j
    for j in range(first, len(durations) - 2):
        assert abs(durations[j + 2] - durations[j]) < 0.01
    for j in range(first, len(steps) - 2):
        np.testing.assert_allclose(steps[j + 2], steps[j], atol=5e-3)


@pytest.mark.slow
def test_mip_mpc_walks_periodically_on_the_rom():
    ep = simulate(StlMpc(backend="mip"), None, steps_after=6)
    assert ep.recovered and ep.fallbacks == 0, ep.reason
    _assert_periodic(ep, first=2)


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_unrecoverable_state_gives_the_least_violating_plan(backend, smooth):
    """Acceptance 6: no exception, a solver status, rho < 0 reported. (At 3 m/s IPOPT's
    restoration phase fails from the ALIP start with the keyframe tolerance 2.5 and the loop
    takes the documented fallback, tested below.)"""
    mpc = smooth if backend == "smooth" else StlMpc(backend="mip")
    mpc.reset()
    x = NOM.state(Stance.LEFT, 0.1)
    x[4] = 2.5  # 2.5 m/s sideways (an 800 N push for 0.1 s)
    plan = mpc.solve(x, Stance.LEFT, 0.1)
    assert plan.status in ("optimal", "feasible"), plan.message
    assert plan.rho_check < 0 and plan.spec == mpc.specs[-1]  # every spec was tried
    _assert_rom_plan(plan, mpc, x, 0.1)


def test_a_spent_budget_stops_the_spec_chain():
    """With a CPU budget spent by the first spec's solve, the unrecoverable state of the test
    above keeps the first spec's least-violating plan instead of trying the next spec; a
    budget that is not a positive time is a data error."""
    from stlc.errors import DataError

    x = NOM.state(Stance.LEFT, 0.1)
    x[4] = 2.5
    mpc = StlMpc(budget=1e-9)
    assert len(mpc.specs) > 1
    plan = mpc.solve(x, Stance.LEFT, 0.1)
    assert plan.ok and plan.rho_check < 0 and plan.spec == mpc.specs[0], plan.message
    assert "budget is spent" in plan.message
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(DataError, match="budget"):
            StlMpc(budget=bad)


def test_a_sticky_chain_starts_a_step_where_it_fell_to():
    """``sticky``: once a step's chain has fallen to a weaker spec (pushed forward and
    sideways, no plan keeps a keyframe in every step's region), the step's later solves start
    at that spec; the next step starts at the strongest again. Without it every solve tries
    the strongest spec first."""
    x = NOM.state(Stance.LEFT, 0.2)
    x[3] += 0.2
    x[4] += 0.4
    later = flow(x, np.zeros(3), 0.03, GAIT)
    for sticky in (True, False):
        mpc = StlMpc(sticky=sticky)
        first = mpc.solve(x, Stance.LEFT, 0.2)
        assert first.spec == "mpc" and first.message.startswith("mpc_each:"), first.message
        second = mpc.solve(later, Stance.LEFT, 0.23)
        assert second.ok and second.rho_check > 0
        assert second.message.startswith("mpc_each:") is not sticky, second.message
        step = mpc.solve(NOM.state(Stance.RIGHT, 0.0), Stance.RIGHT, 0.0)
        assert step.message.startswith("mpc_each:"), step.message


def test_keep_never_trades_the_previous_plan_for_a_worse_solve():
    """``keep``: when the solve's plan is worse (exact monitor) than the previous plan shifted
    to the present (as it was or steered, whichever is better), that plan is returned, flagged
    "kept" (and ok); a better solve is used. The worse solve: the backend made to return the
    ALIP plan from a state 0.4 m/s off, whose robustness from this state is far below the
    walking plan's."""
    from stlc.loco.mpc_problem import Result

    x0, x1 = NOM.state(Stance.LEFT, 0.0), NOM.state(Stance.LEFT, 0.04)
    bounds1 = first_step_bounds(0.04, GAIT, (GAIT.T_min, GAIT.T_max))
    for keep in (True, False):
        mpc = StlMpc(spec="mpc", keep=keep)
        first = mpc.solve(x0, Stance.LEFT, 0.0)
        assert first.ok and first.rho_check > 0
        backend = mpc._backend("mpc", Stance.LEFT)
        off = x1.copy()
        off[4] += 0.4
        bad = mpc.alip_guess(off, Stance.LEFT, 0.04, np.zeros(3), bounds1)
        backend.solve = lambda *args, bad=bad: Result(dataclasses.replace(bad, status="optimal"),
                                                      "made worse")  # fmt: skip
        second = mpc.solve(x1, Stance.LEFT, 0.04)
        moved = [shift_plan(first, x1, Stance.LEFT, 0.04, bounds1, GAIT, steer=steer)
                 for steer in (False, True)]  # fmt: skip
        shifted = max(moved, key=lambda plan: _rho_by_hand(plan, "mpc"))
        rho_shifted, rho_bad = _rho_by_hand(shifted, "mpc"), _rho_by_hand(bad, "mpc")
        assert rho_shifted > rho_bad + 0.1
        if keep:
            assert second.status == "kept" and second.ok
            np.testing.assert_allclose(second.x, shifted.x)
            assert second.rho_check == pytest.approx(rho_shifted, abs=1e-9)
        else:
            np.testing.assert_allclose(second.x, bad.x)
            assert second.rho_check == pytest.approx(rho_bad, abs=1e-9)
    # a solve better than the previous plan is used: the previous plan made the bad one
    mpc = StlMpc(spec="mpc", keep=True)
    backend = mpc._backend("mpc", Stance.LEFT)
    backend.solve = lambda *args: Result(dataclasses.replace(bad, status="optimal"), "worse")
    first = mpc.solve(x0, Stance.LEFT, 0.0)
    del backend.solve
    second = mpc.solve(x1, Stance.LEFT, 0.04)
    for steer in (False, True):
        shifted = shift_plan(first, x1, Stance.LEFT, 0.04, bounds1, GAIT, steer=steer)
        assert second.status == "optimal" and second.rho_check > _rho_by_hand(shifted, "mpc") + 0.1


def test_keep_never_keeps_a_plan_that_violates_the_collision_constraint():
    """A previous plan is kept only where it meets constraint (7), as a solve's plan must: with
    a collision function no plan meets (g = -1 - p_sw_z^2 < eps) the worse solve is used."""
    from stlc.loco.mpc_problem import Result

    x0, x1 = NOM.state(Stance.LEFT, 0.0), NOM.state(Stance.LEFT, 0.04)
    bounds1 = first_step_bounds(0.04, GAIT, (GAIT.T_min, GAIT.T_max))
    mpc = StlMpc(spec="mpc", keep=True, collision=lambda x: -1.0 - x[8] ** 2)
    first = mpc.solve(x0, Stance.LEFT, 0.0)  # the solve fails: the ALIP plan
    off = x1.copy()
    off[4] += 0.4
    bad = mpc.alip_guess(off, Stance.LEFT, 0.04, np.zeros(3), bounds1)
    backend = mpc._backend("mpc", Stance.LEFT)
    backend.solve = lambda *args: Result(dataclasses.replace(bad, status="optimal"), "worse")
    second = mpc.solve(x1, Stance.LEFT, 0.04)
    for steer in (False, True):
        shifted = shift_plan(first, x1, Stance.LEFT, 0.04, bounds1, GAIT, steer=steer)
        assert _rho_by_hand(shifted, "mpc") > _rho_by_hand(bad, "mpc") + 0.1
    assert second.status == "optimal"
    np.testing.assert_allclose(second.x, bad.x)


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_failed_solve_falls_back_to_the_shifted_previous_plan(backend):
    """Acceptance 6: a failed solve returns the shifted previous plan, flagged. The failure: a
    collision function that no plan can satisfy (g = -1 - p_sw_z^2 < eps)."""
    mpc = StlMpc(backend=backend, spec="mpc", collision=lambda x: -1.0 - x[8] ** 2)
    x0 = NOM.state(Stance.LEFT, 0.0)
    first = mpc.solve(x0, Stance.LEFT, 0.0)  # no previous plan: the ALIP plan
    assert first.status == "fallback" and not first.ok, first.message
    bounds0 = first_step_bounds(0.0, GAIT, mpc.T_bounds)
    np.testing.assert_allclose(first.x, mpc.alip_guess(x0, Stance.LEFT, 0.0, np.zeros(3),
                                                       bounds0).x)  # fmt: skip
    x1 = NOM.state(Stance.LEFT, 0.04)
    second = mpc.solve(x1, Stance.LEFT, 0.04)
    bounds1 = first_step_bounds(0.04, GAIT, mpc.T_bounds)
    shifted = shift_plan(first, x1, Stance.LEFT, 0.04, bounds1, GAIT)
    assert second.status == "fallback" and mpc.specs[0] in second.message
    np.testing.assert_allclose(second.x, shifted.x)
    np.testing.assert_allclose(second.T, shifted.T)
    assert second.rho_check == pytest.approx(_rho_by_hand(second, "mpc"), abs=1e-9)
    assert second.rho_check > 0


def test_shift_plan_within_a_step_and_across_a_touchdown():
    plan = RomAlipPlanner(GAIT).solve(NOM.state(Stance.LEFT, 0.0), Stance.LEFT, 0.0)
    x = NOM.state(Stance.LEFT, 0.08)
    b = first_step_bounds(0.08, GAIT, (GAIT.T_min, GAIT.T_max))
    s = shift_plan(plan, x, Stance.LEFT, 0.08, b, GAIT)
    assert s.T[0] == pytest.approx(plan.T[0] - 0.08) and s.stance == plan.stance
    np.testing.assert_array_equal(s.x[0, 0], x)
    np.testing.assert_allclose(s.x, rollout(x, s.u, s.T, GAIT))  # dynamically feasible
    np.testing.assert_allclose(s.footholds, plan.footholds, atol=2e-3)  # the same steps
    # after the touchdown the next step comes first; the steps after it (the old last one,
    # whose landing nothing constrained, and a new one) repeat the step before, mirrored
    y = reset(plan.x[0, K])
    t = shift_plan(plan, y, Stance.RIGHT, 0.0, (GAIT.T_min, GAIT.T_max), GAIT)
    assert t.stance == (Stance.RIGHT, Stance.LEFT, Stance.RIGHT)
    np.testing.assert_allclose(t.T, [plan.T[1], plan.T[2], plan.T[2]])
    np.testing.assert_allclose(t.footholds[1], plan.footholds[2] - plan.footholds[1], atol=2e-3)
    for j in (1, 2):
        np.testing.assert_allclose(t.x[j, K, 6:8], t.x[j - 1, K, 6:8] * [1, -1], atol=1e-12)
    np.testing.assert_allclose(t.x, rollout(y, t.u, t.T, GAIT))
    np.testing.assert_allclose(t.x[:, K, 8], 0.0, atol=1e-15)  # the guards
    assert shift_plan(plan, y, Stance.LEFT, 0.0, b, GAIT) is not None  # same leg: within step
    assert shift_plan(t, x, Stance.LEFT, 0.0, b, GAIT) is not None


def test_steered_shift_keeps_each_touchdowns_capture_point():
    """From a state the plan did not predict (pushed), the steered shift moves each foothold
    but the last by its touchdown's capture-point error, so that every later step starts
    with the previous plan's capture point p_xy + v_xy / omega (the unsteered shift's
    footholds stay and its capture points drift); from the predicted state it takes the same
    steps (to the ALIP plan's exact flow against the MPC's Taylor knots, 1 mm)."""
    plan = RomAlipPlanner(GAIT).solve(NOM.state(Stance.LEFT, 0.0), Stance.LEFT, 0.0)
    w = GAIT.omega

    def capture(x):
        return x[:2] + x[3:5] / w

    b = first_step_bounds(0.08, GAIT, (GAIT.T_min, GAIT.T_max))
    x = NOM.state(Stance.LEFT, 0.08)
    cases = [(x, Stance.LEFT, 0.08, b, plan.x[1:, 0])]
    y = reset(plan.x[0, K])
    cases.append((y, Stance.RIGHT, 0.0, (GAIT.T_min, GAIT.T_max), plan.x[2:, 0]))
    for state, leg, elapsed, bounds, aims in cases:
        same = shift_plan(plan, state, leg, elapsed, bounds, GAIT)
        steady = shift_plan(plan, state, leg, elapsed, bounds, GAIT, steer=True)
        np.testing.assert_allclose(steady.footholds, same.footholds, atol=2e-3)
        pushed = state + np.r_[0.01, -0.02, 0, 0.15, 0.1, 0, 0, 0, 0]
        s = shift_plan(plan, pushed, leg, elapsed, bounds, GAIT, steer=True)
        u = shift_plan(plan, pushed, leg, elapsed, bounds, GAIT)
        np.testing.assert_allclose(s.x, rollout(pushed, s.u, s.T, GAIT))  # dynamically feasible
        np.testing.assert_allclose(s.x[:, K, 8], 0.0, atol=1e-15)
        for j, aim in enumerate(aims, start=1):
            np.testing.assert_allclose(capture(s.x[j, 0]), capture(aim), atol=1e-9)
            assert np.linalg.norm(capture(u.x[j, 0]) - capture(aim)) > 0.03
        np.testing.assert_allclose(s.x[-1, K, 6:8], u.x[-1, K, 6:8], atol=1e-12)  # not steered


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_collision_hook_holds_at_every_knot(backend):
    """Any CasADi function g(x) >= eps at every knot, g written for left stance (right-stance
    knots mirrored): here a narrow step, |p_sw_y| <= 0.2 m, which the nominal gait violates."""

    def g(x):
        return ca.vertcat(0.23 + x[7], 0.23 - x[7])  # eps = 0.03

    mpc = StlMpc(backend=backend, spec="mpc", collision=g)
    x0 = NOM.state(Stance.LEFT, 0.1)
    x0[7] = -0.18  # the swing foot starts inside the band (knot 0 is not constrained)
    plan = mpc.solve(x0, Stance.LEFT, 0.1)
    assert plan.ok, plan.message
    values = []
    for j, stance in enumerate(plan.stance):
        for k in range(1 if j == 0 else 0, K + 1):
            state = plan.x[j, k] if stance is Stance.LEFT else mirror(plan.x[j, k])
            values.append(np.asarray(g(state)).ravel())
    assert np.min(values) >= mpc.eps - 1e-5
    assert np.isclose(np.min(values), mpc.eps, atol=1e-3)  # it binds
    free = RomAlipPlanner(GAIT).solve(NOM.state(Stance.LEFT, 0.1), Stance.LEFT, 0.1)
    assert np.abs(free.x[..., 7]).max() > 0.25

def test_a_collision_function_far_from_eps_leaves_the_plan_as_without_it():
    """Linearised pairs farther than FAR above eps are not constrained, and when no pair is
    that close the smooth backend solves its NLP without the rows: the plan is the one of the
    same MPC without a collision function (to the solver's tolerance)."""
    from stlc.loco import mpc_smooth

    def g(x):
        return ca.vertcat(5.0 + x[7], 5.0 - x[7])

    x0 = NOM.state(Stance.LEFT, 0.1)
    with_g = StlMpc(spec="mpc", collision=g)
    backend = with_g._backend("mpc", Stance.LEFT)
    assert backend.lin is not None and 5.0 - 0.3 - with_g.eps > mpc_smooth.FAR
    rows, run = [], backend._run
    backend._run = lambda args, with_rows=True: rows.append(with_rows) or run(args, with_rows)
    plans = [with_g.solve(x0, Stance.LEFT, 0.1), StlMpc(spec="mpc").solve(x0, Stance.LEFT, 0.1)]
    assert rows == [False]
    assert plans[0].ok and plans[1].ok, (plans[0].message, plans[1].message)
    np.testing.assert_allclose(plans[0].x, plans[1].x, atol=1e-6)
    np.testing.assert_allclose(plans[0].T, plans[1].T, atol=1e-6)


def test_the_held_sensitivity_is_the_finite_difference_at_a_fixed_touchdown():
    """sensitivity="held": the derivative of the optimum with the current step's touchdown
    time T^0 fixed, against central differences of re-solves whose T^0 bounds are pinned to
    the plan's; T^0 does not move, the foothold moves more than the free sensitivity moves it
    (the timing no longer absorbs part of the change)."""
    from stlc.errors import DataError
    from stlc.loco.plan import SENSITIVE

    opts = {"tol": 1e-10, "acceptable_tol": 1e-10}
    mpc = StlMpc(spec="mpc", sensitivity="held", options=opts)
    x0 = NOM.state(Stance.LEFT, 0.1)
    x0[[3, 4]] += [0.03, 0.05]
    plan = mpc.solve(x0, Stance.LEFT, 0.1)
    assert plan.ok and plan.sensitivity is not None, plan.message
    backend = mpc._backend("mpc", Stance.LEFT)
    pinned = (float(plan.T[0]), float(plan.T[0]))
    h, nx, nu = 1e-5, plan.x.size, plan.u.size
    for i, c in enumerate(SENSITIVE):
        up, down = x0.copy(), x0.copy()
        up[c] += h
        down[c] -= h
        fd = (_resolved(backend, up, plan, 0.1, GAIT, pinned)
              - _resolved(backend, down, plan, 0.1, GAIT, pinned)) / (2 * h)  # fmt: skip
        np.testing.assert_allclose(plan.sensitivity[:, i], fd, atol=1e-3 * (1 + np.abs(fd).max()))
    assert np.all(plan.sensitivity[nx + nu] == 0.0)  # T^0 held
    free = StlMpc(spec="mpc", sensitivity=True, options=opts).solve(x0, Stance.LEFT, 0.1)
    assert np.any(free.sensitivity[nx + nu] != 0.0)
    lateral = SENSITIVE.index(4)  # v_y: the foothold's lateral move for 0.01 m/s of it
    d_held = plan.moved(0.01 * np.eye(4)[lateral], plan.T - 1, plan.T + 1).footholds[1, 1]
    d_free = free.moved(0.01 * np.eye(4)[lateral], free.T - 1, free.T + 1).footholds[1, 1]
    assert abs(d_held - plan.footholds[1, 1]) > abs(d_free - free.footholds[1, 1])
    with pytest.raises(DataError, match="sensitivity"):
        StlMpc(sensitivity="fixed")


def _resolved(backend, x0, start, elapsed, gait, bounds0=None):
    bounds0 = bounds0 or first_step_bounds(elapsed, gait, (gait.T_min, gait.T_max))
    r = backend.solve(x0, elapsed, np.zeros(3), start, bounds0, True)
    assert r.plan is not None, r.message
    return np.concatenate([r.plan.x.ravel(), r.plan.u.ravel(), r.plan.T])


@pytest.mark.parametrize("binding", [False, True])
def test_the_smooth_plans_sensitivity_is_its_finite_difference(binding):
    """LocoPlan.sensitivity (the barrier KKT system at IPOPT's solution) against central
    differences of re-solves from the perturbed CoM state (tight tolerances, warm-started from
    the plan); with ``binding``, a collision row (|p_sw_y| <= 0.2 m, as in the test above)
    binds at the solution, so its barrier curvature is in the system; and LocoPlan.moved is
    the plan plus the derivative times the move."""
    from stlc.loco.plan import SENSITIVE

    def g(x):
        return ca.vertcat(0.23 + x[7], 0.23 - x[7])

    mpc = StlMpc(spec="mpc", collision=g if binding else None, sensitivity=True,
                 options={"tol": 1e-10, "acceptable_tol": 1e-10})  # fmt: skip
    x0 = NOM.state(Stance.LEFT, 0.1)
    x0[[3, 4]] += [0.03, 0.05]  # a small push
    if binding:
        x0[7] = -0.18
    plan = mpc.solve(x0, Stance.LEFT, 0.1)
    assert plan.ok and plan.sensitivity is not None, plan.message
    assert StlMpc(spec="mpc").solve(x0, Stance.LEFT, 0.1).sensitivity is None  # only on request
    backend = mpc._backend("mpc", Stance.LEFT)
    if binding:
        assert backend.lin is not None and np.isclose(np.abs(plan.x[..., 7]).max(), 0.2, atol=1e-3)
    h = 1e-5
    for i, c in enumerate(SENSITIVE):
        up, down = x0.copy(), x0.copy()
        up[c] += h
        down[c] -= h
        fd = (_resolved(backend, up, plan, 0.1, GAIT) - _resolved(backend, down, plan, 0.1, GAIT)) / (2 * h)
        scale = 1 + np.abs(fd).max()
        np.testing.assert_allclose(plan.sensitivity[:, i], fd, atol=1e-3 * scale)
    delta = np.array([0.002, -0.001, 0.01, 0.005])
    T = plan.T + plan.sensitivity[-plan.n_segments :] @ delta
    moved = plan.moved(delta, T - 1, T + 1)
    np.testing.assert_allclose(moved.T, T)
    np.testing.assert_allclose(moved.x.ravel(), plan.x.ravel() + plan.sensitivity[: plan.x.size] @ delta)
    assert pytest.approx(T + 0.5) == plan.moved(delta, T + 0.5, T + 1).T  # clipped


def test_bad_input_is_a_data_error(smooth):
    from stlc.errors import DataError

    with pytest.raises(DataError, match="backend"):
        StlMpc(backend="gurobi")
    with pytest.raises(DataError, match="finite"):
        smooth.solve(np.full(9, np.nan), Stance.LEFT, 0.0)
    with pytest.raises(DataError, match="elapsed"):
        smooth.solve(NOM.state(Stance.LEFT, 0.0), Stance.LEFT, -1.0)


def test_one_plan_puts_both_footholds_on_stones():
    """phi_stones in one smooth plan: the nominal footholds miss these stones, the plan's land
    on them (Stones.margin, an independent computation, and the monitor agree)."""
    stones = Stones.scenario(seed=0, n=4)
    start = np.array([0.0, -0.15, 0.0])  # the right foot, on stone 0
    x = NOM.state(Stance.RIGHT, 0.0)
    nominal = RomAlipPlanner(GAIT).solve(x, Stance.RIGHT, 0.0, foot=start)
    assert stones.margin((nominal.origin + nominal.footholds)[1:]).min() < 0
    mpc = StlMpc(stones=stones)
    plan = mpc.solve(x, Stance.RIGHT, 0.0, foot=start)
    feet = (plan.origin + plan.footholds)[1:]
    assert plan.ok and plan.rho_check > 0 and stones.margin(feet).min() > 0.1
    phi = load_specs().formula("stones", **spec_params(GAIT, BOX, mpc.N, stones))
    assert phi.robustness(plan.signals()) == pytest.approx(stones.margin(feet).min(), abs=1e-9)


def _gap_field(dx: float) -> Stones:
    """A stone under the right foot at (0, -0.15) and the next two footholds' stones ``dx``
    beyond the nominal gait's: the keyframe and the stones cannot both be met."""
    return Stones(x=np.array([0.0, 0.13 + dx, 0.26 + dx]), y=np.array([-0.15, 0.15, -0.15]),
                  yaw=np.zeros(3), hx=np.full(3, 0.07), hy=np.full(3, 0.06))  # fmt: skip


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_on_stones_the_footholds_are_a_constraint_not_a_trade(backend):
    """Where the spec cannot be met, the least-violating plan of phi_stones would trade the
    footholds' stone margins against the keyframe (the same program without the required
    spec puts both feet off, by Stones.margin); the MPC's plan keeps both on their stones (by
    Stones.margin and the monitor) and violates the keyframe instead."""
    stones, start, x = _gap_field(0.25), np.array([0.0, -0.15, 0.0]), NOM.state(Stance.RIGHT, 0.0)
    mpc = StlMpc(backend=backend, stones=stones)
    plan = mpc.solve(x, Stance.RIGHT, 0.0, foot=start)
    assert plan.ok and plan.rho_check < 0  # the spec is not met ...
    feet = (plan.origin + plan.footholds)[1:]
    assert stones.margin(feet).min() >= -1e-6  # ... but every foothold is on a stone
    phi = load_specs().formula("stones", **spec_params(GAIT, BOX, mpc.N, stones))
    assert phi.robustness(plan.signals()) == pytest.approx(stones.margin(feet).min(), abs=1e-6)
    bounds0 = first_step_bounds(0.0, GAIT, mpc.T_bounds)
    free = mpc._module.Backend(dataclasses.replace(mpc.problem(mpc.specs[-1], Stance.RIGHT),
                                                   required=None))  # fmt: skip
    guess = mpc.alip_guess(x, Stance.RIGHT, 0.0, start, bounds0)
    traded = free.solve(x, 0.0, start, guess, bounds0, False).plan
    assert stones.margin((start + traded.footholds)[1:]).max() < 0


@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_with_no_stone_in_reach_the_solve_falls_back(backend):
    """No stone the next footholds can reach (none under the stance foot either): no plan
    meets the required spec, every solve of the chain fails and the MPC falls back (its
    previous plan shifted; here, with none, ALIP's), said so in the plan."""
    stones = dataclasses.replace(_gap_field(0.0), x=np.array([0.5, 0.63, 0.76]))
    mpc = StlMpc(backend=backend, stones=stones)
    plan = mpc.solve(NOM.state(Stance.RIGHT, 0.0), Stance.RIGHT, 0.0, foot=np.zeros(3))
    assert plan.status == "fallback" and not plan.ok
    assert all(name in plan.message for name in mpc.specs)
    assert stones.margin((plan.origin + plan.footholds)[1:]).max() < 0


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["smooth", "mip"])
def test_stepping_stone_walk(backend):
    """Acceptance 5: the seeded scenario walked by both backends, every foothold on a stone
    (checked by the monitor's on_stones on the executed footholds)."""
    stones = Stones.scenario(seed=0, n=11)
    ep = simulate(StlMpc(backend=backend, stones=stones), None, steps_after=6)
    assert ep.fallbacks == 0
    assert footholds_on_stones(ep, stones) > 0
    assert stones.margin(foothold_sequence(ep)).min() > 0
    baseline = simulate(RomAlipPlanner(GAIT), None, steps_after=6)
    assert (stones.margin(foothold_sequence(baseline)) < 0).sum() >= 3
