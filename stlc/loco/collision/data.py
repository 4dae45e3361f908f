"""The collision data set: ROM states and their six capsule-pair distances from MuJoCo.

A sample is a left-stance ROM configuration (locomotion.md section 1, stance-foot frame):
features ``[p_com (3), p_sw (3)]`` drawn uniformly from :data:`BOX`, and its label the six
signed pair distances (m, :data:`~stlc.loco.collision.pairs.PAIRS` order) of the pose that
:meth:`stlc.sim.ik.CassieIK.rom` gives (pelvis level and facing forward, feet level and facing
forward, springs at rest), measured with ``mujoco.mj_geomDistance`` (min over each link's
capsules). Draws the IK cannot reach are redrawn (``attempts`` counts them). Poses beyond the
joint limits are kept (the geometry is well defined there and the MPC needs g(x) smooth over
the box) and flagged in ``within_limits``. The CoM velocity does not change the pose, so it is
not a feature; right stance is the mirror image (:mod:`stlc.loco.collision.model`).

Generation is split into chunks with their own random streams (``SeedSequence([seed, k])``),
so the result does not depend on the number of workers, an interrupted run resumes from the
chunks on disk (``OUT.parts/``), and another seed gives an independent set.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stlc.errors import DataError
from stlc.loco.collision.pairs import PAIRS

#: Feature names, in input order (the stance-foot frame of the ROM).
FEATURES = ("p_com_x", "p_com_y", "p_com_z", "p_sw_x", "p_sw_y", "p_sw_z")

#: The sampling box (left stance), lower and upper bounds, in the coordinates
#: :data:`BOX_COORDS`: CoM relative to the stance foot, the swing foot's horizontal position
#: relative to the CoM (the hips sit over the CoM, so this box is the swing leg's workspace), and
#: the swing foot's height. It spans what walking and push recovery reach within (and somewhat
#: past) Cassie's hip-roll range: CoM up to 0.35 m before/behind the stance foot, 0.35 m towards
#: the swing side and 0.15 m past the stance foot; swing foot up to 0.5 m before/behind the CoM,
#: 0.55 m out (wide steps) and 0.2 m across it (crossed legs), 0-0.2 m high; CoM 0.75-0.85 m
#: high (the ROM's h = 0.8 m). Draws are uniform in these coordinates; the rare draw out of the
#: legs' reach is redrawn (the data set records the number of draws).
BOX = np.array(
    [
        [-0.35, -0.35, 0.75, -0.50, -0.55, 0.00],
        [+0.35, +0.15, 0.85, +0.50, +0.20, 0.20],
    ]
)
BOX_COORDS = ("p_com_x", "p_com_y", "p_com_z", "p_sw_x - p_com_x", "p_sw_y - p_com_y", "p_sw_z")

#: Samples per chunk of a generation run (a unit of work, resumption and progress).
CHUNK = 5000
#: Data-set format version, stored in every file.
VERSION = 2


def sample_rom(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` uniform draws from :data:`BOX`: (p_com (n, 3), p_sw (n, 3))."""
    u = rng.uniform(BOX[0], BOX[1], size=(n, len(BOX_COORDS)))
    com = u[:, :3]
    swing = np.stack([com[:, 0] + u[:, 3], com[:, 1] + u[:, 4], u[:, 5]], axis=1)
    return com, swing


def in_box(com: np.ndarray, swing: np.ndarray) -> np.ndarray:
    """Whether ROM positions (..., 3) lie in the sampling box (the MLPs' training domain)."""
    com, swing = np.asarray(com, float), np.asarray(swing, float)
    u = np.concatenate([com, swing[..., :2] - com[..., :2], swing[..., 2:]], axis=-1)
    return np.all((u >= BOX[0] - 1e-12) & (u <= BOX[1] + 1e-12), axis=-1)


class GroundTruth:
    """IK + ``mj_geomDistance``: the distances the MLPs learn (about 1 kHz on one core)."""

    def __init__(self) -> None:
        import mujoco

        from stlc.sim.ik import CassieIK

        self.ik = CassieIK()
        self.data = mujoco.MjData(self.ik.model)

    def __call__(
        self, com: Sequence[float], swing: Sequence[float], stance: str = "left"
    ) -> tuple[np.ndarray, bool, bool]:
        """(distances (6,), reachable, within joint limits) of one ROM configuration.

        Unreachable configurations give NaN distances and ``reachable = False``."""
        import mujoco

        pose = self.ik.rom(com, swing, stance, best_effort=True)
        if not pose.converged:
            return np.full(len(PAIRS), np.nan), False, False
        self.data.qpos[:] = pose.qpos
        mujoco.mj_kinematics(self.ik.model, self.data)
        return self.ik.cassie.pair_distances(self.data), True, not pose.violations

    def batch(
        self, com: np.ndarray, swing: np.ndarray, stance: str = "left"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row-wise :meth:`__call__`: distances (n, 6), reachable (n,), within_limits (n,)."""
        com, swing = np.atleast_2d(com), np.atleast_2d(swing)
        out = [self(c, s, stance) for c, s in zip(com, swing, strict=True)]
        return (
            np.array([o[0] for o in out]).reshape(-1, len(PAIRS)),
            np.array([o[1] for o in out], dtype=bool),
            np.array([o[2] for o in out], dtype=bool),
        )


@dataclass(frozen=True)
class Dataset:
    """A collision data set (left stance): features (n, 6), distances (n, 6), flags."""

    features: np.ndarray
    distances: np.ndarray
    within_limits: np.ndarray
    attempts: int  #: draws made, reachable or not
    seed: int

    def __len__(self) -> int:
        return len(self.features)


def _chunk(seed: int, k: int, size: int, truth: GroundTruth) -> dict[str, np.ndarray]:
    """Chunk ``k``: ``size`` reachable samples from its own random stream."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, k]))
    feats, dists, limits, attempts = [], [], [], 0
    while len(feats) < size:
        com, swing = sample_rom(rng, 1)
        attempts += 1
        dist, ok, inside = truth(com[0], swing[0])
        if ok:
            feats.append(np.concatenate([com[0], swing[0]]))
            dists.append(dist)
            limits.append(inside)
    return {
        "features": np.array(feats),
        "distances": np.array(dists),
        "within_limits": np.array(limits, dtype=bool),
        "attempts": np.array(attempts),
    }


_worker_truth: GroundTruth | None = None


def _work(job: tuple[int, int, int, str]) -> int:
    global _worker_truth
    seed, k, size, path = job
    if _worker_truth is None:
        _worker_truth = GroundTruth()
    part = _chunk(seed, k, size, _worker_truth)
    tmp = f"{path}.tmp.npz"
    np.savez(tmp, **part)
    os.replace(tmp, path)
    return size


def generate(
    n: int,
    out: str | os.PathLike,
    seed: int = 0,
    jobs: int | None = None,
    progress: bool = True,
    chunk: int = CHUNK,
) -> Path:
    """Generate ``n`` samples into ``out`` (.npz), in parallel over ``jobs`` processes
    (default: all cores), resuming from ``OUT.parts/`` if an earlier run was interrupted.
    The samples depend on ``seed`` and ``chunk`` only.

    Returns the path written. The parts directory is removed once the file is complete."""
    from tqdm import tqdm

    if n < 1:
        raise DataError(f"collision generate: --n must be positive, got {n}")
    out = Path(out)
    if out.suffix != ".npz":
        raise DataError(f"collision generate: the output must be a .npz file, got {out}")
    parts = out.with_name(out.name + ".parts")
    parts.mkdir(parents=True, exist_ok=True)
    meta = {"version": VERSION, "n": n, "seed": seed, "chunk": chunk, "box": BOX.tolist()}
    meta_path = parts / "meta.json"
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if old != meta:
            raise DataError(
                f"{parts} holds an unfinished run with other settings ({old}); "
                f"rerun with those settings to resume it, or delete {parts}"
            )
    else:
        meta_path.write_text(json.dumps(meta))
    sizes = [min(chunk, n - k * chunk) for k in range(-(-n // chunk))]
    paths = [parts / f"chunk_{k:05d}.npz" for k in range(len(sizes))]
    todo = [(seed, k, sizes[k], str(p)) for k, p in enumerate(paths) if not p.exists()]
    done = sum(sizes) - sum(job[2] for job in todo)
    t0 = time.perf_counter()
    with tqdm(total=n, initial=done, unit="sample", disable=not progress, smoothing=0.05) as bar:
        jobs = min(jobs or os.cpu_count() or 1, max(len(todo), 1))
        if jobs == 1:
            for job in todo:
                bar.update(_work(job))
        else:
            import multiprocessing as mp

            with mp.get_context("spawn").Pool(jobs) as pool:
                for size in pool.imap_unordered(_work, todo):
                    bar.update(size)
    chunks = [dict(np.load(p)) for p in paths]
    np.savez(
        out,
        features=np.concatenate([c["features"] for c in chunks]),
        distances=np.concatenate([c["distances"] for c in chunks]),
        within_limits=np.concatenate([c["within_limits"] for c in chunks]),
        attempts=np.array(sum(int(c["attempts"]) for c in chunks)),
        seed=np.array(seed),
        version=np.array(VERSION),
        box=BOX,
        pairs=np.array(PAIRS),
        feature_names=np.array(FEATURES),
        seconds=np.array(time.perf_counter() - t0),
    )
    for p in paths:
        p.unlink()
    meta_path.unlink()
    parts.rmdir()
    return out


def load(path: str | os.PathLike) -> Dataset:
    """Read a data set written by :func:`generate`, checking its layout."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such data set (write one with `stlc collision generate`)")
    try:
        f = np.load(path)
    except (OSError, ValueError, EOFError) as err:
        raise DataError(f"{path}: not a collision data set (.npz): {err or 'empty file'}") \
            from err
    if not isinstance(f, np.lib.npyio.NpzFile):
        raise DataError(f"{path}: not a collision data set (an .npz archive of arrays)")
    need = ("features", "distances", "within_limits", "attempts", "seed", "pairs")
    missing = [k for k in need if k not in f]
    if missing:
        raise DataError(f"{path}: not a collision data set, missing {', '.join(missing)}")
    if tuple(f["pairs"]) != PAIRS:
        raise DataError(f"{path}: pairs {tuple(f['pairs'])} differ from {PAIRS}")
    feats, dists = f["features"], f["distances"]
    if feats.ndim != 2 or feats.shape[1] != len(FEATURES) or dists.shape != (len(feats), 6):
        raise DataError(
            f"{path}: expected features (n, {len(FEATURES)}) and distances (n, 6), "
            f"got {feats.shape} and {dists.shape}"
        )
    if not (np.isfinite(feats).all() and np.isfinite(dists).all()):
        raise DataError(f"{path}: the data set holds NaN or infinite values")
    return Dataset(feats, dists, f["within_limits"], int(f["attempts"]), int(f["seed"]))
