"""Pushed MuJoCo episodes at a measured planning latency (issue 13: what the fixed latencies of
the sweeps hide).

A sweep needs a fixed latency (its rows must be reproducible); this runs the same pushed
episodes one by one with any latency, ``cpu`` included (each plan used its own solve's CPU
time after its estimate), walking in from the start (no snapshot), and writes one CSV row per
episode as it ends: outcome, solve times, plan ages, dropped plans, time on a continuation.

    PYTHONPATH=. python bench/sim_latency.py --latency cpu --out out/sim_latency_cpu.csv
    PYTHONPATH=. python bench/sim_latency.py --latency 0.045 --out out/sim_latency_45.csv
    PYTHONPATH=. python bench/sim_latency.py --random 40 --seed 2026 --out out/sim_latency_r40.csv
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from stlc.commands.options import parsed_by
from stlc.errors import StlcError
from stlc.loco.push import Push, random_pushes
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.schedule import parse_latency

#: The default pushes: 80 and 120 N from the 12 directions at s = 0.5 (docs/sim-mpc.md's 24).
PUSHES = [f"{F}@{d}:0.5" for F in (80, 120) for d in range(0, 360, 30)]
FIELDS = ("push", "outcome", "reason", "plans", "dropped", "held", "solve_median", "solve_p90",
          "solve_max", "age_median", "age_p90", "age_max", "refine_median")



def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="rom-smooth-mpc")
    ap.add_argument("--latency", type=parsed_by(parse_latency), default="cpu",
                    help="cpu, wall or seconds")
    ap.add_argument("--push", action="append", help="pushes F@DEG:PHASE (default: the 24)")
    ap.add_argument("--random", type=int, metavar="N",
                    help="instead: N random pushes (stlc sim --sweep --random's draw)")
    ap.add_argument("--seed", type=int, default=0, help="seed of --random")
    ap.add_argument("--out", type=Path, default=Path("out/sim_latency.csv"))
    args = ap.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    try:
        pushes = (args.push or PUSHES if args.random is None
                  else [str(p) for p in random_pushes(args.random, args.seed)])  # fmt: skip
        configs = [EpisodeConfig(controller=args.controller, duration=5.0, speed=0.3,
                                 push=Push.parse(text), push_after=2.0, latency=args.latency,
                                 stop_when_decided=True) for text in pushes]  # fmt: skip
    except StlcError as err:
        ap.error(str(err))
    for text, cfg in zip(pushes, configs, strict=True):
        r = run_episode(cfg)
        s = r.planning.summary()
        rows.append({"push": text, "outcome": r.outcome.kind, "reason": r.outcome.reason,
                     **{k: s[k] for k in FIELDS[3:]}})  # fmt: skip
        print(f"{text}: {r.outcome.kind}; solve median {s['solve_median'] * 1e3:.1f} ms, "
              f"plan age max {s['age_max'] * 1e3:.0f} ms", flush=True)
        with open(args.out, "w", newline="") as f:  # every row as it ends
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
    done = sum(row["outcome"] == "recovered" for row in rows)
    print(f"recovered {done} of {len(rows)}; wrote {args.out}")


if __name__ == "__main__":
    main()
