"""The sweep runner: the specs not yet in the table, on an executor, one durable row each.

:func:`run_sweep` opens the table (:class:`stlc.sweep.table.Table`: a truncated last row from a
kill is cut off), skips every spec whose key is there, lets each loop prepare what its episodes
share (``prepare``: the MuJoCo loop's snapshots), runs the rest on the executor and appends each
row the moment its episode returns. An episode that raises becomes an ``error`` row (the sweep
goes on); Ctrl-C stops the workers and keeps every row written. One progress bar covers the
whole grid (rows already in the table count as done), with the ETA and the recovered count
per controller; the :class:`Summary` says what was done, skipped and failed, and the wall time.
"""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stlc.sweep.executors import InProcess
from stlc.sweep.spec import EpisodeSpec
from stlc.sweep.table import RESULTS, Table, code_digest, fmt, key_of

#: The module that runs each loop's specs (``prepare``, ``run_spec``).
LOOPS: dict[str, str] = {"rom": "stlc.sweep.rom", "mujoco": "stlc.sweep.mujoco"}


@dataclass
class Summary:
    """What a sweep did; ``rows`` are the table's rows of the sweep's specs, in their order."""

    path: Path
    done: int = 0
    skipped: int = 0
    failed: int = 0
    wall_time: float = 0.0
    rows: list[dict[str, str]] = field(default_factory=list)

    def line(self) -> str:
        return (f"{self.done} done, {self.skipped} skipped (already in {self.path}), "
                f"{self.failed} failed, wall time {self.wall_time:.1f} s")  # fmt: skip


def _loop(name: str) -> Any:
    return importlib.import_module(LOOPS[name])


def run_task(spec: EpisodeSpec, shared: Any) -> dict[str, str]:
    """One spec's row (its loop's ``run_spec``); an exception becomes an ``error`` row."""
    tic = time.perf_counter()
    try:
        results = _loop(spec.loop).run_spec(spec, shared)
    except Exception as err:  # a sweep never dies because one episode failed
        results = {"recovered": 0, "outcome": "error",
                   "reason": f"error: {type(err).__name__}: {err}",
                   "wall_time": time.perf_counter() - tic}  # fmt: skip
    results["code"] = code_digest()[:12]
    return {**spec.key_fields(), **{c: fmt(results.get(c)) for c in RESULTS}}


def _counts(rows: Iterable[dict[str, str]]) -> dict[str, str]:
    ok: dict[str, int] = {}
    n: dict[str, int] = {}
    for r in rows:
        name = r["controller"]
        n[name] = n.get(name, 0) + 1
        ok[name] = ok.get(name, 0) + (r["recovered"] == "1")
    return {name: f"{ok[name]}/{n[name]}" for name in n}


def run_sweep(
    specs: Sequence[EpisodeSpec],
    path: str | Path,
    executor: Any = None,
    progress: bool = True,
    snapshots: bool = True,
    cache: str | Path | None = None,
) -> Summary:
    """Run every spec not yet in the table at ``path`` (see the module docstring).

    ``executor`` defaults to :class:`~stlc.sweep.executors.InProcess` (the caller closes it);
    ``snapshots`` lets the MuJoCo loop start pushed episodes from a snapshot of the walk
    (cached in ``cache``, default ``snapshots/`` beside the table). Each loop module
    (:data:`LOOPS`) has ``prepare(specs, executor, cache, snapshots,
    progress)``, which checks its specs (a bad setting is an error before any episode runs)
    and returns what its episodes share, and ``run_spec(spec, shared)``, which returns the
    result columns of one episode.
    """
    from tqdm import tqdm

    tic = time.perf_counter()
    executor = executor or InProcess()
    path = Path(path)
    specs = list({s.key: s for s in specs}.values())  # each key once
    with Table(path) as table:
        done = table.keys()
        todo = [s for s in specs if s.key not in done]
        summary = Summary(path, skipped=len(specs) - len(todo))
        wanted = {s.key for s in specs}
        grid_rows = [r for r in table.rows if key_of(r) in wanted]
        other = sum(r["code"] not in ("", code_digest()[:12]) for r in grid_rows)
        if other:
            print(f"{path}: {other} of the rows kept were computed by other code (column "
                  "'code'); delete them, or run into another folder, to recompute them",
                  file=sys.stderr)  # fmt: skip
        shared: dict[str, Any] = {}
        for loop in sorted({s.loop for s in todo}):  # checks the specs, builds snapshots
            mine = [s for s in todo if s.loop == loop]
            shared[loop] = _loop(loop).prepare(mine, executor, cache or path.parent / "snapshots",
                                               snapshots, progress)  # fmt: skip
        bar = tqdm(total=len(specs), initial=summary.skipped, unit="episode", disable=not progress,
                   desc=path.name, smoothing=0.05)  # fmt: skip
        bar.set_postfix(_counts(grid_rows), refresh=False)
        try:
            for _, row in executor.map(_run_shared, todo, shared):
                table.append(row)
                grid_rows.append(row)
                summary.done += 1
                summary.failed += row["outcome"] == "error"
                bar.set_postfix(_counts(grid_rows), refresh=False)
                bar.update()
        finally:
            bar.close()
            summary.wall_time = time.perf_counter() - tic
    by_key = {key_of(r): r for r in grid_rows}
    summary.rows = [by_key[s.key] for s in specs if s.key in by_key]
    return summary


def _run_shared(spec: EpisodeSpec, shared: dict[str, Any] | None) -> dict[str, str]:
    return run_task(spec, (shared or {}).get(spec.loop))
