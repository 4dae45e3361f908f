"""``stlc eval FILE --signal CSV``: robustness of a spec on a recorded signal.

``FILE`` may be ``-`` (the spec from standard input), or replaced by ``--formula TEXT`` (one
formula, RTAMT style, over the CSV's columns); ``--signal -`` reads the CSV from standard input.
The result is data on stdout: the robustness line, or with ``--trace`` the CSV of robustness
at every sample (the summary line then goes to stderr), or with ``--json`` a JSON report.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from stlc.commands.options import add_param_option, parse_params, positive_float, read_spec
from stlc.commands.output import number, to_json

HELP = "evaluate the robustness of a spec on signals from a CSV file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", nargs="?",
                   help="spec file (.stl; - reads standard input)")  # fmt: skip
    p.add_argument("--formula", metavar="TEXT",
                   help="a formula instead of FILE, e.g. 'always[0,5](x >= 1)'; its signals "
                        "are the CSV's columns")  # fmt: skip
    p.add_argument("--signal", required=True, metavar="CSV",
                   help="CSV file with the signals (- reads standard input)")  # fmt: skip
    p.add_argument("--spec", metavar="NAME", help="spec to evaluate (default: main, else last)")
    add_param_option(p)
    p.add_argument("--dt", type=positive_float,
                   help="sampling period (default: the step of the t/time column, else 1)")
    p.add_argument("--trace", action="store_true", help="print robustness at every sample")
    p.add_argument("--json", action="store_true", help="print a JSON report")


def _formula(args: argparse.Namespace, columns: list[str]) -> Any:
    from stlc.errors import DataError
    from stlc.lang import parse_formula

    if args.formula is None:
        if args.file is None:
            raise DataError("stlc eval: give a spec FILE or --formula TEXT")
        return read_spec(args.file).formula(args.spec, **parse_params(args.param))
    if args.file is not None:
        raise DataError("stlc eval: give a spec FILE or --formula TEXT, not both")
    if args.spec is not None or args.param:
        raise DataError("--spec and --param need a spec FILE; --formula has neither")
    return parse_formula(args.formula, columns).formula()


def _sampling(args: argparse.Namespace, csv_dt: float | None, time_col: str) -> tuple[float, str]:
    """dt and where it came from."""
    from stlc.errors import DataError
    from stlc.signal_csv import TIME_TOL

    if args.dt is None:
        return (csv_dt, f"the step of column '{time_col}'") if csv_dt else (1.0, "the default")
    if csv_dt is not None and abs(args.dt - csv_dt) > TIME_TOL * csv_dt:
        raise DataError(f"--dt {args.dt:g} disagrees with column '{time_col}' of {args.signal} "
                        f"(step {csv_dt:g}); drop --dt or fix the column")  # fmt: skip
    return args.dt, "--dt"


def run(args: argparse.Namespace) -> int:
    from stlc.core import formula_signals
    from stlc.errors import DataError
    from stlc.signal_csv import load_csv

    if args.file == "-" and args.signal == "-":
        raise DataError("the spec and the CSV cannot both come from standard input")
    table = load_csv(args.signal) if args.formula is not None else None
    phi = _formula(args, table.header if table else [])
    table = table or load_csv(args.signal)
    # A formula that reads no signal still needs a column to tell the signal's length.
    needed = sorted(formula_signals(phi.node)) or list(phi.signals[:1]) or table.header[:1]
    signals, csv_dt, time_col = table.signals(needed)
    dt, dt_from = _sampling(args, csv_dt, time_col)
    rho = phi.robustness(signals, t=0, dt=dt)
    trace = phi.robustness_trace(signals, dt=dt) if args.trace else None
    verdict = "satisfied" if rho >= 0 else "violated"
    samples = len(next(iter(signals.values())))
    if args.json:
        report = {
            "file": args.file, "formula": args.formula, "spec": phi.name, "signal": table.name,
            "dt": dt, "samples": samples, "horizon_time": phi.horizon_time(),
            "horizon_samples": phi.horizon(dt), "robustness": rho, "satisfied": rho >= 0,
        }  # fmt: skip
        if trace is not None:
            report["trace"] = [float(r) for r in trace]
        print(to_json(report))
        return 0
    summary = (f"spec {phi.name}: robustness {number(rho)} at t = 0 ({verdict}); {samples} "
               f"samples, dt {dt:g} ({dt_from})")  # fmt: skip
    print(summary, file=sys.stderr if trace is not None else sys.stdout)
    if trace is not None:
        print("t,robustness")
        for k, r in enumerate(trace):
            print(f"{number(k * dt, '.10g')},{number(r, '.10g')}")
    return 0
