"""State estimation: the ROM state of the paper (eq. 1) from the simulator, and the step clock.

The estimate uses the simulator's state the way a robot uses encoders and an IMU: the floating
base pose and velocity, the joint angles, and foot contact forces. In the stance-foot frame
(origin at the stance foot point, axes parallel to the world's; :mod:`stlc.loco.rom`):

- ``p_com``, ``v_com``: whole-body CoM and its velocity (``subtree_com``, ``mj_subtreeVel``);
- ``p_sw``, ``v_sw``: swing foot point and its velocity;
- ``L``: angular momentum about the stance foot point, ``L = L_com + m p_com x v_com``
  (``subtree_angmom`` is about the CoM): the ALIP state;
- ``v_lip``: the LIPM-equivalent CoM velocity ``(L_y, -L_x, 0) / (m h)`` (h the ROM's CoM
  height), the velocity of the ROM state :attr:`RomEstimate.x` that the planners and the
  recovery verdict read (see below);
- ``ground``: the height of the floor's contact surface for a foot point, in the stance-foot
  frame (the foot radius minus the stance foot point's height): the terrain height h_terrain of
  the ROM's guard. Zero for a foot resting on a rigid floor; MuJoCo's soft contacts let a
  loaded foot sink ~7 mm, and a swing foot aimed at the stance foot point's height touched the
  floor ~13 ms before the planned touchdown, every step;
- stance leg, time since touchdown and step phase s = (t - t_touchdown) / T from the
  :class:`StepClock`, and the feet's normal contact forces.

:class:`StepClock` switches the stance leg at touchdown: once the planned step duration is over
(phase s >= 1) at the first contact of the swing foot (normal force >= ``contact_force``), or
earlier (s >= ``min_phase``) if the swing foot already carries ``touchdown_force`` (about half
the robot's weight: the ground came early). Keeping the switch on the planned time matters:
ALIP predicts the angular momentum at the *planned* end of the step, and a controller that
switches at the first light contact (~20 ms early with this swing tracking) walks ~20% slower
than commanded.

**Why the ROM velocity comes from L.** The ROM (the LIPM) has a point mass at constant height;
the robot has swinging legs, a CoM that bounces ~3 cm and rebounds upward at ~0.3 m/s after
each touchdown, and feet whose impacts change the whole-body CoM velocity abruptly. The
angular momentum about the stance foot point is what the LIPM gets right: (dL_x, dL_y)/dt =
m g (-p_com,y, p_com,x) holds for the real robot whenever the ground force acts at the foot
point, whatever the legs do (measured in the loop: the residual torque is ~1-2 N m, a CoP
~0.5 cm off the foot point), and L does not jump at a touchdown. So the ROM state uses the
velocity whose point-mass angular momentum m h (-v_y, v_x) equals the measured L, as the ALIP
baseline does. Measured
with the STL-MPC in the loop (0.3 m/s, 4 s): fed the whole-body velocity, its lateral steps
scattered from -0.46 to +0.03 m about the stance foot and the keyframes' rho_riem went down to
-2.4; fed v_lip, steps regular to ~2 cm and keyframes at rho_riem 0.7-0.8.

What v_lip does not see: for ~30 ms after a touchdown the old stance foot still carries ~300
N, whose moment about the new foot makes the LIPM flow of the state at the switch miss the
velocity 25 ms later by ~58 mm/s laterally (``bench/sim_touchdown.py``). Correcting v_lip for
it regularised the nominal walk but cost push recoveries (docs/sim-mpc.md), so it is not done.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stlc.loco.rom import GaitParams, Stance
from stlc.sim.scene import Contacts, Scene, read_contacts, side_of


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (``np.cross`` costs ~20 us of argument handling per call)."""
    out = np.empty(3)
    mujoco.mju_cross(out, a, b)
    return out


@dataclass(frozen=True)
class RomEstimate:
    """What the planners and the controller know about the robot at time ``t``."""

    t: float
    stance: Stance
    t_touchdown: float  #: when the current step began
    phase: float  #: s = (t - t_touchdown) / T of the planned step duration T
    switched: bool  #: True on the first estimate of a new step
    origin: np.ndarray  #: stance foot point, world (3)
    p_com: np.ndarray
    v_com: np.ndarray
    p_sw: np.ndarray
    v_sw: np.ndarray
    L: np.ndarray  #: angular momentum about the stance foot point (kg m^2/s)
    v_lip: np.ndarray  #: LIPM-equivalent CoM velocity (L_y, -L_x, 0) / (m h) (3)
    ground: float  #: the floor's height for a foot point, stance-foot frame (m)
    foot_force: dict[str, float]  #: normal contact force per side (N)
    pelvis_pos: np.ndarray  #: world (3)
    pelvis_rot: np.ndarray  #: world rotation matrix (3, 3)
    pelvis_omega: np.ndarray  #: angular velocity, world axes (3)

    @property
    def x(self) -> np.ndarray:
        """The ROM state [p_com, v_lip, p_sw] (9): the measured CoM and swing foot, the
        LIPM-equivalent velocity (the module docstring says why)."""
        return np.concatenate([self.p_com, self.v_lip, self.p_sw])

    @property
    def pelvis_yaw(self) -> float:
        r = self.pelvis_rot
        return float(np.arctan2(r[1, 0], r[0, 0]))


class StepClock:
    """Stance leg and step timing, switched by touchdown detection."""

    def __init__(
        self,
        stance: Stance,
        t0: float,
        duration: float,
        touchdown_force: float = 150.0,
        min_phase: float = 0.5,
        contact_force: float = 5.0,
    ) -> None:
        self.stance, self.t_touchdown, self.duration = stance, t0, duration
        self.touchdown_force, self.min_phase = touchdown_force, min_phase
        self.contact_force = contact_force
        self.steps = 0

    def phase(self, t: float) -> float:
        return (t - self.t_touchdown) / self.duration

    def update(self, t: float, foot_force: dict[str, float]) -> bool:
        """Switch the stance leg if the swing foot has touched down; True if it did."""
        swing = side_of(self.stance.other)
        s, f = self.phase(t), foot_force[swing]
        if (s >= 1.0 and f >= self.contact_force) or (
            s >= self.min_phase and f >= self.touchdown_force
        ):
            self.stance, self.t_touchdown = self.stance.other, t
            self.steps += 1
            return True
        return False


class Estimator:
    """ROM state estimation on a :class:`Scene` (call after ``mj_step1``); ``height`` is the
    ROM's CoM height h of :attr:`RomEstimate.v_lip` (default: ``GaitParams.h``)."""

    def __init__(self, scene: Scene, clock: StepClock, height: float | None = None) -> None:
        self.scene, self.clock = scene, clock
        self._mh = scene.robot.mass * (GaitParams().h if height is None else height)
        self._jac = np.zeros((3, scene.model.nv))
        self.contacts = Contacts(dict.fromkeys(("left", "right"), 0.0), None)

    def estimate(self) -> RomEstimate:
        """The estimate at the data's current time; advances the step clock at touchdown.

        Contact forces are those of the previous ``mj_step2`` (:meth:`observe_contacts`): a
        0.5 ms delay, as a real force estimate has.
        """
        sc, d, r = self.scene, self.scene.data, self.scene.robot
        t = float(d.time)
        switched = self.clock.update(t, self.contacts.foot_force)
        stance = self.clock.stance
        st, sw = side_of(stance), side_of(stance.other)
        mujoco.mj_subtreeVel(sc.model, d)
        origin = r.foot_point(d, st)
        com = d.subtree_com[r.pelvis] - origin
        vcom = d.subtree_linvel[r.pelvis].copy()
        L = d.subtree_angmom[r.pelvis] + r.mass * cross(com, vcom)
        p_sw = r.foot_point(d, sw)
        mujoco.mj_jac(sc.model, d, self._jac, None, p_sw, r.legs[sw].body["foot"])
        rot = d.xmat[r.pelvis].reshape(3, 3).copy()
        omega = rot @ d.qvel[r.free_dof + 3 : r.free_dof + 6]
        return RomEstimate(
            t=t,
            stance=stance,
            t_touchdown=self.clock.t_touchdown,
            phase=self.clock.phase(t),
            switched=switched,
            origin=origin,
            p_com=com,
            v_com=vcom,
            p_sw=p_sw - origin,
            v_sw=self._jac @ d.qvel,
            L=L,
            v_lip=np.array([L[1], -L[0], 0.0]) / self._mh,
            ground=sc.foot_radius - float(origin[2]),
            foot_force=self.contacts.foot_force,
            pelvis_pos=d.xpos[r.pelvis].copy(),
            pelvis_rot=rot,
            pelvis_omega=omega,
        )

    def observe_contacts(self) -> Contacts:
        """Read the contact forces (call after ``mj_step2``)."""
        self.contacts = read_contacts(self.scene)
        return self.contacts
