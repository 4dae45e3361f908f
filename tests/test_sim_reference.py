"""The gait reference: Hermite swing trajectories, the quintic, the ALIP swing path, checks."""

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.reference import (
    GaitReference,
    SwingShape,
    SwingTrajectory,
    quintic,
    reference_from_plan,
    swing_knots,
)
from stlc.loco.rom import Stance


def _fd(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


def _random_trajectory(seed=0, k=6):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.02, 0.1, k))
    return SwingTrajectory(t, rng.normal(size=(k, 3)), rng.normal(size=(k, 3)))


def test_hermite_passes_through_the_knots_with_their_velocities():
    tr = _random_trajectory()
    for i, t in enumerate(tr.times[:-1]):
        p, v, _ = tr.at(t + 1e-12)
        np.testing.assert_allclose(p, tr.positions[i], atol=1e-9)
        np.testing.assert_allclose(v, tr.velocities[i], atol=1e-8)


def test_hermite_derivatives_match_finite_differences():
    tr = _random_trajectory(1)
    for t in np.linspace(tr.times[0] + 1e-3, tr.times[-1] - 1e-3, 17):
        np.testing.assert_allclose(tr.at(t)[1], _fd(lambda x: tr.at(x)[0], t), atol=1e-5)
        np.testing.assert_allclose(tr.at(t)[2], _fd(lambda x: tr.at(x)[1], t), atol=1e-3)


def test_outside_the_knots_hold_before_and_continue_after():
    tr = _random_trajectory(2)
    p, v, _ = tr.at(tr.times[0] - 1.0)
    np.testing.assert_allclose(p, tr.positions[0])
    np.testing.assert_allclose(v, 0.0)
    p, v, _ = tr.at(tr.times[-1] + 0.2)
    np.testing.assert_allclose(p, tr.positions[-1] + 0.2 * tr.velocities[-1])
    np.testing.assert_allclose(v, tr.velocities[-1])


@pytest.mark.parametrize("k", [1, 2, 6])
def test_sampling_many_times_at_once_is_at_at_each(k):
    """SwingTrajectory.sample (vectorised) against at, before, on, between and after the knots
    (a single-knot trajectory is a held point)."""
    tr = _random_trajectory(3, k)
    t = np.concatenate([tr.times, tr.times[0] - [1.0, 0.01], tr.times[-1] + [0.0, 0.3],
                        np.random.default_rng(4).uniform(tr.times[0], tr.times[-1], 40)])  # fmt: skip
    got = tr.sample(t)
    for i, ti in enumerate(t):
        for a, b in zip(tr.at(ti), got, strict=True):
            np.testing.assert_allclose(b[i], a, atol=1e-12)


def test_quintic_meets_its_boundary_states():
    rng = np.random.default_rng(3)
    p0, v0, a0, pf = (rng.normal(size=2) for _ in range(4))
    D = 0.37
    p, v, a = quintic(p0, v0, a0, pf, D, np.array([0.0, D]))
    np.testing.assert_allclose(p, [p0, pf], atol=1e-12)
    np.testing.assert_allclose(v, [v0, np.zeros(2)], atol=1e-11)
    np.testing.assert_allclose(a, [a0, np.zeros(2)], atol=1e-9)
    tau = np.linspace(0.05, 0.3, 5)
    np.testing.assert_allclose(
        quintic(p0, v0, a0, pf, D, tau)[1],
        _fd(lambda x: quintic(p0, v0, a0, pf, D, np.atleast_1d(x))[0], tau[:, None])[:, 0],
        atol=1e-6,
    )


def test_quintic_meets_moving_end_states():
    rng = np.random.default_rng(4)
    p0, v0, a0, pf, vf, af = (rng.normal(size=2) for _ in range(6))
    D = 0.29
    p, v, a = quintic(p0, v0, a0, pf, D, np.array([0.0, D]), vf=vf, af=af)
    np.testing.assert_allclose(p, [p0, pf], atol=1e-12)
    np.testing.assert_allclose(v, [v0, vf], atol=1e-11)
    np.testing.assert_allclose(a, [a0, af], atol=1e-9)


def test_swing_path_lifts_off_rises_and_lands_moving_down():
    lift, foot = np.array([-0.1, -0.3, 0.0]), np.array([0.12, -0.28, 0.0])
    tr = swing_knots(lift, foot, 1.0, 1.4, 1.0, SwingShape(0.1, liftoff_speed=1.0,
                     touchdown_speed=0.2), knots=41)
    p0, v0, _ = tr.at(1.0)
    np.testing.assert_allclose(p0, lift, atol=1e-12)
    assert v0[2] == pytest.approx(1.0)  # at the first knot: its velocity
    assert tr.at(1.0 - 1e-9)[1][2] == 0.0  # holding (at rest) before it
    np.testing.assert_allclose(tr.velocities[0], [0.0, 0.0, 1.0], atol=1e-12)  # lift-off
    np.testing.assert_allclose(tr.positions[-1], foot, atol=1e-12)
    np.testing.assert_allclose(tr.velocities[-1], [0.0, 0.0, -0.2], atol=1e-12)
    assert 0.1 <= tr.positions[:, 2].max() <= 0.13  # apex: the clearance plus the speed terms
    assert tr.at(1.45)[0][2] < 0  # late: keeps going down


def test_replanning_from_the_previous_reference_is_continuous():
    lift = np.array([-0.1, -0.3, 0.0])
    shape = SwingShape(0.1, liftoff_speed=0.0, touchdown_speed=0.2)
    first = swing_knots(lift, np.array([0.1, -0.3, 0.0]), 0.0, 0.4, 0.0, shape)
    state = first.at(0.23)
    second = swing_knots(lift, np.array([0.25, -0.45, 0.0]), 0.0, 0.4, 0.23, shape, start=state)
    p, v, _ = second.at(0.23 + 1e-12)
    np.testing.assert_allclose(p[:2], state[0][:2], atol=1e-9)
    np.testing.assert_allclose(v[:2], state[1][:2], atol=1e-8)
    np.testing.assert_allclose(second.positions[-1][:2], [0.25, -0.45], atol=1e-12)


def test_bad_references_are_data_errors():
    tr = _random_trajectory()
    with pytest.raises(DataError, match="footholds"):
        GaitReference(0.0, Stance.LEFT, 0.1, np.array([[np.nan, 0.0, 0.0]]), tr, 0.8)
    with pytest.raises(DataError, match="com_height"):
        GaitReference(0.0, Stance.LEFT, 0.1, np.zeros((1, 3)), tr, -1.0)
    with pytest.raises(DataError, match="increase"):
        SwingTrajectory(np.array([0.0, 0.0]), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(DataError, match="precedes"):
        swing_knots(np.zeros(3), np.zeros(3), 1.0, 0.5, 1.0, SwingShape())


def test_a_rom_plan_becomes_a_reference_with_its_knots_and_footholds():
    from stlc.loco.alip import RomAlipPlanner
    from stlc.loco.rom import GaitParams, NominalGait

    gait = GaitParams()
    x = NominalGait.of(gait).state(Stance.LEFT, 0.1)
    plan = RomAlipPlanner(gait=gait).solve(x, Stance.LEFT, 0.1)
    ref = reference_from_plan(plan, 2.0, com_height=gait.h)
    K = plan.knots
    assert ref.stance is Stance.LEFT
    assert ref.touchdown_time == pytest.approx(2.0 + plan.T[0])
    assert ref.durations == tuple(plan.T[1:])
    np.testing.assert_allclose(ref.footholds, plan.footholds[1:])
    np.testing.assert_allclose(ref.footholds[0], plan.x[0, K, 6:9])  # where the swing lands
    for k in range(K + 1):
        p = ref.swing.at(2.0 + k * plan.T[0] / K + 1e-12)[0]
        np.testing.assert_allclose(p, plan.x[0, k, 6:9], atol=1e-9)
    # between knots the velocity is the plan's input on that interval, to Hermite accuracy
    mid = ref.swing.at(2.0 + 2.5 * plan.T[0] / K)[1]
    np.testing.assert_allclose(mid[:2], plan.u[0, 2, :2], rtol=0.05, atol=1e-3)


def test_an_executable_reference_continues_the_last_one_and_lands_at_rest():
    """reference_from_plan with a SwingShape: from the previous reference's (p, v, a) at the
    re-plan, over the plan's foothold at rest at the planned touchdown, the controller's vertical
    profile from the step's lift-off (checked against vertical_profile and finite differences)."""
    from stlc.loco.alip import RomAlipPlanner
    from stlc.loco.reference import vertical_profile
    from stlc.loco.rom import GaitParams, NominalGait

    gait = GaitParams()
    shape = SwingShape(height=gait.swing_height)
    elapsed, t0 = 0.12, 5.0
    x = NominalGait.of(gait).state(Stance.LEFT, elapsed)
    plan = RomAlipPlanner(gait=gait).solve(x, Stance.LEFT, elapsed)
    start = (x[6:9] + np.array([0.0, 0.0, 0.01]), np.array([0.9, 0.1, 0.3]), np.array([2.0, -1.0, 0.5]))
    ref = reference_from_plan(plan, t0, gait.h, shape=shape, start=start, z_liftoff=0.0)
    p, v, _ = ref.swing.at(t0 + 1e-12)
    np.testing.assert_allclose(p[:2], start[0][:2], atol=1e-9)
    np.testing.assert_allclose(v[:2], start[1][:2], atol=1e-6)
    t1 = ref.touchdown_time
    p, v, _ = ref.swing.at(t1)
    np.testing.assert_allclose(p, plan.footholds[1], atol=1e-12)
    np.testing.assert_allclose(v[:2], 0.0, atol=1e-12)  # over the foothold at rest
    T = elapsed + plan.T[0]
    ts = np.linspace(t0, t1, 7)
    z, vz = vertical_profile(ts, t0 - elapsed, T, 0.0, 0.0, shape)
    np.testing.assert_allclose([ref.swing.at(t)[0][2] for t in ts[1:-1]], z[1:-1], atol=2e-4)
    assert vz[-1] == pytest.approx(-shape.touchdown_speed)
    assert vertical_profile(np.array([t0 - elapsed]), t0 - elapsed, T, 0.0, 0.0, shape)[1][0] \
        == pytest.approx(shape.liftoff_speed)
    for t in np.linspace(t0 + 0.01, t1 - 0.01, 9):  # the sampled path is smooth
        np.testing.assert_allclose(ref.swing.at(t)[1], _fd(lambda s: ref.swing.at(s)[0], t),
                                   atol=1e-4)
    # with no start given, the path starts where the plan does, at the plan's velocity
    own = reference_from_plan(plan, t0, gait.h, shape=shape)
    np.testing.assert_allclose(own.swing.at(t0 + 1e-12)[1][:2], plan.u[0, 0, :2], rtol=0.05,
                               atol=1e-3)
