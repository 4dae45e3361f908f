"""The STL-MPC's transcription on the knot grid, written once for numpy, CasADi and cvxpy.

A plan of S segments of K knots (the layout of :mod:`stlc.loco.plan`) is held as a matrix of
knot states with one row per knot -- knot k = 0..K of segment j is row :meth:`Knots.index`
``(j, k) = j (K + 1) + k`` -- and a matrix of inputs, row :meth:`Knots.input_index` ``(j, k) =
j K + k`` (k < K). The same functions serve a :class:`~stlc.loco.plan.LocoPlan`'s numpy arrays
(for the exact monitor), the smooth backend's CasADi symbols (its knot-per-column matrices
transposed) and the MIP backend's cvxpy variables:

- :meth:`Knots.signals`: the signals of the specs on the S K + 1 rows of the knot grid;
- :meth:`Knots.swing_height`: the swing-foot height the MPC pins knots 1..K of every segment to
  (``swing_height * swing_profile(phase)``, the ALIP baseline's profile);
- :meth:`Knots.collision_knots`: the knots where the collision constraint (7) holds, and which
  of them the collision function (written for left stance) sees mirrored;
- :class:`CollisionLinearisation`: the collision function's values and Jacobians at those
  knots of a plan, for the backends that linearise constraint (7).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from stlc.loco._array import is_casadi
from stlc.loco.rom import N_STATE, Y_NAMES, GaitParams, Stance, swing_profile


@dataclass(frozen=True)
class Knots:
    """The knot grid of S segments (the current step's remainder and N full steps) of K knots.

    As a signal for the specs, time is the knot index: rows j K + k hold knot k < K of segment
    j and the last row the final state (knot K of segment S - 1); row j K is the state just
    after touchdown j. The inputs of the last row are 0 (nothing is applied after the horizon).
    """

    S: int
    K: int

    @property
    def n_knots(self) -> int:
        """S (K + 1): every segment's knots 0..K (knot K of segment j precedes the reset into
        knot 0 of segment j + 1)."""
        return self.S * (self.K + 1)

    def index(self, j: Any, k: Any) -> Any:
        """Row of knot k of segment j in the knot-state matrix (numbers or arrays)."""
        return j * (self.K + 1) + k

    def input_index(self, j: Any, k: Any) -> Any:
        """Row of the input of interval k (< K) of segment j in the input matrix."""
        return j * self.K + k

    @cached_property
    def rows(self) -> np.ndarray:
        """(S K + 1,) the knot-state row of each signal row."""
        S, K = self.S, self.K
        knots = self.index(np.repeat(np.arange(S), K), np.tile(np.arange(K), S))
        return np.append(knots, self.index(S - 1, K))

    @cached_property
    def segment(self) -> np.ndarray:
        """(S K + 1,) the segment of each signal row (the last row: segment S - 1)."""
        return np.append(np.repeat(np.arange(self.S), self.K), self.S - 1)

    @property
    def pinned(self) -> range:
        """The knots of each segment whose swing height is pinned: 1..K (knot 0 is the
        measured state or the reset of the previous touchdown)."""
        return range(1, self.K + 1)

    def signals(self, x: Any, u: Any, legs: Sequence[Stance], origin: Any) -> dict[str, Any]:
        """The signals of ``specs/loco.stl`` and ``specs/stones.stl`` on the signal rows.

        ``x`` is the (S (K + 1), 9) knot-state matrix, ``u`` the (S K, 3) input matrix (numpy,
        CasADi or cvxpy), ``legs`` the stance leg of each segment, ``origin`` the world position
        of segment 0's stance foot (at least its x, y). Signals: the 12 columns of y = [x; u]
        (Y_NAMES), ``side`` (the stance sign of each row's segment) and ``foot_x``, ``foot_y``
        (each row's stance foot in the world: the origin plus the touchdown steps before it).
        """
        ops = _Ops(x)
        out = {name: ops.column(x, self.rows, i) for i, name in enumerate(Y_NAMES[:N_STATE])}
        inputs = np.arange(self.S * self.K)
        for i, name in enumerate(Y_NAMES[N_STATE:]):
            out[name] = ops.concat([ops.column(u, inputs, i), 0.0])
        out["side"] = np.array([legs[j].sign for j in self.segment], dtype=float)
        for c, name in enumerate(("foot_x", "foot_y")):
            feet, steps = [origin[c]], None  # each segment's stance foot; the steps so far
            for j in range(self.S - 1):
                step = x[self.index(j, self.K), 6 + c]  # the swing foot at touchdown j + 1
                steps = step if steps is None else steps + step
                feet.append(origin[c] + steps)
            out[name] = ops.concat([feet[j] for j in self.segment])
        return out

    def swing_height(self, j: int, k: Any, elapsed: Any, T0: Any, gait: GaitParams) -> Any:
        """The pinned swing-foot height of knot ``k`` (in :attr:`pinned`; a number or an array)
        of segment ``j``: ``swing_height * swing_profile(phase)``, the phase over the whole
        current step for segment 0 (it began ``elapsed`` ago and lasts ``T0`` more)."""
        K = self.K
        phase = (elapsed + k * T0 / K) / (elapsed + T0) if j == 0 else k / K
        return gait.swing_height * swing_profile(phase)

    def collision_knots(self, legs: Sequence[Stance]) -> list[tuple[int, int, bool]]:
        """(j, k, mirrored) of every knot constraint (7) holds at: all but the measured state,
        mirrored in the right-stance segments (the collision function is written for a left
        stance leg; :func:`stlc.loco.rom.mirror` turns a right-stance state into one)."""
        return [
            (j, k, legs[j] is Stance.RIGHT)
            for j in range(self.S)
            for k in range(1 if j == 0 else 0, self.K + 1)
        ]


class CollisionLinearisation:
    """g(x) of constraint (7) and its Jacobian at every constrained knot of a plan (the
    collision function is written for a left stance leg: right-stance knots are mirrored, and
    their Jacobians are taken with respect to the unmirrored state), so that
    ``g(xbar) + J (x - xbar) >= eps`` linearises (7) at a plan ``xbar``.

    A collision function with a numpy ``linearise(states) -> (values, Jacobians)`` (the
    collision MLPs, :class:`stlc.loco.collision.CollisionModel`) is evaluated by it; any other
    through one mapped CasADi function of g and its Jacobian. Measured on the MLPs at the 31
    knots of N = 2: numpy 1.1 ms a call, CasADi's virtual machine 15 ms."""

    def __init__(self, collision: Any, knots: Knots, legs: Sequence[Stance]) -> None:
        import casadi as ca

        from stlc.loco.rom import mirror

        self.at = knots.collision_knots(legs)
        flip = np.asarray(mirror(np.eye(N_STATE)), dtype=float)
        self._M = np.stack([flip if m else np.eye(N_STATE) for _, _, m in self.at])
        self._numpy = getattr(collision, "linearise", None)
        xs = ca.SX.sym("x", N_STATE)
        gx = ca.vec(collision(xs))
        self.n_g = int(gx.numel())
        if self._numpy is None:
            self._f = ca.Function("g", [xs], [gx, ca.jacobian(gx, xs)]).map(len(self.at))

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For knot states ``x`` (S, K+1, 9): (values (n, n_g), Jacobians (n, n_g, 9), the
        knot states (n, 9)) at the n constrained knots."""
        xbar = np.stack([x[j, k] for j, k, _ in self.at])
        seen = np.einsum("nij,nj->ni", self._M, xbar)
        if self._numpy is not None:
            values, jac = self._numpy(seen)
        else:
            values, jac = (np.asarray(v, dtype=float) for v in self._f(seen.T))
            values = values.reshape(self.n_g, -1, order="F").T
            jac = jac.reshape(self.n_g, N_STATE, -1, order="F").transpose(2, 0, 1)
        return values, np.einsum("nij,njk->nik", jac, self._M), xbar


class _Ops:
    """Column selection and concatenation for the matrices' library (numpy, CasADi, cvxpy)."""

    def __init__(self, like: Any) -> None:
        self.casadi = is_casadi(like)
        self.cvxpy = type(like).__module__.startswith("cvxpy")

    def column(self, m: Any, rows: np.ndarray, i: int) -> Any:
        """Entries ``rows`` of column i (a vector)."""
        return m[rows.tolist() if self.casadi else rows, i]

    def concat(self, parts: list[Any]) -> Any:
        """Scalars and vectors joined into one vector."""
        if self.casadi:
            import casadi as ca

            return ca.vertcat(*parts)
        if self.cvxpy:
            import cvxpy as cp

            return cp.hstack(parts)
        return np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)) for p in parts])
