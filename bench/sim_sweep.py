"""MuJoCo push sweeps: snapshot starts against walking in, and 1 against 2 worker processes.

Part 1 runs pushes of one row of the paper's grid (phase ``--phase``, 108 pushes; every
``--every``-th with that option) twice each in this process, alternating: walked in from the
start, and started from the snapshot of the walk (built once, timed). It checks that both give
the same outcome and prints the wall time per episode of each and the ratio. Part 2 runs the
first ``--parallel`` pushes of the row through ``stlc.sweep.run_sweep`` in-process and on 2
local worker processes (fresh tables, the snapshot cached) and prints the speedup. The machine's
load average is printed with each figure: the cores may be shared.

    python bench/sim_sweep.py --controller alip --speed 0.3 --push-after 2 --phase 0.5 --latency 0

(from a source checkout without an install: prefix PYTHONPATH=.)
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from stlc.loco.push import PAPER_GRID, PushGrid
from stlc.sim.episode import EpisodeConfig, run_episode, walk_to_push
from stlc.sweep import mujoco as sim_sweep
from stlc.sweep.executors import InProcess, Processes
from stlc.sweep.runner import run_sweep


def _load() -> str:
    return "load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="alip")
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--push-after", type=float, default=2.0)
    ap.add_argument("--phase", type=float, default=0.5)
    ap.add_argument("--latency", type=float, default=0.0,
                    help="the fixed planning latency (s) a sweep needs (default 0: ALIP)")
    ap.add_argument("--every", type=int, default=1,
                    help="every k-th push of the row in part 1 (0: skip part 1)")
    ap.add_argument("--parallel", type=int, default=24, help="pushes of part 2 (0: skip it)")
    args = ap.parse_args()
    base = EpisodeConfig(controller=args.controller, speed=args.speed,
                         push_after=args.push_after, latency=args.latency)  # fmt: skip
    row = PushGrid(PAPER_GRID.forces, PAPER_GRID.directions, (args.phase,))
    specs = sim_sweep.specs(base, row)
    configs = [sim_sweep.config(s) for s in specs]
    print(f"{args.controller} at {args.speed} m/s, push after {args.push_after} s, phase "
          f"{args.phase}: {len(configs)} pushes; {_load()}")
    if args.every > 0:
        _snapshots_vs_walking(configs[:: args.every])
    if args.parallel > 0:
        _one_vs_two_workers(specs[: args.parallel])


def _snapshots_vs_walking(chosen: list[EpisodeConfig]) -> None:
    tic = time.perf_counter()
    start = walk_to_push(chosen[0])
    t0 = float(start.mj_state[0])  # mjSTATE_INTEGRATION begins with the time
    print(f"snapshot: walked {t0:.2f} s in {time.perf_counter() - tic:.1f} s")
    walked, snapped, sim_w, sim_s = [], [], [], []
    for i, cfg in enumerate(chosen):
        pair = [("walk", None), ("snap", start)]
        if i % 2:
            pair.reverse()  # alternate the order: load changes hit both the same
        out = {}
        for name, snap in pair:
            out[name] = run_episode(cfg, snapshot=snap)
        a, b = out["walk"], out["snap"]
        assert a.outcome == b.outcome, (cfg.push, a.outcome, b.outcome)
        walked.append(a.wall_time)
        snapped.append(b.wall_time)
        sim_w.append(a.sim_time)
        sim_s.append(b.sim_time - t0)
        print(f"  {i + 1}/{len(chosen)} {cfg.push}: {a.outcome.kind}, walked in {a.wall_time:.1f}"
              f" s, from the snapshot {b.wall_time:.1f} s", flush=True)
    mw, ms = statistics.mean(walked), statistics.mean(snapped)
    print(f"part 1 ({len(chosen)} pushes, the same outcomes): wall time per episode walked in "
          f"{mw:.2f} s, from the snapshot {ms:.2f} s: {mw / ms:.2f}x (simulated time per "
          f"episode {statistics.mean(sim_w):.2f} s vs {statistics.mean(sim_s):.2f} s); {_load()}")


def _one_vs_two_workers(todo: list) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "snapshots"
        sim_sweep.prepare(todo, InProcess(), cache, progress=False)  # the walk, not timed
        times = {}
        for name, ex in (("1 process", InProcess()), ("2 processes", Processes(2))):
            s = run_sweep(todo, Path(tmp) / f"{name}.csv", ex, progress=False, cache=cache)
            times[name] = s.wall_time
            print(f"part 2: {len(todo)} pushes on {name}: {s.wall_time:.1f} s; {_load()}",
                  flush=True)
    print(f"part 2: speedup 1 -> 2 workers {times['1 process'] / times['2 processes']:.2f}x")


if __name__ == "__main__":
    main()
