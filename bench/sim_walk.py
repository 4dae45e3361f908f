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
import math
import os
import time

import numpy as np

from stlc.commands.options import parsed_by
from stlc.loco.riemannian import RiemannianBox
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.schedule import parse_latency


def gait_figures(result, settle: float, cpu_time: float) -> dict[str, float]:
    """The acceptance figures of one unpushed episode (see the module docstring)."""
    log, steps = result.log, result.steps
    t = log["t"]
    late = t >= settle
    speed = float(np.polyfit(t[late], log["com_x"][late], 1)[0]) if late.sum() > 2 else math.nan
    drift = float(np.polyfit(t[late], log["com_y"][late], 1)[0]) if late.sum() > 2 else math.nan
    # whole steps only: the last one is cut by the end of the episode
    done = [s for s in steps[:-1] if s.t_start >= settle]
    feet = np.array([s.foothold for s in done])
    d = np.diff(feet, axis=0) if len(feet) > 1 else np.zeros((0, 3))
    durations = np.array([s.t_end - s.t_start for s in done])
    box = RiemannianBox.of(result.config.gait(mass=1.0))  # the box does not depend on the mass
    rho = [float(box.rho(s.keyframe, s.stance)) for s in done if s.keyframe is not None]
    out = {
        "outcome": result.outcome.kind,
        "steps": len(done),
        "speed": speed,
        "lateral_drift": drift,
        "length_mean": float(d[:, 0].mean()) if len(d) else math.nan,
        "length_std": float(d[:, 0].std()) if len(d) else math.nan,
        "width_mean": float(np.abs(d[:, 1]).mean()) if len(d) else math.nan,
        "width_std": float(np.abs(d[:, 1]).std()) if len(d) else math.nan,
        "T_mean": float(durations.mean()) if durations.size else math.nan,
        "T_std": float(durations.std()) if durations.size else math.nan,
        "rho_min": min(rho) if rho else math.nan,
        "rho_mean": float(np.mean(rho)) if rho else math.nan,
        "keyframes": len(rho),
        "rtf_cpu": result.sim_time / cpu_time if cpu_time > 0 else math.nan,
    }
    out.update(result.planning.summary())
    return out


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
        tic = time.process_time()
        result = run_episode(cfg, progress=True)
        rows[name] = gait_figures(result, args.settle, time.process_time() - tic)
        r = rows[name]
        print(f"{name}: {r['outcome']}, {r['steps']} steps after {args.settle:g} s; speed "
              f"{r['speed']:.3f} m/s (lateral {r['lateral_drift']:+.3f}); length "
              f"{r['length_mean']:.3f} +- {r['length_std']:.4f} m, width {r['width_mean']:.3f} "
              f"+- {r['width_std']:.4f} m, T {r['T_mean']:.3f} +- {r['T_std']:.3f} s; "
              f"keyframe rho_riem min {r['rho_min']:.2f} mean {r['rho_mean']:.2f}; CPU per "
              f"solve median {r['cpu_median'] * 1e3:.1f} ms, p90 {r['cpu_p90'] * 1e3:.1f}, max "
              f"{r['cpu_max'] * 1e3:.1f}; latency {r['solve_median'] * 1e3:.1f} ms; plan age "
              f"max {r['age_max'] * 1e3:.1f} ms; {r['fallbacks']:.0f} fallbacks; RTF (CPU) "
              f"{r['rtf_cpu']:.2f}")  # fmt: skip
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "results": rows}, f, indent=1)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
