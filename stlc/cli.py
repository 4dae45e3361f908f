"""The ``stlc`` command.

Each subcommand lives in ``stlc/commands/<name>.py`` and defines ``HELP``, ``add_arguments(p)``
and ``run(args) -> int``; heavy imports (cvxpy, CasADi, MuJoCo) happen inside ``run`` so that
``stlc check`` starts fast. Errors derived from :class:`stlc.errors.StlcError` print as one
message and exit 1; usage errors exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from stlc.errors import StlcError

COMMANDS = ["check", "eval", "compile", "plan", "sim", "collision", "report"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stlc", description="Signal Temporal Logic specification compiler and planner."
    )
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
        return int(args._run(args) or 0)
    except StlcError as err:
        print(err, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
