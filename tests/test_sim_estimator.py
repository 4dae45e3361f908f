"""State estimation against independent computations: the nominal gait the initial pose was
built from, finite differences of MuJoCo kinematics, and the body-by-body angular momentum."""

import mujoco
import numpy as np
import pytest

from stlc.loco.rom import GaitParams, NominalGait, Stance
from stlc.sim.estimator import Estimator, StepClock
from stlc.sim.scene import FALL_BODIES, Scene, read_contacts


@pytest.fixture(scope="module")
def scene():
    return Scene()


def _estimator(scene, stance=Stance.LEFT):
    return Estimator(scene, StepClock(stance, 0.0, 0.4))


@pytest.mark.parametrize("stance", list(Stance))
def test_positions_match_the_rom_state_of_the_initial_pose(scene, stance):
    gait = GaitParams(mass=scene.robot.mass, v_nom=0.3)
    scene.reset_on_gait(gait, stance)
    est = _estimator(scene, stance).estimate()
    nom = NominalGait.of(gait).state(stance, 0.0)
    np.testing.assert_allclose(est.p_com, nom[0:3], atol=1e-5)
    np.testing.assert_allclose(est.p_sw, nom[6:9], atol=1e-5)
    np.testing.assert_allclose(est.x, np.concatenate([est.p_com, est.v_lip, est.p_sw]))
    # the stance foot stands on the floor: its capsule touches z = 0
    assert est.origin[2] == pytest.approx(scene.foot_radius, abs=1e-9)


def test_velocities_and_angular_momentum_against_independent_computations(scene):
    m, d, r = scene.model, scene.data, scene.robot
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    rng = np.random.default_rng(0)
    d.qvel[:] = rng.normal(scale=0.3, size=m.nv)
    mujoco.mj_forward(m, d)
    est = _estimator(scene).estimate()

    # finite differences of positions along qvel
    h = 1e-6
    q0 = d.qpos.copy()
    probe = mujoco.MjData(m)

    def points(qpos):
        probe.qpos[:] = qpos
        mujoco.mj_kinematics(m, probe)
        mujoco.mj_comPos(m, probe)
        return probe.subtree_com[r.pelvis].copy(), r.foot_point(probe, "right")

    qp, qm = q0.copy(), q0.copy()
    mujoco.mj_integratePos(m, qp, d.qvel, h)
    mujoco.mj_integratePos(m, qm, d.qvel, -h)
    (cp, sp), (cm, sm) = points(qp), points(qm)
    np.testing.assert_allclose(est.v_com, (cp - cm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(est.v_sw, (sp - sm) / (2 * h), atol=1e-6)

    # angular momentum about the stance foot point, body by body: m (x - p) x v + I w
    L = np.zeros(3)
    vel = np.zeros(6)
    for b in range(1, m.nbody):
        # (angular; linear) velocity of the body's inertial frame (its CoM), world axes
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        R = d.ximat[b].reshape(3, 3)
        L += m.body_mass[b] * np.cross(d.xipos[b] - est.origin, vel[3:])
        L += R @ np.diag(m.body_inertia[b]) @ R.T @ vel[:3]
    np.testing.assert_allclose(est.L, L, atol=1e-9)


def test_lipm_velocity_is_the_com_velocity_of_a_translating_point_mass_at_height_h(scene):
    """v_lip = (L_y, -L_x, 0) / (m h): for a robot that only translates (no joint or base
    rotation speeds) with its CoM h above the stance foot, L = m p x v, so v_lip is the CoM
    velocity; a rotating robot's v_lip is not."""
    m, d, r = scene.model, scene.data, scene.robot
    gait = GaitParams(mass=r.mass, v_nom=0.3)
    scene.reset_on_gait(gait)
    d.qvel[:] = 0.0
    d.qvel[r.free_dof : r.free_dof + 3] = [0.37, -0.21, 0.0]
    mujoco.mj_forward(m, d)
    est = Estimator(scene, StepClock(Stance.LEFT, 0.0, 0.4), height=gait.h).estimate()
    assert est.p_com[2] == pytest.approx(gait.h, abs=1e-5)
    np.testing.assert_allclose(est.v_com, [0.37, -0.21, 0.0], atol=1e-9)
    np.testing.assert_allclose(est.v_lip, [0.37, -0.21, 0.0], atol=1e-5)
    d.qvel[r.free_dof + 3 : r.free_dof + 6] = [0.0, 0.5, 0.0]  # pitching: L_com != 0
    mujoco.mj_forward(m, d)
    est = Estimator(scene, StepClock(Stance.LEFT, 0.0, 0.4), height=gait.h).estimate()
    assert abs(est.v_lip[0] - est.v_com[0]) > 0.01


def test_step_clock_switches_on_the_planned_time_or_a_heavy_early_contact():
    clock = StepClock(Stance.LEFT, 0.0, 0.4, touchdown_force=150.0, min_phase=0.5,
                      contact_force=5.0)  # fmt: skip
    light, heavy = {"left": 300.0, "right": 20.0}, {"left": 100.0, "right": 200.0}
    assert not clock.update(0.1, heavy)  # before min_phase: scuffing
    assert not clock.update(0.3, light)  # early light contact: keep swinging
    assert clock.update(0.3, heavy) and clock.stance is Stance.RIGHT
    assert clock.t_touchdown == 0.3 and clock.steps == 1
    assert not clock.update(0.69, {"left": 20.0, "right": 300.0})  # phase 0.975
    assert clock.update(0.71, {"left": 20.0, "right": 300.0})  # planned time over, contact
    assert clock.stance is Stance.LEFT


def test_contacts_on_the_feet_and_a_fallen_body_is_reported(scene):
    m, d, r = scene.model, scene.data, scene.robot
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    for _ in range(10):
        mujoco.mj_step(m, d)
    c = read_contacts(scene)
    assert c.foot_force["left"] > 0 and c.fall_contact is None
    # lay the robot on the floor: some link capsule touches it
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    d.qpos[r.free_qpos + 2] = 0.1
    mujoco.mj_step(m, d)
    assert read_contacts(scene).fall_contact in FALL_BODIES
