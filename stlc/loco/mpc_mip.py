"""The MIP STL-MPC backend: eq. 4-9 as a mixed-integer linear program (cvxpy, HiGHS), T fixed.

The dynamics (5) are bilinear in (T, x), so the step durations are fixed per solve and the
knots follow ``x+ = A(T^j) x + B(T^j) u`` (:func:`stlc.loco.rom.discrete_matrices`): T^j = T_nom
for the full steps; T^0 (the remainder of the current step) is taken from a small candidate
set, each candidate solved in turn and the plan with the best exact objective (rho_check - cost)
kept. The candidates are the warm start's T^0 (the shifted previous plan's timing, or ALIP's
T_nom - elapsed) and that value moved by each of ``T0_OFFSETS`` (``STONE_T0_OFFSETS`` on
stepping stones), clipped into the bounds of T^0. docs/locomotion-mpc.md measures one
candidate against three.

Robustness is exact (``stlc.compile_mip``, big-M from the signal bounds below, which are also
imposed on the variables so that M is valid), but the predicates that are not linear in the
signals -- sigma, zeta (products of CoM position and velocity), the reach (a square) and the
inner-side branch (side * p_com_y, linear because side is data) -- are linearised at the warm
start's signals, as is the collision function (its CasADi Jacobian) when given. The input cost
is w * (sum |u| + sum |u_{k+1} - u_k| of the swing foot's horizontal velocity within each
step): an L1 norm keeps the program a MILP for HiGHS (the paper's squared norm would make it a
MIQP that only SCIP solves), but sum |u| alone is the same for every monotone swing path and
the LP's vertex put the whole swing into the last knot (6 m/s; the foot then sprinted at
touchdown in MuJoCo and the robot fell within 0.22 s); the difference term picks the uniform
speed the smooth backend's squared norm gives. ``rho`` of the plan is the MILP's (linearised)
robustness; ``rho_check`` the exact monitor's.

Options (``StlMpc(options=...)``): ``T0_offsets`` (default ``T0_OFFSETS``), ``encoding``
(``"standard"``/``"reduced"``), ``time_limit`` (s, per MILP), ``solver`` (``"HIGHS"``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np

from stlc.backends.mip import compile_mip
from stlc.errors import DataError
from stlc.loco.mpc_problem import MpcProblem, Result
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import N_INPUT, N_STATE, Y_NAMES, discrete_matrices, mirror, reset
from stlc.synth.mip_solvers import run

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

_OPTIONS = ("T0_offsets", "encoding", "time_limit", "solver", "solver_options", "trust")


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
        self.encoding = options.get("encoding", "standard")
        self.time_limit = options.get("time_limit")
        self.solver = options.get("solver", "HIGHS")
        self.solver_options = dict(options.get("solver_options", {}))
        self.trust = options.get("trust", TRUST)
        self.T_full = float(np.clip(problem.gait.T_nom, *problem.T_bounds))
        self.R = reset(np.eye(N_STATE)).T  # reset(x) = R x
        self.build_time = 0.0

    def solve(
        self,
        x: np.ndarray,
        elapsed: float,
        origin: np.ndarray,
        guess: LocoPlan,
        bounds0: tuple[float, float],
        continuing: bool,
    ) -> Result:
        """Solve one MILP per T^0 candidate; keep the best by exact objective."""
        base = float(np.clip(guess.T[0], *bounds0))
        candidates = sorted({base, *(float(np.clip(base + d, *bounds0)) for d in self.offsets)})
        at = guess.signals()
        best: tuple[float, LocoPlan] | None = None
        messages = []
        for T0 in candidates:
            for trust in dict.fromkeys((self.trust, None)):  # without it if it is infeasible
                plan, message = self._milp(x, elapsed, origin, at, guess, T0, trust)
                note = "" if trust else " (no trust region)"
                messages.append(f"T0 = {T0:.3f}{note}: {message}")
                if plan is not None:
                    break
            if plan is None:
                continue
            score = self._score(plan)
            if best is None or score > best[0]:
                best = (score, plan)
        message = "; ".join(messages)
        if best is None:
            return Result(None, message)
        if self._score(guess) > best[0] and self._collision_free(guess):
            # the linearised step made the exact objective worse: keep the start (the test of
            # a sequential linear programming step)
            message += "; kept the warm start (the MILP step did not improve rho_check - cost)"
            best = (best[0], dataclasses.replace(guess, status="optimal", rho=None))
        return Result(dataclasses.replace(best[1], message=message), message)

    def _score(self, plan: LocoPlan) -> float:
        """The exact objective: rho_check - the input cost."""
        u = plan.u.reshape(-1, N_INPUT)
        return self.problem.check(plan) - self._cost(u, lambda e: float(np.abs(e).sum()))

    def _cost(self, U: Any, abs_sum: Callable[[Any], Any]) -> Any:
        """The input cost (module docstring) of the (S K, 3) inputs, numpy or cvxpy, with
        ``abs_sum`` the sum of absolute values of that kind."""
        K, S = self.K, self.S
        step = np.eye(K - 1, K, 1) - np.eye(K - 1, K)  # u_{k+1} - u_k within a step
        diff = np.kron(np.eye(S), step)
        return self.problem.w * (abs_sum(U) + abs_sum(diff @ U[:, :2]))

    def _milp(
        self,
        x: np.ndarray,
        elapsed: float,
        origin: np.ndarray,
        at: dict,
        guess: LocoPlan,
        T0: float,
        trust: tuple[float, float] | None,
    ) -> tuple[LocoPlan | None, str]:
        g, knots, K, S = self.gait, self.knots, self.K, self.S
        T = np.array([T0] + [self.T_full] * (S - 1))
        ref = guess.x.reshape(knots.n_knots, N_STATE)
        span = np.maximum(STATE_BOUNDS, np.abs(ref) + STATE_BOUNDS / 2)  # holds the warm start
        lo, hi = -span, span.copy()
        lo[0], hi[0] = x, x
        if trust is not None:  # the linearisation's trust region around the warm start
            box = np.full(N_STATE, np.inf)
            box[[0, 1]], box[[3, 4]] = trust
            lo, hi = np.maximum(lo, ref - box), np.minimum(hi, ref + box)
            lo[0], hi[0] = x, x
        X = cp.Variable((knots.n_knots, N_STATE), bounds=[lo, hi], name="x")
        U = cp.Variable((S * K, N_INPUT), bounds=[-INPUT_BOUND, INPUT_BOUND], name="u")
        cons = [X[0] == x]
        pinned = np.array(knots.pinned)
        for j in range(S):
            A, B = discrete_matrices(float(T[j]), g)
            a, u = knots.index(j, 0), knots.input_index(j, 0)
            cons.append(X[a + 1 : a + K + 1] == X[a : a + K] @ A.T + U[u : u + K] @ B.T)
            if j > 0:
                cons.append(X[a] == self.R @ X[knots.index(j - 1, K)])
            rows = knots.index(j, pinned)
            cons.append(X[rows, 8] == knots.swing_height(j, pinned, elapsed, T0, g))
        if self.problem.collision is not None:
            cons += self._collision(X, guess)
        signals = knots.signals(X, U, self.legs, origin)
        rows, steps = knots.rows, knots.segment  # touchdowns before each row: its segment
        bounds = {name: (lo[rows, i], hi[rows, i]) for i, name in enumerate(Y_NAMES[:N_STATE])}
        bounds.update({name: (-INPUT_BOUND, INPUT_BOUND) for name in Y_NAMES[N_STATE:]})
        for c, name in enumerate(("foot_x", "foot_y")):  # each touchdown within the swing bounds
            reach = steps * STATE_BOUNDS[6 + c]
            bounds[name] = (origin[c] - reach, origin[c] + reach)
        used = {s: signals[s] for s in self.problem.formula.signals if s in signals}
        start = time.perf_counter()
        enc = compile_mip(
            self.problem.formula,
            used,
            encoding=self.encoding,
            bounds={s: b for s, b in bounds.items() if s in used},
            linearize_at={s: at[s] for s in used},
        )
        objective = cp.Maximize(enc.rho - self._cost(U, lambda e: cp.sum(cp.abs(e))))
        problem = cp.Problem(objective, cons + enc.constraints)
        out = run(problem, self.solver, self.time_limit, solver_options=self.solver_options)
        self.build_time = time.perf_counter() - start
        message = f"{out.message} ({enc.n_binary} binaries)"
        if out.status not in ("optimal", "feasible") or X.value is None:
            return None, message
        xs = np.asarray(X.value).reshape(S, K + 1, N_STATE)
        us = np.asarray(U.value).reshape(S, K, N_INPUT)
        plan = LocoPlan(
            x=xs,
            u=us,
            T=T,
            stance=self.legs,
            status=out.status,
            message=message,
            rho=float(enc.rho.value),
            origin=origin,
        )
        return plan, message

    def _collision_free(self, plan: LocoPlan) -> bool:
        """Whether a plan satisfies the collision constraint (7) (trivially without one)."""
        collision = self.problem.collision
        if collision is None:
            return True
        return bool(np.all(collision_values(collision, plan) >= self.problem.eps - 1e-6))

    def _collision(self, X: cp.Variable, guess: LocoPlan) -> list[cp.Constraint]:
        """g(x) >= eps linearised at the warm start's knot states (right stance mirrored)."""
        import casadi as ca

        xs = ca.SX.sym("x", N_STATE)
        gx = ca.vec(self.problem.collision(xs))
        f = ca.Function("g", [xs], [gx, ca.jacobian(gx, xs)])
        out = []
        flip = mirror(np.eye(N_STATE))
        for j, k, mirrored in self.knots.collision_knots(self.legs):
            xb = guess.x[j, k]
            M = flip if mirrored else np.eye(N_STATE)
            val, jac = (np.asarray(v, dtype=float) for v in f(M @ xb))
            jac = jac @ M
            step = X[self.knots.index(j, k)] - xb
            out.append(val.reshape(-1) + jac @ step >= self.problem.eps)
        return out


def collision_values(collision: Callable[[Any], Any], plan: LocoPlan) -> np.ndarray:
    """g at every constrained knot of a plan (right-stance knots mirrored), numerically."""
    out = []
    for j, k, mirrored in plan.grid.collision_knots(plan.stance):
        state = mirror(plan.x[j, k]) if mirrored else plan.x[j, k]
        out.append(np.asarray(collision(state), dtype=float).reshape(-1))
    return np.concatenate(out)
