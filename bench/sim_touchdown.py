"""The double support after each touchdown in MuJoCo: what the ROM state at the switch misses.

For one episode (a controller, a planning latency, optionally a push), at every touchdown after
``--settle`` seconds: when it came against the reference's touchdown time at the tick before
(< 0 early: the step clock switches early when the swing foot carries half the weight), the
old stance foot's normal force at the switch, its remaining impulse
(until it leaves the ground) over that force, and how far the LIPM flow of the ROM state at the
switch lands from the measured v_lip ``--ahead`` later (past the ~30 ms double support): with
the estimate's v_lip = (L_y, -L_x) / (m h), and with it corrected for the old foot's remaining
load, v_lip - F_old ``--unload-time`` p_old / (m h) (p_old the old foot point, stance frame; a
candidate cure, measured and not adopted: docs/sim-mpc.md). And what happens at the switch tick
itself: the CoM's and the swing foot's vertical speed just before it, and the jump of v_lip when
L is taken about the new foot instead of the old one, against the identity's (v_z / h) d (d the
step, new foot minus old foot: L_new - L_old = m (p_old - p_new) x v_com, nonzero when the CoM
moves vertically at the touchdown; the ROM's reset assumes v_lip continuous).

    PYTHONPATH=. python bench/sim_touchdown.py --controller rom-smooth-mpc --latency 0.07
    PYTHONPATH=. python bench/sim_touchdown.py --controller rom-smooth-mpc --latency 0.07 \\
        --push 200@90:0.5
"""

from __future__ import annotations

import argparse
from typing import NamedTuple

import numpy as np

from stlc.commands.options import parsed_by
from stlc.loco.push import Push
from stlc.loco.rom import Stance
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.schedule import parse_latency


class Tick(NamedTuple):
    """What the bench keeps of one control tick (stance frame)."""

    t: float
    switched: bool
    f_old: float  # the old stance foot's normal force (N)
    p_com: np.ndarray  # (x, y)
    v_lip: np.ndarray
    corrected: np.ndarray  # v_lip corrected for the old foot's remaining load
    planned_end: float  # the reference's touchdown time
    v_com_z: float
    v_sw_z: float
    p_sw: np.ndarray  # (x, y): at the tick before a switch, the new foot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="rom-smooth-mpc")
    ap.add_argument("--latency", type=parsed_by(parse_latency), default=0.07)
    ap.add_argument("--push", type=parsed_by(Push.parse), default=None)
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--settle", type=float, default=1.0)
    ap.add_argument("--ahead", type=float, default=0.025, help="seconds after the switch")
    ap.add_argument("--unload-time", type=float, default=0.0142,
                    help="the correction's remaining impulse over F_old (s)")
    args = ap.parse_args()
    config = EpisodeConfig(controller=args.controller, duration=args.duration, speed=0.3,
                           latency=args.latency, push=args.push, push_after=2.0)  # fmt: skip
    gait = config.gait(1.0)
    ticks: list[Tick] = []

    def planned_end(est):  # the reference's touchdown time (the clock's step duration)
        if est.phase <= 0.0:
            return np.nan
        return est.t_touchdown + (est.t - est.t_touchdown) / est.phase

    def hook(scene, est):
        old = "right" if est.stance is Stance.LEFT else "left"
        f_old, mh = est.foot_force[old], scene.robot.mass * gait.h
        corrected = est.v_lip[:2] - f_old * args.unload_time / mh * est.p_sw[:2]
        ticks.append(Tick(est.t, est.switched, f_old, est.p_com[:2].copy(), est.v_lip[:2].copy(),
                          corrected, planned_end(est), est.v_com[2], est.v_sw[2],
                          est.p_sw[:2].copy()))  # fmt: skip

    result = run_episode(config, hook=hook)
    print(f"{args.controller} at {args.latency} s, push {args.push}: {result.outcome.reason}")
    dt = float(np.median(np.diff([k.t for k in ticks])))
    n, w = round(args.ahead / dt), gait.omega
    ratios, errors = [], []
    print(" switch (s) | - planned (ms) | F_old (N) | impulse / F_old (ms) | flow error v_lip, "
          "corrected (mm/s) | v_z CoM, foot (m/s) | jump of v_lip, (v_z / h) d (mm/s)")
    jumps = []
    for i, tick in enumerate(ticks[: len(ticks) - n]):
        t, f_old, p, v = tick.t, tick.f_old, tick.p_com, tick.v_lip
        if not tick.switched or t < args.settle or f_old <= 0.0:
            continue
        j = i
        while j < len(ticks) and ticks[j].f_old > 0.0:
            j += 1
        impulse = dt * sum(k.f_old for k in ticks[i:j])
        t1, v1 = ticks[i + n].t, ticks[i + n].v_lip
        s, c = np.sinh(w * (t1 - t)), np.cosh(w * (t1 - t))  # the LIPM flow of (p, v0)
        err = [1e3 * (p * w * s + v0 * c - v1) for v0 in (v, tick.corrected)]
        ratios.append(impulse / f_old)
        errors.append(np.abs(err))
        before = ticks[i - 1]
        late = 1e3 * (t - before.planned_end)
        jump = 1e3 * (v - (before.v_lip + w**2 * before.p_com * (t - before.t)))
        identity = 1e3 * before.v_com_z / gait.h * before.p_sw  # d: the new foot
        jumps.append((jump, identity))
        print(f" {t:10.3f} | {late:+14.0f} | {f_old:9.0f} | {1e3 * impulse / f_old:20.1f} | "
              f"{np.round(err[0]).tolist()}, {np.round(err[1]).tolist()} | "
              f"{before.v_com_z:+.3f}, {before.v_sw_z:+.3f} | "
              f"{np.round(jump).tolist()}, {np.round(identity).tolist()}")  # fmt: skip
    if errors:
        e = np.mean(errors, axis=0)
        print(f"impulse / F_old: median {1e3 * np.median(ratios):.1f} ms "
              f"({1e3 * min(ratios):.1f}-{1e3 * max(ratios):.1f}); mean |flow error| (x, y) "
              f"with v_lip {np.round(e[0], 1).tolist()} mm/s, "
              f"corrected {np.round(e[1], 1).tolist()} mm/s")  # fmt: skip
        miss = np.round(np.abs([a - b for a, b in jumps]).max(axis=0), 1).tolist()
        print(f"jump of v_lip at the switch against (v_z / h) d: at most {miss} mm/s apart")


if __name__ == "__main__":
    main()
