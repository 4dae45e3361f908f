"""The smooth STL-MPC's solves on the MuJoCo robot, captured and replayed offline.

``capture`` runs one MuJoCo episode of ``rom-smooth-mpc`` (fixed latency, so the episode does
not depend on the machine) and stores every solve's input (ROM state, stance leg, elapsed time,
stance foot, the MPC's previous plan and its backends' multipliers: all the solve depends on),
its plan and its CPU time. ``replay`` re-solves them with today's code (and optional IPOPT
options) from exactly those inputs and prints the CPU time per solve, IPOPT's iterations and
how far the plans are from the captured ones. Replays are deterministic in their plans, not in
their times: to compare two versions of the code, replay the same captures with both at the
same time (one per core), so that both see the same machine.

    PYTHONPATH=. python bench/mpc_robot_solves.py capture --out out/solves/nominal.pkl
    PYTHONPATH=. python bench/mpc_robot_solves.py capture --push 80@90:0.5 --out out/solves/p80.pkl
    PYTHONPATH=. python bench/mpc_robot_solves.py replay out/solves/nominal.pkl out/solves/p80.pkl
    PYTHONPATH=. python bench/mpc_robot_solves.py replay out/solves/*.pkl \
        --ipopt mu_strategy=monotone
"""

from __future__ import annotations

import argparse
import ast
import copy
import pickle
import re
import time
from pathlib import Path

import numpy as np

from stlc.commands.options import parsed_by, run_script
from stlc.errors import DataError
from stlc.loco.mpc import StlMpc
from stlc.loco.push import Push
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.planners import PLANNERS
from stlc.sim.scene import Scene

SPEED = 0.3


def capture(push: Push | None, duration: float, latency: float, out: Path) -> None:
    solves: list[dict] = []
    solve = StlMpc.solve

    def recorded(self, x, stance, elapsed, foot=None):  # type: ignore[no-untyped-def]
        state = {"x": np.array(x), "stance": stance, "elapsed": elapsed,
                 "foot": None if foot is None else np.array(foot), "prev": self._prev,
                 "lams": {k: copy.deepcopy(b._lam) for k, b in self._backends.items()}}  # fmt: skip
        cpu = time.process_time()
        plan = solve(self, x, stance, elapsed, foot)
        solves.append({**state, "cpu": time.process_time() - cpu, "plan": plan})
        return plan

    StlMpc.solve = recorded  # type: ignore[method-assign]
    config = EpisodeConfig(controller="rom-smooth-mpc", speed=SPEED, duration=duration, push=push,
                           push_after=2.0, latency=latency, stop_when_decided=True)  # fmt: skip
    result = run_episode(config, progress=True)
    StlMpc.solve = solve  # type: ignore[method-assign]
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as fh:
        pickle.dump(solves, fh)
    cpu = np.array([s["cpu"] for s in solves])
    print(f"{result.outcome.kind} ({result.outcome.reason}); {len(solves)} solves, CPU median "
          f"{1e3 * np.median(cpu):.1f} ms; wrote {out}")  # fmt: skip


def load(path: Path) -> list[dict]:
    """The solves stored by ``capture`` in ``path``."""
    try:
        solves = pickle.loads(path.read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError) as err:
        raise DataError(f"{path}: not a capture of this script ({err})") from None
    if not (isinstance(solves, list) and all(isinstance(s, dict) and "plan" in s for s in solves)):
        raise DataError(f"{path}: not a capture of this script")
    return solves



def replay(paths: list[Path], ipopt: dict) -> None:
    solves = [s for p in paths for s in load(p)]
    gait = EpisodeConfig(controller="rom-smooth-mpc", speed=SPEED).gait(Scene().robot.mass)
    mpc = PLANNERS["rom-smooth-mpc"](gait, (SPEED, 0.0)).planner  # the loop's own MPC
    mpc.options.update(ipopt)  # before its NLPs are built
    mpc.prepare()
    rows = []
    for s in solves:
        mpc._prev = s["prev"]
        for key, lam in s["lams"].items():
            mpc._backends[key]._lam = lam
        cpu = time.process_time()
        plan = mpc.solve(s["x"], s["stance"], s["elapsed"], s["foot"])
        cpu = time.process_time() - cpu
        iters = sum(int(n) for n in re.findall(r"after (\d+) iterations", plan.message))
        old = s["plan"]
        moved = (float(np.abs(plan.footholds[1] - old.footholds[1]).max())
                 if plan.x.shape == old.x.shape else np.nan)  # fmt: skip
        rows.append((cpu, s["cpu"], iters, plan.rho_check, old.rho_check, moved,
                     plan.status == "fallback"))  # fmt: skip
    a = np.array(rows, dtype=float)
    pct = lambda v, q: np.percentile(v, q)  # noqa: E731
    print(f"{len(a)} solves replayed (IPOPT options {ipopt or 'default'})")
    for name, col in (("replayed", 0), ("captured", 1)):
        print(f"  CPU per solve, {name}: median {1e3 * np.median(a[:, col]):.1f} ms, p90 "
              f"{1e3 * pct(a[:, col], 90):.1f}, max {1e3 * a[:, col].max():.0f}")  # fmt: skip
    print(f"  IPOPT iterations per solve: median {np.median(a[:, 2]):.0f}, p90 "
          f"{pct(a[:, 2], 90):.0f}, max {a[:, 2].max():.0f}")  # fmt: skip
    print(f"  rho_check: median {np.median(a[:, 3]):.3f} (captured {np.median(a[:, 4]):.3f}), "
          f"min {a[:, 3].min():.3f} ({a[:, 4].min():.3f}); first foothold moved: median "
          f"{1e3 * np.nanmedian(a[:, 5]):.1f} mm, p90 {1e3 * np.nanpercentile(a[:, 5], 90):.1f}, "
          f"max {1e3 * np.nanmax(a[:, 5]):.1f}; fallbacks {a[:, 6].sum():.0f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("capture", help="run one MuJoCo episode and store its solves")
    c.add_argument("--push", type=parsed_by(Push.parse),
                   help="F@DEG:S (default: none, a nominal walk)")
    c.add_argument("--duration", type=float, default=5.0)
    c.add_argument("--latency", type=float, default=0.03, help="fixed planning latency (s)")
    c.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("replay", help="re-solve stored solves with today's code")
    r.add_argument("paths", type=Path, nargs="+")
    r.add_argument("--ipopt", nargs="*", default=[], metavar="KEY=VALUE",
                   help="IPOPT options (values as Python literals, else strings)")
    args = ap.parse_args()
    if args.command == "capture":
        capture(args.push, args.duration, args.latency, args.out)
        return
    options = {}
    for item in args.ipopt:
        key, _, value = item.partition("=")
        try:
            options[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            options[key] = value
    replay(args.paths, options)


if __name__ == "__main__":
    run_script(main)
