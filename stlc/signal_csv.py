"""Signals from CSV files: a header row naming the columns, one row per sample.

Columns that name the spec's signals are used, others ignored. A ``t`` or ``time`` column
gives the sampling period when none is given otherwise; it must be uniform. The file is UTF-8,
with or without the byte-order mark spreadsheet programs write; ``-`` reads standard input.
Two columns of the same name are an error (which one would be meant?).
"""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stlc.errors import DataError

#: Relative tolerance on the uniformity of a time column.
TIME_TOL = 1e-6
#: Names of a time column, in the order they are looked for.
TIME_COLUMNS = ("t", "time")


@dataclass
class CsvTable:
    """The header and data rows of a CSV file (``name`` is used in messages)."""

    name: str
    header: list[str]
    body: list[list[str]]

    def signals(self, needed: Iterable[str]) -> tuple[dict[str, np.ndarray], float | None, str]:
        """The ``needed`` columns as float arrays, dt from the time column (None if there is
        none) and that column's name ("" if none)."""
        needed = list(needed)
        path, header = self.name, self.header
        time_col = next((h for h in TIME_COLUMNS if h in header and h not in needed), "")
        missing = [n for n in needed if n not in header]
        if missing:
            raise DataError(
                f"{path}: no column for signal(s) {', '.join(missing)} "
                f"(columns: {', '.join(header)})"
            )
        wanted = needed + ([time_col] if time_col else [])
        data = {name: np.empty(len(self.body)) for name in wanted}
        index = {name: header.index(name) for name in wanted}
        for k, row in enumerate(self.body):
            if len(row) != len(header):
                raise DataError(
                    f"{path}: data row {k + 1} has {len(row)} fields, the header has "
                    f"{len(header)}"
                )
            for name, col in index.items():
                cell = row[col].strip()
                try:
                    value = float(cell)
                except ValueError:
                    value = float("nan")
                if not np.isfinite(value):
                    raise DataError(f"{path}: data row {k + 1}, column '{name}': {cell!r} is "
                                    "not a finite number")  # fmt: skip
                data[name][k] = value
        dt = _uniform_step(data.pop(time_col), path, time_col) if time_col else None
        return data, dt, time_col if dt is not None else ""


def load_csv(path: str | Path) -> CsvTable:
    """Read a CSV file (``-``: standard input) into its header and data rows."""
    rows, name = _rows(path)
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{name}: the CSV file is empty (expected a header row naming columns)")
    header = [h.strip() for h in rows[0]]
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise DataError(f"{name}: the header names column(s) {', '.join(map(repr, twice))} "
                        "more than once")  # fmt: skip
    if len(rows) == 1:
        raise DataError(f"{name}: the CSV file has a header but no data rows")
    return CsvTable(name, header, rows[1:])


def _rows(path: str | Path) -> tuple[list[list[str]], str]:
    """The rows of a CSV file, and its name for messages."""
    name = "<stdin>" if str(path) == "-" else str(path)
    if not name.strip():
        raise DataError("the CSV file name is empty")
    try:
        if str(path) == "-":
            text = sys.stdin.buffer.read().decode("utf-8-sig")
            return list(csv.reader(io.StringIO(text, newline=""))), name
        with Path(path).open(newline="", encoding="utf-8-sig") as fh:
            return list(csv.reader(fh)), name
    except OSError as err:
        raise DataError(f"cannot read CSV file {name}: {err.strerror or err}") from None
    except (UnicodeDecodeError, csv.Error) as err:
        raise DataError(f"{name}: not a readable CSV file ({err})") from None


def _uniform_step(times: np.ndarray, path: str, name: str) -> float | None:
    if len(times) < 2:
        return None
    steps = np.diff(times)
    dt = float(np.mean(steps))
    if dt <= 0 or np.max(np.abs(steps - dt)) > TIME_TOL * abs(dt):
        k = int(np.argmax(np.abs(steps - dt))) + 1
        raise DataError(
            f"{path}: column '{name}' is not uniformly increasing (step {steps[k - 1]:g} after "
            f"data row {k}, mean step {dt:g}); resample the data or give --dt"
        )
    return dt
