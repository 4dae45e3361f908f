"""The MuJoCo closed loop: walking, a push, the failure checks and the fault paths.

The 5 s walking episodes are the CI versions of acceptance point 1; the 20 s ones are slow."""

import math
import time

import mujoco
import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.push import Push
from stlc.loco.rom import GaitParams
from stlc.sim.alip import AlipPlanner
from stlc.sim.checks import Checks
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.scene import Scene


def _steady_speed(result, after=1.0):
    t, x = result.log["t"], result.log["com_x"]
    i = t > after
    return float(np.polyfit(t[i], x[i], 1)[0])


def _check_walk(result, speed):
    assert result.outcome.kind == "ok", result.outcome.reason
    assert result.sim_time == pytest.approx(result.config.duration, abs=1e-3)
    assert _steady_speed(result) == pytest.approx(speed, abs=0.04)
    assert abs(float(np.polyfit(result.log["t"], result.log["com_y"], 1)[0])) < 0.03
    # steps end near the planned time (ALIP's fixed T_nom): at the swing foot's first contact
    # once it is over, or at a heavy contact up to ~15 ms earlier (the stance foot sinks
    # ~7 mm into MuJoCo's soft floor, so the ground comes before the reference's zero height)
    durations = np.array([s.t_end - s.t_start for s in result.steps[1:-1]])
    np.testing.assert_allclose(durations, GaitParams().T_nom, atol=0.015)
    assert durations.std() < 0.005
    # vertical momentum balance over whole steps: the mean ground force is the weight
    t = result.log["t"]
    i = (t >= result.steps[1].t_start) & (t < result.steps[-1].t_start)
    fz = result.log["force_left"][i] + result.log["force_right"][i]
    assert fz.mean() == pytest.approx(33.312 * 9.81, rel=0.05)
    assert result.log["pelvis_z"].min() > 0.85


#: ALIP's closed form takes ~0.2 ms: its plans reach the controller at the next tick. A fixed
#: figure keeps these tests independent of the machine's load.
ALIP_LATENCY = 0.0005


def test_walks_forward_at_0_3_m_per_s_for_5_s():
    r = run_episode(EpisodeConfig(duration=5.0, speed=0.3, latency=ALIP_LATENCY))
    _check_walk(r, 0.3)
    assert r.distance == pytest.approx(1.5, abs=0.2)


def test_walks_in_place_for_5_s():
    cpu = time.process_time()
    r = run_episode(EpisodeConfig(duration=5.0, speed=0.0, latency=ALIP_LATENCY))
    cpu = time.process_time() - cpu
    _check_walk(r, 0.0)
    assert abs(r.distance) < 0.1
    # the loop's CPU time and the builds' split the episode's, measured around it
    assert r.cpu_time > 0 and r.build_cpu > 0 and r.cpu_time + r.build_cpu <= cpu
    assert r.cpu_time + r.build_cpu == pytest.approx(cpu, rel=0.05)
    assert r.rtf_cpu_loop == pytest.approx(5.0 / r.cpu_time) and r.t_start == 0.0


def test_a_rom_planner_walks_through_the_adapter():
    """The ROM ALIP planner (a stlc.loco.plan.Planner, the STL-MPC's interface) drives the same
    whole-body controller through RomPlanner / reference_from_plan."""
    r = run_episode(EpisodeConfig(controller="rom-alip", duration=2.0, speed=0.3))
    assert r.outcome.kind == "ok", r.outcome.reason
    assert r.distance > 0.4


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.0, 0.3])
def test_walks_for_20_s(speed):
    cfg = EpisodeConfig(duration=20.0, speed=speed, latency=ALIP_LATENCY)
    _check_walk(run_episode(cfg), speed)


def test_recovers_from_100_N_to_the_right_at_mid_left_stance():
    push = Push(100.0, 270.0, 0.5)
    cfg = EpisodeConfig(duration=5.0, speed=0.3, push=push, push_after=1.6,
                        stop_when_decided=True, latency=ALIP_LATENCY)  # fmt: skip
    r = run_episode(cfg)
    assert r.outcome.kind == "recovered", r.outcome.reason
    pushed = r.steps[r.push_step]
    assert pushed.stance.name == "LEFT" and pushed.t_start >= 1.6
    assert (r.push_time - pushed.t_start) / GaitParams().T_nom == pytest.approx(0.5, abs=0.01)
    # the impulse went where it should: 10 N s toward -y (the robot faces +x)
    dt = np.diff(r.log["t"]).mean()
    assert np.sum(r.log["push_y"]) * dt == pytest.approx(-10.0, rel=0.1)
    assert np.abs(r.log["push_x"]).max() < 1e-6 * push.force + 2.0
    # the keyframes judged are inside the Riemannian region
    judged = r.steps[r.push_step + cfg.recovery_steps : r.push_step + cfg.recovery_steps + 2]
    assert all(s.rho > 0 for s in judged)


def test_a_nan_in_the_simulation_ends_the_episode_with_a_reason():
    def poison(scene, est):
        if est.t >= 0.3:
            scene.data.qvel[0] = math.nan

    r = run_episode(EpisodeConfig(duration=2.0, speed=0.3), hook=poison)
    assert r.outcome.kind == "nan"
    assert "diverged" in r.outcome.reason
    assert r.outcome.t == pytest.approx(0.3, abs=0.002)


class _FarPlanner(AlipPlanner):
    """ALIP, but asking for a foothold 3 m to the side after 0.3 s."""

    def plan(self, est, current=None):
        ref = super().plan(est, current)
        if est.t < 0.3:
            return ref
        from dataclasses import replace

        from stlc.loco.reference import SwingTrajectory

        far = ref.swing.positions + np.array([0.0, 3.0, 0.0])
        return replace(ref, swing=SwingTrajectory(ref.swing.times, far, ref.swing.velocities))


def test_an_unreachable_swing_target_is_an_ik_outcome():
    cfg = EpisodeConfig(duration=2.0, speed=0.3)
    r = run_episode(cfg, planner=_FarPlanner(cfg.gait(33.312), velocity=(0.3, 0.0)))
    assert r.outcome.kind == "ik"
    assert "out of the" in r.outcome.reason and "reach" in r.outcome.reason
    # the schedule blends the far plan in from the reference in use: it leaves the reach soon
    assert 0.3 <= r.outcome.t <= 0.4


def test_failure_checks_name_what_happened():
    scene = Scene()
    m, d, r = scene.model, scene.data, scene.robot
    config = EpisodeConfig()
    checks = Checks(scene, config.pelvis_min, config.joint_tolerance)
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    assert checks.fall(None) is None and checks.self_collision() is None
    assert checks.joint_limit() is None and not checks.diverged()
    # feet on the same spot: the tarsi interpenetrate
    pose = scene.ik.rom([0.0, -0.05, 0.8], [0.0, 0.05, 0.0], "left")
    d.qpos[:] = pose.qpos
    mujoco.mj_kinematics(m, d)
    assert checks.self_collision().startswith("self-collision: LTRT")
    # a knee bent past its range
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    lo, _ = r.joint_range("left", "knee")
    d.qpos[r.legs["left"].qpos["knee"]] = lo - 0.05
    assert checks.joint_limit().startswith("joint-limit: left-knee")
    d.qpos[r.free_qpos + 2] = 0.3
    mujoco.mj_kinematics(m, d)
    assert checks.fall(None).startswith("fall: pelvis at 0.30 m")
    assert checks.fall("left-shin") == "fall: left-shin touched the ground"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"controller": "nope"}, "unknown controller"),
        ({"push": Push(100, 0, 0.5)}, "needs forward walking"),
        ({"push": Push(100, 0, 0.5), "speed": 0.3, "duration": 4.0}, "needs --duration"),
        ({"duration": -1.0}, "duration must be positive"),
    ],
)
def test_bad_configurations_are_data_errors(kwargs, message):
    with pytest.raises(DataError, match=message):
        EpisodeConfig(**kwargs)
