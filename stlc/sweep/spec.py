"""What a sweep runs: one :class:`EpisodeSpec` per pushed episode, and its key.

A spec names everything that decides an episode's result: the loop (``rom``: the ROM closed
loop of :mod:`stlc.loco.romsim`; ``mujoco``: the MuJoCo loop of :mod:`stlc.sim.episode`), the
controller, the commanded speed, the push, the recovery criterion (the keyframes of the
``recover_by``-th step after the pushed one and of the step after it inside the Riemannian
region) and ``options``: every other setting, as a dict (the MuJoCo loop's
:class:`~stlc.sim.episode.EpisodeConfig` fields, the ROM loop's planner keywords). The key of a
spec is all of it as text, options as canonical JSON, so a setting added to the options later
changes the key without a change of the table's columns, and a rerun with any setting changed
never reuses a row of other settings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from stlc.errors import DataError
from stlc.loco.push import Push, PushGrid

#: The loops a spec can run on (their modules: :data:`stlc.sweep.runner.LOOPS`).
LOOP_NAMES = ("rom", "mujoco")

#: The columns that key a row (a rerun skips a spec whose key is in the table).
KEY: tuple[str, ...] = ("loop", "controller", "speed", "force", "direction", "phase",
                        "push_duration", "recover_by", "options")  # fmt: skip


def number(x: float) -> str:
    """A number as the table writes it: ``repr`` of the float (exact, round-trips)."""
    return repr(float(x))


def canonical(options: Mapping[str, Any]) -> str:
    """Options as canonical JSON (sorted keys, no spaces): their part of the key."""
    try:
        return json.dumps(dict(options), sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as err:
        raise DataError(f"sweep options must be JSON values (finite numbers, strings, lists, "
                        f"dicts): {err}") from None  # fmt: skip


@dataclass(frozen=True)
class EpisodeSpec:
    """One pushed episode of a sweep (see the module docstring)."""

    loop: str
    controller: str
    speed: float
    push: Push
    recover_by: int = 2
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.loop not in LOOP_NAMES:
            raise DataError(f"unknown loop {self.loop!r}: expected one of "
                            f"{', '.join(LOOP_NAMES)}")  # fmt: skip
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed)):
            raise DataError(f"speed must be a finite number, got {self.speed!r}")
        if int(self.recover_by) != self.recover_by or self.recover_by < 1:
            raise DataError(f"recover_by must be an integer >= 1, got {self.recover_by!r}")
        object.__setattr__(self, "options", dict(self.options))
        canonical(self.options)

    @property
    def key(self) -> tuple[str, ...]:
        """The row key (the values of :data:`KEY` as the table holds them)."""
        p = self.push
        return (self.loop, self.controller, number(self.speed), number(p.force),
                number(p.direction), number(p.phase), number(p.duration), str(self.recover_by),
                canonical(self.options))  # fmt: skip

    @property
    def label(self) -> str:
        """``loop controller``: a curve of the report."""
        return f"{self.loop} {self.controller}"

    def key_fields(self) -> dict[str, str]:
        """The key as a row's columns."""
        return dict(zip(KEY, self.key, strict=True))


def grid_specs(loop: str, controller: str, speed: float, pushes: PushGrid | Iterable[Push],
               recover_by: int = 2, options: Mapping[str, Any] | None = None,
               ) -> list[EpisodeSpec]:  # fmt: skip
    """One spec per push of a grid (or any pushes), in the grid's order."""
    cases = pushes.cases() if isinstance(pushes, PushGrid) else pushes
    return [EpisodeSpec(loop, controller, speed, p, recover_by, options or {}) for p in cases]
