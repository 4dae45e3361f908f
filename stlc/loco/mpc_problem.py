"""What the STL-MPC hands a backend (:class:`MpcProblem`) and what it gets back (:class:`Result`).

:class:`~stlc.loco.mpc.StlMpc` builds one backend program per spec and per stance leg of
segment 0 (the stance pattern fixes the ``side`` signal and which knots the collision function
sees mirrored) and re-solves it from each measured state; a backend is any class with the
:class:`MpcBackend` interface (:mod:`stlc.loco.mpc_smooth`, :mod:`stlc.loco.mpc_mip`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from stlc.formula import Formula
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import GaitParams, Stance
from stlc.loco.transcription import Knots

#: Largest violation of the exact constraint (7) a plan may keep (m): a solve's (the smooth
#: backend re-linearises above it) and a previous plan kept by ``StlMpc(keep=True)``.
COLLISION_TOL = 1e-3

#: The kinds of :attr:`MpcProblem.sensitivity`.
SENSITIVITIES = ("free", "held")


@dataclass(frozen=True)
class MpcProblem:
    """One program of the STL-MPC (paper eq. 4-9) for a bound spec and the stance legs."""

    formula: Formula
    """The bound spec whose robustness the plan maximises."""
    legs: tuple[Stance, ...]
    """Stance leg of each segment (S = N + 1 of them, alternating)."""
    gait: GaitParams
    """The ROM and gait constants (``gait.knots`` knots per segment)."""
    T_bounds: tuple[float, float]
    """(T_min, T_max) of the full steps (eq. 8)."""
    w: float
    """Weight of the input cost (eq. 4)."""
    collision: Callable[[Any], Any] | None = None
    """g(x) of constraint (7) on a left-stance state, or None."""
    eps: float = 0.0
    """The threshold of constraint (7): g(x) >= eps."""
    collision_form: str = "linear"
    """How the smooth backend imposes (7): ``"linear"``, g linearised at the warm start and
    re-linearised at the solution while the exact g is violated; ``"exact"``, g itself in the
    NLP (see :mod:`stlc.loco.mpc_smooth`). The MIP backend always linearises."""
    k: float = 10.0
    """Sharpness of the smooth robustness (smooth backend)."""
    method: str = "lse"
    """Smooth semantics (smooth backend)."""
    options: Mapping[str, Any] = field(default_factory=dict)
    """The backend's own options."""
    on_stones: bool = False
    """Whether the specs place the footholds on stepping stones."""
    required: Formula | None = None
    """A bound spec every plan must meet: its robustness >= 0 is a constraint of the program,
    not a term of the objective (on stones, StlMpc's ``stones``: a foot off its stone is a
    fall, not a violation to trade against the keyframe's). When no plan meets it the solve
    fails (the MPC then falls back to its previous plan, shifted: measured on stones in MuJoCo,
    the least-violating plan instead walked worse; docs/sim-mpc.md). None: no such spec."""
    sensitivity: str | None = None
    """Whether each plan carries its sensitivity to the measured state (smooth backend; ~6 ms
    a solve, read only by a loop that refines late plans): None, ``"free"`` (every variable
    moves) or ``"held"`` (the current step's touchdown time held: :data:`SENSITIVITIES`)."""

    @property
    def knots(self) -> Knots:
        """The knot grid of the plan."""
        return Knots(len(self.legs), self.gait.knots)

    def check(self, plan: LocoPlan) -> float:
        """The exact monitor's robustness of the spec on a plan."""
        return plan.robustness(self.formula)


def meets_required(plan: LocoPlan, required: Formula | None) -> bool:
    """Whether a plan meets a required spec (:attr:`MpcProblem.required`) by the exact
    monitor; always when there is none."""
    return required is None or plan.robustness(required) >= 0


@dataclass
class Result:
    """What a backend's ``solve`` returns: the plan (None if the solve failed: the MPC then
    falls back) and the solver's words."""

    plan: LocoPlan | None
    message: str


class MpcBackend(Protocol):
    """A backend: built once from a :class:`MpcProblem`, then solved from each state.

    ``solve`` plans from the measured state ``x`` (stance frame), ``elapsed`` seconds into the
    current step, with segment 0's stance foot at ``origin`` (world), starting from ``guess``
    (the shifted previous plan, or ALIP's), with T^0 within ``bounds0``; ``continuing`` says the
    previous solve was this program's, earlier in the same step (its multipliers may
    warm-start this one).
    """

    def __init__(self, problem: MpcProblem) -> None: ...

    def solve(
        self,
        x: np.ndarray,
        elapsed: float,
        origin: np.ndarray,
        guess: LocoPlan,
        bounds0: tuple[float, float],
        continuing: bool,
    ) -> Result: ...
