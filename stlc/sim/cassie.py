"""The Cassie model: the one loader, and the robot facts every client shares.

The model is the MuJoCo Menagerie's ``agility_cassie``, obtained through the ``mujoco-menagerie``
package (downloaded into its cache on first use, or read from ``MENAGERIE_ROOT``); it is never
copied into this repository. Two entry points are offered:

- :func:`load` / :func:`spec` with ``scene=False``: the bare robot (``cassie.xml``), for
  kinematics, inverse kinematics and collision distances;
- ``scene=True``: ``scene.xml``, the robot on a floor, for simulation.

Both get two MjSpec edits of the collision capsules (group 4, no contact bits): an achilles-rod
capsule per side (:func:`add_achilles_capsules`; the model's shin and tarsus bodies carry
capsules, the rods none), and right capsules made exact mirrors of the left ones
(:func:`mirror_capsules`: the file's tarsus capsules are 1.84 mm off). The capsules have no
contact bits and the bodies explicit inertials, so neither the dynamics nor the contacts change.

:class:`Cassie` wraps a compiled model with name-to-index lookups and the facts read from it
(hip offsets, masses, joint limits, the foot point), so that a dimension lives in the model and
nowhere else. Names follow the model: ``f"{side}-{part}"``.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stlc.errors import StlcError
from stlc.loco.collision.pairs import PAIRS, SIDES

if TYPE_CHECKING:  # MuJoCo is imported lazily so that `import stlc` stays light.
    import mujoco

ROBOT = "agility_cassie"

#: Every joint of one leg, in qpos order. ``achilles-rod`` is a ball joint (4 qpos, 3 dofs).
LEG_JOINTS = (
    "hip-roll", "hip-yaw", "hip-pitch", "achilles-rod", "knee", "shin", "tarsus",
    "heel-spring", "foot-crank", "plantar-rod", "foot",
)  # fmt: skip
#: The motor-driven joints of one leg (the model's actuators, in actuator order).
ACTUATED = ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot")
#: Passive spring joints (shin: 1500 N m/rad, heel: 1250 N m/rad); at rest their angle is 0.
SPRINGS = ("shin", "heel-spring")
#: Joints fixed by the closed chains once the actuated and spring angles are given.
CLOSURE = ("achilles-rod", "tarsus", "foot-crank", "plantar-rod")

#: The links of the collision model and the bodies that carry their capsules.
LINKS = {"S": "shin", "T": "tarsus", "A": "achilles-rod"}

#: Radius of the achilles-rod capsule (m). The rod mesh is 6.4 mm thick along its shaft with
#: 9.6 mm ball sockets at both ends; the capsule bounds the whole mesh (checked in the tests).
ACHILLES_CAPSULE_RADIUS = 0.010
#: Capsule geoms are named ``f"{side}-{ACHILLES_CAPSULE}"``.
ACHILLES_CAPSULE = "achilles-rod-capsule"
#: Geom group of the collision-model capsules (the model's own shin and tarsus capsules).
CAPSULE_GROUP = 4

#: Where the feet are measured: the midpoint of the foot's two contact sites, which is the
#: midpoint of the foot's contact capsule axis (a capsule of radius 0.02 m: the point is 0.02 m
#: above flat ground when the foot rests on it). ROM positions are positions of this point.
FOOT_SITES = ("feet_front", "feet_back")


class ModelUnavailable(StlcError):
    """The Cassie model cannot be had (no network and no local copy)."""


def joint(side: str, part: str) -> str:
    """The model's name for a leg part, e.g. ``joint("left", "knee") == "left-knee"``."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return f"{side}-{part}"


def other(side: str) -> str:
    """The opposite side."""
    return SIDES[1 - SIDES.index(side)]


def _robot():
    import mujoco_menagerie

    return mujoco_menagerie.get(ROBOT)


def model_dir() -> str:
    """The directory holding ``cassie.xml`` (download on first use, or ``MENAGERIE_ROOT``)."""
    from mujoco_menagerie import MenagerieError

    try:
        return str(_robot().path())
    except (MenagerieError, OSError) as err:
        root = os.environ.get("MENAGERIE_ROOT")
        where = (
            f"MENAGERIE_ROOT={root} has no {ROBOT}/ directory"
            if root
            else "MENAGERIE_ROOT is not set and the download failed"
        )
        raise ModelUnavailable(
            f"cannot load the Cassie model ({ROBOT}): {where} ({err}). "
            f"Set MENAGERIE_ROOT to a directory that contains {ROBOT}/ (a checkout of "
            "github.com/google-deepmind/mujoco_menagerie), or allow network access so that "
            "mujoco-menagerie can download it into its cache (MENAGERIE_CACHE_DIR)."
        ) from err


def spec(
    scene: bool = False, achilles_capsules: bool = True, symmetric_capsules: bool = True
) -> mujoco.MjSpec:
    """The editable model: the bare robot, or the robot on a floor (``scene=True``), with the
    collision-capsule edits :func:`add_achilles_capsules` and :func:`mirror_capsules`."""
    import mujoco

    entry = _robot().entry("scene" if scene else "cassie")
    s = mujoco.MjSpec.from_file(os.path.join(model_dir(), entry.file))
    if achilles_capsules:
        add_achilles_capsules(s)
    if symmetric_capsules:
        mirror_capsules(s)
    return s


def mirror_capsules(s: mujoco.MjSpec) -> None:
    """Make each right shin/tarsus capsule the mirror image of its left twin (local z negated,
    as the right meshes are the left ones scaled by (1, 1, -1)).

    The menagerie file gives both tarsi the same capsules, one end at z = +0.92 mm (the left
    heel-spring offset; the right one is at -0.92 mm), so the right capsules sit 1.84 mm off
    the mirror of the left ones, and mirrored stances differ by up to 1.9 mm in the tarsus pairs.
    The shin capsules (z = 0) are unchanged."""
    for part in ("shin", "tarsus"):
        left, right = (_capsules(s.body(joint(side, part))) for side in SIDES)
        if len(left) != len(right):
            raise StlcError(f"the Cassie model's {part} capsules differ in number between legs")
        for lg, rg in zip(left, right, strict=True):
            rg.fromto = np.asarray(lg.fromto) * [1, 1, -1, 1, 1, -1]
            rg.size = lg.size


def _capsules(body) -> list:
    import mujoco

    return [
        g
        for g in body.geoms
        if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE and g.group == CAPSULE_GROUP
    ]


def add_achilles_capsules(s: mujoco.MjSpec) -> None:
    """Add to each achilles-rod body a capsule along the rod, from its ball joint to the
    anchor of its ``connect`` constraint (the heel-spring end), radius
    :data:`ACHILLES_CAPSULE_RADIUS`; group 4 like the model's shin and tarsus capsules, no
    contacts (contype = conaffinity = 0), no mass (the body's inertial is explicit)."""
    import mujoco

    for side in SIDES:
        body = s.body(joint(side, "achilles-rod"))
        length = _rod_length(s, body.name)
        g = body.add_geom()
        g.name = joint(side, ACHILLES_CAPSULE)
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = [0.0, 0.0, 0.0, length, 0.0, 0.0]
        g.size = [ACHILLES_CAPSULE_RADIUS, 0.0, 0.0]
        g.group = CAPSULE_GROUP
        g.contype = 0
        g.conaffinity = 0
        g.mass = 0.0


def _rod_length(s: mujoco.MjSpec, body: str) -> float:
    """Length of an achilles rod: the x of its connect anchor in the rod frame."""
    for eq in s.equalities:
        if eq.name1 == body:
            return float(eq.data[0])
    raise StlcError(f"the Cassie model has no connect constraint on {body!r}")


def load(
    scene: bool = False, achilles_capsules: bool = True, symmetric_capsules: bool = True
) -> mujoco.MjModel:
    """Compile the model (a fresh :class:`mujoco.MjModel` on each call)."""
    return spec(scene, achilles_capsules, symmetric_capsules).compile()


@dataclass(frozen=True)
class LegIndex:
    """Indices of one leg in a compiled model."""

    side: str
    qpos: dict[str, int]  #: first qpos address of each joint in LEG_JOINTS
    dof: dict[str, int]  #: first dof address of each joint in LEG_JOINTS
    body: dict[str, int]  #: body id of each leg body (named like its joint)
    actuator: tuple[int, ...]  #: actuator ids, in ACTUATED order
    equality: dict[str, int]  #: connect ids: "achilles" and "plantar"
    capsules: dict[str, tuple[int, ...]]  #: capsule geom ids per link letter (S, T, A)
    foot_point: np.ndarray  #: the foot point in the foot body frame (3,)

    @property
    def qpos_slice(self) -> slice:
        """All qpos of the leg (they are contiguous)."""
        return slice(self.qpos[LEG_JOINTS[0]], self.qpos[LEG_JOINTS[-1]] + 1)

    @property
    def dof_slice(self) -> slice:
        """All dofs of the leg (they are contiguous)."""
        return slice(self.dof[LEG_JOINTS[0]], self.dof[LEG_JOINTS[-1]] + 1)


class Cassie:
    """A compiled Cassie model with its index tables and robot facts.

    ``Cassie()`` loads the bare robot with achilles capsules; ``Cassie(scene=True)`` the robot
    on a floor; ``Cassie(model=m)`` wraps a model compiled elsewhere (it must come from
    :func:`spec`, since the capsule geoms are looked up by name).
    """

    def __init__(self, scene: bool = False, model: mujoco.MjModel | None = None) -> None:

        self.model: mujoco.MjModel = load(scene) if model is None else model
        m = self.model
        self.pelvis: int = m.body("cassie-pelvis").id
        self.free_qpos: int = int(m.jnt_qposadr[m.body_jntadr[self.pelvis]])
        self.free_dof: int = int(m.jnt_dofadr[m.body_jntadr[self.pelvis]])
        self.legs: dict[str, LegIndex] = {s: self._leg(s) for s in SIDES}
        self.mass: float = float(m.body_subtreemass[self.pelvis])

    def _leg(self, side: str) -> LegIndex:
        import mujoco

        m = self.model
        qpos, dof, body = {}, {}, {}
        for part in LEG_JOINTS:
            j = m.joint(joint(side, part))
            qpos[part] = int(m.jnt_qposadr[j.id])
            dof[part] = int(m.jnt_dofadr[j.id])
            body[part] = int(m.jnt_bodyid[j.id])
        equality = {}
        for e in range(m.neq):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.eq_obj1id[e])
            if name == joint(side, "achilles-rod"):
                equality["achilles"] = e
            elif name == joint(side, "plantar-rod"):
                equality["plantar"] = e
        capsules = {}
        for letter, part in LINKS.items():
            b = body[part]
            capsules[letter] = tuple(
                g
                for g in range(m.ngeom)
                if m.geom_bodyid[g] == b
                and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
                and m.geom_group[g] == CAPSULE_GROUP
            )
            if not capsules[letter]:
                raise StlcError(
                    f"the Cassie model has no capsule on {joint(side, part)!r}; "
                    "compile it through stlc.sim.cassie.spec() (which adds the achilles capsules)"
                )
        sites = [m.site(f"{side}_{name}") for name in FOOT_SITES]
        foot_point = np.mean([m.site_pos[s.id] for s in sites], axis=0)
        actuator = tuple(m.actuator(joint(side, part)).id for part in ACTUATED)
        return LegIndex(side, qpos, dof, body, actuator, equality, capsules, foot_point)

    # --- facts read from the model ---------------------------------------------------------

    def hip_offset(self, side: str) -> np.ndarray:
        """Position of the hip-roll joint in the pelvis frame, (0.021, +/-0.135, 0) m."""
        return self.model.body_pos[self.legs[side].body["hip-roll"]].copy()

    def joint_range(self, side: str, part: str) -> tuple[float, float]:
        """Joint limits (rad) of a hinge of the leg."""
        lo, hi = self.model.joint(joint(side, part)).range
        return float(lo), float(hi)

    def torque_limit(self, side: str, part: str) -> float:
        """Largest joint torque of an actuated joint (N m): gear times control range."""
        a = self.model.actuator(joint(side, part))
        return float(a.gear[0] * np.max(np.abs(a.ctrlrange)))

    # --- state helpers ---------------------------------------------------------------------

    def home(self) -> np.ndarray:
        """The model's ``home`` keyframe qpos (standing; its closed chains are met to ~1.5 mm)."""
        return self.model.key("home").qpos.copy()

    def foot_point(self, data: mujoco.MjData, side: str) -> np.ndarray:
        """World position of the foot point (after ``mj_kinematics``)."""
        leg = self.legs[side]
        b = leg.body["foot"]
        return data.xpos[b] + data.xmat[b].reshape(3, 3) @ leg.foot_point

    def foot_heading(self, data: mujoco.MjData, side: str) -> float:
        """World heading (rad) of the foot's heel-to-toe axis, from its two sites (after
        ``mj_kinematics``)."""
        front, back = (data.site_xpos[i] for i in self._foot_sites[side])
        return math.atan2(front[1] - back[1], front[0] - back[0])

    @functools.cached_property
    def _foot_sites(self) -> dict[str, tuple[int, ...]]:
        return {s: tuple(self.model.site(f"{s}_{n}").id for n in FOOT_SITES) for s in SIDES}

    def com(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the whole-body centre of mass (after ``mj_kinematics`` and
        ``mj_comPos``, or ``mj_forward``)."""
        return data.subtree_com[self.pelvis].copy()

    def constraint_residual(self, data: mujoco.MjData, sides: Sequence[str] = SIDES) -> float:
        """Largest violation (m) of the closed chains (the four ``connect`` constraints), from
        the anchor positions after ``mj_kinematics``: ``|p_anchor1 - p_anchor2|_inf``."""
        return max(
            float(np.max(np.abs(connect_error(self.model, data, self.legs[s].equality[k]))))
            for s in sides
            for k in ("achilles", "plantar")
        )

    def pair_distances(self, data: mujoco.MjData) -> np.ndarray:
        """Signed distances (m) of the six collision pairs :data:`PAIRS` (after
        ``mj_kinematics``): per pair, the minimum of ``mujoco.mj_geomDistance`` over the two
        links' capsules (negative = penetration depth)."""
        import mujoco

        m = self.model
        out = np.empty(len(PAIRS))
        for i, (g1s, g2s) in enumerate(self._pair_geoms):
            out[i] = min(
                mujoco.mj_geomDistance(m, data, g1, g2, _DISTMAX, None) for g1 in g1s for g2 in g2s
            )
        return out

    @functools.cached_property
    def _pair_geoms(self) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
        left, right = self.legs["left"].capsules, self.legs["right"].capsules
        return [(left[p[1]], right[p[3]]) for p in PAIRS]


_DISTMAX = 10.0  # m: larger than any distance between two legs, so distances are never cut


def connect_error(m: mujoco.MjModel, d: mujoco.MjData, eq: int) -> np.ndarray:
    """World-frame violation of a ``connect`` constraint: anchor on body 1 minus anchor on
    body 2 (``eq_data[0:3]`` and ``eq_data[3:6]`` in the bodies' frames)."""
    b1, b2 = m.eq_obj1id[eq], m.eq_obj2id[eq]
    p1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[eq, 0:3]
    p2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[eq, 3:6]
    return p1 - p2


@functools.lru_cache(maxsize=2)
def shared(scene: bool = False) -> Cassie:
    """One :class:`Cassie` per process and entry point, for read-only use (do not edit its
    model; build your own ``Cassie()`` for that)."""
    return Cassie(scene)
