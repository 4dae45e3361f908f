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
is w * sum |u| (an L1 norm keeps the program a MILP for HiGHS; the paper's squared norm would
make it a MIQP that only SCIP solves). ``rho`` of the plan is the MILP's (linearised)
robustness; ``rho_check`` the exact monitor's.

Options (``StlMpc(options=...)``): ``T0_offsets`` (default ``T0_OFFSETS``), ``encoding``
(``"standard"``/``"reduced"``), ``time_limit`` (s, per MILP), ``solver`` (``"HIGHS"``).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import cvxpy as cp
import numpy as np

from stlc.backends.mip import compile_mip
from stlc.backends.mip_solvers import run
from stlc.errors import DataError
from stlc.loco.mpc import Result
from stlc.loco.plan import LocoPlan
from stlc.loco.rom import (
    N_INPUT,
    N_STATE,
    Y_NAMES,
    Stance,
    discrete_matrices,
    mirror,
    reset,
    swing_profile,
)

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
    """The MILP for one stance leg of segment 0 (see the module docstring)."""

    def __init__(self, mpc: Any, stance: Stance, formula: Any) -> None:
        unknown = sorted(set(mpc.options) - set(_OPTIONS))
        if unknown:
            raise DataError(f"unknown option(s) {', '.join(unknown)} for the MIP MPC; valid: "
                            f"{', '.join(_OPTIONS)}")  # fmt: skip
        self.mpc, self.formula = mpc, formula
        self.gait = mpc.gait
        self.K, self.S = mpc.gait.knots, mpc.N + 1
        self.legs = mpc.legs(stance)
        default = T0_OFFSETS if mpc.stones is None else STONE_T0_OFFSETS
        self.offsets = tuple(mpc.options.get("T0_offsets", default))
        self.encoding = mpc.options.get("encoding", "standard")
        self.time_limit = mpc.options.get("time_limit")
        self.solver = mpc.options.get("solver", "HIGHS")
        self.solver_options = dict(mpc.options.get("solver_options", {}))
        self.trust = mpc.options.get("trust", TRUST)
        self.T_full = float(np.clip(mpc.gait.T_nom, *mpc.T_bounds))
        K, S = self.K, self.S
        # rows of LocoPlan.y(): knot k of segment j is state row j (K + 1) + k
        self.rows = np.append(np.arange(S * K) + np.repeat(np.arange(S), K), S * (K + 1) - 1)
        self.seg = np.append(np.repeat(np.arange(S), K), S - 1)
        self.side = np.array([self.legs[j].sign for j in self.seg], dtype=float)
        self.R = reset(np.eye(N_STATE)).T  # reset(x) = R x
        self.build_time = 0.0

    def solve(self, x: np.ndarray, elapsed: float, origin: np.ndarray, guess: LocoPlan,
              bounds0: tuple[float, float], continuing: bool) -> Result:  # fmt: skip
        """Solve one MILP per T^0 candidate; keep the best by exact objective."""
        base = float(np.clip(guess.T[0], *bounds0))
        candidates = sorted({base, *(float(np.clip(base + d, *bounds0)) for d in self.offsets)})
        at = guess.signals()
        best: tuple[float, LocoPlan] | None = None
        messages = []
        for T0 in candidates:
            for trust in dict.fromkeys((self.trust, None)):  # without it if it is infeasible
                plan, message = self._milp(x, elapsed, origin, at, guess, T0, trust)
                messages.append(f"T0 = {T0:.3f}{'' if trust else ' (no trust region)'}: "
                                f"{message}")  # fmt: skip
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
        """The exact objective: rho_check - w sum |u|."""
        return self.mpc.check(plan, self.formula) - self.mpc.w * float(np.abs(plan.u).sum())

    def _milp(self, x: np.ndarray, elapsed: float, origin: np.ndarray, at: dict,
              guess: LocoPlan, T0: float, trust: tuple[float, float] | None,
              ) -> tuple[LocoPlan | None, str]:  # fmt: skip
        g, K, S = self.gait, self.K, self.S
        T = np.array([T0] + [self.T_full] * (S - 1))
        n_knots = S * (K + 1)
        ref = guess.x.reshape(n_knots, N_STATE)
        span = np.maximum(STATE_BOUNDS, np.abs(ref) + STATE_BOUNDS / 2)  # holds the warm start
        lo, hi = -span, span.copy()
        lo[0], hi[0] = x, x
        if trust is not None:  # the linearisation's trust region around the warm start
            box = np.full(N_STATE, np.inf)
            box[[0, 1]], box[[3, 4]] = trust
            lo, hi = np.maximum(lo, ref - box), np.minimum(hi, ref + box)
            lo[0], hi[0] = x, x
        X = cp.Variable((n_knots, N_STATE), bounds=[lo, hi], name="x")
        U = cp.Variable((S * K, N_INPUT), bounds=[-INPUT_BOUND, INPUT_BOUND], name="u")
        cons = [X[0] == x]
        for j in range(S):
            A, B = discrete_matrices(float(T[j]), g)
            a = j * (K + 1)
            cons.append(X[a + 1:a + K + 1] == X[a:a + K] @ A.T + U[j * K:(j + 1) * K] @ B.T)
            if j > 0:
                cons.append(X[a] == self.R @ X[a - 1])
            k = np.arange(1, K + 1)
            phase = (elapsed + k * T0 / K) / (elapsed + T0) if j == 0 else k / K
            cons.append(X[a + 1:a + K + 1, 8] == g.swing_height * swing_profile(phase))
        if self.mpc.collision is not None:
            cons += self._collision(X, guess)
        Y = X[self.rows]
        Uy = cp.vstack([U, np.zeros((1, N_INPUT))])
        signals: dict[str, Any] = {name: Y[:, i] for i, name in enumerate(Y_NAMES[:N_STATE])}
        signals.update({name: Uy[:, i] for i, name in enumerate(Y_NAMES[N_STATE:])})
        signals["side"] = self.side
        feet = np.zeros((S, n_knots))  # stance foot of segment j = origin + sum of touchdowns
        for j in range(1, S):
            feet[j] = feet[j - 1]
            feet[j, j * (K + 1) - 1] = 1.0
        F = feet[self.seg]
        signals["foot_x"] = origin[0] + F @ X[:, 6]
        signals["foot_y"] = origin[1] + F @ X[:, 7]
        bounds = {name: (lo[self.rows, i], hi[self.rows, i])
                  for i, name in enumerate(Y_NAMES[:N_STATE])}  # fmt: skip
        bounds.update({name: (-INPUT_BOUND, INPUT_BOUND) for name in Y_NAMES[N_STATE:]})
        steps = F.sum(axis=1)  # touchdowns before each row, each within the swing bounds
        bounds["foot_x"] = (origin[0] - steps * STATE_BOUNDS[6],
                            origin[0] + steps * STATE_BOUNDS[6])
        bounds["foot_y"] = (origin[1] - steps * STATE_BOUNDS[7],
                            origin[1] + steps * STATE_BOUNDS[7])
        used = {s: signals[s] for s in self.formula.signals if s in signals}
        start = time.perf_counter()
        enc = compile_mip(self.formula, used, encoding=self.encoding,
                          bounds={s: b for s, b in bounds.items() if s in used},
                          linearize_at={s: at[s] for s in used})  # fmt: skip
        objective = cp.Maximize(enc.rho - self.mpc.w * cp.sum(cp.abs(U)))
        problem = cp.Problem(objective, cons + enc.constraints)
        out = run(problem, self.solver, self.time_limit, solver_options=self.solver_options)
        self.build_time = time.perf_counter() - start
        message = f"{out.message} ({enc.n_binary} binaries)"
        if out.status not in ("optimal", "feasible") or X.value is None:
            return None, message
        xs = np.asarray(X.value).reshape(S, K + 1, N_STATE)
        us = np.asarray(U.value).reshape(S, K, N_INPUT)
        return LocoPlan(x=xs, u=us, T=T, stance=self.legs, status=out.status, message=message,
                        rho=float(enc.rho.value), origin=origin), message  # fmt: skip

    def _collision_free(self, plan: LocoPlan) -> bool:
        """Whether a plan satisfies the collision constraint (7) (trivially without one)."""
        if self.mpc.collision is None:
            return True
        return bool(np.all(collision_values(self.mpc.collision, plan) >= self.mpc.eps - 1e-6))

    def _collision(self, X: cp.Variable, guess: LocoPlan) -> list[cp.Constraint]:
        """g(x) >= eps linearised at the warm start's knot states (right stance mirrored)."""
        import casadi as ca

        xs = ca.SX.sym("x", N_STATE)
        gx = ca.vec(self.mpc.collision(xs))
        f = ca.Function("g", [xs], [gx, ca.jacobian(gx, xs)])
        out = []
        flip = mirror(np.eye(N_STATE))
        for j in range(self.S):
            for k in range(1 if j == 0 else 0, self.K + 1):  # not the measured state
                xb = guess.x[j, k]
                M = np.eye(N_STATE) if self.legs[j] is Stance.LEFT else flip
                val, jac = (np.asarray(v, dtype=float) for v in f(M @ xb))
                jac = jac @ M
                out.append(val.reshape(-1) + jac @ (X[j * (self.K + 1) + k] - xb) >= self.mpc.eps)
        return out


def collision_values(collision: Any, plan: LocoPlan) -> np.ndarray:
    """g at every constrained knot of a plan (right-stance knots mirrored), numerically."""
    out = []
    for j, stance in enumerate(plan.stance):
        for k in range(1 if j == 0 else 0, plan.knots + 1):
            state = plan.x[j, k] if stance is Stance.LEFT else mirror(plan.x[j, k])
            out.append(np.asarray(collision(state), dtype=float).reshape(-1))
    return np.concatenate(out)
