"""The ``stlc`` command.

Each subcommand lives in ``stlc/commands/<name>.py`` and defines ``HELP``, ``add_arguments(p)``
and ``run(args) -> int``; heavy imports (cvxpy, CasADi, MuJoCo) happen inside ``run`` so that
``stlc check`` starts fast. Data goes to stdout, messages to stderr. Errors derived from
:class:`stlc.errors.StlcError` print as one message and exit 1; usage errors exit 2; Ctrl-C
exits 130 with one line; a closed stdout (``stlc ... | head``) ends the command quietly.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys
from collections.abc import Sequence

from stlc import __version__
from stlc.errors import StlcError

COMMANDS = ["check", "eval", "compile", "plan", "sim", "collision", "report"]


@functools.cache  # built once per process: it holds no state between parse_args calls
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stlc", description="Signal Temporal Logic specification compiler and planner."
    )
    parser.add_argument("--version", action="version", version=f"stlc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f"stlc.commands.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except StlcError as err:
        print(err, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("stlc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``stlc eval ... | head``): stop writing, without a traceback
        # at exit when Python flushes stdout again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
