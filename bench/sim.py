"""Real-time factor of the MuJoCo ALIP loop (target >= 1 on one core).

    python bench/sim.py [--duration S] [--speed V]

Runs one walking episode (estimation, ALIP planning at 200 Hz, whole-body control at 2 kHz with
the swing IK at 250 Hz, checks, logging) and reports simulated seconds per second of CPU time
of this process (single-threaded: the one-core figure, robust to other jobs on the machine) and
per wall-clock second. The baseline, measured in the same run, is the bare physics: the same
number of ``mj_step1``/``mj_step2`` calls with constant controls. A second, instrumented run
splits the loop's time into its parts.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco

from stlc.loco.rom import GaitParams
from stlc.sim import checks, episode, estimator, ik, wbc
from stlc.sim.alip import AlipPlanner
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.scene import Scene


def physics_only(duration: float) -> tuple[float, float]:
    """(CPU s, wall s) of bare physics steps for ``duration`` simulated seconds."""
    scene = Scene()
    scene.reset_on_gait(GaitParams(mass=scene.robot.mass, v_nom=0.3))
    m, d = scene.model, scene.data
    n = round(duration / m.opt.timestep)
    c0, w0 = time.process_time(), time.perf_counter()
    for _ in range(n):
        mujoco.mj_step1(m, d)
        mujoco.mj_step2(m, d)
    return time.process_time() - c0, time.perf_counter() - w0


def timed_run(config: EpisodeConfig) -> tuple[float, float, object]:
    c0, w0 = time.process_time(), time.perf_counter()
    result = run_episode(config)
    return time.process_time() - c0, time.perf_counter() - w0, result


PATCHES = [  # (owner, attribute, label): the parts of the loop that get a timer
    (estimator.Estimator, "estimate", "estimate"),
    (estimator.Estimator, "observe_contacts", "contacts"),
    (AlipPlanner, "plan", "ALIP plan"),
    (wbc.WholeBodyController, "torques", "whole-body control (incl. IK)"),
    (ik.CassieIK, "leg", "  of which swing IK"),
    (checks.Checks, "self_collision", "self-collision check"),
    (checks.Checks, "joint_limit", "joint-limit check"),
    (episode, "_row", "logging"),
]


def breakdown(config: EpisodeConfig) -> dict[str, float]:
    """CPU seconds per part of the loop (an instrumented run: the timers cost a little)."""
    spent: dict[str, float] = dict.fromkeys([label for _, _, label in PATCHES], 0.0)
    saved = []
    for owner, name, label in PATCHES:
        fn = getattr(owner, name)
        saved.append((owner, name, fn))

        def timed(*a, _fn=fn, _label=label, **k):
            t = time.process_time()
            try:
                return _fn(*a, **k)
            finally:
                spent[_label] += time.process_time() - t

        setattr(owner, name, timed)
    try:
        c0 = time.process_time()
        run_episode(config)
        spent["total"] = time.process_time() - c0
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    return dict(spent)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--speed", type=float, default=0.3)
    args = ap.parse_args()
    config = EpisodeConfig(duration=args.duration, speed=args.speed)
    cpu_phys, wall_phys = physics_only(args.duration)
    cpu, wall, result = timed_run(config)
    sim = result.sim_time
    print(f"ALIP loop, {sim:.1f} s simulated at {args.speed} m/s ({result.outcome.reason}), "
          f"{round(sim / 0.0005)} physics steps")  # fmt: skip
    print(f"{'':24}{'CPU s':>8}{'RTF (CPU)':>11}{'wall s':>9}{'RTF (wall)':>12}")
    print(f"{'physics only':24}{cpu_phys:8.2f}{sim / cpu_phys:11.2f}{wall_phys:9.2f}"
          f"{sim / wall_phys:12.2f}")  # fmt: skip
    print(f"{'full ALIP loop':24}{cpu:8.2f}{sim / cpu:11.2f}{wall:9.2f}{sim / wall:12.2f}")
    print(f"controller overhead: the loop costs {cpu / cpu_phys:.1f}x the bare physics")
    parts = breakdown(config)
    total = parts.pop("total")
    print(f"\nwhere the time goes (instrumented run, {total:.2f} CPU s = {sim / total:.2f} x real "
          "time):")  # fmt: skip
    print(f"{'part':32}{'ms per sim s':>14}{'share':>8}")
    for label, t in parts.items():
        print(f"{label:32}{1e3 * t / sim:14.1f}{100 * t / total:7.1f}%")
    rest = total - sum(t for k, t in parts.items() if not k.startswith("  "))
    print(f"{'physics + loop glue':32}{1e3 * rest / sim:14.1f}{100 * rest / total:7.1f}%")


if __name__ == "__main__":
    main()
