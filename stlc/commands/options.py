"""Command-line options and inputs shared by several commands."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stlc.errors import DataError, StlcError


def parsed_by(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """argparse type from a parser that raises :class:`StlcError` on bad text (e.g.
    ``Push.parse``, ``parse_latency``): its message becomes the usage error."""

    def convert(text: str) -> Any:
        try:
            return parse(text)
        except StlcError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    convert.__name__ = getattr(parse, "__name__", "value")  # argparse names it in errors
    return convert


def run_script(main: Callable[[], int | None]) -> None:
    """A script's entry (the bench scripts): exit with ``main()``'s code; bad input (a
    :class:`StlcError`) is a one-line message on stderr and code 1, an interrupt code 130."""
    try:
        code = main()
    except StlcError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(code or 0)


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (else a usage error)."""
    return _int_at_least(text, 1)


def natural_int(text: str) -> int:
    """argparse type: a whole number >= 0 (else a usage error)."""
    return _int_at_least(text, 0)


#: Most points per axis of a grid (``collision heatmap --grid``): 1001^2 points take ~1 GB.
MAX_GRID = 1001


def grid_size(text: str) -> int:
    """argparse type: a whole number in 2..MAX_GRID (points per axis of a grid)."""
    value = _int_at_least(text, 2)
    if value > MAX_GRID:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_GRID}, got {value}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (else a usage error)."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """argparse type: a finite number (not nan or inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be a whole number >= {least}, got {value}")
    return value


def add_param_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE",
        help="parameter value; arrays as 1,2,3 or [1,2,3] (repeatable)",
    )  # fmt: skip


def parse_params(items: list[str]) -> dict[str, Any]:
    """``["K=10", "cx=[1,2]"]`` -> ``{"K": 10.0, "cx": [1.0, 2.0]}``; ``"e=[]"`` is an empty
    array. Anything else (an open bracket, an empty element, a word) is an error."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name:
            raise StlcError(f"--param expects NAME=VALUE, got {item!r}")
        bad = StlcError(f"--param {name}: {text!r} is not a number or a list of numbers "
                        "(1,2,3 or [1,2,3])")  # fmt: skip
        bracketed = text.startswith("[") and text.endswith("]") and len(text) > 1
        if ("[" in text or "]" in text) and not bracketed:
            raise bad
        inner = text[1:-1] if bracketed else text
        is_list = bracketed or "," in inner
        parts = inner.split(",") if inner.strip() or not bracketed else []
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise bad from None
        if not (is_list or values):
            raise bad
        out[name] = values if is_list else values[0]
    return out


def read_spec(path: str) -> Any:
    """A spec file (``-``: standard input; its includes are relative to the working folder)."""
    from stlc.lang import load, parse

    if path != "-":
        return load(path)
    try:
        text = sys.stdin.buffer.read().decode("utf-8")
    except UnicodeDecodeError as err:
        raise DataError(f"<stdin>: the spec is not UTF-8 text ({err.reason})") from None
    except OSError as err:
        raise DataError(f"cannot read the spec from standard input: {err}") from None
    return parse(text, "<stdin>")


def writable_dir(path: str | Path, option: str = "--out") -> Path:
    """Create the output folder ``path`` now (before any work), or a one-line error."""
    if not str(path).strip():
        raise DataError(f"{option}: the folder name is empty")
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise DataError(f"{option} {path}: exists and is not a folder") from None
    except OSError as err:
        raise DataError(f"{option} {path}: cannot create the folder ({err.strerror})") from None
    probe = path / ".stlc-write-test"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise DataError(f"{option} {path}: cannot write there ({err.strerror})") from None
    return path


def writable_file(path: str | Path, option: str = "--out") -> Path:
    """Check now (before any work) that the file ``path`` can be written; its folder is made."""
    if not str(path).strip():
        raise DataError(f"{option}: the file name is empty")
    path = Path(path)
    if path.is_dir():
        raise DataError(f"{option} {path}: is a folder, expected a file name")
    writable_dir(path.parent if str(path.parent) else ".", option)
    return path
