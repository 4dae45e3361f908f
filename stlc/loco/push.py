"""Pushes and the paper's push-recovery grid (Sec. V-B), shared by the ROM and MuJoCo loops.

A push is a horizontal force of ``force`` newtons held for ``duration`` (0.1 s in the paper)
on the CoM (the pelvis in MuJoCo). ``direction`` is in degrees counter-clockwise from the
robot's forward axis (90 = toward the robot's left, 270 = toward its right); it starts at
``phase`` (a fraction in [0, 1)) of a LEFT-stance step. On the command line a push is written
``F@DEG:PHASE``, e.g. ``200@90:0.5`` or ``200@90:50%``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from stlc.errors import DataError

#: The paper's push duration (s).
PUSH_DURATION = 0.1


@dataclass(frozen=True)
class Push:
    """A push: force (N), direction (deg, CCW from forward), phase of a left-stance step."""

    force: float
    direction: float
    phase: float
    duration: float = PUSH_DURATION

    def __post_init__(self) -> None:
        if not (math.isfinite(self.force) and self.force >= 0):
            raise DataError(f"push force must be a finite number >= 0 N, got {self.force}")
        if not math.isfinite(self.direction):
            raise DataError(f"push direction must be finite, got {self.direction}")
        if not 0 <= self.phase < 1:
            raise DataError(f"push phase must lie in [0, 1) of the step, got {self.phase}")
        if not self.duration > 0:
            raise DataError(f"push duration must be positive, got {self.duration}")

    def vector(self, yaw: float = 0.0) -> np.ndarray:
        """The horizontal force (F_x, F_y) (N) in axes rotated by ``yaw`` (rad) from the
        robot's heading: yaw = 0 gives the robot's frame (the ROM's), the robot's heading
        gives world axes (MuJoCo)."""
        a = yaw + math.radians(self.direction)
        return self.force * np.array([math.cos(a), math.sin(a)])

    @classmethod
    def parse(cls, text: str) -> Push:
        """``F@DEG:PHASE`` with PHASE a fraction (0.5) or a percentage (50%)."""
        try:
            force, rest = text.split("@")
            direction, phase = rest.split(":")
            phase = phase.strip()
            value = float(phase[:-1]) / 100 if phase.endswith("%") else float(phase)
            return cls(force=float(force), direction=float(direction), phase=value)
        except ValueError:
            raise DataError(
                f"bad push {text!r}: expected F@DEG:PHASE, e.g. 200@90:0.5 or 200@90:50%"
            ) from None

    def __str__(self) -> str:
        return f"{self.force:g}@{self.direction:g}:{self.phase:g}"


@dataclass(frozen=True)
class PushGrid:
    """A full-factorial set of pushes."""

    forces: tuple[float, ...]
    directions: tuple[float, ...]
    phases: tuple[float, ...]

    def cases(self) -> Iterator[Push]:
        """Every push, phases outermost, then directions, then forces (ascending)."""
        for phase in self.phases:
            for direction in self.directions:
                for force in self.forces:
                    yield Push(force=force, direction=direction, phase=phase)

    def __len__(self) -> int:
        return len(self.forces) * len(self.directions) * len(self.phases)


#: The paper's grid: 9 magnitudes 80-400 N, 12 directions 0-330 deg, 4 phases: 432 pushes.
PAPER_GRID = PushGrid(
    forces=tuple(float(f) for f in np.linspace(80.0, 400.0, 9)),
    directions=tuple(float(d) for d in range(0, 360, 30)),
    phases=(0.0, 0.25, 0.5, 0.75),
)


def random_pushes(n: int, seed: int, forces: tuple[float, float] = (100.0, 350.0),
                  phases: tuple[float, float] = (0.0, 0.8)) -> list[Push]:  # fmt: skip
    """``n`` pushes drawn uniformly (force in ``forces`` N, any direction, phase in ``phases``),
    rounded to 1 N, 1 deg and 0.01 of the step so that their rows read like the grid's."""
    if n < 1:
        raise DataError(f"random pushes: expected n >= 1, got {n}")
    rng = np.random.default_rng(seed)
    return [Push(force=round(float(rng.uniform(*forces))),
                 direction=round(float(rng.uniform(0.0, 360.0))) % 360,
                 phase=round(float(rng.uniform(*phases)), 2)) for _ in range(n)]  # fmt: skip
