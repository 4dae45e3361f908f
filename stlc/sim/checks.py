"""The MuJoCo episode's failure checks (:class:`Checks`), run by the loop of
:mod:`stlc.sim.episode` after each physics step."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from stlc.sim.cassie import PAIRS
from stlc.sim.scene import Scene

#: MuJoCo's warnings of a state gone non-finite.
_BAD_STATE = [
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
]


class Checks:
    """The failure checks on the scene's current state: a fall (a fall contact, or the pelvis
    below ``pelvis_min`` m), divergence, self-collision, a joint beyond its range by more than
    ``joint_tolerance`` rad. Each returns None or the reason in words."""

    def __init__(self, scene: Scene, pelvis_min: float, joint_tolerance: float) -> None:
        m = scene.model
        self.scene, self.pelvis_min, self.joint_tolerance = scene, pelvis_min, joint_tolerance
        self.limited = [
            (m.joint(j).name, m.jnt_qposadr[j], *m.jnt_range[j])
            for j in range(m.njnt)
            if m.jnt_limited[j] and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ]
        # the same as arrays, the ranges widened by the tolerance (one test per check)
        self._adr = np.array([j[1] for j in self.limited], dtype=int)
        self._lo = np.array([j[2] for j in self.limited]) - joint_tolerance
        self._hi = np.array([j[3] for j in self.limited]) + joint_tolerance
        self.warnings = self._warning_count()

    def _warning_count(self) -> int:
        return int(self.scene.data.warning.number[_BAD_STATE].sum())

    def diverged(self, full: bool = True) -> bool:
        """MuJoCo's bad-state warnings (set, with a reset of the data, the moment the state goes
        non-finite); with ``full`` also a finiteness check of qpos and qvel."""
        if self._warning_count() > self.warnings:
            return True
        d = self.scene.data
        return full and not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def fall(self, fall_contact: str | None) -> str | None:
        if fall_contact is not None:
            return f"fall: {fall_contact} touched the ground"
        z = self.scene.data.xpos[self.scene.robot.pelvis][2]
        if z < self.pelvis_min:
            return f"fall: pelvis at {z:.2f} m, below {self.pelvis_min} m"
        return None

    def self_collision(self) -> str | None:
        dist = self.scene.robot.pair_distances(self.scene.data)
        i = int(np.argmin(dist))
        if dist[i] > 0:
            return None
        return f"self-collision: {PAIRS[i]} (distance {dist[i] * 1e3:.1f} mm)"

    def joint_limit(self) -> str | None:
        q = self.scene.data.qpos[self._adr]
        out = np.flatnonzero((q < self._lo) | (q > self._hi))
        if not out.size:
            return None
        name, _, lo, hi = self.limited[out[0]]
        return (
            f"joint-limit: {name} at {math.degrees(q[out[0]]):.1f} deg, range "
            f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}]"
        )
