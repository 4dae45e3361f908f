"""The simulation scene: Cassie on a floor, its initial state, and the push.

The model is the menagerie scene from the one loader (:func:`stlc.sim.cassie.spec`) with two
edits: the friction model (:data:`FRICTION`), and the link capsules of the pelvis, hips, shins
and tarsi (group 4; no contacts in the original model) get a contact bit that only the floor
answers (:data:`FALL_CONTACT_BIT`), so that a body other than a foot touching the ground is a
contact MuJoCo detects for free (the "fall" outcome). Feet keep the model's own contact
capsules; nothing else changes.

The initial state is a pose on the nominal periodic gait (:class:`stlc.loco.rom.NominalGait`)
at the start of a step, built with the ROM inverse kinematics (:meth:`CassieIK.rom`), set on the
floor, and given the nominal CoM velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stlc.errors import DataError
from stlc.loco.rom import GaitParams, NominalGait, Stance
from stlc.sim import cassie
from stlc.sim.cassie import SIDES, Cassie
from stlc.sim.ik import CassieIK

#: Contact bit of the non-foot link capsules: the floor (conaffinity 15) collides with it, the
#: feet (contype 2/4, conaffinity 4/2) and the capsules themselves (conaffinity 0) do not.
FALL_CONTACT_BIT = 8
#: Bodies whose group-4 capsules touch the floor in a fall.
FALL_BODIES = ("cassie-pelvis", "left-hip-pitch", "right-hip-pitch", "left-shin", "right-shin",
               "left-tarsus", "right-tarsus")  # fmt: skip


#: Friction model (cone, impratio). The menagerie scene's defaults (pyramidal cones, impratio 1)
#: make friction soft: measured with ALIP at 0.3 m/s, every stance foot slid 13 mm outward over
#: its step (3 cm/s under the leg's lateral force, far inside the friction cone), which the ROM
#: does not know about. Elliptic cones with impratio 10 (MuJoCo's advice for legged robots):
#: 1.2 mm per step, and the loop runs no slower.
FRICTION = (mujoco.mjtCone.mjCONE_ELLIPTIC, 10.0)

_SIDE = {Stance.LEFT: "left", Stance.RIGHT: "right"}


def side_of(stance: Stance) -> str:
    """The model's side name of a stance leg ("left" / "right")."""
    return _SIDE[stance]


def build_model() -> mujoco.MjModel:
    """The scene model: menagerie floor + Cassie with achilles capsules, fall contacts on, and
    elliptic friction cones with ``impratio`` 10 (:data:`FRICTION`)."""
    s = cassie.spec(scene=True)
    s.option.cone, s.option.impratio = FRICTION
    for name in FALL_BODIES:
        for g in s.body(name).geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE and g.group == cassie.CAPSULE_GROUP:
                g.contype, g.conaffinity = FALL_CONTACT_BIT, 0
    return s.compile()


class Scene:
    """A Cassie scene: model, data, index tables, foot contact geoms, the push.

    One ``Scene`` per episode worker; :meth:`reset` puts it back to an initial state.
    """

    def __init__(self) -> None:
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        self.robot = Cassie(model=self.model)
        m = self.model
        self.floor = m.geom("floor").id
        #: contact capsule of each foot (the only geoms meant to touch the floor)
        self.foot_geom = {
            side: next(
                g for g in range(m.ngeom)
                if m.geom_bodyid[g] == self.robot.legs[side].body["foot"] and m.geom_contype[g]
            )
            for side in SIDES
        }  # fmt: skip
        self.foot_radius = float(m.geom_size[self.foot_geom["left"], 0])
        self.fall_geoms = frozenset(
            g for g in range(m.ngeom) if m.geom_contype[g] == FALL_CONTACT_BIT
        )
        self._ik: CassieIK | None = None

    @property
    def ik(self) -> CassieIK:
        """IK on this scene's model (built on first use)."""
        if self._ik is None:
            self._ik = CassieIK(self.robot)
        return self._ik

    # --- initial state ----------------------------------------------------------------------

    def reset_on_gait(self, gait: GaitParams, stance: Stance = Stance.LEFT) -> None:
        """Pose on the nominal periodic gait of ``gait`` at the start of a ``stance`` step.

        CoM and swing foot from :meth:`NominalGait.state` at t = 0 (swing foot on the ground
        behind), both feet level on the floor, CoM velocity set on the free joint (joints at
        rest; the first step absorbs the small mismatch of the leg velocities).
        """
        nom = NominalGait.of(gait).state(stance, 0.0)
        pose = self.ik.rom(nom[0:3], nom[6:9], side_of(stance))
        if pose.violations:
            raise DataError(f"initial pose violates joint limits: {', '.join(pose.violations)}")
        m, d, r = self.model, self.data, self.robot
        mujoco.mj_resetData(m, d)
        d.qpos[:] = pose.qpos
        mujoco.mj_kinematics(m, d)
        d.qpos[r.free_qpos + 2] += self.foot_radius - r.foot_point(d, side_of(stance))[2]
        d.qvel[r.free_dof : r.free_dof + 3] = nom[3:6]
        mujoco.mj_forward(m, d)

    # --- the push -----------------------------------------------------------------------------

    def set_pelvis_force(self, force_xy: np.ndarray) -> None:
        """Apply a horizontal force (N, world axes) at the pelvis CoM until changed."""
        f = self.data.xfrc_applied[self.robot.pelvis]
        f[:] = 0.0
        f[0:2] = force_xy


@dataclass(frozen=True)
class Contacts:
    """Normal contact forces (N) on the feet and whether a non-foot body touches the floor."""

    foot_force: dict[str, float]
    fall_contact: str | None  #: name of a non-foot geom's body touching the floor, if any


def read_contacts(scene: Scene) -> Contacts:
    """Contact forces of the last ``mj_step2`` (``mj_contactForce`` per contact)."""
    m, d = scene.model, scene.data
    force = dict.fromkeys(SIDES, 0.0)
    fall = None
    c6 = np.zeros(6)
    geoms = d.contact.geom[: d.ncon].tolist()  # one read of the list, not one per contact
    for i, (g1, g2) in enumerate(geoms):
        other = g2 if g1 == scene.floor else g1 if g2 == scene.floor else -1
        if other < 0:
            continue
        if other in scene.fall_geoms:
            fall = m.body(m.geom_bodyid[other]).name
            continue
        for side, g in scene.foot_geom.items():
            if other == g:
                mujoco.mj_contactForce(m, d, i, c6)
                force[side] += c6[0]
    return Contacts(force, fall)
