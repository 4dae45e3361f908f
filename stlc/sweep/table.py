"""The results table of a sweep: one CSV schema for both loops, appended one row per episode.

Columns: the key (:data:`stlc.sweep.spec.KEY`) and the results (:data:`RESULTS`). Each row is
written by one ``write`` of a whole line, flushed and ``fsync``-ed before the next episode's
result is taken, so an interruption at any moment (Ctrl-C, a kill, a power cut) loses no
finished row. A kill in the middle of that ``write`` can leave a last line without its newline:
:class:`Table` cuts such a line off when it opens the file (the episode runs again), so new
rows never land inside it. Rows are read back as strings (``csv.DictReader``; ``pandas.read_csv``
reads the file as well).

The tables written before this schema -- the ROM grid's (``planner, force, direction, phase,
recovered, reason, first_inside, rho_step2, ...``) and the MuJoCo sweep's (``planner, speed,
force, ..., outcome, reason, t_end, steps, distance, rtf``) -- are read by :func:`read_table`
converted to it (:func:`convert` writes the conversion); a sweep does not append to them.
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from stlc.errors import DataError
from stlc.sources import code_digest  # noqa: F401  (the code column's digest)
from stlc.sweep.spec import KEY, canonical, number

#: The result columns (empty where a loop has no such figure).
RESULTS: tuple[str, ...] = (
    "recovered", "outcome", "reason", "t_end", "steps", "first_inside", "rho_judged",
    "min_reach_margin", "n_solves", "solve_total", "solve_median", "solve_p90", "solve_max",
    "fallbacks", "sim_time", "wall_time", "snapshot", "code",
)  # fmt: skip
COLUMNS: tuple[str, ...] = KEY + RESULTS
#: Columns that hold wall-clock measurements (they differ between two runs of a row).
TIMING: tuple[str, ...] = ("solve_total", "solve_median", "solve_p90", "solve_max", "wall_time")

_LEGACY_ROM = ("planner", "force", "direction", "phase", "recovered", "reason", "first_inside",
               "rho_step2", "rho_last", "min_reach_margin", "n_solves", "solve_time",
               "fallbacks")  # fmt: skip
_LEGACY_SIM = ("planner", "speed", "force", "direction", "phase", "recovered", "outcome",
               "reason", "t_end", "steps", "distance", "rtf")  # fmt: skip


def key_of(row: Mapping[str, str]) -> tuple[str, ...]:
    """The key of a row."""
    return tuple(row[c] for c in KEY)


def fmt(value: Any) -> str:
    """A result value as the table writes it (numbers to 6 significant digits, None empty)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return " ".join(str(value).split())  # one line: a field never holds a newline


def solve_stats(times: Sequence[float]) -> dict[str, float | None]:
    """The solve-time columns of an episode's solve times (s): total, median, 90th
    percentile, largest (None without solves)."""
    import numpy as np

    t = np.asarray(times, dtype=float)
    if t.size == 0:
        return {"solve_total": None, "solve_median": None, "solve_p90": None, "solve_max": None}
    return {"solve_total": float(t.sum()), "solve_median": float(np.median(t)),
            "solve_p90": float(np.percentile(t, 90)), "solve_max": float(t.max())}  # fmt: skip


def _decode(path: Path) -> str:
    data = path.read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text (byte {err.start}): not a sweep table") from None


def _parse(path: Path, text: str) -> tuple[list[str], list[dict[str, str]]]:
    reader = csv.DictReader(io.StringIO(text))
    header = list(reader.fieldnames or ())
    rows = []
    for row in reader:
        if None in row or any(v is None for v in row.values()):
            raise DataError(f"{path}:{reader.line_num}: a row with {len(row)} fields where "
                            f"the header has {len(header)}")  # fmt: skip
        rows.append(row)
    return header, rows


def read_table(path: str | Path, recover_by: int = 2) -> list[dict[str, str]]:
    """The rows of a results table (empty if there is no file), one per key (the first);
    a table of the old ROM or MuJoCo columns is converted (``recover_by``: the criterion it
    was run with, which the old MuJoCo table does not record)."""
    path = Path(path)
    if not path.exists():
        return []
    text = _decode(path)
    complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
    header, rows = _parse(path, complete)
    if header and tuple(header) != COLUMNS:
        rows = _convert(path, header, rows, recover_by)
    return _unique(rows)


def _unique(rows: Iterable[dict[str, str]]) -> list[dict[str, str]]:
    seen, out = set(), []
    for r in rows:
        k = key_of(r)
        if k not in seen:
            seen.add(k)
            out.append(r)
    return out


def _convert(path: Path, header: list[str], rows: list[dict[str, str]],
             recover_by: int) -> list[dict[str, str]]:  # fmt: skip
    cols = set(header)
    if set(_LEGACY_ROM) <= cols:
        return [_from_rom(r) for r in rows]
    if set(_LEGACY_SIM) <= cols:
        return [_from_sim(r, recover_by) for r in rows]
    raise DataError(f"{path}: not a sweep table (expected the columns {', '.join(COLUMNS)})")


def _row(key: Mapping[str, str], results: Mapping[str, Any]) -> dict[str, str]:
    return {**{c: key[c] for c in KEY}, **{c: fmt(results.get(c)) for c in RESULTS}}


def _from_rom(r: Mapping[str, str]) -> dict[str, str]:
    from stlc.loco.rom import GaitParams
    from stlc.loco.romsim import STEPS_AFTER, rom_outcome

    rhos = [float(v) for v in (r["rho_step2"], r["rho_last"]) if v != ""]
    key = {"loop": "rom", "controller": r["planner"], "speed": number(GaitParams().v_nom),
           "force": number(r["force"]), "direction": number(r["direction"]),
           "phase": number(r["phase"]), "push_duration": number(0.1), "recover_by": "2",
           "options": canonical({"steps_after": STEPS_AFTER})}  # fmt: skip
    n = int(r["n_solves"] or 0)
    total = float(r["solve_time"] or 0.0)
    return _row(key, {
        "recovered": r["recovered"], "outcome": rom_outcome(r["recovered"] == "1", r["reason"]),
        "reason": r["reason"], "first_inside": r["first_inside"],
        "rho_judged": min(rhos) if rhos else None, "min_reach_margin": r["min_reach_margin"],
        "n_solves": n, "solve_total": total, "fallbacks": r["fallbacks"],
    })  # fmt: skip


def _from_sim(r: Mapping[str, str], recover_by: int) -> dict[str, str]:
    planner = r["planner"]
    key = {"loop": "mujoco", "controller": planner.removeprefix("mujoco-"),
           "speed": number(r["speed"]), "force": number(r["force"]),
           "direction": number(r["direction"]), "phase": number(r["phase"]),
           "push_duration": number(0.1), "recover_by": str(recover_by),
           "options": canonical({})}  # fmt: skip
    return _row(key, {"recovered": r["recovered"], "outcome": r["outcome"], "reason": r["reason"],
                      "t_end": r["t_end"], "steps": r["steps"]})  # fmt: skip


def convert(src: str | Path, dst: str | Path, recover_by: int = 2) -> int:
    """Write the rows of a table of the old columns (or the new) to ``dst`` in the new
    schema; the number of rows."""
    rows = read_table(src, recover_by)
    with open(dst, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return len(rows)


class Table:
    """A results table open for appending (the file is created with its header)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.repaired = 0
        """Bytes of a truncated last line cut off when the table was opened."""
        self.rows: list[dict[str, str]] = []
        if self.path.exists():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):  # a kill mid-write: drop the partial line
                keep = data.rfind(b"\n") + 1
                self.repaired = len(data) - keep
                os.truncate(self.path, keep)
                print(f"{self.path}: dropped a truncated last row ({self.repaired} bytes; its "
                      "episode runs again)", file=sys.stderr)
            text = _decode(self.path)
            header, self.rows = _parse(self.path, text)
            if header and tuple(header) != COLUMNS:
                _convert(self.path, header, [], 2)  # names the old kind, or raises
                raise DataError(f"{self.path} has the columns of an older sweep table: `stlc "
                                "report` reads it, but a sweep does not append to it (run into "
                                "another folder)")  # fmt: skip
            self.rows = _unique(self.rows)
            new = not header
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            new = True
        self._file = open(self.path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        if new:
            self._write(COLUMNS)

    def keys(self) -> set[tuple[str, ...]]:
        return {key_of(r) for r in self.rows}

    def _write(self, values: Iterable[str]) -> None:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        if self._replaced():  # rows written since went to a file no name points to
            print(f"{self.path} was replaced or deleted under the sweep: written again from "
                  f"its {len(self.rows)} rows", file=sys.stderr)  # fmt: skip
            self._file.close()
            self._file = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115
            writer.writerow(COLUMNS)
            writer.writerows([r[c] for c in COLUMNS] for r in self.rows)
        writer.writerow(values)
        self._file.write(buf.getvalue())  # one write of the whole line
        self._file.flush()
        os.fsync(self._file.fileno())

    def _replaced(self) -> bool:
        """Whether the path no longer names the file this table writes (a ``git checkout`` or
        ``git stash`` of a committed table replaces the file: appends to the old one are lost)."""
        try:
            return os.stat(self.path).st_ino != os.fstat(self._file.fileno()).st_ino
        except FileNotFoundError:
            return True

    def append(self, row: Mapping[str, str]) -> None:
        """Write one row (every column of :data:`COLUMNS`) and make it durable."""
        self._write(row[c] for c in COLUMNS)
        self.rows.append(dict(row))

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Table:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
