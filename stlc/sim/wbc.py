"""The whole-body controller: one low-level controller that executes any planner's reference.

It tracks a :class:`stlc.loco.reference.GaitReference` (swing-foot trajectory, CoM height, pelvis
heading) with the design the ALIP authors used on Cassie (Gong & Grizzle; locomotion.md sec. 7):
virtual-model control of the stance leg, inverse kinematics + joint PD for the swing leg,
feed-forward of gravity, and nothing that needs a QP. Per control tick (2 kHz):

Stance leg (foot on the ground; the horizontal CoM motion is left to the planner's foot
placement, as in the LIPM). The leg pushes with the LIPM force, directed from the foot point to
the CoM so that it has no moment about the CoM::

    F = F_z (p_com,x / p_com,z, p_com,y / p_com,z, 1),   F_z = m g + k_z (h_ref - p_com,z) - d_z v_z
    tau_stance = -J_foot^T F

where J_foot (3 x 5) is the foot-point Jacobian over hip roll, yaw, pitch, knee and toe relative
to the pelvis (the knee column includes the four-bar's tarsus motion, d tarsus/d knee = -1).
Its toe row puts the centre of pressure at the foot point, which is the ROM's contact point.
The pelvis orientation error e = log(R R_ref^T) (world axes; R_ref = yaw ``pelvis_yaw``, level)
becomes a torque on the pelvis, tau_p = -K_p e - K_d omega, produced by the stance hip's roll,
pitch and yaw joints (tau_j = -a_j . tau_p for joint axis a_j), minus the reaction of the
swing hip's torques on the pelvis.

Swing leg: the reference foot point is mapped to leg joint angles by the closed-chain IK
(:meth:`stlc.sim.ik.CassieIK.leg`, the foot kept level and facing the reference heading, the
springs as measured once the foot is in the air but at rest while it still touches the
ground: solved with the stance-loaded deflection at lift-off, the knee would hold the loaded
spring, whose release then pushes the robot up off the old stance foot;
every ``ik_every`` ticks, warm-started, and moved on with the joint velocity J^+ v_ref in
between), tracked by joint PD with that velocity feed-forward and gravity/Coriolis compensation
(``qfrc_bias``). The swing foot faces the reference heading, but never more than
``swing_heading_window`` (5 deg) from the stance foot's measured heading. Measured
(docs/sim-mpc.md): in a step after a hard push the stance foot spins on the ground by 15-20 deg
while its normal force dips to 35-160 N (pushes at 120 and 270 deg, both planners); a swing foot
that kept facing the reference heading then yawed the two hips in opposite senses, which
brought the shins together by ~45 mm more than the collision MLPs (trained on feet facing the
pelvis heading) predicted. With the window, the STL-MPC's `self-collision` outcomes went from 14
to 6 in the s = 0.5 row at 70 ms and from 62 to 38 over the 432 grid (ALIP's from 8 to 2 in
each); recovered counts unchanged.

Joint limits: swing targets are kept ``limit_margin`` inside the joint ranges (the knee's range
also keeps the four-bar's tarsus inside its own), and any motor joint of either leg that enters
that margin meets a stiff virtual limit (spring + damper). Torques are clipped to the motors'
limits (gear x ctrlrange). After each touchdown the torques are blended from the ones at the
switch over ``blend`` seconds (a few ticks: locomotion.md sec. 7 suggests ~0.02 s, but measured
here any blend longer than a few ms keeps the old stance leg loaded, a double support that
costs the lateral angular momentum ALIP counts on; docs/sim.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from stlc.loco.reference import GaitReference
from stlc.sim.cassie import ACTUATED
from stlc.sim.estimator import RomEstimate, cross
from stlc.sim.ik import CassieIK, IKError
from stlc.sim.scene import Scene, side_of

_ROLL, _YAW, _PITCH, _KNEE, _TOE = range(5)
_RPK = np.array([_ROLL, _PITCH, _KNEE])  # the joints that place the swing foot
_HIP = np.array([_ROLL, _YAW, _PITCH])  # the joints that turn the pelvis
_DAMP = 1e-6 * np.eye(3)


@dataclass(frozen=True)
class Gains:
    """Controller gains (tuned in MuJoCo on the menagerie model; docs/sim.md)."""

    torso_kp: tuple[float, float, float] = (400.0, 400.0, 100.0)
    """Pelvis orientation stiffness about world x, y, z (N m/rad)."""
    torso_kd: tuple[float, float, float] = (20.0, 20.0, 10.0)
    """Pelvis orientation damping (N m s/rad)."""
    height_kp: float = 2500.0
    """CoM height stiffness of the stance leg (N/m)."""
    height_kd: float = 250.0
    """CoM height damping (N s/m)."""
    swing_kp: tuple[float, ...] = (800.0, 300.0, 800.0, 800.0, 60.0)
    """Swing joint stiffness, ACTUATED order: roll, yaw, pitch, knee, toe (N m/rad)."""
    swing_kd: tuple[float, ...] = (30.0, 5.0, 30.0, 30.0, 1.0)
    """Swing joint damping (N m s/rad)."""
    stance_toe_kd: float = 1.0
    """Damping of the stance toe (N m s/rad)."""
    ik_every: int = 8
    """Swing IK period in control ticks (8 = 250 Hz at the 0.5 ms timestep); in between, the
    joint targets move with the velocity feed-forward."""
    swing_heading_window: float = math.radians(5.0)
    """The swing foot faces the reference heading kept within this angle (rad) of the stance
    foot's measured heading (the module docstring says why)."""
    ik_tol: float = 1e-4
    """Convergence tolerance of the swing IK (m)."""
    ik_tolerance: float = 0.02
    """Largest swing-foot IK miss (m) before the target counts as unreachable."""
    limit_margin: float = 0.05
    """Joint-limit margin (rad): swing targets stay this far inside the joint ranges, and
    within it a virtual limit pushes back."""
    limit_kp: float = 1000.0
    """Stiffness of the virtual joint limits (N m/rad)."""
    limit_kd: float = 20.0
    """Damping of the virtual joint limits, against motion toward the limit (N m s/rad)."""
    blend: float = 0.002
    """Torque blending time after a touchdown (s)."""


def rotation_error(rot: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """e = vee(log(rot ref^T)): the rotation (axis x angle, world axes) from ref to rot."""
    r = rot @ ref.T
    c = min(1.0, max(-1.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))
    angle = math.acos(c)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return 0.5 * w if angle < 1e-6 else angle / (2.0 * math.sin(angle)) * w


def yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class WholeBodyController:
    """Joint torques that make the robot in ``scene`` execute a gait reference.

    Raises :class:`IKError` when the swing-foot target is out of the leg's reach.
    """

    def __init__(self, scene: Scene, gains: Gains | None = None) -> None:
        self.scene = scene
        self.gains = Gains() if gains is None else gains
        m, r = scene.model, scene.robot
        self._jac = np.zeros((3, m.nv))
        self._gear = m.actuator_gear[:, 0].copy()
        self._lo, self._hi = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        self.ik = CassieIK(r, tol=self.gains.ik_tol)
        self._mass = np.zeros((m.nv, m.nv))
        self._m_leg = np.zeros((3, 3))
        # (roll, pitch, knee) -> generalized velocities, with the four-bar's tarsus = -knee
        self._knee_map = {}
        for side, leg in r.legs.items():
            E = np.zeros((m.nv, 3))
            E[leg.dof["hip-roll"], 0] = E[leg.dof["hip-pitch"], 1] = E[leg.dof["knee"], 2] = 1.0
            E[leg.dof["tarsus"], 2] = -1.0
            self._knee_map[side] = E
        self._weight = r.mass * -float(m.opt.gravity[2])
        self._leg = {}
        for side, leg in r.legs.items():
            self._leg[side] = {
                "act": np.array(leg.actuator),
                "q": np.array([leg.qpos[p] for p in ACTUATED]),
                "dq": np.array([leg.dof[p] for p in ACTUATED]),
                "hip": np.array([m.dof_jntid[leg.dof[p]] for p in ACTUATED])[_HIP],
                "tarsus": leg.dof["tarsus"],
                "shin": leg.qpos["shin"],
                "heel": leg.qpos["heel-spring"],
                "foot": leg.body["foot"],
                "range": self._ranges(side),
            }
        g = self.gains
        self._kp_sw, self._kd_sw = np.asarray(g.swing_kp), np.asarray(g.swing_kd)
        self._kp_torso, self._kd_torso = np.asarray(g.torso_kp), np.asarray(g.torso_kd)
        legs = [self._leg[s] for s in r.legs]
        self._all = {k: np.concatenate([leg[k] for leg in legs]) for k in ("q", "dq", "act")}
        self._all_lo = np.concatenate([leg["range"][:, 0] for leg in legs])
        self._all_hi = np.concatenate([leg["range"][:, 1] for leg in legs])
        self.reset()

    def _ranges(self, side: str) -> np.ndarray:
        """(5, 2) ranges of the motor joints (ACTUATED order), shrunk by the limit margin; the
        knee's also keeps the tarsus in its range (four-bar: tarsus = c0 - knee)."""
        m, r, g = self.scene.model, self.scene.robot, self.gains
        q = r.legs[side].qpos
        out = np.array([r.joint_range(side, p) for p in ACTUATED])
        c0 = m.qpos0[q["knee"]] + m.qpos0[q["tarsus"]]
        t_lo, t_hi = r.joint_range(side, "tarsus")
        out[_KNEE] = max(out[_KNEE, 0], c0 - t_hi), min(out[_KNEE, 1], c0 - t_lo)
        return out + np.array([g.limit_margin, -g.limit_margin])

    def reset(self) -> None:
        self._tick = 0
        self._q_ref, self._t_ik = np.zeros(5), 0.0
        self._ik_q0: np.ndarray | None = None
        self._u_last = np.zeros(self.scene.model.nu)
        self._u_switch = np.zeros(self.scene.model.nu)
        self._t_switch = -np.inf
        self.ik_error = 0.0

    def swing_heading(self, heading: float, stance: str) -> float:
        """The swing foot's heading (rad): ``heading`` kept within
        :attr:`Gains.swing_heading_window` of the ``stance`` foot's measured heading."""
        h = self.scene.robot.foot_heading(self.scene.data, stance)
        w = self.gains.swing_heading_window
        return h + min(max(math.remainder(heading - h, math.tau), -w), w)

    def _swing_springs(self, side: str, est: RomEstimate) -> tuple[float, float]:
        """Spring deflections for the swing IK: as measured once the foot is off the ground, at
        rest while it still touches it."""
        if est.foot_force[side] > 0.0:
            return (0.0, 0.0)
        q = self.scene.data.qpos
        return (q[self._leg[side]["shin"]], q[self._leg[side]["heel"]])

    def foot_jacobian(self, side: str, point: np.ndarray | None = None) -> np.ndarray:
        """3 x 5 Jacobian of the foot point over (roll, yaw, pitch, knee, toe), pelvis fixed
        (``point``: the foot point's world position, when the caller has it)."""
        sc, lg = self.scene, self._leg[side]
        p = sc.robot.foot_point(sc.data, side) if point is None else point
        mujoco.mj_jac(sc.model, sc.data, self._jac, None, p, lg["foot"])
        J = self._jac[:, lg["dq"]]
        J[:, _KNEE] -= self._jac[:, lg["tarsus"]]
        return J

    def torques(self, est: RomEstimate, ref: GaitReference) -> np.ndarray:
        """Motor torques (N m, actuator order) for the current tick; also sets ``data.ctrl``."""
        g, sc = self.gains, self.scene
        d = sc.data
        st, sw = side_of(est.stance), side_of(est.stance.other)
        S, W = self._leg[st], self._leg[sw]
        if est.switched:
            self._u_switch, self._t_switch = self._u_last.copy(), est.t
            self._ik_q0, self._tick = None, 0

        u = np.zeros(sc.model.nu)
        # --- swing leg: IK + joint PD + feed-forward ---------------------------------------
        p_ref, v_ref, a_ref = ref.swing.at(est.t)
        p_world = est.origin + p_ref
        if self._tick % g.ik_every == 0:
            sol = self.ik.leg(
                sw,
                p_world - est.pelvis_pos,
                d.xquat[sc.robot.pelvis],
                foot_yaw=self.swing_heading(ref.pelvis_yaw, st) - est.pelvis_yaw,
                springs=self._swing_springs(sw, est),
                q0=self._ik_q0,
                best_effort=True,
            )
            self.ik_error = sol.position_error
            if sol.position_error > g.ik_tolerance:
                raise IKError(
                    f"IK: swing-foot target {np.round(p_ref, 3).tolist()} m (stance frame) is "
                    f"out of the {sw} leg's reach (misses by {sol.position_error * 1e3:.0f} mm)"
                )
            self._ik_q0, self._q_ref, self._t_ik = sol.qpos, sol.actuated, est.t
            mujoco.mj_fullM(sc.model, d, self._mass)
            E = self._knee_map[sw]
            self._m_leg = E.T @ self._mass @ E
        self._tick += 1
        p_foot = est.origin + est.p_sw
        J3 = self.foot_jacobian(sw, p_foot)[:, _RPK]
        v_pelvis = d.qvel[sc.robot.free_dof : sc.robot.free_dof + 3]
        v_rel = v_ref - v_pelvis - cross(est.pelvis_omega, p_foot - est.pelvis_pos)
        # damped J^+ of the velocity and the acceleration (J is square, damping only near
        # singular configurations)
        vel_acc = J3.T @ np.linalg.solve(J3 @ J3.T + _DAMP, np.array([v_rel, a_ref]).T)
        qd_ref = np.zeros(5)
        qd_ref[_RPK] = vel_acc[:, 0]
        bias = d.qfrc_bias[W["dq"]]
        bias[_RPK] += self._m_leg @ vel_acc[:, 1]
        bias[_KNEE] -= d.qfrc_bias[W["tarsus"]]
        lo, hi = W["range"].T
        q_sw = np.minimum(np.maximum(self._q_ref + qd_ref * (est.t - self._t_ik), lo), hi)
        u_sw = (
            self._kp_sw * (q_sw - d.qpos[W["q"]]) + self._kd_sw * (qd_ref - d.qvel[W["dq"]]) + bias
        )
        u[W["act"]] = u_sw

        # --- stance leg: LIPM force + pelvis orientation ------------------------------------
        r, v = est.p_com, est.v_com
        fz = self._weight + g.height_kp * (ref.com_height - r[2]) - g.height_kd * v[2]
        force = np.array([fz * r[0] / r[2], fz * r[1] / r[2], fz])
        u_st = -(force @ self.foot_jacobian(st, est.origin))
        e = rotation_error(est.pelvis_rot, yaw_rotation(ref.pelvis_yaw))
        tau_p = -self._kp_torso * e - self._kd_torso * est.pelvis_omega
        # the hips' roll, yaw and pitch axes (world) of the stance and the swing leg
        a_st, a_sw = d.xaxis[S["hip"]], d.xaxis[W["hip"]]
        u_st[_HIP] -= a_st @ tau_p + u_sw[_HIP] * (a_sw * a_st).sum(axis=1)
        u_st[_TOE] -= g.stance_toe_kd * d.qvel[S["dq"][_TOE]]
        u[S["act"]] = u_st
        # virtual joint limits (both legs): a stiff spring and a one-sided damper in the margin
        q, qd, lo, hi = d.qpos[self._all["q"]], d.qvel[self._all["dq"]], self._all_lo, self._all_hi
        inside = np.minimum(np.maximum(q, lo), hi)
        damp = np.minimum(qd, 0.0) * (q < lo) + np.maximum(qd, 0.0) * (q > hi)
        u[self._all["act"]] += g.limit_kp * (inside - q) - g.limit_kd * damp

        # --- touchdown blending, limits -------------------------------------------------------
        b = (est.t - self._t_switch) / g.blend
        if b < 1.0:
            u = b * u + (1.0 - b) * self._u_switch
        ctrl = np.minimum(np.maximum(u / self._gear, self._lo), self._hi)
        d.ctrl[:] = ctrl
        self._u_last = ctrl * self._gear
        return self._u_last
