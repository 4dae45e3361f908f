"""``compile_mip``: a bound formula over cvxpy signal expressions to a mixed-integer program.

The signals and their bounds are checked here, the two passes of the encoder run
(:mod:`.expand`, :mod:`.emit` with an encoding of :mod:`.encodings`), and :func:`assemble`
turns the emitted rows into two vectorised cvxpy constraints. The package docstring
(:mod:`stlc.backends.mip`) describes the encoding.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from stlc.backends.mip.emit import Choice, Emitter, Equality, Row
from stlc.backends.mip.encodings import ENCODINGS, STRATEGIES
from stlc.backends.mip.expand import LEAF, Expansion, PredLeaf, as_samples
from stlc.backends.mip.start import assignment
from stlc.core import Node, signals_needed
from stlc.errors import DataError
from stlc.formula import Formula
from stlc.robustness import horizon

#: Bound assumed for a signal with no declared bound (|s| <= this), with a warning.
DEFAULT_SIGNAL_BOUND = 1e3


class BigMWarning(UserWarning):
    """Big-M was derived from a default signal bound, not a declared one."""


@dataclass
class MipEncoding:
    """A formula compiled to mixed-integer linear constraints (see the package docstring).

    ``rho`` is the robustness at t = 0 (a cvxpy expression; a constant +/-inf when the formula
    is trivially true or false whatever the signals, and then there are no constraints).
    Sizes count the auxiliary variables and the scalar constraint rows of the encoding (not
    the caller's signal variables; variable bounds are not rows).
    """

    rho: cp.Expression
    constraints: list[cp.Constraint]
    n_binary: int
    n_continuous: int
    n_constraints: int
    encoding: str = ENCODINGS[0]
    build_time: float = 0.0
    big_m: float = 0.0
    warnings: list[str] = field(default_factory=list)
    aux: cp.Variable | None = None
    """The auxiliary variables (entry 0 is rho), or None for a static formula."""
    binaries: cp.Variable | None = None
    """The binary variables, or None when there are none."""
    _emitter: Emitter | None = field(default=None, repr=False)
    _signals: list[str] = field(default_factory=list, repr=False)

    def start(self, signals: Mapping[str, Any]) -> MipStart:
        """A MIP start at the signal values ``signals`` (name -> (T,) array, every signal the
        formula reads): the encoding's own variables set so that its rows hold, rho the
        robustness of the encoded formula there (stlc.backends.mip.start). Hand its
        ``values``, with those of the signals' variables, to the solver. Values outside the
        ``bounds`` given to compile_mip may violate a big-M row (the solver then rejects it).
        """
        emitter = self._emitter
        if emitter is None:
            return MipStart(float(self.rho.value), {})
        if not isinstance(signals, Mapping):
            raise DataError("a MIP start needs signals as a mapping name -> values (T,)")
        T = emitter.x.T
        y = np.empty((len(self._signals), T))
        for i, name in enumerate(self._signals):
            if name not in signals:
                raise DataError(f"the MIP start has no values for signal '{name}'")
            v = np.asarray(signals[name], dtype=float)
            if v.shape != (T,):
                raise DataError(
                    f"the MIP start's signal '{name}' has shape {v.shape}, expected ({T},)"
                )
            if not np.all(np.isfinite(v)):
                raise DataError(f"the MIP start's signal '{name}' is not finite (NaN or inf)")
            y[i] = v
        aux, bins = assignment(emitter, y)
        values = {self.aux: aux}
        if self.binaries is not None:
            values[self.binaries] = bins
        return MipStart(float(aux[0]), values)

    def priorities(self) -> np.ndarray:
        """A branching priority per binary (:attr:`binaries`' order): for the binaries of a
        disjunction whose options are conditions over time windows (``eventually[a, b]
        always[0, d] ...``: where to dwell), the longest window among them, in samples, minus
        one; 0 (the solver's own order) where every option is a condition at one sample (a
        time to reach a set, a side of an obstacle). Choosing a window fixes every sample in
        it, so the solver branches on those choices first (docs/mip.md: either_or with the
        L1 cost at T = 40 took 91 nodes instead of 2387; ordering every disjunction by its
        width instead also moved reach_avoid's single-sample choices first and cost it up to
        1.8x the nodes). Empty without binaries."""
        emitter = self._emitter
        if emitter is None or self.binaries is None:
            return np.zeros(0, dtype=int)
        instances = emitter.x.instances
        first = np.full(len(instances), np.iinfo(np.int64).max)
        last = np.full(len(instances), -1)
        for i, inst in enumerate(instances):  # children before parents
            if inst.kind == LEAF:
                if isinstance(inst.data, PredLeaf):
                    first[i] = last[i] = inst.data.t
            elif inst.data:
                first[i] = first[inst.data].min()
                last[i] = last[inst.data].max()
        span = np.maximum(last - first, 0)  # samples of a condition, minus one
        out = np.zeros(emitter.n_bin, dtype=int)
        for op in emitter.ops:
            if isinstance(op, Choice):
                out[emitter.encoding.binaries(op.columns)] = span[op.kids].max()
        return out

    @property
    def static(self) -> bool:
        """Whether the robustness does not depend on the signals (+/-inf)."""
        return not self.constraints and isinstance(self.rho, cp.Constant)

    def sizes(self) -> dict[str, int]:
        return {
            "binary": self.n_binary,
            "continuous": self.n_continuous,
            "constraints": self.n_constraints,
        }


@dataclass
class MipStart:
    """A MIP start of an encoding (:meth:`MipEncoding.start`): rho there, and the values of
    the encoding's variables."""

    rho: float
    values: dict[cp.Variable, np.ndarray]


def _signal_expressions(node: Node, signals: Mapping[str, Any]) -> tuple[list[str], dict, int]:
    """The signals the formula reads as cvxpy expressions of one common shape (T,)."""
    if not isinstance(signals, Mapping):
        raise DataError("signals must map each signal name to a cvxpy expression of shape (T,)")
    used = signals_needed(node, signals, "compile_mip")
    exprs = {}
    for s in used:
        e = signals[s]
        if not isinstance(e, cp.Expression):
            e = cp.Constant(np.asarray(e, dtype=float))
        if len(e.shape) != 1:
            raise DataError(f"signal '{s}' has shape {e.shape}, expected a vector (T,)")
        exprs[s] = e
    lengths = {s: e.shape[0] for s, e in exprs.items()}
    if len(set(lengths.values())) > 1:
        raise DataError(f"signals must have one common length, got {lengths}")
    if not exprs:
        first = next(iter(signals.values()), None)  # a formula that reads no signal
        shape = getattr(first, "shape", None) if isinstance(first, cp.Expression) else None
        length = 0 if first is None else int(np.prod(shape or np.shape(first)))
    else:
        length = next(iter(lengths.values()))
    if length == 0:
        raise DataError("compile_mip needs signals of at least one sample (none given)")
    return used, exprs, length


def _signal_bounds(
    used: list[str], exprs: dict, length: int, bounds: Mapping[str, Any] | None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(lo, hi) arrays (n_signals, T): declared bounds, else a constant signal's own values,
    else the default bound (reported)."""
    bounds = dict(bounds or {})
    lo = np.empty((len(used), length))
    hi = np.empty((len(used), length))
    defaulted = []
    for i, s in enumerate(used):
        e = exprs[s]
        if s in bounds:
            try:
                b_lo, b_hi = bounds[s]
            except (TypeError, ValueError):
                raise DataError(
                    f"bounds['{s}'] must be a pair (lo, hi), got {bounds[s]!r}"
                ) from None
            lo[i] = as_samples(b_lo, length, f"lower bound of '{s}'")
            hi[i] = as_samples(b_hi, length, f"upper bound of '{s}'")
            if np.any(lo[i] > hi[i]):
                raise DataError(f"bounds['{s}']: lower bound above upper bound")
        elif not e.variables() and not e.parameters():
            lo[i] = hi[i] = np.asarray(e.value, dtype=float).reshape(length)
        else:
            lo[i], hi[i] = -DEFAULT_SIGNAL_BOUND, DEFAULT_SIGNAL_BOUND
            defaulted.append(s)
    return lo, hi, defaulted


def compile_mip(
    formula: Formula | Node,
    signals: Mapping[str, Any],
    dt: float = 1.0,
    encoding: str = ENCODINGS[0],
    big_m: float | None = None,
    bounds: Mapping[str, tuple[Any, Any]] | None = None,
    linearize_at: Mapping[str, Any] | None = None,
) -> MipEncoding:
    """Compile ``formula`` over ``signals`` (name -> cvxpy expression (T,)) to a MIP.

    ``encoding`` is ``"standard"`` or ``"reduced"`` (module docstring); ``big_m`` overrides the
    interval-derived M of every row; ``bounds`` maps signal names to (lo, hi) (scalars or (T,)
    arrays) for big-M; ``linearize_at`` maps signal names to values (T,) at which nonlinear
    predicates are linearised (without it they raise :class:`NonlinearPredicateError`).
    Maximise ``enc.rho`` subject to ``enc.constraints`` to get the robustness at t = 0.
    """
    start = time.perf_counter()
    node = formula.node if isinstance(formula, Formula) else formula
    if encoding not in ENCODINGS:
        raise DataError(f"unknown encoding {encoding!r}; choose one of {', '.join(ENCODINGS)}")
    if big_m is not None and not (math.isfinite(big_m) and big_m >= 0):
        raise DataError(f"big_m must be a finite number >= 0, got {big_m}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise DataError(f"dt must be a positive number, got {dt}")
    used, exprs, length = _signal_expressions(node, signals)
    unknown = sorted(set(bounds or {}) - set(signals))
    if unknown:
        raise DataError(f"bounds for unknown signal(s) {', '.join(map(repr, unknown))}; the "
                        f"signals are {', '.join(map(repr, signals))}")  # fmt: skip
    need = horizon(node, dt) + 1
    if length < need:
        raise DataError(
            f"signals of {length} samples are too short: the robustness at t = 0 needs "
            f"{need} (the spec's horizon + 1)"
        )
    lo, hi, defaulted = _signal_bounds(used, exprs, length, bounds)
    expansion = Expansion(node, used, length, dt, lo, hi, linearize_at)
    notes = []
    if defaulted and big_m is None:
        notes.append(
            f"no bounds for signal(s) {', '.join(defaulted)}: big-M assumes |s| <= "
            f"{DEFAULT_SIGNAL_BOUND:g}; declare bounds={{name: (lo, hi)}} (values outside "
            "the bounds silently cut solutions)"
        )
        warnings.warn(notes[-1], BigMWarning, stacklevel=2)
    root = expansion.expand(expansion.root, 0, 1, 0)
    if type(root) is float:
        build_time = time.perf_counter() - start
        return MipEncoding(cp.Constant(root), [], 0, 0, 0, encoding, build_time, 0.0, notes)
    emitter = Emitter(expansion, STRATEGIES[encoding](), big_m)
    emitter.emit(root)
    constraints, aux, bins = assemble(emitter, used, exprs, length)
    return MipEncoding(
        rho=aux[0],
        constraints=constraints,
        n_binary=emitter.n_bin,
        n_continuous=len(emitter.aux_lb),
        n_constraints=len(emitter.rows) + len(emitter.eqs),
        encoding=encoding,
        build_time=time.perf_counter() - start,
        big_m=emitter.max_m,
        warnings=notes,
        aux=aux,
        binaries=bins,
        _emitter=emitter,
        _signals=used,
    )


def assemble(
    emitter: Emitter, used: list[str], exprs: dict, length: int
) -> tuple[list[cp.Constraint], cp.Variable, cp.Variable | None]:
    """The emitted rows as two vectorised cvxpy constraints (inequalities, equalities), the
    auxiliary variables (column 0: rho) and the binaries (None if there are none)."""
    n_aux, n_bin = len(emitter.aux_lb), emitter.n_bin
    bounds = [np.array(emitter.aux_lb), np.array(emitter.aux_ub)]
    aux = cp.Variable(n_aux, name="mip_aux", bounds=bounds)
    bins = cp.Variable(n_bin, boolean=True, name="mip_bin") if n_bin else None
    width = {"a": n_aux, "b": n_bin, "y": len(used) * length}

    def matrices(rows: list[Row] | list[Equality]) -> tuple[dict[str, sp.csr_matrix], np.ndarray]:
        blocks: dict[str, tuple[list, list, list]] = {k: ([], [], []) for k in width}
        rhs = np.empty(len(rows))
        for r, row in enumerate(rows):
            parts = {"a": row.aux, "b": row.bins}
            if isinstance(row, Row):
                parts["y"] = row.ys
            for name, terms in parts.items():
                rr, cc, vv = blocks[name]
                for c, v in terms:
                    rr.append(r)
                    cc.append(c)
                    vv.append(v)
            rhs[r] = row.rhs
        n = len(rows)
        mats = {
            k: sp.csr_matrix((v[2], (v[0], v[1])), shape=(n, width[k]))
            for k, v in blocks.items()
            if v[0]
        }
        return mats, rhs

    def lhs(mats: dict[str, sp.csr_matrix]) -> Any:
        out = mats["a"] @ aux if "a" in mats else 0
        if "b" in mats:
            out = out + mats["b"] @ bins
        if "y" in mats:
            y = cp.hstack([exprs[s] for s in used])
            out = out + mats["y"] @ y
        return out

    constraints = []
    if emitter.rows:
        mats, rhs = matrices(emitter.rows)
        constraints.append(lhs(mats) <= rhs)
    if emitter.eqs:
        mats, rhs = matrices(emitter.eqs)
        constraints.append(lhs(mats) == rhs)
    return constraints, aux, bins
