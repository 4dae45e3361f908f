"""``stlc sim``: Cassie walking in MuJoCo under a planner and the whole-body controller.

One episode (``--duration``, ``--speed``, optional ``--push F@DEG:PHASE``) writes its log, step
table, summary and plots into ``--out``; ``--sweep`` instead runs the paper's push grid (forces x
directions at the given phases) into ``sweep.csv`` (resumable) and a polar plot.
Exit status: 0 if the robot walked (or recovered), 1 if it fell or did not recover.
"""

from __future__ import annotations

import argparse
import os

HELP = "walk Cassie in MuJoCo (a planner + the whole-body controller), optionally pushed"


def _floats(text: str) -> list[float]:
    from stlc.errors import DataError

    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise DataError(f"expected comma-separated numbers, got {text!r}") from None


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
    p.add_argument("--recovery-steps", type=int, default=2, metavar="N",
                   help="steps after the pushed one by which the gait must be steady again "
                        "(default: 2, the paper's)")  # fmt: skip
    p.add_argument("--out", default="sim_out", metavar="DIR",
                   help="output directory (default: sim_out)")  # fmt: skip
    p.add_argument("--snapshots", type=int, default=4, metavar="N",
                   help="rendered frames to write (default: 4; 0 for none)")  # fmt: skip
    p.add_argument("--sweep", action="store_true",
                   help="run the push grid instead of one episode (needs --speed > 0)")  # fmt: skip
    p.add_argument("--forces", default="80,120,160,200,240,280,320,360,400", metavar="LIST",
                   help="sweep forces in N (default: the paper's 80..400)")  # fmt: skip
    p.add_argument("--directions", default="0,30,60,90,120,150,180,210,240,270,300,330",
                   metavar="LIST", help="sweep directions, degrees (default: 0..330)")  # fmt: skip
    p.add_argument("--phases", default="0.5", metavar="LIST",
                   help="sweep phases of the left-stance step (default: 0.5)")  # fmt: skip
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes for --sweep (default: 1)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    # offscreen rendering for the snapshots: EGL unless the user chose a GL backend
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    from stlc.loco.push import Push
    from stlc.sim.episode import EpisodeConfig, run_episode

    push = Push.parse(args.push) if args.push else None
    config = EpisodeConfig(
        controller=args.controller, duration=args.duration, speed=args.speed, push=push,
        push_after=args.push_after, recovery_steps=args.recovery_steps,
    )  # fmt: skip
    os.makedirs(args.out, exist_ok=True)
    if args.sweep:
        return _sweep(args, config)
    from stlc.sim.report import write_episode

    result = run_episode(config, progress=True)
    notes = write_episode(result, args.out, snapshots=args.snapshots)
    s = result.summary()
    print(f"{args.controller}: {result.outcome.reason} (t = {result.outcome.t:.2f} s)")
    print(
        f"walked {s['distance']:.2f} m in {result.sim_time:.2f} s (mean {s['mean_speed']:.3f} "
        f"m/s, {s['steps']} steps); real-time factor {result.rtf:.2f}"
    )
    for note in notes:
        print(note)
    print(f"wrote {args.out}/: log.csv steps.csv summary.json top.png height.png phase.png")
    return 0 if result.outcome.success else 1


def _sweep(args: argparse.Namespace, base) -> int:
    from stlc.loco.plots import plot_push_grid
    from stlc.loco.push import PushGrid
    from stlc.sim.sweep import grid, run_sweep, table

    pushes = PushGrid(tuple(_floats(args.forces)), tuple(_floats(args.directions)),
                      tuple(_floats(args.phases)))  # fmt: skip
    path = os.path.join(args.out, "sweep.csv")
    rows = run_sweep(grid(base, pushes), path, workers=args.workers)
    title = f"MuJoCo {args.controller}: largest recovered push (N)"
    plot_push_grid(rows, os.path.join(args.out, "sweep.png"), title)
    print(f"largest recovered force (N) per direction (deg), {args.controller}:")
    print(table(rows))
    print(f"wrote {path} and sweep.png")
    return 0
