"""The MIP STL-MPC's parametrised program (stlc.loco.mpc_mip.Program): nonlinear predicates as
tangent signals keep the robustness, a re-solve of the re-used program equals a fresh build's
solve, and data leaving the program's big-M box build a new one."""

from __future__ import annotations

import numpy as np
import pytest

from stlc.core import NUMPY_FUNCTIONS, Apply, Num, Pred, Signal, eval_expr
from stlc.formula import Formula
from stlc.loco.mpc import StlMpc
from stlc.loco.mpc_mip import _Data, linear_predicates
from stlc.loco.rom import NominalGait, Stance, swing_profile
from stlc.loco.warm_start import first_step_bounds, retime
from tests.strategies import SIGNALS
from tests.test_loco_mpc import _assert_rom_plan, _rho_by_hand


def test_tangent_signals_keep_the_robustness():
    """Replacing each nonlinear predicate by 'lin >= 0' (or > 0, == 0, != 0) and setting lin
    to the predicate's margin gives the monitor's robustness of the original formula."""
    mpc = StlMpc(backend="mip")
    phi = mpc.formula
    node, lins = linear_predicates(phi.node)
    assert {len(lin.signals) for lin in lins} >= {2}  # sigma, zeta: products of two signals
    assert len({lin.name for lin in lins}) == len(lins)
    plan = mpc.solve(NominalGait.of(mpc.gait).keyframe(Stance.LEFT), Stance.LEFT, 0.1)
    signals = plan.signals()
    for lin in lins:
        signals[lin.name] = eval_expr(lin.expr, signals, NUMPY_FUNCTIONS)
    linear = Formula(node, (*phi.signals, *(lin.name for lin in lins)))
    assert linear.robustness(signals) == pytest.approx(phi.robustness(plan.signals()), abs=1e-12)


def test_operators_of_replaced_predicates():
    xy = Apply("*", (Signal("x"), Signal("y")))
    for op, want in ((">=", ">="), ("<=", ">="), (">", ">"), ("<", ">"), ("==", "=="),
                     ("!=", "!=")):  # fmt: skip
        node, lins = linear_predicates(Pred(xy, op, Num(1.0)))
        assert node.op == want and node.lhs == Signal(lins[0].name)
        assert lins[0].signals == tuple(sorted(SIGNALS))


def test_resolve_equals_a_fresh_build():
    """Three consecutive solves of one episode with the re-used program, then each state again
    from a fresh MPC given the same warm start (its program built for that data): the plans
    agree (same objective to the solver's gap; same knots where the optimum is unique)."""
    nom = NominalGait.of(StlMpc(backend="mip").gait)
    reused = StlMpc(backend="mip")
    x = nom.keyframe(Stance.LEFT)
    plans, elapsed = [], 0.1
    for _ in range(3):
        plan = reused.solve(x, Stance.LEFT, elapsed)
        plans.append((plan, x, elapsed))
        x, elapsed = plan.x[0, 1], elapsed + float(plan.dt[0])
    backend = reused._backends[(reused.specs[0], Stance.LEFT)]
    assert backend.builds == 1  # one program for the three solves
    w = reused.w
    for i in (1, 2):
        plan, x0, el = plans[i]
        fresh = StlMpc(backend="mip")
        fresh._prev = plans[i - 1][0]  # the same warm start (the shifted previous plan)
        again = fresh.solve(x0, Stance.LEFT, el)
        assert fresh._backends[(fresh.specs[0], Stance.LEFT)].builds == 1
        for p in (plan, again):  # the ROM (eq. 5-9) and the swing heights pinned by hand
            _assert_rom_plan(p, reused, x0, el)
            T0, K = float(p.T[0]), p.knots
            phase = (el + np.arange(1, K + 1) * T0 / K) / (el + T0)
            want = reused.gait.swing_height * swing_profile(phase)
            np.testing.assert_allclose(p.x[0, 1:, 8], want, atol=1e-7)
        score = [p.rho_check - w * np.abs(p.u).sum() for p in (plan, again)]
        assert score[0] == pytest.approx(score[1], abs=1e-4)
        assert again.rho_check == pytest.approx(plan.rho_check, abs=1e-6)


def test_data_outside_the_box_build_a_new_program():
    mpc = StlMpc(backend="mip")
    nom = NominalGait.of(mpc.gait)
    mpc.solve(nom.keyframe(Stance.LEFT), Stance.LEFT, 0.1)
    backend = mpc._backends[(mpc.specs[0], Stance.LEFT)]
    program = backend.program
    assert backend.builds == 1
    far = nom.keyframe(Stance.LEFT).copy()
    far[3] += 2.0 * program.span[3]  # a CoM velocity beyond the program's box
    mpc.reset()
    mpc.solve(far, Stance.LEFT, 0.1)
    assert backend.builds == 2 and backend.program is not program
    assert np.all(backend.program.span >= np.abs(far))


def test_a_moved_stance_foot_rebuilds_only_specs_over_the_feet():
    """The default specs do not read foot_x, foot_y: a new origin re-uses the program; the
    stones' specs do, so there it builds a new one (the feet's bounds hold the origin)."""
    from stlc.loco.stones import Stones

    nom = NominalGait.of(StlMpc(backend="mip").gait)
    x = nom.state(Stance.LEFT, 0.1)
    for stones, want in ((None, 1), (Stones.scenario(seed=2, n=6, start=(0.0, 0.15)), 2)):
        mpc = StlMpc(backend="mip", stones=stones)
        mpc.solve(x, Stance.LEFT, 0.1, np.array([0.0, 0.15, 0.0]))
        mpc.reset()
        mpc.solve(x, Stance.LEFT, 0.1, np.array([0.05, 0.15, 0.0]))
        backend = mpc._backends[(mpc.specs[0], Stance.LEFT)]
        assert backend.builds == want


# ---------------------------------------------------------------------------- the timing search

#: A state after a push: 0.2 s into a left-stance step, 0.5 m/s added forward and sideways.
#: With the durations fixed the MIP MPC's best plan violates the spec (rho_check -0.50).
PUSHED = (0.2, (0.5, 0.5))


def _pushed_state(gait):
    elapsed, (dvx, dvy) = PUSHED
    x = NominalGait.of(gait).state(Stance.LEFT, elapsed)
    x[3] += dvx
    x[4] += dvy
    return x, elapsed


def test_timing_search_beats_the_fixed_timing_from_the_same_state():
    """From the same pushed state (both from ALIP's warm start) the timing search's plan is at
    least as robust as the fixed-timing plan -- here strictly, by the robustness computed by
    hand from the knots (tests.test_loco_mpc._rho_by_hand, not the monitor) and by the
    monitor -- and its durations obey eq. 8 (T^0 within the step's remainder, T^1..T^N within
    [T_min, T_max]) and are the ones the message records. Both linearised once (the passes
    at the plan are tested below)."""
    fixed = StlMpc(backend="mip", options={"timing": "fixed", "relinearise": 0})
    search = StlMpc(backend="mip", options={"timing": "search", "relinearise": 0})
    x, elapsed = _pushed_state(fixed.gait)
    a, b = fixed.solve(x, Stance.LEFT, elapsed), search.solve(x, Stance.LEFT, elapsed)
    assert a.spec == b.spec == "mpc"  # mpc_each cannot be met from there
    rho_a, rho_b = _rho_by_hand(a, "mpc"), _rho_by_hand(b, "mpc")
    assert rho_a == pytest.approx(a.rho_check, abs=1e-9)
    assert rho_b == pytest.approx(b.rho_check, abs=1e-9)
    assert rho_a < 0 and rho_b > rho_a + 0.1
    np.testing.assert_allclose(a.T[1:], search.gait.T_nom)  # fixed: T^1..T^N nominal
    assert not np.allclose(b.T[1:], search.gait.T_nom)
    _assert_rom_plan(b, search, x, elapsed)  # the dynamics (5-6, 9) at b.T and eq. 8
    timing = "timing T = (" + ", ".join(f"{t:.3f}" for t in b.T) + ")"
    assert timing in b.message


def test_the_search_stopped_at_once_is_the_fixed_timing():
    """With a stop threshold every plan reaches (-inf) the search solves only the warm
    start's timing: the same plan as the fixed timing (from ALIP's nominal timing), both
    linearised once."""
    fixed = StlMpc(backend="mip", options={"timing": "fixed", "relinearise": 0})
    stopped = StlMpc(backend="mip", options={"timing": "search", "timing_stop": -np.inf,
                                             "relinearise": 0})  # fmt: skip
    x, elapsed = _pushed_state(fixed.gait)
    a, b = fixed.solve(x, Stance.LEFT, elapsed), stopped.solve(x, Stance.LEFT, elapsed)
    np.testing.assert_allclose(b.T, a.T)
    np.testing.assert_allclose(b.x, a.x, atol=1e-6)
    assert b.rho_check == pytest.approx(a.rho_check, abs=1e-9)
    assert "candidate 1 of 1" in b.message


def test_a_floor_above_the_optimum_prunes_the_candidate():
    """The incumbent's bound: with the objective's floor above the MILP's optimum the
    candidate is infeasible, with it just below the optimum the same plan comes back."""
    mpc = StlMpc(backend="mip", spec="mpc", options={"timing": "search"})
    x, elapsed = _pushed_state(mpc.gait)
    origin = np.zeros(3)
    bounds0 = first_step_bounds(elapsed, mpc.gait, mpc.T_bounds)
    guess = mpc.alip_guess(x, Stance.LEFT, elapsed, origin, bounds0)
    backend = mpc._backend("mpc", Stance.LEFT)
    backend.solve(x, elapsed, origin, guess, bounds0, False)  # builds the program
    data = _Data(x, elapsed, origin, guess, guess.signals())
    free, _ = backend._candidate(data, guess.T)
    optimum = float(backend.program.problem.value)
    assert free is not None and free.rho is not None
    for floor, solved in ((optimum + 1e-3, False), (optimum - 1e-3, True)):
        out, message = backend._candidate(data, guess.T, floor)
        assert (out is not None) == solved, message
        if solved:
            assert float(backend.program.problem.value) == pytest.approx(optimum, abs=1e-5)
    assert backend.builds == 1


def test_retimed_plans_keep_the_footholds_and_obey_the_rom():
    mpc = StlMpc(backend="mip")
    x, elapsed = _pushed_state(mpc.gait)
    bounds0 = first_step_bounds(elapsed, mpc.gait, mpc.T_bounds)
    guess = mpc.alip_guess(x, Stance.LEFT, elapsed, np.zeros(3), bounds0)
    T = np.array([0.15, 0.45, 0.35])
    plan = retime(guess, x, T, mpc.gait)
    np.testing.assert_array_equal(plan.T, T)
    np.testing.assert_allclose(plan.x[:, -1, 6:8], guess.x[:, -1, 6:8])  # the same touchdowns
    _assert_rom_plan(plan, mpc, x, elapsed)
    K = plan.knots
    phase = (elapsed + np.arange(1, K + 1) * T[0] / K) / (elapsed + T[0])
    np.testing.assert_allclose(plan.x[0, 1:, 8], mpc.gait.swing_height * swing_profile(phase),
                               atol=1e-12)


def test_relinearising_at_the_plan_reaches_a_plan_that_meets_the_spec():
    """From the pushed state, durations fixed, the MILP linearised at ALIP's warm start plans
    rho_check -2.72 (its tangents of sigma and zeta are far off at the plan); linearised again
    at that plan -0.50, and once more +0.24 (measured): each pass at least as good by the
    exact monitor, the last meeting the spec, so that no further pass runs; every plan a ROM
    trajectory at its durations."""
    rhos, passes = [], []
    for n in (0, 1, 2, 3):
        mpc = StlMpc(backend="mip", spec="mpc", options={"timing": "fixed", "relinearise": n})
        x, elapsed = _pushed_state(mpc.gait)
        plan = mpc.solve(x, Stance.LEFT, elapsed)
        _assert_rom_plan(plan, mpc, x, elapsed)
        rhos.append(plan.rho_check)
        passes.append(plan.message.count("relinearised"))
    assert rhos[0] < 0 < rhos[2] and rhos == sorted(rhos)
    assert rhos[3] == rhos[2] and passes == [0, 1, 2, 2]


def test_bad_timing_options_are_data_errors():
    from stlc.errors import DataError

    x, elapsed = _pushed_state(StlMpc(backend="mip").gait)
    for options, match in (({"timing": "free"}, "timing"), ({"T_offsets": ()}, "T_offsets"),
                           ({"T_offsets": (0.05, float("nan"))}, "T_offsets"),
                           ({"T_offsets": "x"}, "T_offsets"),
                           ({"timing_stop": "high"}, "timing_stop"),
                           ({"relinearise": -1}, "relinearise"),
                           ({"relinearise": 1.5}, "relinearise")):  # fmt: skip
        with pytest.raises(DataError, match=match):
            StlMpc(backend="mip", options=options).solve(x, Stance.LEFT, elapsed)


def test_the_smooth_start_is_the_plan_where_it_meets_the_spec_and_the_milp_repairs_it():
    """StlMpc(smooth_start=True): the smooth MPC's plan from the same state is one of the MIP's
    starts. From the pushed state the MIP alone (timing search) plans for `mpc` at rho_check
    0.01 (measured); the smooth plan misses `mpc_each` (-1.20) and meets `mpc` (0.99). So the
    chain solves the MILP for `mpc_each` only (it cannot meet it either) and for `mpc` the
    smooth plan is the plan, its knots unchanged and no MILP built. With `mpc_each` alone the
    MILP repairs the smooth plan: started at its durations, its plan is at least as good by
    the exact objective (rho_check - L1 cost, the MIP backend's measure) and by the robustness
    computed by hand from the knots, and it is a ROM trajectory at those durations. The smooth
    backend cannot start from itself."""
    from stlc.errors import DataError

    alone = StlMpc(backend="mip", options={"timing": "search"})
    hybrid = StlMpc(backend="mip", options={"timing": "search"}, smooth_start=True)
    x, elapsed = _pushed_state(alone.gait)
    a, b = alone.solve(x, Stance.LEFT, elapsed), hybrid.solve(x, Stance.LEFT, elapsed)
    smooth = hybrid._smooth._prev
    assert smooth is not None and smooth.planner == "smooth-start"
    assert hybrid.check(smooth, hybrid.formulas["mpc_each"]) < 0 < smooth.rho_check
    assert (b.spec, b.planner) == ("mpc", hybrid.name) and "mpc: the smooth start meets it" in b.message
    np.testing.assert_array_equal(b.x, smooth.x)
    np.testing.assert_array_equal(b.T, smooth.T)
    assert list(hybrid._backends) == [("mpc_each", Stance.LEFT)]
    assert _rho_by_hand(b, "mpc") == pytest.approx(b.rho_check, abs=1e-9)
    assert b.rho_check > a.rho_check + 0.5

    each = StlMpc("mpc_each", backend="mip", options={"timing": "search"}, smooth_start=True)
    c = each.solve(x, Stance.LEFT, elapsed)
    smooth = each._smooth._prev
    assert smooth.rho_check < 0 and "smooth start" not in c.message
    np.testing.assert_allclose(c.T[0], smooth.T[0], atol=1e-6)  # the search's start
    backend = each._backend(c.spec, Stance.LEFT)
    assert backend._scored(c)[0] >= backend._scored(smooth)[0] - 1e-9
    assert _rho_by_hand(c, c.spec) == pytest.approx(c.rho_check, abs=1e-9)
    assert c.rho_check >= smooth.rho_check - 1e-9
    _assert_rom_plan(c, each, x, elapsed)
    hybrid.reset()
    assert hybrid._smooth._prev is None
    with pytest.raises(DataError, match="smooth_start"):
        StlMpc(backend="smooth", smooth_start=True)
