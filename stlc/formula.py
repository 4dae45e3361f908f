"""A bound formula: a core formula together with the signals it is defined over.

This is what ``Spec.formula(...)`` returns and what users evaluate, print and hand to the
backends (``compile_mip``, ``compile_smooth``, ``plan``).
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from stlc.core import (
    Always,
    Eventually,
    Node,
    Until,
    children,
    formula_signals,
    signals_needed,
)
from stlc.errors import DataError
from stlc.monitor import CompiledPred, NumpyAlgebra, has_nan
from stlc.robustness import evaluate, horizon

#: Largest problem the ``compile`` and ``plan`` commands build: samples x formula nodes. The
#: MIP encoding takes about 1 kB per unit (measured at 1e5 samples), so this is ~1 GB.
MAX_BUILD_SIZE = 1_000_000

#: Signals as accepted by the monitor: a mapping of names to arrays (T,), or an array (T, n)
#: whose columns are the spec's signals in declaration order.
Signals = Mapping[str, Any] | np.ndarray


class Formula:
    """A bound STL formula over named signals.

    ``node`` is the core formula (:mod:`stlc.core`); ``signals`` the spec's signal names in
    declaration order (the column order of array input); ``name`` the spec it came from.
    ``str(formula)`` is spec text that parses back to an equal formula.
    """

    def __init__(self, node: Node, signals: tuple[str, ...], name: str = "main") -> None:
        self.node = node
        self.signals = tuple(signals)
        self.name = name

    # ------------------------------------------------------------------ evaluation
    def horizon(self, dt: float = 1.0) -> int:
        """Samples after t that the robustness at t depends on."""
        return horizon(self.node, _check_dt(dt))

    def horizon_time(self) -> float:
        """The horizon in the time unit of the spec's bounds (``horizon(dt) * dt`` for any
        dt the bounds are multiples of)."""
        return _time_horizon(self.node)

    def robustness_trace(self, signals: Signals, dt: float = 1.0) -> np.ndarray:
        """Robustness at every sample t = 0..T-1 (windows cut at the signal's end)."""
        dt = _check_dt(dt)
        env, length = self._signals(signals)
        return _monitor(self, env, length, 0, length - 1, dt)

    def robustness(self, signals: Signals, t: int = 0, dt: float = 1.0) -> float:
        """Robustness at sample t; the signal must cover t + horizon + 1 samples."""
        dt = _check_dt(dt)
        env, length = self._signals(signals)
        try:
            t = operator.index(t)
        except TypeError:
            raise DataError(f"t is a sample index (a whole number), got {t!r}") from None
        if not 0 <= t < length:
            raise DataError(f"time index t = {t} is outside the signal (0..{length - 1})")
        need = t + horizon(self.node, dt) + 1
        if length < need:
            raise DataError(
                f"signal too short: robustness at t = {t} of spec '{self.name}' needs "
                f"{need} samples (t + horizon + 1 = {t} + {need - t - 1} + 1), got {length}"
            )
        return float(_monitor(self, env, length, t, t, dt)[0])

    def satisfied(self, signals: Signals, t: int = 0, dt: float = 1.0) -> bool:
        """Whether robustness at t is >= 0 (the non-strict convention)."""
        return self.robustness(signals, t, dt) >= 0.0

    def _signals(self, signals: Signals) -> tuple[dict[str, np.ndarray], int]:
        """Validate and convert the input to {name: float array (T,)}."""
        used = self._used_signals
        if isinstance(signals, Mapping):
            signals_needed(self.node, signals, f"spec '{self.name}'", used)
            # Signals the formula does not read still fix the length of a constant formula.
            arrays = {k: _numbers(signals[k], f"signal '{k}'") for k in (used or set(signals))}
        else:
            arr = _numbers(signals, "the signal array")
            if arr.ndim == 1 and len(self.signals) == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[1] != len(self.signals):
                raise DataError(
                    f"signal array of shape {arr.shape} does not match the spec's "
                    f"{len(self.signals)} signal(s) ({', '.join(self.signals)}): expected "
                    f"(T, {len(self.signals)})"
                )
            arrays = {k: arr[:, i] for i, k in enumerate(self.signals)}
        shapes = {k: v.shape for k, v in arrays.items()}
        if not shapes:
            raise DataError("no signals given")
        if any(len(s) != 1 for s in shapes.values()) or len(set(shapes.values())) != 1:
            raise DataError(f"signals must be one-dimensional and of equal length, got {shapes}")
        length = next(iter(shapes.values()))[0]
        if length == 0:
            raise DataError("the signal is empty (0 samples)")
        nan = [k for k, v in arrays.items() if has_nan(v)]
        if nan:
            bad = np.flatnonzero(np.isnan(arrays[nan[0]]))
            raise DataError(f"signal '{nan[0]}' is NaN at sample {bad[0]} ({bad.size} NaN in all)")
        return arrays, length

    @functools.cached_property
    def _used_signals(self) -> set[str]:
        """The signals the formula reads (a walk over the whole tree: done once)."""
        return formula_signals(self.node)

    @functools.cached_property
    def _programs(self) -> dict[int, CompiledPred]:
        """The monitor's compiled predicates, kept from one evaluation to the next."""
        return {}

    def __getstate__(self) -> dict[str, Any]:
        # the caches above are rebuilt on use; the compiled predicates cannot be pickled
        return {k: v for k, v in self.__dict__.items() if k not in ("_programs", "_used_signals")}

    # ------------------------------------------------------------------- printing
    @property
    def text(self) -> str:
        """The formula alone, in canonical spec syntax."""
        return str(self.node)

    def __str__(self) -> str:
        sig = f"signal {', '.join(self.signals)}\n" if self.signals else ""
        return f"{sig}spec {self.name} := {self.text}\n"

    def __repr__(self) -> str:
        return f"Formula({self.name!r}: {self.text})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Formula)
            and self.node == other.node
            and self.signals == other.signals
        )

    def __hash__(self) -> int:
        return hash((self.node, self.signals))


def check_build_size(formula: Formula, samples: int) -> None:
    """A DataError, before anything is built, when ``samples`` x the formula's node count
    exceeds :data:`MAX_BUILD_SIZE` (``always[0, 1e12] p`` would need terabytes)."""
    nodes = _count_nodes(formula.node)
    if samples * nodes > MAX_BUILD_SIZE:
        raise DataError(
            f"spec '{formula.name}' over {samples:g} samples ({nodes} formula nodes) is too large "
            f"to build (more than {MAX_BUILD_SIZE:g} samples x nodes, about 1 GB); shorten its "
            "time bounds or the horizon, or use a coarser dt"
        )


def _count_nodes(node: Node) -> int:
    return 1 + sum(_count_nodes(c) for c in children(node))


def _check_dt(dt: float) -> float:
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise DataError(f"dt must be a positive number, got {dt!r}") from None
    if not np.isfinite(dt) or dt <= 0:
        raise DataError(f"dt must be a positive number, got {dt}")
    return dt


def _numbers(value: Any, what: str) -> np.ndarray:
    """``value`` as a float array, or a DataError for text, complex numbers, ragged lists."""
    try:
        arr = np.asarray(value)
    except ValueError:  # ragged nested lists
        raise DataError(f"{what} is not a rectangular array of numbers") from None
    if arr.dtype.kind == "c":
        raise DataError(f"{what} holds complex numbers; robustness is defined for real signals")
    if arr.dtype.kind not in "biuf":
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError):
            raise DataError(f"{what} holds values that are not numbers (dtype {arr.dtype}, "
                            f"e.g. {arr.flat[0]!r})") from None  # fmt: skip
    return arr.astype(float, copy=False)


def _monitor(formula: Formula, env: Mapping[str, np.ndarray], length: int, lo: int, hi: int,
             dt: float) -> np.ndarray:  # fmt: skip
    """Robustness at t = lo..hi by the exact monitor; NaN is an error, not a value."""
    with np.errstate(all="ignore"):  # overflow gives +-inf; invalid gives NaN, checked in pred
        alg = NumpyAlgebra(env, length, formula.name, formula._programs)
        return evaluate(formula.node, alg, lo, hi, dt)


def _time_horizon(node: Node) -> float:
    """:func:`stlc.robustness.horizon` in time units: the bounds are not divided by dt."""
    below = max((_time_horizon(c) for c in children(node)), default=0.0)
    if isinstance(node, Always | Eventually | Until):
        return (node.a if node.b is None else node.b) + below
    return below
