"""Snapshot starts: the unpushed walk up to the pushed step, saved once and resumed per push.

Every pushed episode of a sweep with the same controller, speed and settings walks the same
unpushed gait until the left-stance step in which the push comes (the first one that begins
after ``push_after``): the push is the first thing that differs. :func:`stlc.sim.episode.
walk_to_push` walks it once and returns a :class:`Snapshot` taken at the start of the control
tick in which that step begins; :func:`stlc.sim.episode.run_episode` started from the snapshot
continues from that tick, and gives the same episode as the walked-in one, bit for bit (the
log before the snapshot included; tests/test_sim_snapshot.py).

What a snapshot holds:

- MuJoCo's full integration state (``mj_getState`` with ``mjSTATE_INTEGRATION``: time, qpos,
  qvel, act, the constraint solver's warm start, ctrl, applied forces, ...), which
  ``mj_setState`` restores for bitwise-identical stepping;
- the state of the Python objects the loop carries from tick to tick -- the step clock, the
  estimator's contact forces, the whole-body controller (IK warm start, blending, swing
  targets), the planner (ALIP's step memory and last reference; ``RomPlanner``'s last
  reference; the STL-MPC's previous plan, the warm start, and each built NLP's IPOPT
  multipliers ``_lam``), and the loop's step records and log -- captured by :func:`capture`.

:func:`capture` is the one place that knows what is state. It is copy-based and generic: every
attribute of an object is deep-copied, except *resources* built from the configuration (the
scene and its MuJoCo model and data, the IK, modules, callables such as CasADi functions and
the collision MLPs, bound formulas); attributes holding other mutable ``stlc`` objects (the
STL-MPC inside ``RomPlanner``, its backends) are captured the same way, recursively, so an
attribute a planner gains later is saved without a change here. The one special case: the
STL-MPC builds one backend problem per (spec, stance leg) on first use (``StlMpc._backends``),
so a restore builds those the snapshot had before setting their multipliers (:data:`_BUILDERS`;
the same for its collision checks per stance pattern, ``StlMpc._collision_checks``);
and an object with a ``snapshot_taken()`` method is told it was captured (the MIP backends then
drop the SCIP model they keep between re-solves, which a restored copy builds afresh).

Snapshots are cached on disk (:func:`load_or_build`) under a key of the controller, the speed,
every other setting of :class:`~stlc.sim.episode.EpisodeConfig` but the push itself, and the
code version (:func:`code_version`: the package's sources, MuJoCo's version and the compiled
model), so a change of any of them builds a new one.
"""

from __future__ import annotations

import copy
import dataclasses
import enum
import hashlib
import json
import os
import pickle
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from stlc.errors import DataError

#: Configuration fields that do not change the walk up to the pushed step.
_NOT_IN_KEY = ("push", "duration", "stop_when_decided")


@dataclass
class Snapshot:
    """The loop's full state at the start of the tick in which the pushed step begins."""

    key: str
    """:func:`snapshot_key` of the configurations it serves."""
    tick: int
    """The control tick to resume at."""
    mj_state: np.ndarray
    """``mj_getState(mjSTATE_INTEGRATION)``."""
    parts: dict[str, Any] = field(default_factory=dict)
    """:func:`capture` of the loop's objects, by the loop's attribute name."""
    walk_time: float = 0.0
    """Wall time (s) of the walk that made it."""


# ----------------------------------------------------------------------------------------------
# capture / restore


class _Object(dict):
    """The captured attributes of a mutable stlc object (restored into the live one)."""


class _Objects(dict):
    """A captured dict whose values are mutable stlc objects (restored key by key)."""


def _resource_types() -> tuple[type, ...]:
    from stlc.formula import Formula
    from stlc.sim.ik import CassieIK
    from stlc.sim.scene import Scene

    return (Scene, CassieIK, Formula, mujoco.MjModel, mujoco.MjData, types.ModuleType, type)


def is_object(value: Any) -> bool:
    """A mutable object of this package: captured attribute by attribute."""
    cls = type(value)
    if (not cls.__module__.startswith("stlc.") or not hasattr(value, "__dict__")
            or isinstance(value, enum.Enum)):  # fmt: skip
        return False
    params = getattr(cls, "__dataclass_params__", None)
    return not (params is not None and params.frozen)


def _left_out(value: Any, resources: tuple[type, ...]) -> bool:
    """Whether a capture leaves ``value`` out: a resource, a callable that is not an stlc
    object, an object whose class sets ``snapshot_rebuilt`` (a cache its owner rebuilds), or a
    dict of such values (the smooth MPC's solvers by kind: deep-copied, CasADi would serialise
    each NLP, 138 MB a snapshot)."""
    if isinstance(value, dict) and value:
        return all(_left_out(v, resources) for v in value.values())
    return (isinstance(value, resources) or (callable(value) and not is_object(value))
            or getattr(type(value), "snapshot_rebuilt", False))  # fmt: skip


def capture(obj: Any, seen: set[int] | None = None) -> _Object:
    """The state of ``obj``: its attributes deep-copied except those :func:`_left_out`,
    mutable stlc objects captured recursively (each object once: ``seen`` holds those already
    taken). An object with a ``snapshot_taken()`` method is told once it is captured: it drops
    the caches a restored copy rebuilds differently, so that it continues as the copy will
    (:meth:`stlc.loco.mpc_mip.Backend.snapshot_taken`)."""
    seen = set() if seen is None else seen
    seen.add(id(obj))
    resources = _resource_types()
    out = _Object()
    for name, value in vars(obj).items():
        if _left_out(value, resources):
            continue
        if is_object(value):
            if id(value) not in seen:
                out[name] = capture(value, seen)
        elif isinstance(value, dict) and value and all(map(is_object, value.values())):
            out[name] = _Objects({k: capture(v, seen) for k, v in value.items()
                                  if id(v) not in seen})  # fmt: skip
        else:
            out[name] = copy.deepcopy(value)
    taken = getattr(obj, "snapshot_taken", None)
    if callable(taken):  # it drops what a restored copy cannot have (the MIP's solver model)
        taken()
    return out


def restore(obj: Any, state: _Object) -> None:
    """Put a :func:`capture` back into ``obj``, a live object of the same configuration."""
    for name, value in state.items():
        if isinstance(value, _Object):
            restore(getattr(obj, name), value)
        elif isinstance(value, _Objects):
            live = getattr(obj, name)
            rebuilt = {}
            for key, sub in value.items():
                target = live.get(key)
                if target is None:
                    target = _build(obj, name, key)
                restore(target, sub)
                rebuilt[key] = target
            live.clear()
            live.update(rebuilt)
        else:
            setattr(obj, name, copy.deepcopy(value))


#: (class name, attribute) -> builder(owner, key) of a dict entry that a fresh object lacks.
_BUILDERS: dict[tuple[str, str], Callable[[Any, Any], Any]] = {
    ("StlMpc", "_backends"): lambda mpc, key: mpc._backend(*key),  # (spec, stance)
    ("StlMpc", "_collision_checks"): lambda mpc, legs: mpc._collision_check(legs),
}


def _build(owner: Any, name: str, key: Any) -> Any:
    builder = _BUILDERS.get((type(owner).__name__, name))
    if builder is None:
        raise DataError(f"snapshot: {type(owner).__name__}.{name}[{key!r}] does not exist in the "
                        "live object and there is no builder for it")  # fmt: skip
    return builder(owner, key)


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's integration state of ``data``."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


def set_state(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray) -> None:
    """Restore :func:`get_state`."""
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)


# ----------------------------------------------------------------------------------------------
# keys and the disk cache


@cache
def code_version() -> str:
    """A digest of what the walk depends on besides its settings: the package's sources
    (:func:`stlc.sources.code_digest`), MuJoCo's version and the compiled scene model."""
    from stlc.sim.scene import build_model
    from stlc.sources import code_digest

    h = hashlib.sha256(mujoco.__version__.encode())
    h.update(code_digest().encode())
    model = build_model()
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    h.update(buf.tobytes())
    return h.hexdigest()


def snapshot_key(config: Any) -> str:
    """Key of the walk a pushed configuration starts from: every setting but the push (and
    the episode's end), and the code version."""
    settings = {k: v for k, v in dataclasses.asdict(config).items() if k not in _NOT_IN_KEY}
    text = json.dumps(settings, sort_keys=True, default=str) + code_version()
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cache_path(directory: str | Path, config: Any) -> Path:
    """File of a configuration's snapshot in a cache directory."""
    return Path(directory) / f"{config.controller}-v{config.speed:g}-{snapshot_key(config)}.pkl"


def load(path: str | Path, key: str) -> Snapshot | None:
    """The snapshot in ``path`` if it is there, readable and of ``key`` (else None)."""
    try:
        with open(path, "rb") as f:
            snap = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
        return None
    return snap if isinstance(snap, Snapshot) and snap.key == key else None


def save(snap: Snapshot, path: str | Path) -> None:
    """Write a snapshot (to a temporary file, then renamed: never half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        pickle.dump(snap, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
