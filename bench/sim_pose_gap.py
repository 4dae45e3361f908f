"""Where a self-collision's distance goes: the MLPs, their training pose, the robot's pose.

Runs one MuJoCo episode and, at the closest approach of any leg pair, splits the gap between
the MLPs' prediction (on the logged ROM state) and MuJoCo's ``mj_geomDistance`` (on the robot's
pose) into the MLPs' fit (prediction against the pose they were trained on, ``CassieIK.rom`` of
the same ROM state) and the pose (that training pose against the robot's). Then replaces one
joint at a time of the robot's pose by the training pose's and prints the pair's distance: the
joints whose replacement moves it are where the robot's pose leaves the MLPs' model. The pair
distances depend on the joint angles only (both legs hang from the pelvis), so the free joint
is not compared.

    PYTHONPATH=. python bench/sim_pose_gap.py --push 240@120:0.5 --latency 0.005
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from stlc.commands.options import parsed_by, positive_int, run_script
from stlc.loco.collision.data import GroundTruth
from stlc.loco.collision.pairs import PAIRS
from stlc.loco.push import Push
from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.figures import collision_trace
from stlc.sim.schedule import parse_latency


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="rom-smooth-mpc")
    ap.add_argument("--push", type=parsed_by(Push.parse), default=Push.parse("240@120:0.5"))
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--latency", type=parsed_by(parse_latency), default=0.07)
    ap.add_argument("--samples", type=positive_int, default=5,
                    help="logged samples up to the closest")
    args = ap.parse_args()
    config = EpisodeConfig(controller=args.controller, duration=5.0, speed=args.speed,
                           push=args.push, push_after=2.0, latency=args.latency)  # fmt: skip
    result = run_episode(config, progress=True)
    trace, log = collision_trace(result), result.log
    i = int(np.argmin(trace.truth.min(axis=1)))
    pair = int(np.argmin(trace.truth[i]))
    print(f"{args.controller}, {args.push}: {result.outcome.reason}; closest pair {PAIRS[pair]}")
    truth = GroundTruth()
    model, data = truth.ik.model, mujoco.MjData(truth.ik.model)

    def distance(qpos: np.ndarray) -> float:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        return float(truth.ik.cassie.pair_distances(data)[pair])

    def stance(j: int) -> str:
        return "left" if log["stance"][j] > 0 else "right"

    def training_pose(j: int) -> np.ndarray:
        """The MLPs' training pose (CassieIK.rom) of logged sample j's ROM state."""
        com, swing = ([log[f"{p}_{a}"][j] for a in "xyz"] for p in ("p_com", "p_sw"))
        return truth.ik.rom(com, swing, stance(j), best_effort=True).qpos

    print("t (s)   stance  MLP (m)  training pose (m)  MuJoCo (m)  roll, pitch (deg)")
    for j in np.linspace(max(0, i - 3 * (args.samples - 1)), i, args.samples).astype(int):
        print(f"{log['t'][j]:.3f}   {stance(j):6s}  {trace.predicted[j, pair]:+.3f}    "
              f"{distance(training_pose(j)):+.3f}             {trace.truth[j, pair]:+.3f}      "
              f"{np.degrees(log['roll'][j]):+.1f}, {np.degrees(log['pitch'][j]):+.1f}")  # fmt: skip
    robot, trained = np.asarray(result.qpos[i], float), training_pose(i)
    print(f"\nat t = {log['t'][i]:.3f} s, the robot's pose with one joint of the training pose's:")
    print("joint                 robot - training (rad)  distance (m)")
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        a = model.jnt_qposadr[j]
        q = robot.copy()
        q[a] = trained[a]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        print(f"{name:22s}{robot[a] - trained[a]:+.3f}                  {distance(q):+.4f}")
    print(f"(the robot's own pose {distance(robot):+.4f})")
    return 0


if __name__ == "__main__":
    run_script(main)
