"""Cassie IK: accuracy, closed-chain residual and rate, measured on MuJoCo's own kinematics.

    python bench/ik.py [--n 2000]

Leg IK (the whole-body controller's call): random reachable foot targets (hip-to-foot 0.6-0.9 m
within 25 deg of vertical) under random pelvis tilts up to 15 deg, cold (closed form) and warm
(previous solution of a target 2 mm away). ROM IK (the collision data set's call): random CoM
and swing-foot positions in the collision generator's box. Errors come from a fresh
``mj_forward`` of the returned qpos: foot/CoM position error and the equality rows' efc_pos.
Times are CPU time of this process (the machine is shared).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from stlc.sim.ik import CassieIK


def _tilted(rng: np.random.Generator, tilt: float) -> np.ndarray:
    axis = np.array([*rng.normal(size=2), 0.0])
    axis /= np.linalg.norm(axis)
    a = rng.uniform(0, tilt)
    heading = rng.uniform(-np.pi, np.pi)
    q_tilt = np.array([np.cos(a / 2), *(np.sin(a / 2) * axis)])
    q_yaw = np.array([np.cos(heading / 2), 0, 0, np.sin(heading / 2)])
    q = np.empty(4)
    mujoco.mju_mulQuat(q, q_yaw, q_tilt)
    return q


def _equality(m: mujoco.MjModel, qpos: np.ndarray) -> tuple[mujoco.MjData, float]:
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return d, float(np.abs(d.efc_pos[rows]).max())


def bench_leg(ik: CassieIK, n: int, rng: np.random.Generator) -> None:
    m, c = ik.model, ik.cassie
    d0 = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d0)
    cases = []
    for i in range(n):
        side = ("left", "right")[i % 2]
        hip = d0.xpos[c.legs[side].body["hip-pitch"]] - d0.xpos[c.pelvis]
        r, a, b = rng.uniform(0.6, 0.9), rng.uniform(-0.45, 0.45), rng.uniform(-0.2, 0.2)
        local = hip + r * np.array([np.sin(a), np.sin(b), -np.cos(a) * np.cos(b)])
        quat = _tilted(rng, np.radians(15))
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat)
        cases.append((side, rot.reshape(3, 3) @ local, quat))
    t0 = time.process_time()
    sols = [ik.leg(side, t, q, best_effort=True) for side, t, q in cases]
    cold = (time.process_time() - t0) / n
    t0 = time.process_time()
    warm_sols = [
        ik.leg(side, t + 0.002, q, q0=s.qpos, best_effort=True)
        for (side, t, q), s in zip(cases, sols, strict=True)
    ]
    warm = (time.process_time() - t0) / n
    pos, eq = [], []
    for (side, t, q), s in zip(cases, sols, strict=True):
        qpos = m.qpos0.copy()
        qpos[c.free_qpos : c.free_qpos + 7] = [0, 0, 0, *q]
        qpos[c.legs[side].qpos_slice] = s.qpos
        d, _ = _equality(m, qpos)
        pos.append(np.linalg.norm(c.foot_point(d, side) - t))
        rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        mine = np.isin(d.efc_id, list(c.legs[side].equality.values())) & rows
        eq.append(np.abs(d.efc_pos[mine]).max())
    conv = np.mean([s.converged for s in sols])
    its = np.array([s.iterations for s in sols])
    wits = np.array([s.iterations for s in warm_sols])
    print(f"leg IK, {n} targets, pelvis tilt <= 15 deg: converged {conv:.1%}")
    print(f"  foot position error (mj_forward): max {max(pos):.2e} m, mean {np.mean(pos):.2e} m")
    print(f"  equality residual (efc_pos):      max {max(eq):.2e} m")
    print(f"  cold: {cold * 1e6:.0f} us/solve ({1 / cold:.0f} Hz), {its.mean():.2f} iterations")
    print(f"  warm: {warm * 1e6:.0f} us/solve ({1 / warm:.0f} Hz), {wits.mean():.2f} iterations")


def bench_rom(ik: CassieIK, n: int, rng: np.random.Generator) -> None:
    from stlc.loco.collision.data import sample_rom

    m, c = ik.model, ik.cassie
    com, swing = sample_rom(rng, n)
    t0 = time.process_time()
    sols = [ik.rom(p, s, "left", best_effort=True) for p, s in zip(com, swing, strict=True)]
    rate = (time.process_time() - t0) / n
    ok = [i for i, s in enumerate(sols) if s.converged]
    pos, eq = [], []
    for i in ok:
        d, res = _equality(m, sols[i].qpos)
        base = c.foot_point(d, "left")
        pos.append(max(np.abs(d.subtree_com[c.pelvis] - base - com[i]).max(),
                       np.abs(c.foot_point(d, "right") - base - swing[i]).max()))  # fmt: skip
        eq.append(res)
    its = np.array([sols[i].iterations for i in ok])
    print(f"ROM IK, {n} samples of the collision box: converged (reachable) {len(ok) / n:.1%}")
    print(f"  CoM / swing-foot error (mj_forward): max {max(pos):.2e} m")
    print(f"  equality residual (efc_pos):         max {max(eq):.2e} m")
    print(f"  {rate * 1e6:.0f} us/sample overall ({1 / rate:.0f} Hz); {its.mean():.2f} iterations")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    ik = CassieIK()
    bench_leg(ik, args.n, rng)
    bench_rom(ik, args.n, rng)


if __name__ == "__main__":
    main()
