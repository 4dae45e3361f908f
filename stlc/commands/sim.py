"""``stlc sim``: Cassie walking in MuJoCo under a planner and the whole-body controller.

One episode (``--duration``, ``--speed``, optional ``--push F@DEG:PHASE``) writes its log, step
table, summary and plots into ``--out``; ``--sweep`` instead runs the paper's push grid (forces x
directions at the given phases, or ``--random N`` pushes drawn with ``--seed``) through
:mod:`stlc.sweep` into ``sweep.csv`` (resumable; each pushed episode starts from a snapshot of
the walk, ``--walk-in`` to walk every time) on ``--workers`` local processes or Dask
(``--dask``, ``--scheduler``), and writes the report (``sweep.png``, ``sweep.md``) of
``stlc report``.
Exit status: 0 if the robot walked (or recovered) or the sweep ran, 1 if it fell or did not
recover; 2 for a usage error.
"""

from __future__ import annotations

import argparse
import os
import sys

from stlc.commands.options import natural_int, parsed_by, positive_int, writable_dir
from stlc.loco.stones import LAYOUTS

HELP = "walk Cassie in MuJoCo (a planner + the whole-body controller), optionally pushed"

#: The paper's grid (stlc.loco.push.PAPER_GRID), as the sweep options' defaults.
_FORCES = "80,120,160,200,240,280,320,360,400"
_DIRECTIONS = "0,30,60,90,120,150,180,210,240,270,300,330"
_PHASES = "0.5"


def _floats(text: str) -> tuple[float, ...]:
    """A comma-separated list of numbers (argparse type: a bad one is a usage error)."""
    import math

    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected comma-separated finite numbers, got {text!r}")
    return values


def _latency(text: str) -> str | float:
    from stlc.sim.schedule import parse_latency  # imported on use: it pulls in MuJoCo

    return parsed_by(parse_latency)(text)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", default="alip", metavar="NAME",
                   help="planner: alip (the baseline, default), rom-alip (the ROM planner "
                        "through the adapter the STL-MPC uses), rom-smooth-mpc or rom-mip-mpc "
                        "(the STL-MPC)")  # fmt: skip
    p.add_argument("--duration", type=float, default=20.0, metavar="S",
                   help="simulated time in seconds (default: 20)")  # fmt: skip
    p.add_argument("--speed", type=float, default=0.0, metavar="V",
                   help="forward walking speed in m/s (default: 0, walking in place)")  # fmt: skip
    p.add_argument("--push", metavar="F@DEG:PHASE",
                   help="push the pelvis with F newtons for 0.1 s, DEG counter-clockwise "
                        "from forward (90 = left), at PHASE in [0, 1) of left stance")  # fmt: skip
    p.add_argument("--push-after", type=float, default=3.0, metavar="S",
                   help="seconds of walking before the pushed step (default: 3)")  # fmt: skip
    p.add_argument("--latency", type=_latency, metavar="S",
                   help="when a plan reaches the controller after its estimate: 'cpu' (its "
                        "solve's CPU time, the default for one episode), 'wall', or a fixed "
                        "number of seconds (required by --sweep: reproducible rows)")  # fmt: skip
    p.add_argument("--stones", type=natural_int, metavar="SEED",
                   help="walk over seeded stepping stones (an STL-MPC controller; the paper's "
                        "Fig. 7a): every foothold must be on a stone")  # fmt: skip
    p.add_argument("--stone-layout", choices=tuple(LAYOUTS),
                   help="--stones: one stone under each nominal foothold (path, the default, "
                        "Fig. 7a) or a jittered grid of them around the path (lattice: room "
                        "for wide and crossed recovery steps, Fig. 7b)")  # fmt: skip
    p.add_argument("--full", action="store_true",
                   help="a pushed episode: keep walking after the verdict, to --duration "
                        "(default: stop at the verdict, as sweeps do)")  # fmt: skip
    p.add_argument("--recovery-steps", type=int, default=2, metavar="N",
                   help="steps after the pushed one by which the gait must be steady again "
                        "(default: 2, the paper's)")  # fmt: skip
    p.add_argument("--out", default="sim_out", metavar="DIR",
                   help="output directory (default: sim_out)")  # fmt: skip
    p.add_argument("--snapshots", type=natural_int, default=4, metavar="N",
                   help="rendered frames to write (default: 4; 0 for none)")  # fmt: skip
    p.add_argument("--video", metavar="FILE.mp4",
                   help="also render the episode as an MP4 video (offscreen GL; needs pip "
                        "install 'stlc[video]')")  # fmt: skip
    p.add_argument("--sweep", action="store_true",
                   help="run the push grid instead of one episode (needs --speed > 0)")  # fmt: skip
    p.add_argument("--forces", type=_floats, metavar="LIST",
                   help=f"sweep forces in N (default: the paper's {_FORCES})")  # fmt: skip
    p.add_argument("--directions", type=_floats, metavar="LIST",
                   help=f"sweep directions, degrees (default: {_DIRECTIONS})")  # fmt: skip
    p.add_argument("--phases", type=_floats, metavar="LIST",
                   help=f"sweep phases of the left-stance step (default: {_PHASES})")  # fmt: skip
    p.add_argument("--random", type=positive_int, metavar="N",
                   help="sweep N pushes drawn at random instead of the grid (100-350 N, any "
                        "direction, phases 0-0.8; the off-grid check)")  # fmt: skip
    p.add_argument("--seed", type=natural_int, default=None, metavar="S",
                   help="seed of --random (default 0)")  # fmt: skip
    p.add_argument("--workers", type=positive_int, metavar="N",
                   help="worker processes for --sweep (default: the core count)")  # fmt: skip
    p.add_argument("--dask", action="store_true",
                   help="run --sweep on a Dask LocalCluster of --workers processes (needs "
                        "pip install 'stlc[cluster]')")  # fmt: skip
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run --sweep on a running Dask cluster, e.g. tcp://host:8786")  # fmt: skip
    p.add_argument("--walk-in", action="store_true",
                   help="--sweep: walk every pushed episode in from the start instead of "
                        "starting it from a snapshot of the walk (the same results)")  # fmt: skip


def _usage(message: str) -> int:
    print(f"stlc sim: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    if not args.sweep:
        given = [f"--{n.replace('_', '-')}" for n in ("forces", "directions", "phases", "random",
                 "seed", "workers", "dask", "scheduler", "walk_in")
                 if getattr(args, n) not in (None, False)]  # fmt: skip
        if given:
            return _usage(f"{', '.join(given)} only apply to --sweep")
    else:
        given = [f"--{n.replace('_', '-')}" for n in ("video", "full", "stones", "stone_layout")
                 if getattr(args, n) not in (None, False)]  # fmt: skip
        if given:
            return _usage(f"{', '.join(given)}: one episode only, not a --sweep")
    if args.stone_layout is not None and args.stones is None:
        return _usage("--stone-layout is the layout of --stones SEED")
    if args.random is not None and (args.forces or args.directions or args.phases):
        return _usage("--random replaces the grid: give it or --forces/--directions/--phases")
    if args.seed is not None and args.random is None:
        return _usage("--seed is the seed of --random")
    if args.push is not None and not args.push.strip():
        return _usage("--push: expected F@DEG:PHASE, e.g. 100@270:0.5, got an empty string")
    # offscreen rendering for the snapshots: EGL unless the user chose a GL backend
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    from stlc.loco.push import Push
    from stlc.sim.episode import EpisodeConfig, run_episode

    push = Push.parse(args.push) if args.push else None
    if args.sweep and not isinstance(args.latency, float):
        return _usage("--sweep needs --latency SECONDS, a fixed planning latency (so that its "
                      "rows are reproducible), e.g. 0 for alip")  # fmt: skip
    latency = {} if args.latency is None else {"latency": args.latency}
    config = EpisodeConfig(
        controller=args.controller, duration=args.duration, speed=args.speed, push=push,
        push_after=args.push_after, recovery_steps=args.recovery_steps,
        stop_when_decided=push is not None and not args.full, stones=args.stones,
        stone_layout=args.stone_layout or "path", **latency,
    )  # fmt: skip
    writable_dir(args.out)
    if args.sweep:
        return _sweep(args, config)
    from stlc.sim.report import stones_rho, write_episode

    result = run_episode(config, progress=True)
    notes = write_episode(result, args.out, snapshots=args.snapshots)
    s = result.summary()
    print(f"{args.controller}: {result.outcome.reason} (t = {result.outcome.t:.2f} s)")
    print(
        f"walked {s['distance']:.2f} m in {result.sim_time:.2f} s (mean {s['mean_speed']:.3f} "
        f"m/s, {s['steps']} steps); real-time factor {result.rtf:.2f}"
    )
    p = result.planning.summary()
    if p["plans"]:
        print(f"planning: {p['plans']:.0f} plans, CPU per solve median "
              f"{1e3 * p['cpu_median']:.1f} ms (p90 {1e3 * p['cpu_p90']:.1f}, max "
              f"{1e3 * p['cpu_max']:.1f}), latency median {1e3 * p['solve_median']:.1f} ms, "
              f"plan age median {1e3 * p['age_median']:.1f} ms (max {1e3 * p['age_max']:.1f}), "
              f"{p['dropped']:.0f} dropped, {p['fallbacks']:.0f} fallbacks")  # fmt: skip
    on_stones = stones_rho(result)
    if on_stones is not None:
        print(f"footholds on stones: rho = {on_stones:+.3f} "
              f"({'every foothold on a stone' if on_stones > 0 else 'a foothold off its stone'})")
    for note in notes:
        print(note)
    print(f"wrote {args.out}/: log.csv steps.csv summary.json top.png height.png phase.png")
    if args.video:
        from stlc.sim.report import render_video

        print(render_video(result, args.video))
    return 0 if result.outcome.success and (on_stones is None or on_stones > 0) else 1


def _sweep(args: argparse.Namespace, base) -> int:
    from stlc.loco.push import PushGrid, random_pushes
    from stlc.sweep import report
    from stlc.sweep.executors import default_workers, make_executor
    from stlc.sweep.mujoco import specs
    from stlc.sweep.runner import run_sweep

    if args.random is not None:
        pushes = random_pushes(args.random, args.seed or 0)
    else:
        pushes = PushGrid(args.forces or _floats(_FORCES),
                          args.directions or _floats(_DIRECTIONS),
                          args.phases or _floats(_PHASES))  # fmt: skip
    grid = specs(base, pushes)  # checks the settings before anything runs
    path = os.path.join(args.out, "sweep.csv")
    executor = make_executor(args.workers or default_workers(), args.dask, args.scheduler)
    try:
        summary = run_sweep(grid, path, executor, snapshots=not args.walk_in)
    finally:
        executor.close()
    title = f"MuJoCo {args.controller}: largest recovered push (N)"
    png, md = report.write(summary.rows, args.out, stem="sweep", title=title)
    print(report.counts_table(summary.rows))
    if report.is_grid(summary.rows):
        print()
        print(report.max_force_table(summary.rows))
    print(summary.line())
    print(f"wrote {path}, {png.name} and {md.name}")
    return 0
