"""The MIP STL-MPC backend: eq. 4-9 as a mixed-integer linear program (cvxpy, SCIP).

The dynamics (5) are bilinear in (T, x), so each MILP fixes the step durations and its knots
follow ``x+ = A(T^j) x + B(T^j) u`` (:func:`stlc.loco.rom.discrete_matrices`; A, B and segment
0's pinned swing heights are the only data that depend on T, and they are Parameters). Which
durations, the option ``timing`` says:

- ``"fixed"`` (the default): T^1..T^N = T_nom; T^0 (the remainder of the current step) is the
  warm start's (the shifted previous plan's timing, or ALIP's T_nom - elapsed) and that value
  moved by each of ``T0_offsets`` (``STONE_T0_OFFSETS`` on stepping stones), clipped into the
  bounds of T^0; each candidate is solved and the plan with the best exact objective
  (rho_check - cost) kept.
- ``"search"``: step timing. The warm start's durations T^0..T^N (clipped into eq. 8) are
  solved first, as above; unless the incumbent's rho_check already reaches ``timing_stop``
  (default 0: the spec is met, so only a plan that does not satisfy it searches), a coordinate
  search follows: each step's duration in turn is moved by each of ``T_offsets`` (default
  +/-0.05 s) from the best timing so far. Every candidate is linearised at the warm start (so
  that the program is re-used: only the dynamics' Parameters change) with the warm start
  retimed (:func:`stlc.loco.warm_start.retime`) as its MIP start, and it must beat the incumbent:
  the objective rho - cost >= the incumbent's exact objective is a constraint (a Parameter),
  so a candidate that cannot is infeasible (pruned). The incumbent (best exact objective,
  starting from the warm start's) wins; the plan's T is its timing and its message says which
  candidate it was. Across re-solves the warm start carries the chosen timing, so the search
  moves the durations step by step. docs/locomotion-mpc.md measures both timings.

Robustness is exact (``stlc.compile_mip``, big-M from the signal bounds below, which are also
imposed on the variables so that M is valid), but the predicates that are not linear in the
signals -- sigma, zeta (products of CoM position and velocity), the reach (a square) and the
inner-side branch (side * p_com_y, linear because side is data) -- are linearised at the warm
start's signals, as is the collision function (its Jacobian) when given. The input cost
is w * (sum |u| + sum |u_{k+1} - u_k| of the swing foot's horizontal velocity within each
step): an L1 norm keeps the program a MILP (the paper's squared norm would make it a MIQP),
but sum |u| alone is the same for every monotone swing path and the LP's vertex put the whole
swing into the last knot (6 m/s; the foot then sprinted at touchdown in MuJoCo and the robot
fell within 0.22 s); the difference term picks the uniform speed the smooth backend's squared
norm gives. ``rho`` of the plan is the MILP's (linearised) robustness; ``rho_check`` the
exact monitor's.

**Re-solves.** The MILP is built once per backend (spec and stance legs) as a cvxpy problem
with Parameters (:class:`Program`): the measured state, the trust region, each segment's
dynamics and segment 0's swing heights (functions of the durations and the time elapsed), the
objective's floor (the search's), the linearised collision constraint, and the nonlinear
predicates' tangents (each such predicate becomes a predicate over a new signal,
:func:`linear_predicates`). A re-solve sets the values, so cvxpy only
re-applies them to its cached canonical form; the warm start goes to the solver as a MIP start
(its encoding values from :meth:`stlc.backends.mip.MipEncoding.start`). A new program is built
when the data leave the box the big-Ms were derived from (:meth:`Program.holds`).

Options (``StlMpc(options=...)``): ``timing`` (above), ``T0_offsets`` (default
``T0_OFFSETS``, the fixed timing's), ``T_offsets``, ``timing_stop`` (the search's), ``encoding``
(``"standard"``/``"reduced"``), ``time_limit`` (s, per MILP), ``solver`` (default
``stlc.synth.mip.AUTO["l1"]``, SCIP: measured in docs/locomotion-mpc.md), ``solver_options``
(default :data:`SCIP_OPTIONS` for SCIP; given, they replace it), ``trust``, ``relinearise``
(default :data:`RELINEARISE`, on stones :data:`STONE_RELINEARISE`: after the timing
candidates, while the best plan violates the spec, it is solved again with the nonlinear
predicates and the collision rows linearised at that plan instead of the warm start, up to
that many times; 0: never).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import cvxpy as cp
import numpy as np

from stlc.backends.linearize import linearize
from stlc.backends.mip import compile_mip
from stlc.core import Expr, Node, Num, Pred, Signal, affine_form, formula_signals, signals_of
from stlc.errors import DataError
from stlc.loco.mpc_problem import MpcProblem, Result, meets_required
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import N_INPUT, N_STATE, Y_NAMES, discrete_matrices, mirror, reset
from stlc.loco.transcription import CollisionLinearisation
from stlc.loco.warm_start import retime
from stlc.synth.mip import AUTO
from stlc.synth.mip_solvers import SOLVERS, KeptModel, assign, run

#: Offsets (s) of the T^0 candidates around the warm start's T^0; () solves one MILP.
#: Measured (docs/locomotion-mpc.md): the nominal timing alone for push recovery; on stepping
#: stones, whose footholds dictate the step lengths, it misses stones that three candidates
#: reach, so STONE_T0_OFFSETS is the default when the MPC has stones.
T0_OFFSETS: tuple[float, ...] = ()
STONE_T0_OFFSETS: tuple[float, ...] = (-0.1, 0.1)

#: Bounds of the knot states and inputs (imposed, and the source of big-M): far outside
#: anything a plan within the legs' reach needs.
STATE_BOUNDS = np.array([1.5, 1.5, 2.0, 5.0, 5.0, 1.0, 2.0, 2.0, 1.0])
INPUT_BOUND = 20.0

#: Trust region of the linearisation (m, m/s): each knot's CoM position and velocity stay
#: within this of the warm start's (None: no trust region).
TRUST: tuple[float, float] | None = (0.05, 0.25)

#: Widening of the tangents' ranges (a fraction of their width at the build) for big-M: the
#: program is re-used while the tangents at later warm starts stay within.
LIN_PAD = 1.0

#: The timing of the MILPs (option ``timing``): "fixed" (T^1..T^N = T_nom, T^0 the warm
#: start's and ``T0_offsets`` around it) or "search" (module docstring).
TIMINGS = ("fixed", "search")
TIMING = "fixed"
#: The search's moves of one step's duration (s), and the incumbent's rho_check at which it
#: stops (None: it tries every candidate). Measured on pushes of the ROM grid that ALIP
#: recovers and the fixed timing does not (docs/locomotion-mpc.md): stopping at 0 (searching
#: only while the spec is violated) recovered more of them than at 0.5 or never stopping, at
#: fewer MILPs.
T_OFFSETS: tuple[float, ...] = (-0.05, 0.05)
TIMING_STOP: float | None = 0.0

#: The objective's floor when none is imposed (a finite number: a Parameter's value).
FREE = 1e6

_OPTIONS = ("T0_offsets", "timing", "T_offsets", "timing_stop", "encoding", "time_limit",
            "solver", "solver_options", "trust", "relinearise")  # fmt: skip

#: Sequential linear programming passes after the timing candidates (option ``relinearise``):
#: while the best plan still violates the spec, its timing is solved again with the
#: predicates linearised at that plan instead of the warm start (module docstring). Measured
#: on the ROM grid (docs/locomotion-mpc.md). On stepping stones none: the seeded stones walk
#: (seed 0) kept every foothold on its stone without passes (min margin 0.08) and put one off
#: with two (-0.36; with one its last keyframe left the region).
RELINEARISE = 2
STONE_RELINEARISE = 0

#: SCIP's settings for the MPC's re-solves (``solver_options`` replaces them): SCIP's
#: easy-instance emphasis and no primal heuristics, as the MIP start (completed by an LP,
#: ``stlc.synth.mip_solvers``) is the incumbent. Measured on 80 MILPs captured from the ROM
#: push episodes of bench/mpc_timing.py (N = 2): 106 ms median CPU a MILP against 156 ms with
#: SCIP's defaults (201 ms before the start was completed), the same optima
#: (docs/locomotion-mpc.md).
SCIP_OPTIONS: dict[str, Any] = {"emphasis": "easycip", "heuristics": "off"}


def _offsets(value: Any) -> tuple[float, ...]:
    """The option T_offsets, checked: nonzero finite durations (s)."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        out = ()
    if not out or not all(np.isfinite(v) and v != 0 for v in out):
        raise DataError("option T_offsets of the MIP MPC must be nonzero finite durations (s), "
                        f"got {value!r}")  # fmt: skip
    return out


class Backend:
    """The MILPs for one spec and one stance leg of segment 0 (see the module docstring)."""

    def __init__(self, problem: MpcProblem) -> None:
        options = problem.options
        unknown = sorted(set(options) - set(_OPTIONS))
        if unknown:
            raise DataError(
                f"unknown option(s) {', '.join(unknown)} for the MIP MPC; valid: "
                f"{', '.join(_OPTIONS)}"
            )
        self.problem = problem
        self.gait, self.knots, self.legs = problem.gait, problem.knots, problem.legs
        self.K, self.S = self.knots.K, self.knots.S
        default = STONE_T0_OFFSETS if problem.on_stones else T0_OFFSETS
        self.offsets = tuple(options.get("T0_offsets", default))
        timing = options.get("timing", TIMING)
        if timing not in TIMINGS:
            raise DataError(f"option timing of the MIP MPC must be one of {', '.join(TIMINGS)}, "
                            f"got {timing!r}")  # fmt: skip
        self.search = timing == "search"
        self.T_offsets = _offsets(options.get("T_offsets", T_OFFSETS))
        stop = options.get("timing_stop", TIMING_STOP)
        if not (stop is None or (isinstance(stop, int | float) and not np.isnan(stop))):
            raise DataError(f"option timing_stop of the MIP MPC must be a robustness or None, "
                            f"got {stop!r}")  # fmt: skip
        self.stop_at = None if stop is None else float(stop)
        self.encoding = options.get("encoding", "standard")
        self.time_limit = options.get("time_limit")
        self.solver = str(options.get("solver", AUTO["l1"][0])).upper()
        if self.solver not in SOLVERS:
            raise DataError(f"unknown MIP solver {self.solver!r} for the MIP MPC; choose one of "
                            f"{', '.join(SOLVERS)}")  # fmt: skip
        default = SCIP_OPTIONS if self.solver == "SCIP" else {}
        self.solver_options = dict(options.get("solver_options", default))
        self.trust = options.get("trust", TRUST)
        passes = options.get("relinearise",
                             STONE_RELINEARISE if problem.on_stones else RELINEARISE)
        if isinstance(passes, bool) or not isinstance(passes, int) or passes < 0:
            raise DataError(f"option relinearise of the MIP MPC must be a whole number >= 0, "
                            f"got {passes!r}")  # fmt: skip
        self.passes = passes
        self.T_full = float(np.clip(problem.gait.T_nom, *problem.T_bounds))
        self.R = reset(np.eye(N_STATE)).T  # reset(x) = R x
        self.linear, self.lins = linear_predicates(problem.formula.node)
        self.required = None if problem.required is None else problem.required.node
        if self.required is not None and linear_predicates(self.required)[1]:
            raise DataError(f"the MIP MPC's required spec '{problem.required.name}' must be "
                            "affine in the signals")  # fmt: skip
        self.program: Program | None = None
        #: the data the program was built from (a snapshot leaves the program out and keeps
        #: this: the restored backend rebuilds the same program)
        self.built_from: tuple | None = None
        self.builds = 0
        #: Seconds of the last solve's MILPs: building the program (0 when it was re-used),
        #: the parameters' values (the check that the program holds the data, the tangents,
        #: dynamics, collision rows and the MIP start), cvxpy's application of them
        #: (get_problem_data, "compile"), the solver (with the kept model's update,
        #: :class:`stlc.synth.mip_solvers.KeptModel`); and their number ("milps").
        self.timings: dict[str, float] = {}

    def snapshot_taken(self) -> None:
        """A snapshot was taken (:func:`stlc.sim.snapshot.capture`): the SCIP model kept in the
        program goes, so that this backend's next solve builds it afresh as a restored copy's
        does (a kept model may return another of equally optimal solutions), and an episode
        resumed from the snapshot is the walked-in one bit for bit."""
        if self.program is not None:
            self.program.kept = KeptModel()

    def solve(
        self,
        x: np.ndarray,
        elapsed: float,
        origin: np.ndarray,
        guess: LocoPlan,
        bounds0: tuple[float, float],
        continuing: bool,
    ) -> Result:
        """Solve the MILPs of the timing candidates; keep the best plan by exact objective."""
        t0 = time.perf_counter()
        if self.program is None and self.built_from is not None:  # restored from a snapshot
            self.program = Program(self, *self.built_from)
        t1 = time.perf_counter()
        data = _Data(x, elapsed, origin, guess, guess.signals())
        ref = guess.x.reshape(self.knots.n_knots, N_STATE)
        fits = self.program is not None and self.program.holds(x, ref, origin, data.at)
        t2 = time.perf_counter()
        if not fits:
            self.program = Program(self, x, ref, origin, data.at)
            self.built_from = copy.deepcopy((x, ref, origin, data.at))
            self.builds += 1
        self.timings = {"build": t1 - t0 + time.perf_counter() - t2, "parameters": t2 - t1}
        kept, kept_rho = self._scored(guess)
        if not self._collision_free(guess) or not meets_required(guess, self.problem.required):
            kept = -np.inf
        search = _Search(self._scored, kept, kept_rho)
        if self.search:
            self._search(search, data, bounds0)
        else:
            base = float(np.clip(guess.T[0], *bounds0))
            for T0 in sorted({base, *(float(np.clip(base + d, *bounds0)) for d in self.offsets)}):
                T = np.array([T0] + [self.T_full] * (self.S - 1))
                search.add(*self._candidate(data, T))
        self._relinearise(search, x, elapsed, origin, kept)
        message = "; ".join(search.messages)
        if search.plan is None:
            return Result(None, message)
        plan = search.plan
        if kept > search.score:
            # the linearised step made the exact objective worse: keep the start (the test of
            # a sequential linear programming step)
            message += "; kept the warm start (the MILP step did not improve rho_check - cost)"
            plan = dataclasses.replace(guess, status="optimal", rho=None)
        elif self.search:
            message += f"; timing T = {_durations(plan.T)} ({search.summary()})"
        return Result(dataclasses.replace(plan, message=message), message)

    def _search(self, search: _Search, data: _Data, bounds0: tuple[float, float]) -> None:
        """The timing search (module docstring): the warm start's durations (as the fixed
        timing: no bound), then, until the incumbent reaches ``timing_stop``, a coordinate
        search (each step's duration in turn moved by each of ``T_offsets`` from the best
        timing so far), each candidate linearised at the warm start, started from it retimed
        (:func:`stlc.loco.warm_start.retime`) and bounded by the incumbent's exact objective."""
        lo = np.array([bounds0[0], *[self.problem.T_bounds[0]] * (self.S - 1)])
        hi = np.array([bounds0[1], *[self.problem.T_bounds[1]] * (self.S - 1)])
        guess = data.guess
        T = np.clip(guess.T, lo, hi)
        start = guess if np.array_equal(T, guess.T) else retime(guess, data.x, T, self.gait)
        search.add(*self._candidate(data, T, start=start))
        centre, seen = T, [T]
        for j in range(self.S):
            if search.stop(self.stop_at):
                break
            for d in self.T_offsets:
                T = centre.copy()
                T[j] = np.clip(T[j] + d, lo[j], hi[j])
                if any(np.allclose(T, t, rtol=0, atol=1e-9) for t in seen):
                    continue
                seen.append(T)
                floor = search.bound()
                plan, message = self._candidate(data, T, floor, retime(guess, data.x, T,
                                                                       self.gait))  # fmt: skip
                if search.add(plan, message, pruned=floor is not None and plan is None):
                    centre = T

    def _relinearise(self, search: _Search, x: np.ndarray, elapsed: float, origin: np.ndarray,
                     kept: float) -> None:  # fmt: skip
        """Up to ``relinearise`` passes of sequential linear programming: while the incumbent
        (better than the warm start) violates the spec, its timing solved again linearised
        at the incumbent, which is its MIP start (and, in a search, its objective the floor);
        a pass that does not improve the exact objective, or whose linearisation leaves the
        program's big-M box, ends them."""
        for _ in range(self.passes):
            base = search.plan
            if base is None or search.rho > 0 or kept > search.score:
                return
            data = _Data(x, elapsed, origin, base, base.signals())
            ref = base.x.reshape(self.knots.n_knots, N_STATE)
            assert self.program is not None
            if not self.program.holds(x, ref, origin, data.at):
                search.messages.append("relinearised: outside the program's box")
                return
            floor = search.bound() if self.search else None
            plan, message = self._candidate(data, base.T, floor, start=base)
            pruned = floor is not None and plan is None
            if not search.add(plan, f"relinearised {message}", pruned=pruned):
                return

    def _candidate(self, data: _Data, T: np.ndarray, floor: float | None = None,
                   start: LocoPlan | None = None) -> tuple[LocoPlan | None, str]:  # fmt: skip
        """The MILP of one timing ``T`` linearised at the warm start (within its trust region;
        without it if that is infeasible, unless a ``floor`` on the objective is imposed: then
        infeasible means the candidate cannot beat the incumbent), MIP start ``start``
        (default the warm start)."""
        messages = []
        for trust in dict.fromkeys((self.trust, None if floor is None else self.trust)):
            plan, message = self._milp(data, T, trust, floor,
                                       data.guess if start is None else start)  # fmt: skip
            note = "" if trust else " (no trust region)"
            label = _durations(T) if self.search else f"T0 = {T[0]:.3f}"
            messages.append(f"{label}{note}: {message}")
            if plan is not None:
                break
        return plan, "; ".join(messages)

    def _scored(self, plan: LocoPlan) -> tuple[float, float]:
        """(the exact objective: rho_check - the input cost, rho_check) of a plan."""
        u = plan.u.reshape(-1, N_INPUT)
        rho = self.problem.check(plan)
        return rho - self._cost(u, lambda e: float(np.abs(e).sum())), rho

    def _cost(self, U: Any, abs_sum: Callable[[Any], Any]) -> Any:
        """The input cost (module docstring) of the (S K, 3) inputs, numpy or cvxpy, with
        ``abs_sum`` the sum of absolute values of that kind."""
        K, S = self.K, self.S
        step = np.eye(K - 1, K, 1) - np.eye(K - 1, K)  # u_{k+1} - u_k within a step
        diff = np.kron(np.eye(S), step)
        return self.problem.w * (abs_sum(U) + abs_sum(diff @ U[:, :2]))

    def _milp(self, data: _Data, T: np.ndarray, trust: tuple[float, float] | None,
              floor: float | None, mip_start: LocoPlan) -> tuple[LocoPlan | None, str]:  # fmt: skip
        """One MILP of the solve's program (:meth:`solve` built or checked it)."""
        program = self.program
        assert program is not None
        ref = data.guess.x.reshape(self.knots.n_knots, N_STATE)
        tic = time.perf_counter()
        program.set(data.x, ref, data.origin, data.at, data.elapsed, T, trust, floor)
        start = program.start(mip_start)
        parameters = time.perf_counter() - tic
        out = run(program.problem, self.solver, self.time_limit,
                  solver_options=self.solver_options, start=start, keep=program.kept)  # fmt: skip
        for key, value in (("parameters", parameters), ("compile", out.compile_time),
                           ("solve", out.solve_time), ("milps", 1)):  # fmt: skip
            self.timings[key] = self.timings.get(key, 0.0) + value
        message = f"{out.message} ({program.enc.n_binary} binaries)"
        X, U = program.X, program.U
        if out.status not in ("optimal", "feasible") or X.value is None:
            return None, message
        S, K = self.S, self.K
        plan = LocoPlan(
            x=np.asarray(X.value).reshape(S, K + 1, N_STATE),
            u=np.asarray(U.value).reshape(S, K, N_INPUT),
            T=np.array(T, dtype=float),
            stance=self.legs,
            status=out.status,
            message=message,
            rho=float(program.enc.rho.value),
            origin=data.origin,
        )
        return plan, message

    def _collision_free(self, plan: LocoPlan) -> bool:
        """Whether a plan satisfies the collision constraint (7) (trivially without one)."""
        collision = self.problem.collision
        if collision is None:
            return True
        return bool(np.all(collision_values(collision, plan) >= self.problem.eps - 1e-6))


class _Data(NamedTuple):
    """One solve's data: the measured state, the time elapsed, segment 0's stance foot (world),
    the warm start (the linearisation point) and its signals."""

    x: np.ndarray
    elapsed: float
    origin: np.ndarray
    guess: LocoPlan
    at: dict


class _Search:
    """The incumbent of one solve's timing candidates: the best plan by exact objective
    (rho_check - cost), against the warm start's (``kept``: -inf when it is not admissible)."""

    def __init__(self, scored: Callable[[LocoPlan], tuple[float, float]], kept: float,
                 kept_rho: float) -> None:  # fmt: skip
        self.scored = scored
        self.kept, self.kept_rho = kept, kept_rho
        self.plan: LocoPlan | None = None
        self.score = self.rho = -np.inf
        self.messages: list[str] = []
        self.n = self.pruned = 0
        self.chosen = 0

    def add(self, plan: LocoPlan | None, message: str, pruned: bool = False) -> bool:
        """Record a candidate's outcome; whether its plan is the new incumbent."""
        self.messages.append(f"pruned: {message}" if pruned else message)
        self.n += 1
        self.pruned += pruned
        if plan is None:
            return False
        score, rho = self.scored(plan)
        if score <= self.score:
            return False
        self.plan, self.score, self.rho, self.chosen = plan, score, rho, self.n
        return True

    def bound(self) -> float | None:
        """The incumbent's exact objective, the floor of the next candidate (None: none)."""
        best = max(self.kept, self.score)
        return None if best == -np.inf else float(best)

    def stop(self, threshold: float | None) -> bool:
        """Whether the incumbent's rho_check reaches ``threshold`` (None: never)."""
        if threshold is None:
            return False
        rho = self.kept_rho if self.kept >= self.score else self.rho
        return rho >= threshold

    def summary(self) -> str:
        return (f"candidate {self.chosen} of {self.n}, {self.pruned} pruned by the "
                "incumbent's bound")  # fmt: skip


def _durations(T: np.ndarray) -> str:
    return "(" + ", ".join(f"{t:.3f}" for t in T) + ")"


class Lin(NamedTuple):
    """A nonlinear predicate's margin ``expr`` (of ``signals``), replaced by the signal
    ``name``: its tangent at the warm start, ``c + sum_i a_i s_i`` (Parameters a, c)."""

    name: str
    expr: Expr
    signals: tuple[str, ...]


def linear_predicates(node: Node) -> tuple[Node, list[Lin]]:
    """``node`` with every predicate that is not affine in the signals replaced by ``lin >= 0``
    (``lin > 0``, ``lin == 0``, ``lin != 0`` for the other operators) over a new signal whose
    value is the predicate's margin (:attr:`stlc.core.Pred.margin`); a margin met twice gets
    one signal. The robustness is unchanged when the new signals equal the margins."""
    lins: dict[Expr, Lin] = {}
    ops = {">=": ">=", "<=": ">=", ">": ">", "<": ">", "==": "==", "!=": "!="}

    def walk(n: Node) -> Node:
        if isinstance(n, Pred):
            margin = n.margin
            if affine_form(margin) is not None:
                return n
            lin = lins.get(margin)
            if lin is None:
                lin = lins[margin] = Lin(f"_lin{len(lins)}", margin,
                                         tuple(sorted(signals_of(margin))))  # fmt: skip
            return Pred(Signal(lin.name), ops[n.op], Num(0.0), span=n.span)
        changes = {}
        for f in dataclasses.fields(n):
            v = getattr(n, f.name)
            if isinstance(v, Node):
                changes[f.name] = walk(v)
            elif isinstance(v, tuple) and v and all(isinstance(c, Node) for c in v):
                changes[f.name] = tuple(walk(c) for c in v)
        return dataclasses.replace(n, **changes) if changes else n

    return walk(node), list(lins.values())


class Program:
    """The MILP of a :class:`Backend` built once and re-solved with new parameter values.

    Parameters: the measured state (knot 0), the trust region's box around the warm start,
    each segment's dynamics A(T^j), B(T^j), segment 0's pinned swing heights (they depend on
    T^0 and the time elapsed), the floor of the objective (only in a program built for the
    timing search), the linearised collision constraint and the tangents of the nonlinear
    predicates (:func:`linear_predicates`). Big-M and the variables' bounds come from a state
    box ``span`` fixed at the build (the warm start with half of STATE_BOUNDS around it, at
    least STATE_BOUNDS) and the tangents' ranges over it (widened by ``LIN_PAD`` of their
    width); the stance foot's world position is build data too (it matters only to specs over
    ``foot_x``, ``foot_y``: the stones). :meth:`holds` says whether new data stays within them
    (else the backend builds a new program). A snapshot of the loop leaves it out (cvxpy's
    problems do not survive a deep copy); the backend rebuilds it from ``built_from``."""

    #: left out of a snapshot's capture (stlc.sim.snapshot), rebuilt on use
    snapshot_rebuilt = True

    def __init__(self, backend: Backend, x: np.ndarray, ref: np.ndarray, origin: np.ndarray,
                 at: dict) -> None:  # fmt: skip
        b = self.backend = backend
        self._memo: tuple[dict | None, dict] = (None, {})
        self.kept = KeptModel()  # the solver's model, kept between re-solves
        g, knots, K, S = b.gait, b.knots, b.K, b.S
        self.span = np.maximum(_need(x, ref), STATE_BOUNDS)
        box = np.broadcast_to(self.span, (knots.n_knots, N_STATE))
        X = self.X = cp.Variable((knots.n_knots, N_STATE), bounds=[-box, box], name="x")
        U = self.U = cp.Variable((S * K, N_INPUT), bounds=[-INPUT_BOUND, INPUT_BOUND],
                                 name="u")  # fmt: skip
        n = knots.n_knots
        self.x0 = cp.Parameter(N_STATE, name="x0")
        self.lo, self.hi = cp.Parameter((n, N_STATE), name="lo"), cp.Parameter((n, N_STATE))
        self.A = [cp.Parameter((N_STATE, N_STATE), name=f"A{j}") for j in range(S)]
        self.B = [cp.Parameter((N_STATE, N_INPUT), name=f"B{j}") for j in range(S)]
        pinned = np.array(knots.pinned)
        self.h0 = cp.Parameter(pinned.size, name="h0")
        self.origin = origin[:2].copy()
        cons = [X[0] == self.x0, X - self.lo >= 0, self.hi - X >= 0]
        for j in range(S):
            a, u = knots.index(j, 0), knots.input_index(j, 0)
            cons.append(X[a + 1 : a + K + 1] == X[a : a + K] @ self.A[j].T
                        + U[u : u + K] @ self.B[j].T)  # fmt: skip
            if j > 0:
                cons.append(X[a] == b.R @ X[knots.index(j - 1, K)])
            h = self.h0 if j == 0 else knots.swing_height(j, pinned, 0.0, g.T_nom, g)
            cons.append(X[knots.index(j, pinned), 8] == h)
        self.collision = None
        if b.problem.collision is not None:
            self.collision = CollisionLinearisation(b.problem.collision, knots, b.legs)
            rows = np.array([knots.index(j, k) for j, k, _ in self.collision.at])
            m = rows.size * self.collision.n_g
            self.J, self.c = cp.Parameter((m, N_STATE), name="J"), cp.Parameter(m)
            picked = X[np.repeat(rows, self.collision.n_g)]
            cons.append(cp.sum(cp.multiply(self.J, picked), axis=1) >= self.c)
        signals = knots.signals(X, U, b.legs, self.origin)
        bounds = self._signal_bounds(signals)
        self.tangents = []
        for lin in b.lins:
            a = cp.Parameter((len(lin.signals), knots.S * K + 1), name=f"a{lin.name}")
            c = cp.Parameter(knots.S * K + 1, name=f"c{lin.name}")
            terms = [cp.multiply(a[i], signals[s]) for i, s in enumerate(lin.signals)]
            signals[lin.name] = c + sum(terms[1:], start=terms[0])
            self.tangents.append((a, c))
        self.lin_bounds = []
        for lin, (lo, hi) in zip(b.lins, self._lin_ranges(at, bounds), strict=True):
            pad = LIN_PAD * (hi - lo) + 1e-3
            self.lin_bounds.append((lo - pad, hi + pad))
            bounds[lin.name] = self.lin_bounds[-1]
        used = formula_signals(b.linear)
        self.reads_feet = bool(used & {"foot_x", "foot_y"})  # their bounds hold the origin
        self.used = {s: signals[s] for s in used}
        self.bounds = bounds
        self.enc = compile_mip(b.linear, self.used, encoding=b.encoding,
                               bounds={s: bounds[s] for s in used})  # fmt: skip
        if b.required is not None:  # a spec every plan meets: robustness >= 0, a constraint
            needs = formula_signals(b.required)
            req = compile_mip(b.required, {s: signals[s] for s in needs}, encoding=b.encoding,
                              bounds={s: bounds[s] for s in needs})  # fmt: skip
            cons += [*req.constraints, req.rho >= 0]
        value = self.enc.rho - b._cost(U, lambda e: cp.sum(cp.abs(e)))
        self.floor = None
        if b.search:  # the incumbent's bound on the objective (Backend.solve)
            self.floor = cp.Parameter(name="floor")
            cons.append(value >= self.floor)
        self.problem = cp.Problem(cp.Maximize(value), cons + self.enc.constraints)

    def _signal_bounds(self, signals: dict) -> dict[str, tuple[Any, Any]]:
        """Bounds of the transcription's signals over the state box (rows of the grid)."""
        knots = self.backend.knots
        rows, steps = knots.rows, knots.segment
        box = self.span[None, :].repeat(rows.size, axis=0)
        out: dict[str, tuple[Any, Any]] = {
            name: (-box[:, i], box[:, i]) for i, name in enumerate(Y_NAMES[:N_STATE])
        }
        out.update({name: (-INPUT_BOUND, INPUT_BOUND) for name in Y_NAMES[N_STATE:]})
        side = np.asarray(signals["side"], dtype=float)
        out["side"] = (side, side)
        for c, name in enumerate(("foot_x", "foot_y")):  # each touchdown within the swing box
            reach = steps * self.span[6 + c]
            out[name] = (self.origin[c] - reach, self.origin[c] + reach)
        return out

    def _tangent(self, lin: Lin, at: dict) -> tuple[np.ndarray, np.ndarray]:
        """(a, c) of ``lin``'s tangent at the signals ``at`` (computed once per ``at``: the
        check, the parameters and the start of one MILP share it)."""
        if self._memo[0] is not at:
            self._memo = (at, {})
        cache = self._memo[1]
        if lin.name not in cache:
            T = self.backend.knots.S * self.backend.K + 1
            point = {s: np.broadcast_to(np.asarray(at[s], dtype=float), (T,))
                     for s in lin.signals}  # fmt: skip
            a, c = linearize(lin.expr, point, lin.signals)
            cache[lin.name] = (np.asarray(a, dtype=float).reshape(len(lin.signals), T),
                               np.asarray(c, dtype=float))  # fmt: skip
        return cache[lin.name]

    def _lin_ranges(self, at: dict, bounds: dict) -> list[tuple[np.ndarray, np.ndarray]]:
        """The range of each tangent at ``at`` over the signals' bounds (interval sums)."""
        out = []
        for lin in self.backend.lins:
            a, c = self._tangent(lin, at)
            lo_s = np.array([np.broadcast_to(bounds[s][0], c.shape) for s in lin.signals])
            hi_s = np.array([np.broadcast_to(bounds[s][1], c.shape) for s in lin.signals])
            out.append((c + np.where(a > 0, a * lo_s, a * hi_s).sum(axis=0),
                        c + np.where(a > 0, a * hi_s, a * lo_s).sum(axis=0)))  # fmt: skip
        return out

    def holds(self, x: np.ndarray, ref: np.ndarray, origin: np.ndarray, at: dict) -> bool:
        """Whether the program's box, foot position and tangent ranges hold this data."""
        moved = not np.array_equal(origin[:2], self.origin)
        if np.any(_need(x, ref) > self.span) or (moved and self.reads_feet):
            return False
        ranges = self._lin_ranges(at, self.bounds)
        pairs = zip(ranges, self.lin_bounds, strict=True)
        return all(np.all(lo >= blo) and np.all(hi <= bhi) for (lo, hi), (blo, bhi) in pairs)

    def set(self, x: np.ndarray, ref: np.ndarray, origin: np.ndarray, at: dict,
            elapsed: float, T: np.ndarray, trust: tuple[float, float] | None,
            floor: float | None = None) -> None:  # fmt: skip
        """The parameter values of one MILP: durations ``T``, and with a ``floor`` the
        objective must reach it (the program must have been built for a search)."""
        b = self.backend
        values: dict[cp.Parameter, Any] = {self.x0: x}
        if self.floor is not None:
            values[self.floor] = -FREE if floor is None else max(floor, -FREE)
        box = np.broadcast_to(self.span, ref.shape)
        lo, hi = -box, box
        if trust is not None:  # the linearisation's trust region around the warm start
            tr = np.full(N_STATE, np.inf)
            tr[[0, 1]], tr[[3, 4]] = trust
            lo, hi = np.maximum(lo, ref - tr), np.minimum(hi, ref + tr)
        lo, hi = lo.copy(), hi.copy()
        lo[0], hi[0] = np.minimum(lo[0], x), np.maximum(hi[0], x)  # knot 0 is x
        values[self.lo], values[self.hi] = lo, hi
        for j, Tj in enumerate(T):
            values[self.A[j]], values[self.B[j]] = discrete_matrices(float(Tj), b.gait)
        pinned = np.array(b.knots.pinned)
        values[self.h0] = b.knots.swing_height(0, pinned, elapsed, float(T[0]), b.gait)
        if self.collision is not None:
            g, jac, xbar = self.collision(ref.reshape(b.S, b.K + 1, N_STATE))
            values[self.J] = jac.reshape(-1, N_STATE)
            values[self.c] = (b.problem.eps - g + np.einsum("nij,nj->ni", jac, xbar)).reshape(-1)
        for lin, (a, c) in zip(b.lins, self.tangents, strict=True):
            values[a], values[c] = self._tangent(lin, at)
        assign(values)

    def start(self, plan: LocoPlan) -> dict:
        """A plan as a MIP start: its knots, inputs and the encoding's values there (with the
        tangents of the parameters set)."""
        values = at = plan.signals()
        for lin, (a, c) in zip(self.backend.lins, self.tangents, strict=True):
            y = np.array([np.broadcast_to(at[s], c.shape) for s in lin.signals])
            values[lin.name] = c.value + (a.value * y).sum(axis=0)  # the margin at the point
        start = self.enc.start({s: values[s] for s in self.used})
        return {self.X: plan.x.reshape(self.X.shape), self.U: plan.u.reshape(self.U.shape),
                **start.values}  # fmt: skip


def _need(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """The state box (per state) a program needs: the warm start with half of STATE_BOUNDS
    around it, and the measured state."""
    return np.maximum(np.abs(ref).max(axis=0) + STATE_BOUNDS / 2, np.abs(x))


def collision_values(collision: Callable[[Any], Any], plan: LocoPlan) -> np.ndarray:
    """g at every constrained knot of a plan (right-stance knots mirrored), numerically."""
    out = []
    for j, k, mirrored in plan.grid.collision_knots(plan.stance):
        state = mirror(plan.x[j, k]) if mirrored else plan.x[j, k]
        out.append(np.asarray(collision(state), dtype=float).reshape(-1))
    return np.concatenate(out)
