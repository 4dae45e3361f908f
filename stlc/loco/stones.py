"""Stepping stones (paper Sec. V-C): rectangles on the ground that every foothold must be on.

A stone is a rectangle with centre (x, y), yaw and half-sizes (hx, hy) along its own axes, in
the world frame of the ROM loop (x forward, y left). :class:`Stones` holds a set of them, gives
the parameters of ``specs/stones.stl`` and tests points independently of the monitor;
:meth:`Stones.scenario` makes the seeded scenario of the paper's Fig. 7a: one stone per
nominal foothold, with random offsets and yaw; :meth:`Stones.lattice` a field of them on a
jittered grid around the path, where a recovery may step wide or cross its legs (Fig. 7b).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc.errors import DataError
from stlc.loco.rom import GaitParams, NominalGait


@dataclass(frozen=True)
class Stones:
    """Rectangular stones: arrays (O,) of centres, yaw (rad) and half-sizes (m)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    hx: np.ndarray
    hy: np.ndarray

    def __post_init__(self) -> None:
        arrays = [
            np.atleast_1d(np.asarray(getattr(self, f), dtype=float))
            for f in ("x", "y", "yaw", "hx", "hy")
        ]
        if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1 or arrays[0].size == 0:
            shapes = [a.shape for a in arrays]
            raise DataError(
                f"Stones: x, y, yaw, hx, hy must be equal-length vectors, got shapes {shapes}"
            )
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise DataError("Stones: values must be finite")
        if np.any(arrays[3] <= 0) or np.any(arrays[4] <= 0):
            raise DataError("Stones: half-sizes must be positive")
        for f, a in zip(("x", "y", "yaw", "hx", "hy"), arrays, strict=True):
            object.__setattr__(self, f, a)

    def __len__(self) -> int:
        return self.x.size

    def spec_params(self) -> dict[str, np.ndarray]:
        """The array parameters of ``specs/stones.stl``."""
        return {
            "stone_x": self.x,
            "stone_y": self.y,
            "stone_yaw": self.yaw,
            "stone_hx": self.hx,
            "stone_hy": self.hy,
        }

    def local(self, points: np.ndarray) -> np.ndarray:
        """(..., O, 2) coordinates of world points (..., 2) in each stone's own axes."""
        p = np.asarray(points, dtype=float)[..., None, :2]
        dx, dy = p[..., 0] - self.x, p[..., 1] - self.y
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.stack([c * dx + s * dy, c * dy - s * dx], axis=-1)

    def margin(self, points: np.ndarray) -> np.ndarray:
        """(...,) largest normalised distance to the edges over the stones: > 0 on a stone
        (1 at a centre), the same quantity as phi_stone's robustness (a second computation,
        for tests)."""
        loc = self.local(points)
        r = np.minimum(1 - np.abs(loc[..., 0]) / self.hx, 1 - np.abs(loc[..., 1]) / self.hy)
        return r.max(axis=-1)

    def corners(self) -> np.ndarray:
        """(O, 5, 2) closed outline of each stone (for plots)."""
        sx = np.array([1, -1, -1, 1, 1])
        sy = np.array([1, 1, -1, -1, 1])
        lx, ly = sx[None] * self.hx[:, None], sy[None] * self.hy[:, None]
        c, s = np.cos(self.yaw)[:, None], np.sin(self.yaw)[:, None]
        return np.stack(
            [self.x[:, None] + c * lx - s * ly, self.y[:, None] + s * lx + c * ly], axis=-1
        )

    @classmethod
    def scenario(
        cls,
        seed: int,
        n: int = 10,
        gait: GaitParams | None = None,
        start: tuple[float, float] = (0.0, -0.15),
        size: tuple[float, float] = (0.07, 0.06),
        offset: float = 0.1,
        yaw: float = 0.5,
    ) -> Stones:
        """One stone under each of the next ``n`` nominal footholds after the stance foot at
        ``start`` (world, a right foot: the first stone is for the left foot), each moved by a
        uniform random offset of up to ``offset`` (m) per axis and turned by up to ``yaw``
        (rad); ``size`` = (hx, hy) half-sizes. The offsets exceed the half-sizes, so a walker
        that ignores the stones misses many (ALIP misses 3-6 of 9 footholds on seeds 0-2).
        The stance foot's own stone comes first."""
        g = gait or GaitParams()
        rng = np.random.default_rng(seed)
        L, W = NominalGait.of(g).step_length, g.step_width
        j = np.arange(n + 1)
        x = start[0] + j * L
        y = start[1] + np.where(j % 2 == 1, W, 0.0)
        dx, dy = rng.uniform(-offset, offset, (2, n + 1))
        dx[0] = dy[0] = 0.0
        turn = rng.uniform(-yaw, yaw, n + 1)
        turn[0] = 0.0
        return cls(x + dx, y + dy, turn, np.full(n + 1, size[0]), np.full(n + 1, size[1]))

    @classmethod
    def lattice(
        cls,
        seed: int,
        n: int = 18,
        gait: GaitParams | None = None,
        start: tuple[float, float] = (0.0, 0.0),
        columns: int = 7,
        size: tuple[float, float] = (0.045, 0.05),
        offset: float = 0.02,
        yaw: float = 0.3,
    ) -> Stones:
        """A field of ``columns`` stones in each of ``n + 1`` rows from the right stance foot at
        ``start`` (world; the first stone, unmoved, is its own): rows one nominal step length apart,
        columns half a step width apart and centred on the walk's path, so that every nominal
        foothold has a stone and each has neighbours on both sides; every stone moved by up to
        ``offset`` (m) per axis and turned by up to ``yaw`` (rad). The gaps between neighbours
        (3 cm along, 5 cm across before the offsets and turns) are where no foot may land: a push
        moves the footholds onto other stones, a wide or crossed step included (Fig. 7b)."""
        if columns < 1 or n < 1:
            raise DataError(f"Stones.lattice: need n, columns >= 1, got {n}, {columns}")
        g = gait or GaitParams()
        rng = np.random.default_rng(seed)
        L, W = NominalGait.of(g).step_length, g.step_width
        across = (np.arange(columns) - (columns - 1) / 2) * W / 2
        x, y = np.meshgrid(start[0] + np.arange(n + 1) * L, start[1] + W / 2 + across,
                           indexing="ij")  # fmt: skip
        x, y = x.ravel(), y.ravel()
        dx, dy = rng.uniform(-offset, offset, (2, x.size))
        turn = rng.uniform(-yaw, yaw, x.size)
        own = int(np.argmin(np.hypot(x - start[0], y - start[1])))
        dx[own] = dy[own] = turn[own] = 0.0
        order = np.r_[own, np.delete(np.arange(x.size), own)]
        half = np.ones(x.size)
        return cls((x + dx)[order], (y + dy)[order], turn[order], size[0] * half, size[1] * half)

    def mirrored(self) -> Stones:
        """The stones mirrored about the x axis (y -> -y, yaw -> -yaw): a :meth:`scenario` for a
        walk that starts on the left foot (the MuJoCo loop's first stance)."""
        return Stones(self.x, -self.y, -self.yaw, self.hx, self.hy)


#: Stone layouts by name: (seed, n, start=...) -> Stones (the MuJoCo loop's ``stone_layout``).
LAYOUTS = {"path": Stones.scenario, "lattice": Stones.lattice}


def foothold_sequence(ep: Any) -> np.ndarray:
    """(n, 2) world positions of the stance feet of an episode (romsim.Episode), one row per
    step, in order (the warm-up step's foot first)."""
    rows, last = [], None
    for step, foot in zip(ep.step, ep.foot, strict=True):
        if step != last:
            rows.append(foot[:2])
            last = step
    return np.array(rows)
