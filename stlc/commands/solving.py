"""Long builds and solves from the command line (``stlc plan``, ``stlc compile``): Ctrl-C
answered at once, a spinner on a TTY.

Python runs signal handlers in the main thread between bytecodes, so a KeyboardInterrupt waits
until a solver's C code returns (37 s into a HiGHS solve, longer for IPOPT). Here the work runs
in a worker thread while the main thread waits in short slices (HiGHS, SCIP and IPOPT release
the GIL while they work), shows the elapsed time on a terminal and, on Ctrl-C, prints one line
and ends the process with status 130: a solver cannot be stopped from outside, and nothing has
been written yet.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: Seconds between looks at the worker (and spinner updates).
POLL = 0.1
#: Seconds before the spinner appears (short solves show nothing).
SPINNER_AFTER = 1.0


def interruptible(work: Callable[[], T], what: str) -> T:
    """``work()`` in a worker thread; its result, or its exception re-raised here."""
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            outcome["value"] = work()
        except BaseException as err:  # handed to the main thread
            outcome["error"] = err

    worker = threading.Thread(target=target, name=f"stlc {what}", daemon=True)
    start = time.monotonic()
    spinner = sys.stderr.isatty()
    shown = False
    worker.start()
    try:
        while worker.is_alive():
            worker.join(POLL)
            elapsed = time.monotonic() - start
            if spinner and worker.is_alive() and elapsed > SPINNER_AFTER:
                print(f"\r{what} ... {elapsed:.0f} s ", end="", file=sys.stderr, flush=True)
                shown = True
    except KeyboardInterrupt:
        if shown:
            print(file=sys.stderr)
        print(f"stlc: interrupted during {what} after {time.monotonic() - start:.1f} s; "
              "nothing written", file=sys.stderr, flush=True)  # fmt: skip
        sys.stdout.flush()
        os._exit(130)  # the solver's thread cannot be stopped; end the process
    if shown:
        print("\r\033[K", end="", file=sys.stderr, flush=True)
    if "error" in outcome:
        raise outcome["error"]  # type: ignore[misc]
    return outcome["value"]  # type: ignore[return-value]
