"""Push sweeps on the MuJoCo closed loop: the paper's grid (Sec. V-B) over episodes.

The grid is :class:`stlc.loco.push.PushGrid` (``PAPER_GRID``: 80-400 N in 9 steps, 12
directions, 4 phases of a left-stance step, 0.1 s each), the same the ROM loop uses. Every
episode is one row of a CSV file written as it finishes, so an interrupted sweep resumes where
it stopped (rows already present are not re-run). The rows carry the ROM loop's columns
(``planner``, ``force``, ``direction``, ``phase``, ``recovered``), so that
:func:`stlc.loco.romsim.max_recovered` and :func:`stlc.loco.plots.plot_push_grid` summarise
either loop, and plot them side by side.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import replace

from stlc.errors import DataError
from stlc.loco.push import PushGrid
from stlc.loco.romsim import max_recovered
from stlc.sim.episode import EpisodeConfig, EpisodeResult, run_batch

FIELDS = (
    "planner", "speed", "force", "direction", "phase", "recovered", "outcome", "reason",
    "t_end", "steps", "distance", "rtf",
)  # fmt: skip


def grid(base: EpisodeConfig, pushes: PushGrid) -> list[EpisodeConfig]:
    """One pushed episode per push of the grid, from ``base`` (its speed and controller),
    stopping as soon as the verdict is known."""
    return [replace(base, push=p, stop_when_decided=True) for p in pushes.cases()]


def row(result: EpisodeResult) -> dict[str, object]:
    """The CSV row of a pushed episode (planner name ``mujoco-<controller>``)."""
    s = result.summary()
    return {
        "planner": f"mujoco-{result.config.controller}",
        "recovered": int(result.outcome.kind == "recovered"),
        **{k: s[k] for k in FIELDS if k in s},
    }


def _key(r) -> tuple[str, float, float, float]:
    return (str(r["planner"]), round(float(r["force"]), 6), round(float(r["direction"]), 6),
            round(float(r["phase"]), 6))  # fmt: skip


def _push_fields(c: EpisodeConfig) -> dict[str, object]:
    p = c.push
    return {"planner": f"mujoco-{c.controller}", "force": p.force, "direction": p.direction,
            "phase": p.phase}  # fmt: skip


def read_rows(path: str) -> list[dict[str, str]]:
    """Rows of a sweep CSV (empty if the file does not exist)."""
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and set(FIELDS) - set(rows[0]):
        raise DataError(f"{path} is not a push-sweep CSV (columns {', '.join(FIELDS)} expected)")
    return rows


def run_sweep(
    configs: Sequence[EpisodeConfig], path: str, workers: int = 1, progress: bool = True
) -> list[dict[str, str]]:
    """Run the episodes not yet in the CSV at ``path``, appending a row per episode."""
    done = {_key(r) for r in read_rows(path)}
    todo = [c for c in configs if _key(_push_fields(c)) not in done]
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        if new:
            writer.writeheader()
        chunk = max(1, workers) * 4  # rows reach the file while the sweep runs
        for i in range(0, len(todo), chunk):
            for res in run_batch(todo[i : i + chunk], workers=workers, progress=progress):
                writer.writerow(row(res))
            f.flush()
    return read_rows(path)


def table(rows: Sequence[dict[str, str]]) -> str:
    """Text table of the largest recovered force: directions across, phases down."""
    best = max_recovered(rows)
    dirs = sorted({a for _, a in best})
    lines = ["phase " + " ".join(f"{a:>5g}" for a in dirs)]
    for phase in sorted({p for p, _ in best}):
        lines.append(f"{phase:5g} " + " ".join(f"{best[(phase, a)]:5.0f}" for a in dirs))
    return "\n".join(lines)
