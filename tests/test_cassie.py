"""The Cassie loader: model facts, the achilles capsules, pair distances, a missing model."""

import mujoco
import numpy as np
import pytest

from stlc.sim import cassie
from stlc.sim.cassie import PAIRS, SIDES, Cassie, ModelUnavailable


@pytest.fixture(scope="module")
def robot() -> Cassie:
    return cassie.shared()


def test_facts_from_the_model(robot):
    assert robot.mass == pytest.approx(33.3, abs=0.05)
    np.testing.assert_allclose(robot.hip_offset("left"), [0.021, 0.135, 0.0])
    np.testing.assert_allclose(robot.hip_offset("right"), [0.021, -0.135, 0.0])
    assert robot.torque_limit("left", "knee") == pytest.approx(195.2)
    assert robot.torque_limit("right", "hip-roll") == pytest.approx(112.5)
    assert robot.torque_limit("left", "foot") == pytest.approx(45.0)
    lo, hi = robot.joint_range("left", "knee")
    assert np.degrees([lo, hi]) == pytest.approx([-164.0, -37.0])
    # the leg's qpos and dofs are contiguous blocks in LEG_JOINTS order
    for side in SIDES:
        leg = robot.legs[side]
        q = [leg.qpos[p] for p in cassie.LEG_JOINTS]
        assert q == sorted(q) and q[-1] - q[0] == 13
        assert leg.dof_slice.stop - leg.dof_slice.start == 13


def test_scene_has_a_floor_and_the_same_state_layout(robot):
    scene = Cassie(scene=True)
    assert scene.model.nq == robot.model.nq and scene.model.nv == robot.model.nv
    assert mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0
    assert mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "floor") < 0
    for side in SIDES:
        assert scene.legs[side].qpos == robot.legs[side].qpos


def test_achilles_capsule_bounds_the_rod_and_changes_no_dynamics(robot):
    m = robot.model
    plain = cassie.load(achilles_capsules=False)
    np.testing.assert_array_equal(plain.body_mass, m.body_mass)
    np.testing.assert_array_equal(plain.body_inertia, m.body_inertia)
    np.testing.assert_array_equal(plain.body_ipos, m.body_ipos)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for side in SIDES:
        body = robot.legs[side].body["achilles-rod"]
        (cap,) = robot.legs[side].capsules["A"]
        assert m.geom_contype[cap] == 0 and m.geom_conaffinity[cap] == 0
        mesh = next(
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] == body and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        )
        first, count = m.mesh_vertadr[m.geom_dataid[mesh]], m.mesh_vertnum[m.geom_dataid[mesh]]
        v = m.mesh_vert[first : first + count]
        world = d.geom_xpos[mesh] + v @ d.geom_xmat[mesh].reshape(3, 3).T
        # capsule segment in world coordinates
        axis = d.geom_xmat[cap].reshape(3, 3)[:, 2]
        half = m.geom_size[cap, 1]
        a, b = d.geom_xpos[cap] - half * axis, d.geom_xpos[cap] + half * axis
        # the segment runs from the ball joint to the heel-spring anchor of the rod
        eq = robot.legs[side].equality["achilles"]
        ends = [d.xpos[body], d.xpos[body] + d.xmat[body].reshape(3, 3) @ m.eq_data[eq, :3]]
        if np.linalg.norm(a - ends[0]) > np.linalg.norm(b - ends[0]):
            a, b = b, a
        np.testing.assert_allclose([a, b], ends, atol=1e-12)
        t = np.clip((world - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        dist = np.linalg.norm(world - (a + t[:, None] * (b - a)), axis=1)
        assert dist.max() <= cassie.ACHILLES_CAPSULE_RADIUS
        assert dist.max() > 0.9 * cassie.ACHILLES_CAPSULE_RADIUS  # and it is not loose


def _capsule_ends(m, d, g, body):
    """A capsule's two axis end points in the frame of ``body``."""
    axis = d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1]
    rot, origin = d.xmat[body].reshape(3, 3), d.xpos[body]
    ends = [(d.geom_xpos[g] + sgn * axis - origin) @ rot for sgn in (-1, 1)]
    return sorted(ends, key=lambda e: tuple(np.round(e, 9)))


def test_right_capsules_mirror_the_left_ones(robot):
    for model, mirrored in ((robot.model, True), (cassie.load(symmetric_capsules=False), False)):
        c = Cassie(model=model)
        d = mujoco.MjData(model)
        mujoco.mj_kinematics(model, d)
        worst = 0.0
        for part, letter in (("shin", "S"), ("tarsus", "T")):
            pairs = zip(c.legs["left"].capsules[letter], c.legs["right"].capsules[letter], strict=True)
            for gl, gr in pairs:
                left = _capsule_ends(model, d, gl, c.legs["left"].body[part])
                right = _capsule_ends(model, d, gr, c.legs["right"].body[part])
                left = sorted((e * [1, 1, -1] for e in left), key=lambda e: tuple(np.round(e, 9)))
                worst = max(worst, np.abs(np.array(left) - np.array(right)).max())
                assert model.geom_size[gl, 0] == model.geom_size[gr, 0]
        # the menagerie file is 1.84 mm off in the tarsus; the edit removes it
        assert worst < 1e-12 if mirrored else worst == pytest.approx(0.00184, abs=1e-6)


def _segment_distance(p0, p1, q0, q1) -> float:
    """Distance between segments by dense sampling plus a local refinement (independent of
    MuJoCo's closed form)."""
    s = np.linspace(0, 1, 401)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    dist = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(dist), dist.shape)
    from scipy.optimize import minimize

    f = lambda x: np.linalg.norm(p0 + x[0] * (p1 - p0) - q0 - x[1] * (q1 - q0))  # noqa: E731
    res = minimize(f, [s[i], s[j]], bounds=[(0, 1), (0, 1)], method="L-BFGS-B", tol=1e-14)
    return float(min(res.fun, dist[i, j]))


def test_pair_distances_match_capsule_geometry(robot):
    from stlc.sim.ik import CassieIK

    ik = CassieIK(robot)
    m = robot.model
    d = mujoco.MjData(m)
    for swing in ([0.0, -0.27, 0.05], [0.05, -0.08, 0.0], [0.15, 0.02, 0.1]):
        d.qpos[:] = ik.rom([0.0, -0.08, 0.8], swing, "left", best_effort=True).qpos
        mujoco.mj_kinematics(m, d)
        got = robot.pair_distances(d)
        for k, pair in enumerate(PAIRS):
            best = np.inf
            for g1 in robot.legs["left"].capsules[pair[1]]:
                for g2 in robot.legs["right"].capsules[pair[3]]:
                    segs = []
                    for g in (g1, g2):
                        axis = d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1]
                        segs += [d.geom_xpos[g] - axis, d.geom_xpos[g] + axis]
                    dist = _segment_distance(*segs) - m.geom_size[g1, 0] - m.geom_size[g2, 0]
                    best = min(best, dist)
            assert got[k] == pytest.approx(best, abs=1e-6), pair


def test_missing_root_names_the_variable(monkeypatch, tmp_path):
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(ModelUnavailable, match="MENAGERIE_ROOT") as err:
        cassie.load()
    assert str(tmp_path) in str(err.value) and "agility_cassie" in str(err.value)


def test_no_network_and_no_root_says_what_to_set(monkeypatch, tmp_path):
    monkeypatch.delenv("MENAGERIE_ROOT", raising=False)
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", (tmp_path / "offline").as_uri())
    with pytest.raises(ModelUnavailable, match="Set MENAGERIE_ROOT to a directory"):
        cassie.load()
