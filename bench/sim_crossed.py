"""Fig. 5 in MuJoCo: a push toward the robot's left during left stance (the recovery crosses
the legs), the six self-collision distances along the executed trajectory (the MLPs of
constraint (7) against MuJoCo's ``mj_geomDistance``, the epsilon line) and the pushed and
unpushed CoM paths and footholds from above; optionally the pushed episode as a video.

    PYTHONPATH=. python bench/sim_crossed.py --controller rom-smooth-mpc --push 200@60:0.5 \\
        --latency 0.07 --out docs/figures/sim_crossed_mpc.png [--video out/crossed.mp4]

Prints the episode's verdict, the MLPs' largest error against MuJoCo and the smallest distance.
"""

from __future__ import annotations

import argparse

import numpy as np

from stlc.commands.options import parsed_by, run_script
from stlc.loco.push import Push
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.figures import collision_trace, plot_crossed
from stlc.sim.schedule import parse_latency

EPS = 0.03  # the threshold of constraint (7) (m)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="rom-smooth-mpc")
    ap.add_argument("--push", type=parsed_by(Push.parse), default=Push.parse("200@60:0.5"))
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--latency", type=parsed_by(parse_latency), default=0.07)
    ap.add_argument("--out", default="out/sim_crossed.png")
    ap.add_argument("--video", default=None, help="also write the pushed episode as MP4")
    args = ap.parse_args()
    runs = {}
    for name, push in (("pushed", args.push), ("unpushed", None)):
        config = EpisodeConfig(controller=args.controller, duration=5.0, speed=args.speed,
                               push=push, push_after=2.0, latency=args.latency)  # fmt: skip
        runs[name] = run_episode(config, progress=True)
    pushed = runs["pushed"]
    trace = collision_trace(pushed)
    window = None if pushed.push_time is None else (pushed.push_time - 0.5, pushed.outcome.t)
    plot_crossed(pushed, runs["unpushed"], trace, EPS, args.out, window=window)
    err = np.abs(trace.predicted - trace.truth)
    print(f"{args.controller}, {args.push}: {pushed.outcome.reason}")
    print(f"MLP vs mj_geomDistance: max error {1e3 * err.max():.1f} mm, mean "
          f"{1e3 * err.mean():.2f} mm; smallest distance {trace.truth.min():.3f} m (MuJoCo), "
          f"{trace.predicted.min():.3f} m (MLP); epsilon {EPS} m")  # fmt: skip
    print(f"wrote {args.out}")
    if args.video:
        from stlc.sim.report import render_video

        print(render_video(pushed, args.video))
    return 0


if __name__ == "__main__":
    run_script(main)
