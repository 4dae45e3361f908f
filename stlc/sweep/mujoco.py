"""The MuJoCo closed loop as the ``mujoco`` loop of the sweep runner (:mod:`stlc.sim.episode`).

A spec's options are the :class:`~stlc.sim.episode.EpisodeConfig` fields other than the
controller, the speed, the push and the criterion (:func:`specs` fills them all in, so the
row key holds every setting). Before the episodes run, :func:`prepare` gets one
:class:`~stlc.sim.snapshot.Snapshot` per distinct walk (controller, speed, settings, code
version) from the cache directory, or walks it -- on the executor, one walk per worker -- and
saves it there; each pushed episode then starts from its snapshot (:func:`run_spec`), which
gives the same episode as walking in (:mod:`stlc.sim.snapshot`). The grid is
:class:`stlc.loco.push.PushGrid` (``PAPER_GRID``: the paper's 432 pushes), the same the ROM loop
uses.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from stlc.errors import DataError
from stlc.loco.push import Push, PushGrid
from stlc.sim import snapshot as snap
from stlc.sim.episode import (
    PUSH_VERDICT_TIME,
    EpisodeConfig,
    EpisodeResult,
    run_episode,
    walk_to_push,
)
from stlc.sweep.spec import EpisodeSpec, grid_specs
from stlc.sweep.table import solve_stats

#: EpisodeConfig fields with their own columns in a spec.
_OWN = ("controller", "speed", "push", "recovery_steps")


def sweep_config(base: EpisodeConfig) -> EpisodeConfig:
    """The settings of a sweep's episodes: ``base``, ending at the verdict. Its planning
    latency must be a fixed number of seconds: with a measured one (``"cpu"``, ``"wall"``)
    a row would depend on the machine's load, and a snapshot would not reproduce the walk."""
    if isinstance(base.latency, str):
        raise DataError(f"a sweep needs a fixed planning latency in seconds (--latency S), not "
                        f"{base.latency!r}: its rows must be reproducible")  # fmt: skip
    return dataclasses.replace(base, duration=base.push_after + PUSH_VERDICT_TIME,
                               stop_when_decided=True, push=None)  # fmt: skip


def specs(base: EpisodeConfig, pushes: PushGrid | Iterable[Push]) -> list[EpisodeSpec]:
    """One spec per push, with the settings of ``base`` (its controller, speed, criterion and
    every other field; see :func:`sweep_config`)."""
    cfg = sweep_config(base)
    if cfg.stones is not None:
        raise DataError("a push sweep walks on flat ground: stones are for single episodes")
    # the stones (None here) stay out of the key: rows written before the fields keep theirs
    options = {k: v for k, v in dataclasses.asdict(cfg).items()
               if k not in _OWN and k not in ("stones", "stone_layout")}  # fmt: skip
    return grid_specs("mujoco", cfg.controller, cfg.speed, pushes, cfg.recovery_steps, options)


def config(spec: EpisodeSpec) -> EpisodeConfig:
    """The episode of a spec (a :class:`DataError` for settings EpisodeConfig refuses)."""
    names = {f.name for f in dataclasses.fields(EpisodeConfig)}
    unknown = sorted(set(spec.options) - names)
    if unknown or set(spec.options) & set(_OWN):
        raise DataError(f"MuJoCo sweep options must be EpisodeConfig fields other than "
                        f"{', '.join(_OWN)}; got {', '.join(unknown or sorted(spec.options))}")
    return EpisodeConfig(controller=spec.controller, speed=spec.speed, push=spec.push,
                         recovery_steps=spec.recover_by, **spec.options)  # fmt: skip


def _walk(cfg: EpisodeConfig, shared: Any = None) -> snap.Snapshot:
    return walk_to_push(cfg, scene=_scene())


def prepare(specs: Sequence[EpisodeSpec], executor: Any, cache: str | Path,
            snapshots: bool = True, progress: bool = True) -> dict[str, snap.Snapshot]:  # fmt: skip
    """Check the specs and return the snapshots they start from, by key: from the cache
    directory, or walked on the executor and saved there. {} without ``snapshots``."""
    configs = [config(s) for s in specs]
    if not snapshots or not configs:
        return {}
    walks: dict[str, EpisodeConfig] = {}
    for cfg in configs:
        walks.setdefault(snap.snapshot_key(cfg), cfg)
    found = {k: snap.load(snap.cache_path(cache, c), k) for k, c in walks.items()}
    missing = [k for k, s in found.items() if s is None]
    if missing:
        if progress:
            print(f"walking {len(missing)} snapshot(s) into {cache}", flush=True)
        for i, s in executor.map(_walk, [walks[k] for k in missing]):
            snap.save(s, snap.cache_path(cache, walks[missing[i]]))
            found[missing[i]] = s
    return found


_SCENE: dict[str, Any] = {}


def _scene():
    """This process's scene (one per worker: building the model costs ~0.1 s)."""
    if "scene" not in _SCENE:
        from stlc.sim.scene import Scene

        _SCENE["scene"] = Scene()
    return _SCENE["scene"]


def run_spec(spec: EpisodeSpec, snapshots: dict[str, snap.Snapshot] | None) -> dict[str, Any]:
    """Run one pushed episode (from its snapshot when there is one); its result columns."""
    cfg = config(spec)
    start = (snapshots or {}).get(snap.snapshot_key(cfg))
    return result_columns(run_episode(cfg, scene=_scene(), snapshot=start))


def result_columns(result: EpisodeResult) -> dict[str, Any]:
    """The result columns (:data:`stlc.sweep.table.RESULTS`) of a pushed episode."""
    r = result
    rhos, inside = [], []
    if r.push_step is not None:
        first = r.push_step + r.config.recovery_steps
        rhos = [s.rho for s in r.steps[first : first + 2] if s.keyframe is not None]
        inside = [s.index - r.push_step for s in r.steps[r.push_step + 1 :] if s.rho > 0]
    times = r.planning.cpu_times
    return {
        "recovered": int(r.outcome.kind == "recovered"),
        "outcome": r.outcome.kind,
        "reason": r.outcome.reason,
        "t_end": r.outcome.t,
        "steps": len(r.steps),
        "first_inside": inside[0] if inside else None,
        "rho_judged": min(rhos) if rhos else None,
        "n_solves": len(times),
        **solve_stats(times),
        "fallbacks": r.planning.fallbacks,
        "sim_time": r.sim_time,
        "wall_time": r.wall_time,
        "snapshot": int(r.from_snapshot),
    }
