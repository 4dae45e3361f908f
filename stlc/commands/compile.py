"""``stlc compile FILE --backend NAME --horizon T --summary``: compile a spec and report.

The backend does the work: ``stlc.backends.<name>.summary(formula, samples, dt, **options)``
returns the fields to print (sizes, build time, ...), so a backend plugs in by defining it.
"""

from __future__ import annotations

import argparse
import math
import sys

from stlc.commands.options import (
    add_param_option,
    natural_int,
    parse_params,
    positive_float,
    read_spec,
)
from stlc.commands.output import number, to_json

HELP = "compile a spec with a planner backend and report its size and build time"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="spec file (.stl; - reads standard input)")
    p.add_argument("--spec", metavar="NAME", help="spec to compile (default: main, else last)")
    p.add_argument("--backend", default="mip", help="backend (mip, smooth; default mip)")
    p.add_argument("--horizon", type=natural_int, metavar="T",
                   help="compile over T + 1 samples (default: the spec's horizon)")  # fmt: skip
    p.add_argument("--dt", type=positive_float, default=1.0, help="sampling period (default 1)")
    p.add_argument("--encoding", help="mip encoding: standard or reduced")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI",
                   help="declared bound of a signal, for big-M (repeatable)")  # fmt: skip
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="further backend option (repeatable)")  # fmt: skip
    add_param_option(p)
    p.add_argument("--summary", action="store_true",
                   help="print sizes and build time (the default report)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def parse_bounds(items: list[str], signals: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """``["x=-1:2"]`` -> ``{"x": (-1.0, 2.0)}``, for names among ``signals``; LO <= HI, and
    -inf / inf for no bound."""
    from stlc.errors import StlcError

    out = {}
    for item in items:
        name, _, rng = item.partition("=")
        name = name.strip()
        lo, sep, hi = rng.partition(":")
        try:
            if not (name and sep):
                raise ValueError
            pair = (float(lo), float(hi))
        except ValueError:
            raise StlcError(f"--bound expects NAME=LO:HI, got {item!r}") from None
        if name not in signals:
            raise StlcError(f"--bound {item}: '{name}' is not a signal of the spec (signals: "
                            f"{', '.join(signals) or 'none'})")  # fmt: skip
        if math.isnan(pair[0]) or math.isnan(pair[1]) or pair[0] > pair[1]:
            raise StlcError(f"--bound {item}: needs LO <= HI")
        out[name] = pair
    return out


def parse_options(items: list[str]) -> dict[str, object]:
    """``["k=10", "verbose=true", "encoding=reduced"]``: numbers, booleans, else strings."""
    from stlc.errors import StlcError

    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not (sep and name.strip()):
            raise StlcError(f"--option expects NAME=VALUE, got {item!r}")
        text = text.strip()
        value: object = text
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = float(text)
                value = int(value) if value.is_integer() and "." not in text else value
            except ValueError:
                pass
        out[name.strip()] = value
    return out


def run(args: argparse.Namespace) -> int:
    import importlib

    from stlc.errors import DataError
    from stlc.formula import check_build_size
    from stlc.synth import BACKENDS

    if args.backend not in BACKENDS:
        raise DataError(f"unknown backend {args.backend!r}; choose one of {', '.join(BACKENDS)}")
    phi = read_spec(args.file).formula(args.spec, **parse_params(args.param))
    need = phi.horizon(args.dt)
    horizon = need if args.horizon is None else args.horizon
    if horizon < need:
        raise DataError(f"--horizon {horizon} is shorter than the horizon of spec "
                        f"'{phi.name}' ({need} samples)")  # fmt: skip
    check_build_size(phi, horizon + 1)
    options = parse_options(args.option)
    if args.encoding is not None:
        options["encoding"] = args.encoding
    if args.bound:
        options["bounds"] = parse_bounds(args.bound, phi.signals)
    module = importlib.import_module(BACKENDS[args.backend])
    if not hasattr(module, "summary"):
        raise DataError(f"the {args.backend} backend does not support stlc compile yet")
    from stlc.commands.solving import interruptible

    report = interruptible(lambda: module.summary(phi, horizon + 1, args.dt, **options),
                           f"compiling ({args.backend})")  # fmt: skip
    warnings = report.pop("warnings", [])
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    head = {"file": args.file, "spec": phi.name, "backend": args.backend,
            "samples": horizon + 1, "horizon": horizon, "dt": args.dt}  # fmt: skip
    if args.json:
        print(to_json({**head, **report, "warnings": warnings}))
        return 0
    print(f"spec {phi.name} ({args.file}), backend {args.backend}: {horizon + 1} samples "
          f"(horizon {horizon}, dt {args.dt:g})")  # fmt: skip
    width = max(map(len, report), default=0)
    for key, value in report.items():
        text = number(value, ".4g") if isinstance(value, float) else value
        print(f"  {key:<{width}}  {text}")
    return 0
