"""``stlc plan SCENARIO.toml``: solve a planning scenario; print rho and the monitor's check,
and with ``--out DIR`` write plan.csv, plan.png and plan.json there.

``stlc plan --loco [--backend smooth|mip|alip] [--push F@DEG:PHASE] [--stones SEED]
[--steps N] [--out DIR]``: the STL-MPC on the walking ROM (stlc.commands.plan_loco): one plan
from the nominal keyframe, or one closed-loop ROM episode with a push or over stepping stones."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from stlc.commands.compile import parse_options

HELP = ("plan a trajectory for a scenario file (spec + linear system) and check it, or "
        "(--loco) plan walking with the STL-MPC on the ROM")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", nargs="?",
                   help="scenario file (.toml); not with --loco")  # fmt: skip
    p.add_argument("--backend", help="planner backend (mip, smooth; default mip; with --loco: "
                   "smooth, mip or alip, default smooth)")  # fmt: skip
    p.add_argument("--horizon", type=int, metavar="T", help="planning horizon (samples)")
    p.add_argument("--solver", help="solver (mip: HIGHS or SCIP)")
    p.add_argument("--time-limit", type=float, metavar="S", help="solver time limit [s]")
    p.add_argument("--rho-min", type=float, metavar="R", help="require robustness >= R")
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="backend option, e.g. encoding=reduced (repeatable)")  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="write plan.csv, plan.png and plan.json here")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    loco = p.add_argument_group("walking (--loco)")
    loco.add_argument("--loco", action="store_true",
                      help="the STL-MPC on the walking ROM instead of a scenario file")
    loco.add_argument("--push", metavar="F@DEG:PHASE",
                      help="a ROM episode with this push, e.g. 200@90:0.5 (N, deg CCW from "
                      "forward, phase of the left-stance step)")
    loco.add_argument("--stones", type=int, metavar="SEED",
                      help="a ROM episode over the seeded stepping stones")
    loco.add_argument("--steps", type=int, default=3, metavar="N",
                      help="steps after the pushed one in an episode (default 3)")  # fmt: skip


def _number(x: float) -> float | str:
    return x if math.isfinite(x) else ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf"))


def run(args: argparse.Namespace) -> int:
    from stlc.errors import DataError

    if args.loco:
        if args.scenario is not None:
            raise DataError("stlc plan --loco takes no scenario file")
        from stlc.commands.plan_loco import run_loco

        return run_loco(args.backend or "smooth", args.push, args.out, args.stones,
                        args.steps, args.json)  # fmt: skip
    if args.scenario is None:
        raise DataError("stlc plan: give a scenario file, or --loco for walking")
    if args.push is not None or args.stones is not None:
        raise DataError("--push and --stones go with --loco")
    args.backend = args.backend or "mip"
    from stlc.scenario import load_scenario, plot_plan, write_plan_csv

    scenario = load_scenario(args.scenario)
    overrides = parse_options(args.option)
    for key in ("solver", "time_limit", "rho_min"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    plan = scenario.plan(args.backend, horizon=args.horizon, **overrides)
    horizon = scenario.horizon if args.horizon is None else args.horizon
    report = {
        "scenario": args.scenario, "backend": args.backend, "solver": plan.solver,
        "horizon": horizon, "status": plan.status, "message": plan.message,
        "rho": _number(plan.rho), "rho_check": _number(plan.rho_check),
        "build_time": plan.build_time, "solve_time": plan.solve_time, "sizes": plan.sizes,
    }  # fmt: skip
    for w in plan.info.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    if args.out and plan.ok:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_plan_csv(scenario, plan, out / "plan.csv")
        plot_plan(scenario, plan, out / "plan.png")
        (out / "plan.json").write_text(json.dumps(report, indent=2) + "\n")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{scenario.title}: {plan.status} ({plan.message})")
        if plan.ok:
            print(f"  rho {plan.rho:.6g} (optimiser), rho_check {plan.rho_check:.6g} (monitor)")
        sizes = ", ".join(f"{k} {v}" for k, v in plan.sizes.items())
        print(f"  {args.backend}/{plan.solver}, horizon {horizon}: {sizes}")
        print(f"  build {plan.build_time:.3f} s, solve {plan.solve_time:.3f} s")
        if args.out and plan.ok:
            print(f"  wrote {Path(args.out) / 'plan.csv'}, plan.png, plan.json")
    if not plan.ok:
        print(f"error: no plan: {plan.status}: {plan.message}", file=sys.stderr)
        return 1
    return 0
