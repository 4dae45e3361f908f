"""Whole-body controller pieces against independent computations (scipy rotations, finite
differences of MuJoCo kinematics) and its torque limits."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stlc.loco.rom import GaitParams, Stance
from stlc.sim.alip import AlipPlanner
from stlc.sim.cassie import ACTUATED, SIDES
from stlc.sim.estimator import Estimator, StepClock
from stlc.sim.scene import Scene
from stlc.sim.wbc import WholeBodyController, rotation_error, yaw_rotation


@pytest.fixture(scope="module")
def scene():
    return Scene()


def test_rotation_error_is_the_rotation_vector_of_r_rref_transposed():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        expected = (a * b.inv()).as_rotvec()
        np.testing.assert_allclose(rotation_error(a.as_matrix(), b.as_matrix()), expected,
                                   atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(yaw_rotation(0.3), Rotation.from_euler("z", 0.3).as_matrix())


@pytest.mark.parametrize("side", SIDES)
def test_foot_jacobian_matches_finite_differences_with_the_four_bar(scene, side):
    m, d, r = scene.model, scene.data, scene.robot
    scene.reset_on_gait(GaitParams(mass=r.mass, v_nom=0.3))
    wbc = WholeBodyController(scene)
    J = wbc.foot_jacobian(side)
    leg, q0, h = r.legs[side], d.qpos.copy(), 1e-6
    probe = mujoco.MjData(m)
    for k, part in enumerate(ACTUATED):
        pts = []
        for sign in (1, -1):
            probe.qpos[:] = q0
            probe.qpos[leg.qpos[part]] += sign * h
            if part == "knee":  # the four-bar: tarsus = c0 - knee
                probe.qpos[leg.qpos["tarsus"]] -= sign * h
            mujoco.mj_kinematics(m, probe)
            pts.append(r.foot_point(probe, side))
        np.testing.assert_allclose(J[:, k], (pts[0] - pts[1]) / (2 * h), atol=1e-6)


def test_torques_stay_within_the_motor_limits(scene):
    m, d, r = scene.model, scene.data, scene.robot
    gait = GaitParams(mass=r.mass, v_nom=0.3)
    limits = np.array([r.torque_limit(s, p) for s in SIDES for p in ACTUATED])
    order = np.array([a for s in SIDES for a in r.legs[s].actuator])
    rng = np.random.default_rng(1)
    for _ in range(5):
        scene.reset_on_gait(gait)
        d.qvel[:] = rng.normal(scale=4.0, size=m.nv)  # violent: most torques saturate
        mujoco.mj_forward(m, d)
        wbc = WholeBodyController(scene)
        est = Estimator(scene, StepClock(Stance.LEFT, 0.0, gait.T_nom)).estimate()
        tau = wbc.torques(est, AlipPlanner(gait, velocity=(0.3, 0.0)).plan(est))
        assert np.all(np.abs(tau[order]) <= limits + 1e-9)
        np.testing.assert_allclose(d.ctrl * m.actuator_gear[:, 0], tau)
        assert np.any(np.isclose(np.abs(tau[order]), limits))  # clipping did happen


def _yaw_robot(scene, psi):
    """Turn the whole robot about world z by ``psi`` (the pelvis free joint's quaternion)."""
    d, r = scene.data, scene.robot
    q = d.qpos[r.free_qpos + 3 : r.free_qpos + 7]
    turned = Rotation.from_euler("z", psi) * Rotation.from_quat(q, scalar_first=True)
    d.qpos[r.free_qpos + 3 : r.free_qpos + 7] = turned.as_quat(scalar_first=True)
    mujoco.mj_kinematics(scene.model, d)


@pytest.mark.parametrize("psi", [0.0, 0.4, 3.1])
def test_the_swing_foot_faces_the_reference_heading_within_a_window_of_the_stance_foot(scene, psi):
    m, d, r = scene.model, scene.data, scene.robot
    gait = GaitParams(mass=r.mass, v_nom=0.3)
    scene.reset_on_gait(gait)
    _yaw_robot(scene, psi)
    mujoco.mj_forward(m, d)
    for side in SIDES:  # both feet face the pelvis heading on the gait's reference pose
        assert abs(math.remainder(r.foot_heading(d, side) - psi, math.tau)) < 1e-6
    wbc = WholeBodyController(scene)
    w = wbc.gains.swing_heading_window
    est = Estimator(scene, StepClock(Stance.LEFT, 0.0, gait.T_nom)).estimate()
    ref = AlipPlanner(gait, velocity=(0.3, 0.0)).plan(est)
    for offset, expected in [(0.0, 0.0), (0.5 * w, 0.5 * w), (0.3, w), (-0.3, -w), (3.0, w)]:
        ref = dataclasses.replace(ref, pelvis_yaw=psi + offset)
        got = wbc.swing_heading(ref.pelvis_yaw, "left")
        assert abs(math.remainder(got - (psi + expected), math.tau)) < 1e-9
        # the swing IK's pose realises it (MuJoCo's kinematics of the solution)
        wbc.reset()
        wbc.torques(est, ref)
        probe = mujoco.MjData(m)
        probe.qpos[:] = d.qpos
        probe.qpos[r.legs["right"].qpos_slice] = wbc._ik_q0
        mujoco.mj_kinematics(m, probe)
        assert abs(math.remainder(r.foot_heading(probe, "right") - got, math.tau)) < 1e-3
