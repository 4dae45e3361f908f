"""The STL-MPC in the MuJoCo loop (issue 13, acceptance 1's 5 s test): it walks with the
collision MLPs on, at a fixed planning latency."""

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.sim.episode import EpisodeConfig, run_episode


@pytest.mark.slow
def test_the_smooth_stl_mpc_walks_5_s_in_mujoco():
    """Acceptance 1 over 5 s, at a 70 ms planning latency (the solve's CPU time in the loop,
    rounded up), the plans refined between solves: after 2 s the speed within 0.03 m/s of the
    command, the steps regular to 1 cm, every keyframe at rho_riem >= 0.5 of the nominal box
    (measured over 20 s: 0.303 m/s, +/- 0.08 / 0.09 cm, rho_riem >= 0.90; docs/sim-mpc.md)."""
    from stlc.sim.report import gait_figures

    r = run_episode(EpisodeConfig(controller="rom-smooth-mpc", duration=5.0, speed=0.3,
                                  latency=0.07))  # fmt: skip
    assert r.outcome.kind == "ok", r.outcome.reason  # no fall, no self-collision, no limit
    f = gait_figures(r, settle=2.0)
    assert abs(f["speed"] - 0.3) <= 0.03
    assert f["steps"] >= 5 and f["length_std"] <= 0.01 and f["width_std"] <= 0.01
    assert f["keyframes"] >= 5 and f["rho_min"] >= 0.5
    assert r.planning.summary()["plans"] > 50 and r.planning.solve_times[0] == 0.07
    assert len(r.planning.refine_times) > 100


@pytest.mark.slow
def test_the_stl_mpc_walks_on_stones_in_mujoco():
    """`stlc sim --stones SEED` (Fig. 7a in MuJoCo): every executed foothold on a stone, by the
    monitor's on_stones and by each foothold's own margin."""
    from stlc.sim.report import stones_rho

    r = run_episode(EpisodeConfig(controller="rom-smooth-mpc", duration=6.0, speed=0.3,
                                  latency=0.03, stones=0))  # fmt: skip
    assert r.outcome.kind == "ok", r.outcome.reason
    feet = np.array([s.foothold[:2] for s in r.steps])
    assert len(feet) >= 14 and np.all(r.config.stone_field().margin(feet) > 0)
    assert stones_rho(r) > 0


@pytest.mark.slow
def test_a_push_on_stones_is_recovered_with_crossed_legs():
    """Fig. 7b in MuJoCo (`stlc sim --stones 0 --stone-layout lattice --push 240@60:0.5`):
    pushed toward its left in left stance, the robot puts its right foot down to the left of
    the left one, walks on to the end and keeps every foothold on a stone (each foothold's own
    margin, not the verdict's)."""
    from stlc.loco.push import Push
    from stlc.loco.rom import Stance

    r = run_episode(EpisodeConfig(controller="rom-smooth-mpc", duration=6.0, speed=0.3,
                                  stones=0, stone_layout="lattice", latency=0.03,
                                  push=Push.parse("240@60:0.5"), push_after=2.0,
                                  stop_when_decided=True))  # fmt: skip
    assert r.outcome.kind == "recovered", r.outcome.reason
    feet = np.array([s.foothold[:2] for s in r.steps])
    assert len(feet) >= 14 and np.all(r.config.stone_field().margin(feet) > 0)
    pushed, caught = r.steps[r.push_step], r.steps[r.push_step + 1]
    assert pushed.stance is Stance.LEFT and caught.stance is Stance.RIGHT
    assert caught.foothold[1] > pushed.foothold[1] + 0.05  # the right foot 5+ cm to the left


def test_stones_settings():
    from stlc.loco.stones import Stones
    from stlc.sweep.mujoco import specs

    cfg = EpisodeConfig(controller="rom-smooth-mpc", duration=4.0, speed=0.3, stones=3,
                        latency=0.03)  # fmt: skip
    field = cfg.stone_field()
    plain = Stones.scenario(seed=3, n=len(field) - 1, start=(0.0, 0.0))
    np.testing.assert_array_equal(field.y, -plain.y)  # mirrored: the right foot steps to -y
    np.testing.assert_array_equal(field.yaw, -plain.yaw)
    assert field.x[0] == field.y[0] == 0.0 and np.all(field.y[1::2] < -0.1)
    assert len(field) == 19  # STONES and the stance foot's own
    for bad in ({"controller": "alip", "stones": 0}, {"controller": "rom-smooth-mpc",
                                                      "stones": -1}):  # fmt: skip
        with pytest.raises(DataError, match="stones need an STL-MPC"):
            EpisodeConfig(speed=0.3, **bad)
    with pytest.raises(DataError, match="flat ground"):
        specs(cfg, [])


def test_a_lattice_has_a_stone_under_every_nominal_foothold_and_neighbours_beside_it():
    """Stones.lattice: with up to 2 cm of offset and 0.3 rad of turn, a nominal foothold lies
    at most 2.9 cm (|dx| + |dy|) from its stone's centre along either of its axes, inside the
    4.5 x 5 cm half-sizes; the stance foot's stone is first and unmoved; a point half a step
    width beside a foothold is on another stone, and the gap between two columns on none."""
    from stlc.loco.rom import GaitParams, NominalGait
    from stlc.loco.stones import Stones

    g = GaitParams()
    L, W = NominalGait.of(g).step_length, g.step_width
    field = Stones.lattice(seed=5, n=10, columns=7)
    assert len(field) == 11 * 7 and field.x[0] == field.y[0] == field.yaw[0] == 0.0
    j = np.arange(11)
    feet = np.stack([j * L, np.where(j % 2 == 1, W, 0.0)], axis=1)  # right foot first
    assert np.all(field.margin(feet) > 1 - 0.029 / 0.045)
    beside = feet + np.array([0.0, W / 2])
    assert np.all(field.margin(beside) > 1 - 0.029 / 0.045)
    flat = Stones.lattice(seed=5, n=10, offset=0.0, yaw=0.0)
    assert np.all(flat.margin(feet + np.array([0.0, W / 4])) < 0)  # 7.5 cm across: between columns
    with pytest.raises(DataError, match="columns"):
        Stones.lattice(seed=0, columns=0)


def test_a_pushed_episode_on_stones_is_judged_by_its_footholds():
    """The stones verdict (EpisodeConfig.stones): a foothold on no stone ends the episode as
    off-stone at once; otherwise it is recovered only at its end, and only with the pushed
    step and recovery_steps + 2 steps after it; unpushed stones walks get no verdict."""
    from stlc.loco.push import Push
    from stlc.loco.rom import GaitParams, Stance
    from stlc.sim.episode import StepRecord, _Steps

    cfg = EpisodeConfig(controller="rom-smooth-mpc", duration=6.0, speed=0.3, stones=2,
                        stone_layout="lattice", push=Push.parse("240@60:0.5"), push_after=2.0,
                        latency=0.03)  # fmt: skip
    field = cfg.stone_field()
    on = np.array([field.x[1], field.y[1], 0.0])
    steps = _Steps(cfg, GaitParams(mass=33.0), np.zeros(3), 0.0)
    for i in range(1, 9):
        steps.records.append(StepRecord(i, Stance.LEFT, 0.4 * i, on))
    assert steps.verdict(cfg, push_step=3, t=3.5) is None  # undecided before the end
    assert steps.verdict(cfg, push_step=3, t=6.0, final=True).kind == "recovered"
    assert steps.verdict(cfg, push_step=5, t=6.0, final=True).kind == "not-steady"  # 3 after
    assert steps.verdict(cfg, push_step=None, t=6.0, final=True).kind == "not-steady"
    gap = np.array([field.x[0] + 0.06, field.y[0] + 0.075, 0.0])  # between the stones
    assert field.margin(gap[:2]) <= 0
    steps.records.append(StepRecord(9, Stance.RIGHT, 3.6, gap))
    outcome = steps.verdict(cfg, push_step=3, t=3.6)
    assert outcome.kind == "off-stone" and "step 9" in outcome.reason
    unpushed = EpisodeConfig(controller="rom-smooth-mpc", duration=6.0, speed=0.3, stones=2)
    assert steps.verdict(unpushed, push_step=None, t=6.0, final=True) is None
    with pytest.raises(DataError, match="stone layout"):
        EpisodeConfig(controller="rom-smooth-mpc", speed=0.3, stones=0, stone_layout="grid")


def _estimate(t, x, t_touchdown=0.0):
    from stlc.loco.rom import Stance
    from stlc.sim.estimator import RomEstimate

    z = np.zeros(3)
    return RomEstimate(
        t=t, stance=Stance.LEFT, t_touchdown=t_touchdown, phase=0.0, switched=False, origin=z,
        p_com=x[0:3].copy(), v_com=x[3:6].copy(), p_sw=x[6:9].copy(), v_sw=z, L=z,
        v_lip=x[3:6].copy(), ground=0.0, foot_force={"left": 0.0, "right": 0.0}, pelvis_pos=z,
        pelvis_rot=np.eye(3), pelvis_omega=z,
    )  # fmt: skip


def test_a_refined_plan_is_the_re_solved_plan_to_first_order(monkeypatch):
    """RomPlanner.refine on the ROM: from the state the plan predicts (the LIPM flow of the
    state it was made from) the reference is unchanged; from a state 1 mm/s off it moves the
    foothold the way a re-solve from the equivalent initial state does (that state flowed back
    to the plan's time: an independent solve), to 2 % of the move; a move below REFINE_SKIP
    keeps the reference in use (None); nothing is refined in another step or with
    refine=False. (From 5 mm/s off the re-solve is on another branch of the optimum: 9.6 mm
    against the first order's 2.3; docs/sim-mpc.md.)"""
    from stlc.loco.mpc import StlMpc
    from stlc.loco.rom import NominalGait, Stance, flow
    from stlc.sim import planners
    from stlc.sim.planners import RomPlanner

    mpc = StlMpc(spec="mpc", sensitivity=True, options={"tol": 1e-9, "acceptable_tol": 1e-9})
    planner = RomPlanner(mpc, mpc.gait)
    x0 = NominalGait.of(mpc.gait).state(Stance.LEFT, 0.1)
    ref = planner.plan(_estimate(0.1, x0), None)
    plan = planner._plan
    same = flow(x0, np.zeros(3), 0.05, mpc.gait)
    off = same.copy()
    off[4] += 0.001
    assert planner.refine(_estimate(0.15, same), ref) is None  # no move: skipped
    assert planner.refine(_estimate(0.15, off), ref) is None  # below REFINE_SKIP
    skip = planners.REFINE_SKIP
    monkeypatch.setattr(planners, "REFINE_SKIP", (0.0, 0.0))
    np.testing.assert_allclose(planner.refine(_estimate(0.15, same), ref).footholds,
                               ref.footholds, atol=1e-9)  # fmt: skip
    moved = planner.refine(_estimate(0.15, off), ref).footholds[0]
    back = flow(off, np.zeros(3), -0.05, mpc.gait)
    back[6:9] = x0[6:9]
    mpc._prev = plan  # warm-started from the plan, as the MPC's next solve is
    again = mpc.solve(back, Stance.LEFT, 0.1).footholds[1]
    shift = np.linalg.norm(again[:2] - plan.footholds[1][:2])
    assert 2e-4 < shift < skip[0]  # the re-solve moves the foothold (less than skip) ...
    assert np.linalg.norm(moved[:2] - again[:2]) < 0.02 * shift  # ... and so does the refinement
    assert planner.refine(_estimate(0.15, off, t_touchdown=0.12), ref) is None
    planner.refines = False
    assert planner.refine(_estimate(0.15, off), ref) is None


def test_the_rom_swing_foot_is_the_plans_own_path_in_a_steady_walk():
    """RomPlanner (docs/sim-mpc.md, "Plans that keep"): in a steady walk a re-plan starts from
    the swing foot where the plan in use has it on its own path (GaitReference.planned), not
    where the executable reference (which starts and arrives at rest) has it, and the first plan
    of a step waits out the double support; a plan that moves the foothold by more than
    STEADY_MOVE ends that until the STEADY_AFTER-th touchdown after it: re-plans then start
    from the reference. The first plan of a step waits out the double support throughout
    (after pushes too); with steady=False it is made at once."""
    from stlc.loco.mpc import StlMpc
    from stlc.loco.rom import NominalGait, Stance, flow
    from stlc.sim import planners
    from stlc.sim.planners import RomPlanner

    mpc = StlMpc(spec="mpc", keep=False)  # as on the robot: every re-plan's plan is used
    planner = RomPlanner(mpc, mpc.gait)
    seen = []
    solve = mpc.solve
    mpc.solve = lambda x, *a, **k: seen.append(x.copy()) or solve(x, *a, **k)
    x0 = NominalGait.of(mpc.gait).state(Stance.LEFT, 0.0)
    assert planner.after_touchdown == planners.DOUBLE_SUPPORT > 0
    ref = planner.plan(_estimate(0.0, x0), None)  # lift-off: from the measured foot
    np.testing.assert_array_equal(seen[-1][6:9], x0[6:9])
    x1 = flow(x0, np.zeros(3), 0.08, mpc.gait)
    x1[6:9] = -1.0  # the measured foot is never read within a step
    ref = planner.plan(_estimate(0.08, x1), ref)
    own, shaped = ref.planned.at(0.12)[0], ref.swing.at(0.12)[0]
    assert np.linalg.norm(own[:2] - shaped[:2]) > 0.005  # the shaping moves the foot
    x2 = flow(x1, np.zeros(3), 0.04, mpc.gait)
    x2[4] += 0.3  # a push: the plan moves the foothold
    pushed = planner.plan(_estimate(0.12, x2), ref)
    np.testing.assert_allclose(seen[-1][6:9], own, atol=1e-12)  # steady: the plan's own path
    assert np.linalg.norm(pushed.footholds[0, :2] - ref.footholds[0, :2]) > planners.STEADY_MOVE
    planner.plan(_estimate(0.16, flow(x2, np.zeros(3), 0.04, mpc.gait)), pushed)
    np.testing.assert_allclose(seen[-1][6:9], pushed.swing.at(0.16)[0], atol=1e-12)
    assert planner.after_touchdown == planners.DOUBLE_SUPPORT  # the wait stays after pushes
    for _ in range(planners.STEADY_AFTER - 1):  # touchdowns: still from the reference
        planner.continuation(_estimate(0.4, x0))
        assert planner.after_touchdown == planners.DOUBLE_SUPPORT
    assert RomPlanner(mpc, mpc.gait, steady=False).after_touchdown == 0.0


def test_a_kept_plan_keeps_the_reference_in_use():
    """A planner that answers "kept" (StlMpc(keep=True): the previous plan beat the solve)
    leaves RomPlanner's reference in use as it is; any other plan makes a new reference."""
    import dataclasses

    from stlc.loco.alip import RomAlipPlanner
    from stlc.loco.rom import GaitParams, NominalGait, Stance
    from stlc.sim.planners import RomPlanner

    gait = GaitParams()
    inner = RomAlipPlanner(gait=gait)
    planner = RomPlanner(inner, gait)
    x = NominalGait.of(gait).state(Stance.LEFT, 0.1)
    first = planner.plan(_estimate(0.1, x), None)
    solve = inner.solve
    inner.solve = lambda *a, **k: dataclasses.replace(solve(*a, **k), status="kept")
    assert planner.plan(_estimate(0.12, x), first) is first
    inner.solve = solve
    assert planner.plan(_estimate(0.12, x), first) is not first
