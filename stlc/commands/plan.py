"""``stlc plan SCENARIO.toml``: solve a planning scenario; print rho and the monitor's check,
and with ``--out DIR`` write plan.csv, plan.png and plan.json there. Exit status 0 when the
plan satisfies the spec (the monitor's rho_check >= 0), 1 when there is no plan or the plan
found violates the spec (its files are still written).

``stlc plan --loco [--backend smooth|mip|alip] [--push F@DEG:PHASE] [--stones SEED]
[--steps N] [--out DIR]``: the STL-MPC on the walking ROM (stlc.commands.plan_loco): one plan
from the nominal keyframe, or one closed-loop ROM episode with a push or over stepping stones."""

from __future__ import annotations

import argparse
import sys

from stlc.commands.compile import parse_options
from stlc.commands.options import finite_float, natural_int, positive_float, writable_dir
from stlc.commands.output import number, to_json

HELP = ("plan a trajectory for a scenario file (spec + linear system) and check it, or "
        "(--loco) plan walking with the STL-MPC on the ROM")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", nargs="?",
                   help="scenario file (.toml); not with --loco")  # fmt: skip
    p.add_argument("--backend", help="planner backend (mip, smooth; default mip; with --loco: "
                   "smooth, mip or alip, default smooth)")  # fmt: skip
    p.add_argument("--horizon", type=natural_int, metavar="T", help="planning horizon (samples)")
    p.add_argument("--solver", help="solver (mip: HIGHS or SCIP)")
    p.add_argument("--time-limit", type=positive_float, metavar="S",
                   help="solver time limit [s]")  # fmt: skip
    p.add_argument("--rho-min", type=finite_float, metavar="R", help="require robustness >= R")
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


#: Options of a scenario plan that mean nothing to --loco.
_SCENARIO_ONLY = {"horizon": "--horizon", "solver": "--solver", "time_limit": "--time-limit",
                  "rho_min": "--rho-min", "option": "--option"}  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from stlc.errors import DataError

    if args.push is not None and not args.push.strip():
        raise DataError("--push expects F@DEG:PHASE (e.g. 200@90:0.5), got ''")
    if args.loco:
        if args.scenario is not None:
            raise DataError("stlc plan --loco takes no scenario file")
        given = [flag for key, flag in _SCENARIO_ONLY.items() if getattr(args, key)
                 not in (None, [])]  # fmt: skip
        if given:
            raise DataError(f"{', '.join(given)}: not used by --loco (the STL-MPC's settings "
                            "are its own; see docs/locomotion-mpc.md)")  # fmt: skip
        from stlc.commands.plan_loco import run_loco

        return run_loco(args.backend or "smooth", args.push, args.out, args.stones,
                        args.steps, args.json)  # fmt: skip
    if args.scenario is None:
        raise DataError("stlc plan: give a scenario file, or --loco for walking")
    if args.push is not None or args.stones is not None:
        raise DataError("--push and --stones go with --loco")
    args.backend = args.backend or "mip"
    from stlc.commands.solving import interruptible
    from stlc.scenario import load_scenario, plot_plan, write_plan_csv

    scenario = load_scenario(args.scenario)
    overrides = parse_options(args.option)
    for key in ("solver", "time_limit", "rho_min"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    out = writable_dir(args.out) if args.out is not None else None
    plan = interruptible(lambda: scenario.plan(args.backend, horizon=args.horizon, **overrides),
                         f"planning ({args.backend})")  # fmt: skip
    horizon = scenario.horizon if args.horizon is None else args.horizon
    satisfied = plan.ok and plan.rho_check >= 0
    report = {
        "scenario": args.scenario, "backend": args.backend, "solver": plan.solver,
        "horizon": horizon, "status": plan.status, "message": plan.message,
        "rho": plan.rho, "rho_check": plan.rho_check, "satisfied": satisfied,
        "build_time": plan.build_time, "solve_time": plan.solve_time, "sizes": plan.sizes,
    }  # fmt: skip
    for w in plan.info.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    if out and plan.ok:
        write_plan_csv(scenario, plan, out / "plan.csv")
        plot_plan(scenario, plan, out / "plan.png")
        (out / "plan.json").write_text(to_json(report) + "\n")
    if args.json:
        print(to_json(report))
    else:
        verdict = f", spec {'satisfied' if satisfied else 'violated'}" if plan.ok else ""
        print(f"{scenario.title}: {plan.status}{verdict} ({plan.message})")
        if plan.ok:
            print(f"  rho {number(plan.rho)} (optimiser), rho_check {number(plan.rho_check)} "
                  "(monitor)")  # fmt: skip
        sizes = ", ".join(f"{k} {v}" for k, v in plan.sizes.items())
        print(f"  {args.backend}/{plan.solver}, horizon {horizon}: {sizes}")
        print(f"  build {plan.build_time:.3f} s, solve {plan.solve_time:.3f} s")
        if out and plan.ok:
            print(f"  wrote {out / 'plan.csv'}, plan.png, plan.json")
    if not plan.ok:
        print(f"error: no plan: {plan.status}: {plan.message}", file=sys.stderr)
        return 1
    if not satisfied:
        print(f"error: the plan found violates the spec (rho_check {number(plan.rho_check)} < "
              "0)", file=sys.stderr)  # fmt: skip
        return 1
    return 0
