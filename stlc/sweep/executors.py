"""Where a sweep's episodes run: in this process, in local worker processes, or on Dask.

Every executor offers ``map(fn, items, shared)``: it calls ``fn(item, shared)`` for each item
and yields ``(index, result)`` as results arrive (in any order); ``shared`` is sent to each
worker once (the MuJoCo snapshots), not with every item. The functions must be importable
(module-level in ``stlc``): worker processes start with the ``spawn`` method and import them.

- :class:`InProcess`: one worker, this process.
- :class:`Processes`: ``workers`` local processes (``concurrent.futures.ProcessPoolExecutor``).
  A pool whose workers cannot start (for instance when the calling program was read from
  standard input, which ``spawn`` cannot re-import) is a :class:`~stlc.errors.DataError` at
  once, not a hang. Workers ignore SIGINT; Ctrl-C in the caller stops them.
- :class:`Dask`: a ``distributed`` cluster -- a ``LocalCluster`` of ``workers`` single-threaded
  processes, or a running scheduler at ``address`` (``dask scheduler`` / ``dask worker`` on
  several machines; each worker needs this package installed). ``dask[distributed]`` is the
  optional ``cluster`` extra, imported only here.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from stlc.errors import DataError

Fn = Callable[[Any, Any], Any]


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class InProcess:
    """Run every item here, in order."""

    workers = 1
    name = "in-process"

    def map(self, fn: Fn, items: Sequence[Any], shared: Any = None) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(item, shared)

    def close(self) -> None:
        pass


_SHARED: dict[str, Any] = {}


def _init_worker(shared: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _SHARED["value"] = shared


def _call(fn: Fn, item: Any) -> Any:
    return fn(item, _SHARED.get("value"))


class Processes:
    """``workers`` local worker processes (spawned)."""

    name = "processes"

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise DataError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def map(self, fn: Fn, items: Sequence[Any], shared: Any = None) -> Iterator[tuple[int, Any]]:
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        if not items:
            return
        pool = ProcessPoolExecutor(min(self.workers, len(items)), mp_context=mp.get_context(
            "spawn"), initializer=_init_worker, initargs=(shared,))  # fmt: skip
        try:
            pending = {pool.submit(_call, fn, item): i for i, item in enumerate(items)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    try:
                        yield i, fut.result()
                    except BrokenProcessPool:
                        raise DataError(
                            "the worker processes died (at start-up, when the calling program "
                            "cannot be re-imported -- e.g. it was read from standard input: "
                            "run it from a file, or use 1 worker; or killed, e.g. out of memory)"
                        ) from None
        finally:
            _stop(pool)

    def close(self) -> None:
        pass


def _stop(pool: Any) -> None:
    """Shut a process pool down now: queued items are cancelled, running ones killed."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5)


class Dask:
    """A Dask ``distributed`` cluster: a new ``LocalCluster`` of ``workers`` processes, or the
    scheduler at ``address``."""

    name = "dask"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise DataError("Dask is not installed: pip install 'stlc[cluster]' (or "
                            "'dask[distributed]')") from None  # fmt: skip
        self.cluster = None
        try:
            if address is None:
                n = workers or default_workers()
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=":0")  # fmt: skip
                self.client = Client(self.cluster)
            else:
                self.client = Client(address, timeout="10s")
        except OSError as err:
            raise DataError(f"cannot reach the Dask scheduler {address or ''}: {err}") from None
        self.workers = len(self.client.scheduler_info().get("workers", {})) or (workers or 1)

    def map(self, fn: Fn, items: Sequence[Any], shared: Any = None) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        if not items:
            return
        # a list: scatter sends each element (a dict would be split into its values)
        ref = None if shared is None else self.client.scatter([shared], broadcast=True)[0]
        futures = self.client.map(fn, list(items), shared=ref, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(workers: int = 1, dask: bool = False, scheduler: str | None = None) -> Any:
    """The executor a command line asks for: Dask with ``dask`` or a ``scheduler`` address,
    else ``workers`` local processes (in-process for 1)."""
    if dask or scheduler:
        return Dask(workers, scheduler)
    return InProcess() if workers == 1 else Processes(workers)
