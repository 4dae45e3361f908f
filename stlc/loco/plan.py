"""What a locomotion planner returns, and the interface every planner offers.

A plan covers the rest of the current step (segment 0) and N further steps (segments 1..N),
each discretised into K knots (paper Fig. 3; T^0 is the remainder of the current step). Each
segment is expressed in its own stance-foot frame (:mod:`stlc.loco.rom`); consecutive segments
are joined by the reset map, x[j+1, 0] = reset(x[j, K]).

As a signal for the specs (:meth:`LocoPlan.y`), time is the knot index (dt = 1 in spec units):
rows j*K + k hold knot k of segment j (k = 0..K-1), and the last row holds the final state
x[N, K]; u on that row is 0 (no input after the horizon). Touchdown j (the end of segment j-1,
T^j in the paper's notation) is row j*K, whose state is the post-reset one. The ALIP baseline and
the STL-MPC return the same type; the optimiser's fields stay None for ALIP.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from stlc.errors import DataError
from stlc.loco.rom import N_INPUT, N_STATE, Y_NAMES, Stance
from stlc.loco.transcription import Knots

if TYPE_CHECKING:
    from stlc.formula import Formula

#: The state components a plan's :attr:`~LocoPlan.sensitivity` is taken with respect to: the
#: CoM's horizontal position and velocity (p_com_x, p_com_y, v_com_x, v_com_y).
SENSITIVE = (0, 1, 3, 4)


@dataclass(frozen=True)
class LocoPlan:
    """Knot states and inputs of a locomotion plan, with its step durations and stance legs."""

    x: np.ndarray
    """(S, K+1, 9) knot states per segment, in that segment's stance frame; x[j, K] is the
    state just before touchdown j+1."""
    u: np.ndarray
    """(S, K, 3) swing-foot velocities, constant over each knot interval."""
    T: np.ndarray
    """(S,) segment durations: T[0] the remaining time of the current step, then full steps."""
    stance: tuple[Stance, ...]
    """Stance leg of each segment (alternating)."""
    elapsed: float = 0.0
    """Time already spent in the current step when the plan was made (s)."""
    planner: str = ""
    status: str = "ok"
    """``"ok"`` (a closed-form planner), a solver status (``"optimal"``, ``"feasible"``, ...),
    ``"kept"`` (the shifted previous plan, better than the solve: ``StlMpc(keep=True)``) or
    ``"fallback"`` (a failed solve replaced by the shifted previous plan)."""
    message: str = ""
    rho: float | None = None
    """The optimiser's (smooth or MIP) robustness; None for ALIP."""
    rho_check: float | None = None
    """The exact monitor's robustness of :meth:`y`; None when no spec was evaluated."""
    solve_time: float | None = None
    """Wall time of the solve (s)."""
    spec: str = ""
    """Name of the spec the plan was made for (and ``rho_check`` evaluates); "" for ALIP."""
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """World position of segment 0's stance foot (m): only specs over world positions (the
    stepping stones' ``foot_x``, ``foot_y``) read it."""
    sensitivity: np.ndarray | None = None
    """(n, 4) derivative of the plan (``x``, ``u``, ``T`` flattened in that order) with respect
    to the CoM part :data:`SENSITIVE` of the state it was planned from, when the optimiser
    gives one (the smooth MPC): :meth:`moved` is the plan from a nearby state, to first
    order."""
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    """:meth:`signals` and :meth:`robustness`, computed once (a plan's arrays are never
    written after it is made; :func:`dataclasses.replace`, a copy and a pickle start a new
    memo: it holds the specs, whose monitors do not pickle)."""

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_memo": {}}

    def __post_init__(self) -> None:
        x, u, T, o = (np.asarray(a, dtype=float) for a in (self.x, self.u, self.T, self.origin))
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "origin", o)
        if o.shape != (3,):
            raise DataError(f"LocoPlan.origin must be a 3-vector, got shape {o.shape}")
        object.__setattr__(self, "stance", tuple(self.stance))
        if x.ndim != 3 or x.shape[2] != N_STATE or x.shape[1] < 2:
            raise DataError(f"LocoPlan.x must have shape (S, K+1, {N_STATE}), got {x.shape}")
        S, K = x.shape[0], x.shape[1] - 1
        if u.shape != (S, K, N_INPUT):
            raise DataError(f"LocoPlan.u must have shape {(S, K, N_INPUT)}, got {u.shape}")
        if T.shape != (S,) or not np.all(T > 0):
            raise DataError(f"LocoPlan.T must be {S} positive durations, got {T}")
        if len(self.stance) != S or any(
            b is not a.other for a, b in zip(self.stance, self.stance[1:], strict=False)
        ):
            raise DataError(f"LocoPlan.stance must alternate over {S} segments: {self.stance}")

    def moved(self, delta: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> LocoPlan:
        """The plan from the initial state moved by ``delta`` (4, in :data:`SENSITIVE`), to first
        order by :attr:`sensitivity`; the durations kept in [``lower``, ``upper``] (S,)."""
        if self.sensitivity is None:
            raise DataError("LocoPlan.moved: this plan has no sensitivity")
        d = self.sensitivity @ np.asarray(delta, dtype=float)
        nx, nu = self.x.size, self.u.size
        T = np.clip(self.T + d[nx + nu :], lower, upper)
        return replace(self, x=self.x + d[:nx].reshape(self.x.shape),
                       u=self.u + d[nx : nx + nu].reshape(self.u.shape), T=T)  # fmt: skip

    @property
    def n_segments(self) -> int:
        """S = N + 1: the current step's remainder and N full steps."""
        return self.x.shape[0]

    @property
    def knots(self) -> int:
        """K, knots per segment."""
        return self.u.shape[1]

    @property
    def ok(self) -> bool:
        """The plan comes from a successful solve (or a closed-form planner, or was kept)."""
        return self.status in ("ok", "optimal", "feasible", "kept")

    @property
    def dt(self) -> np.ndarray:
        """(S,) knot spacing of each segment, T/K (s)."""
        return self.T / self.knots

    @property
    def footholds(self) -> np.ndarray:
        """(S, 3) stance-foot position of each segment in the frame of segment 0's stance foot
        (row 0 is the origin; row j+1 adds the swing foot's touchdown position x[j, K, 6:9])."""
        steps = self.x[:-1, -1, 6:9]
        return np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])

    @property
    def grid(self) -> Knots:
        """The knot grid of the plan (the layout of :meth:`y`)."""
        return Knots(self.n_segments, self.knots)

    def times(self) -> np.ndarray:
        """(S*K + 1,) time of each row of :meth:`y` from the moment of planning (s)."""
        starts = np.concatenate([[0.0], np.cumsum(self.T)])
        t = starts[:-1, None] + np.arange(self.knots + 1)[None, :] * self.dt[:, None]
        t[:, -1] = starts[1:]  # the touchdowns
        return t.reshape(-1)[self.grid.rows]

    def y(self) -> np.ndarray:
        """(S*K + 1, 12) output signal y = [x; u] on the knot grid (columns: Y_NAMES)."""
        signals = self.signals()
        return np.stack([signals[name] for name in Y_NAMES], axis=1)

    def signals(self) -> dict[str, np.ndarray]:
        """The signals of ``specs/loco.stl`` and ``specs/stones.stl`` on the rows of :meth:`y`
        (:meth:`stlc.loco.transcription.Knots.signals`): its 12 columns (Y_NAMES), ``side``
        and ``foot_x``, ``foot_y`` (from :attr:`origin` and the planned touchdowns)."""
        signals = self._memo.get("signals")
        if signals is None:
            x, u = self.x.reshape(-1, N_STATE), self.u.reshape(-1, N_INPUT)
            signals = self._memo["signals"] = self.grid.signals(x, u, self.stance, self.origin)
        return dict(signals)

    def robustness(self, formula: Formula) -> float:
        """The exact monitor's robustness of a bound spec on :meth:`signals`."""
        memo = self._memo.setdefault("robustness", {})
        hit = memo.get(id(formula))
        if hit is None or hit[0] is not formula:
            hit = memo[id(formula)] = (formula, float(formula.robustness(self.signals())))
        return hit[1]

    def com_path(self) -> np.ndarray:
        """(S*K + 1, 3) CoM positions in segment 0's stance frame (for plots)."""
        return self._in_frame0(self.x[..., 0:3])

    def swing_path(self) -> np.ndarray:
        """(S*K + 1, 3) swing-foot positions in segment 0's stance frame (for plots)."""
        return self._in_frame0(self.x[..., 6:9])

    def _in_frame0(self, p: np.ndarray) -> np.ndarray:
        shifted = p + self.footholds[:, None, :]
        return shifted.reshape(-1, 3)[self.grid.rows]


class Planner(Protocol):
    """A locomotion planner: ALIP, the STL-MPC (either backend), ...

    ``solve`` plans from the measured ROM state ``x`` (9, in the stance-foot frame), the stance
    leg, and the time already ``elapsed`` since that leg's touchdown (seconds, not a phase: with
    free step durations a phase would be ambiguous); ``foot`` is the stance foot's world
    position (3), for planners whose specs refer to the world (stepping stones), and becomes
    the plan's ``origin``. ``reset`` forgets warm starts and any other memory before a new
    episode.
    """

    name: str

    def solve(
        self, x: np.ndarray, stance: Stance, elapsed: float, foot: np.ndarray | None = None
    ) -> LocoPlan: ...

    def reset(self) -> None: ...
