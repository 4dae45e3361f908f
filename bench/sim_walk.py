"""Nominal walking in MuJoCo: how regular each planner's gait is (issue 13, acceptance 1).

For each controller, one unpushed episode at the commanded speed; after the first ``--settle``
seconds: mean forward speed (a line fitted to the CoM), the standard deviation of the step
lengths and widths (consecutive footholds), step durations, the keyframes' rho_riem in the
nominal box (the ROM state the planners read), self-collision distances, solve times and plan
ages, and the real-time factor (CPU time). Prints a table; ``--out`` writes a JSON file.

    PYTHONPATH=. python bench/sim_walk.py --controller alip --controller rom-smooth-mpc \\
        --duration 20 --speed 0.3 --out out/sim_walk.json
"""

from __future__ import annotations

import argparse
import json
import os

from stlc.commands.options import parsed_by
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.report import gait_figures
from stlc.sim.schedule import parse_latency


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", action="append", default=None)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--settle", type=float, default=2.0)
    ap.add_argument("--latency", default="cpu", type=parsed_by(parse_latency))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rows = {}
    for name in args.controller or ["alip", "rom-smooth-mpc"]:
        cfg = EpisodeConfig(controller=name, duration=args.duration, speed=args.speed,
                            latency=args.latency)  # fmt: skip
        result = run_episode(cfg, progress=True)
        rows[name] = gait_figures(result, args.settle)
        r = rows[name]
        print(f"{name}: {r['outcome']}, {r['steps']} steps after {args.settle:g} s; speed "
              f"{r['speed']:.3f} m/s (lateral {r['lateral_drift']:+.3f}); length "
              f"{r['length_mean']:.3f} +- {r['length_std']:.4f} m, width {r['width_mean']:.3f} "
              f"+- {r['width_std']:.4f} m, T {r['T_mean']:.3f} +- {r['T_std']:.3f} s; "
              f"keyframe rho_riem min {r['rho_min']:.2f} mean {r['rho_mean']:.2f}; CPU per "
              f"solve median {r['cpu_median'] * 1e3:.1f} ms, p90 {r['cpu_p90'] * 1e3:.1f}, max "
              f"{r['cpu_max'] * 1e3:.1f}; latency {r['solve_median'] * 1e3:.1f} ms; plan age "
              f"max {r['age_max'] * 1e3:.1f} ms; {r['fallbacks']:.0f} fallbacks; RTF (CPU) "
              f"{r['rtf_cpu']:.2f}, the loop alone {r['rtf_cpu_loop']:.2f} (builds "
              f"{r['build_cpu']:.1f} s)")  # fmt: skip
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "results": rows}, f, indent=1)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
