"""``stlc compile FILE --backend NAME --horizon T --summary``: compile a spec and report.

Each backend has a summary here (:data:`SUMMARIES`): ``summary(formula, samples, dt,
**options)`` compiles the spec over free signals of ``samples`` samples with that backend's
compiler (:mod:`stlc.backends`) and returns the fields to print (sizes, build time, ...).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from typing import Any

from stlc.commands.options import (
    add_param_option,
    natural_int,
    parse_params,
    positive_float,
    read_spec,
)
from stlc.commands.output import number, to_json
from stlc.errors import DataError
from stlc.formula import Formula

HELP = "compile a spec with a planner backend and report its size and build time"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="spec file (.stl; - reads standard input)")
    p.add_argument("--spec", metavar="NAME", help="spec to compile (default: main, else last)")
    p.add_argument("--backend", default="mip", help="backend (mip, smooth; default mip)")
    p.add_argument("--horizon", type=natural_int, metavar="T",
                   help="compile over T + 1 samples (default: the spec's horizon)")  # fmt: skip
    p.add_argument("--dt", type=positive_float, default=1.0, help="sampling period (default 1)")
    p.add_argument("--encoding", help="mip encoding: standard or reduced")
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="declared bound of a signal, for big-M (repeatable)",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="further backend option (repeatable)",
    )
    add_param_option(p)
    p.add_argument(
        "--summary", action="store_true", help="print sizes and build time (the default report)"
    )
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


def mip_summary(formula: Formula, samples: int, dt: float = 1.0, **options: Any) -> dict[str, Any]:
    """Sizes and build time of the MIP encoding of ``formula`` (:func:`stlc.backends.mip.
    compile_mip`), and cvxpy's compilation of it to solver form. Options: encoding, big_m,
    bounds."""
    import cvxpy as cp

    from stlc.backends.mip import ENCODINGS, BigMWarning, compile_mip

    unknown = sorted(set(options) - {"encoding", "big_m", "bounds"})
    if unknown:
        raise DataError(
            f"unknown option(s) for compiling with the mip backend: {', '.join(unknown)} "
            "(known: encoding, big_m, bounds)"
        )
    signals = {s: cp.Variable(samples, name=s) for s in formula.signals}
    encoding = options.get("encoding", ENCODINGS[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BigMWarning)  # reported in the summary instead
        big_m, bounds = options.get("big_m"), options.get("bounds")
        enc = compile_mip(formula, signals, dt=dt, encoding=encoding, big_m=big_m, bounds=bounds)
    start = time.perf_counter()
    if not enc.static:  # cvxpy's own compilation to solver form, as plan() pays it
        problem = cp.Problem(cp.Maximize(enc.rho), enc.constraints)
        problem.get_problem_data("HIGHS", ignore_dpp=True)
    return {
        "encoding": enc.encoding,
        "binaries": enc.n_binary,
        "continuous": enc.n_continuous,
        "constraints": enc.n_constraints,
        "largest M": enc.big_m,
        "encode time [s]": enc.build_time,
        "cvxpy time [s]": time.perf_counter() - start,
        "warnings": enc.warnings,
    }


#: Options of :func:`smooth_summary` (those of ``compile_smooth``, and the timing repeats).
SMOOTH_OPTIONS = ("method", "k", "repeat")


def smooth_summary(
    formula: Formula, samples: int, dt: float = 1.0, **options: Any
) -> dict[str, Any]:
    """Size and timings of the smooth robustness rho~ of ``formula``
    (:func:`stlc.backends.smooth.compile_smooth`): expression nodes, build time, and the time
    of one evaluation of rho~ and of rho~ with its gradient (best of ``repeat``)."""
    import casadi as ca
    import numpy as np

    from stlc.backends.smooth import compile_smooth
    from stlc.synth.smooth import OPTIONS

    unknown = sorted(set(options) - set(SMOOTH_OPTIONS))
    if unknown:
        raise DataError(
            f"unknown option(s) for compiling with the smooth backend: {', '.join(unknown)} "
            f"(known: {', '.join(SMOOTH_OPTIONS)})"
        )
    method, k = options.get("method", OPTIONS["method"]), options.get("k", OPTIONS["k"])
    repeat = int(options.get("repeat", 200))
    signals = {s: ca.SX.sym(s, samples) for s in formula.signals}
    start = time.perf_counter()
    rho = compile_smooth(formula, signals, dt=dt, method=method, k=k)
    build = time.perf_counter() - start
    z = ca.vertcat(*signals.values())
    value = ca.Function("rho", [z], [rho])
    start = time.perf_counter()
    both = ca.Function("rho_grad", [z], [rho, ca.gradient(rho, z)])
    gradient_build = time.perf_counter() - start
    point = np.random.default_rng(0).normal(size=z.numel())

    def best(fn: ca.Function) -> float:
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn(point)
            times.append(time.perf_counter() - t)
        return min(times)

    return {
        "method": method,
        "k": k,
        "nodes": ca.n_nodes(rho),
        "gradient instructions": both.n_instructions(),
        "build time [s]": build,
        "gradient build time [s]": gradient_build,
        "eval rho [s]": best(value),
        "eval rho+gradient [s]": best(both),
    }


#: Backend name -> its summary.
SUMMARIES = {"mip": mip_summary, "smooth": smooth_summary}


def run(args: argparse.Namespace) -> int:
    from stlc.commands.solving import interruptible
    from stlc.formula import check_build_size

    if args.backend not in SUMMARIES:
        raise DataError(f"unknown backend {args.backend!r}; choose one of {', '.join(SUMMARIES)}")
    phi = read_spec(args.file).formula(args.spec, **parse_params(args.param))
    need = phi.horizon(args.dt)
    horizon = need if args.horizon is None else args.horizon
    if horizon < need:
        raise DataError(
            f"--horizon {horizon} is shorter than the horizon of spec '{phi.name}' "
            f"({need} samples)"
        )
    check_build_size(phi, horizon + 1)
    options = parse_options(args.option)
    if args.encoding is not None:
        options["encoding"] = args.encoding
    if args.bound:
        options["bounds"] = parse_bounds(args.bound, phi.signals)
    summary = SUMMARIES[args.backend]
    report = interruptible(lambda: summary(phi, horizon + 1, args.dt, **options),
                           f"compiling ({args.backend})")  # fmt: skip
    notes = report.pop("warnings", [])
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    head = {
        "file": args.file,
        "spec": phi.name,
        "backend": args.backend,
        "samples": horizon + 1,
        "horizon": horizon,
        "dt": args.dt,
    }
    if args.json:
        print(to_json({**head, **report, "warnings": notes}))
        return 0
    print(
        f"spec {phi.name} ({args.file}), backend {args.backend}: {horizon + 1} samples "
        f"(horizon {horizon}, dt {args.dt:g})"
    )
    width = max(map(len, report), default=0)
    for key, value in report.items():
        text = number(value, ".4g") if isinstance(value, float) else value
        print(f"  {key:<{width}}  {text}")
    return 0
