"""The smooth STL-MPC backend: eq. 4-9 as one CasADi NLP solved by IPOPT, T free.

Decision variables: every knot state x^j_k (k = 0..K, j = 0..N), every input u^j_k and the
step durations T^j. Constraints: the initial state, the Taylor dynamics (eq. 5, bilinear in
T), the reset maps (eq. 6), the guard and the swing-height profile (eq. 9 and the module
docstring of :mod:`stlc.loco.mpc`), the collision function (eq. 7) when given, the duration
bounds (eq. 8, as variable bounds), and the smooth robustness of a required spec >= 0 when
there is one (``MpcProblem.required``: on stones, every foothold on a stone). Objective: w sum
||u||^2 - rho~, with rho~ the smooth robustness of the MPC's bound formula on the knot signal,
its windows over the whole horizon lifted (``stlc.backends.smooth.compile_smooth_lifted``: one
more variable and one sparse equality each, so that the Hessian is not dense over all knots).

Constraint (7) comes in two forms (``MpcProblem.collision_form``):

- ``"linear"`` (the default): g(x) >= eps linearised at the warm start's knots, the values and
  Jacobians passed as parameters (:class:`~stlc.loco.transcription.CollisionLinearisation`);
  after the solve the exact g is evaluated on the plan, and while it is violated by more than
  :data:`~stlc.loco.mpc_problem.COLLISION_TOL` the NLP is solved again linearised at that
  plan (at most :data:`RELINEARISATIONS` times; a plan still violating it is not kept). Sequential
  linearisation of the constraint only: the robustness and the dynamics stay exact. A pair
  farther than :data:`FAR` above eps at the linearisation point is not constrained in that
  solve, and when no pair is that close (nominal walking, most pushes) the solve uses the same
  NLP built without the rows: free rows cost IPOPT as much as bound ones (measured on 287
  re-solves captured in MuJoCo, N = 2, 192 rows: 10.5 against 7.2 ms an iteration, the same
  8 iterations).
- ``"exact"``: g itself in the NLP. Measured (the shipped MLPs, N = 2, 31 knots): the SX
  expansion of six 2 x 24 tanh networks per knot and their exact Hessian cost ~20 ms of Hessian
  and ~12 ms of Jacobian per IPOPT iteration, 0.3 s a re-solve (7 iterations) against 33 ms
  without them, and 75-140 s to build each NLP; generating C for it (CasADi's JIT) wrote 173 MB
  of source. An MX formulation (the networks as one mapped call) built in 27 s but re-solved in
  0.6 s (median). The linear form costs one mapped evaluation of g and its Jacobian per
  linearisation.

The knot signals, the swing-height pin and the collision knots are those of
:mod:`stlc.loco.transcription` on CasADi symbols. The NLP is built once per spec and stance leg
of segment 0 (the stance pattern fixes the ``side`` signal and which knots the collision
function sees mirrored); the measured state, the elapsed time of the step and the stance foot's
world position are its parameters. Each solve starts from the shifted previous plan and, when
the previous solve used the same NLP, from its multipliers. IPOPT is built and read by
:mod:`stlc.synth.ipopt`.

On request (``MpcProblem.sensitivity``) every plan carries its sensitivity to the measured
CoM state (:attr:`LocoPlan.sensitivity`, :class:`_Sensitivity`: the barrier KKT system at
IPOPT's solution, checked against finite differences of re-solves; ``"held"``: with the
current step's touchdown time fixed, against re-solves with it pinned), from which the MuJoCo
adapter moves a late plan to the state at its arrival
(:meth:`stlc.sim.planners.RomPlanner.refine`). It costs ~6 ms a solve (N = 2 with the MLPs:
1.8 ms to evaluate the KKT matrix, 3 ms of sparse LU). The plan is a smooth function of the
state only nearby: from the nominal state its first order holds to 0.1 mm for a 2 mm/s change
of v_y, but a 5-10 mm/s change can move the re-solved foothold onto another branch (42 mm
against the first order's 2 mm at k = 10; at k = 3 or 5 no such jump in the same sample,
docs/sim-mpc.md).
"""

from __future__ import annotations

import os
import time
from typing import Any

import casadi as ca
import numpy as np

from stlc.backends.smooth import compile_smooth_lifted
from stlc.errors import DataError
from stlc.loco.mpc_problem import COLLISION_TOL, MpcProblem, Result
from stlc.loco.plan import SENSITIVE, LocoPlan
from stlc.loco.rom import N_INPUT, N_STATE, mirror, reset, taylor_step
from stlc.loco.transcription import CollisionLinearisation
from stlc.synth import ipopt

#: IPOPT options tuned for the re-solves (docs/locomotion-mpc.md gives the measurements).
IPOPT_OPTIONS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 200,
    "tol": 1e-5,
    "acceptable_tol": 1e-3,
    "acceptable_iter": 5,
    "mu_strategy": "adaptive",
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "mu_init": 1e-4,
    # MUMPS' own scaling declares the KKT matrix singular far from the region, where the
    # smooth max over knots has curvature ~ -k |grad|^2 ~ -1e4: the solve then stalls.
    "mumps_permuting_scaling": 0,
    "mumps_scaling": 0,
}

#: A solve that IPOPT reports converged (optimal, or feasible at its acceptable level) is kept;
#: after any other status (an iteration limit, a stalled search) the last iterate is kept as
#: "feasible" if it satisfies the constraints to FEASIBILITY_TOL, else the MPC falls back to
#: the shifted previous plan.
FEASIBILITY_TOL = 1e-6

#: How many times the linear form of (7) re-linearises at the solution before it gives up
#: (see the module docstring).
RELINEARISATIONS = 2
#: A linearised pair this far (m) above eps is not constrained in that solve.
FAR = 0.1

#: Sharpness of the soft problem solved first when a solve fails (k-continuation, as the
#: smooth planner's default guess does: at small k the smooth operators average over their
#: operands and show IPOPT a basin that a sharp k hides).
CONTINUATION_K = 1.0


class Backend:
    """The NLP for one spec and one stance leg of segment 0 (see the module docstring)."""

    def __init__(self, problem: MpcProblem) -> None:
        start = time.perf_counter()
        g, knots, formula = problem.gait, problem.knots, problem.formula
        K, S = knots.K, knots.S
        self.K, self.S, self.n_knots = K, S, knots.n_knots
        self.T_bounds = problem.T_bounds
        #: IPOPT iterations of the calls since the caller last emptied it (bench/mpc_timing.py)
        self.timings: dict[str, float] = {}
        self.legs = problem.legs
        X = ca.SX.sym("x", N_STATE, knots.n_knots)
        U = ca.SX.sym("u", N_INPUT, S * K)
        T = ca.SX.sym("T", S)
        x0, elapsed, origin = ca.SX.sym("x0", N_STATE), ca.SX.sym("elapsed"), ca.SX.sym("o", 2)
        sharp = ca.SX.sym("k")

        def xk(j: int, k: int) -> ca.SX:
            return X[:, knots.index(j, k)]

        def uk(j: int, k: int) -> ca.SX:
            return U[:, knots.input_index(j, k)]

        eq = [xk(0, 0) - x0]
        for j in range(S):
            if j > 0:
                eq.append(xk(j, 0) - reset(xk(j - 1, K)))
            for k in range(K):
                eq.append(xk(j, k + 1) - taylor_step(xk(j, k), uk(j, k), T[j], g))
            for k in knots.pinned:
                eq.append(xk(j, k)[8] - knots.swing_height(j, k, elapsed, T[0], g))
        ineq, lin_p = [], []
        self.eps = problem.eps
        self.lin: CollisionLinearisation | None = None
        if problem.collision is not None and problem.collision_form == "exact":
            for j, k, mirrored in knots.collision_knots(self.legs):
                state = mirror(xk(j, k)) if mirrored else xk(j, k)
                ineq.append(ca.vec(problem.collision(state)) - problem.eps)
        elif problem.collision is not None:
            self.lin = CollisionLinearisation(problem.collision, knots, self.legs)
            n, n_g = len(self.lin.at), self.lin.n_g
            g0, jac = ca.SX.sym("g0", n_g, n), ca.SX.sym("J0", n_g * N_STATE, n)
            xbar = ca.SX.sym("xbar", N_STATE, n)
            for i, (j, k, _) in enumerate(self.lin.at):
                J = ca.reshape(jac[:, i], n_g, N_STATE)
                ineq.append(g0[:, i] + ca.mtimes(J, xk(j, k) - xbar[:, i]) - problem.eps)
            lin_p = [ca.vec(g0), ca.vec(jac), ca.vec(xbar)]
        signals = knots.signals(X.T, U.T, self.legs, origin)
        t = time.perf_counter()
        specs = (formula,) if problem.required is None else (formula, problem.required)
        lifted = [compile_smooth_lifted(f, {s: signals[s] for s in f.signals if s in signals},
                                        method=problem.method, k=sharp) for f in specs]  # fmt: skip
        if lifted[0].rho.is_constant():
            raise DataError(f"spec '{formula.name}' has a constant robustness")
        rho = ca.cse(lifted[0].rho)
        self.compile_time = time.perf_counter() - t
        base = ca.vertcat(ca.vec(X), ca.vec(U), T)
        self.n_base = base.numel()
        w = ca.vertcat(base, *(f.variables for f in lifted))
        p = ca.vertcat(x0, elapsed, origin, sharp, *lin_p)
        eq.extend(f.constraints for f in lifted)
        # the rows always in: the equalities, then the required spec's robustness >= 0; then
        # the rows of (7)
        always = [*eq, *(f.rho for f in lifted[1:])]
        G = ca.vertcat(*always, *ineq)
        n_eq = sum(e.numel() for e in eq)
        self.n_eq, self.n_always = n_eq, n_eq + len(lifted) - 1
        self.lbg = np.zeros(G.numel())
        self.ubg = np.concatenate([np.zeros(n_eq), np.full(G.numel() - n_eq, np.inf)])
        self.n_w = w.numel()
        objective = problem.w * ca.sumsqr(U) - rho
        # CasADi's IPOPT plugin loads its own OpenBLAS with the first solver, which reads this
        # then. Measured: a second BLAS thread only spins on these small KKT systems (the same
        # wall time at twice the CPU time), so one is the default; set it to override.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        options = {**IPOPT_OPTIONS, **problem.options}
        # the NLP, keyed by whether the rows of (7) are in, and for the linear form the same
        # NLP without them (see the module docstring)
        full = ipopt.nlpsol("stl_mpc", {"x": w, "p": p, "f": objective, "g": G}, options)
        self._nlps = {True: full, False: full}
        if self.lin is not None:
            free = {"x": w, "p": p, "f": objective, "g": ca.vertcat(*always)}
            self._nlps[False] = ipopt.nlpsol("stl_mpc_free", free, options)
        self.rho_fn = ca.Function("rho", [w, p], [rho])
        held = self.n_base - T.numel() if problem.sensitivity == "held" else None
        self._sensitivity = (_Sensitivity(w, p, objective, G, x0, n_eq, self.n_base, held)
                             if problem.sensitivity else None)  # fmt: skip
        # the lifted variables' values at a point of the base variables (a consistent start)
        self.lift_fn = ca.Function("lift", [base, p], [ca.vertcat(*(f.values for f in lifted))])
        self.sizes = {
            "variables": int(w.numel()),
            "constraints": int(G.numel()),
            "rho_nodes": int(ca.n_nodes(rho)),
            # the Lagrangian Hessian's lower triangle, what IPOPT factorises each iteration
            "hessian_nonzeros": int(full.get_function("nlp_hess_l").sparsity_out(0).nnz()),
        }
        self.k = problem.k
        self._lam: tuple[np.ndarray, np.ndarray] | None = None
        self.build_time = time.perf_counter() - start

    def _pack(self, plan: LocoPlan) -> np.ndarray:
        return np.concatenate([plan.x.reshape(-1), plan.u.reshape(-1), plan.T])

    def _start(self, base: np.ndarray, p: np.ndarray) -> np.ndarray:
        """A starting point: the base variables and the lifted ones consistent with them."""
        return np.concatenate([base, np.asarray(self.lift_fn(base, p)).reshape(-1)])

    def _unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        K, S = self.K, self.S
        nx, nu = self.n_knots * N_STATE, S * K * N_INPUT
        xs = w[:nx].reshape(S, K + 1, N_STATE)
        us = w[nx : nx + nu].reshape(S, K, N_INPUT)
        return xs, us, w[nx + nu : self.n_base]

    def solve(
        self,
        x: np.ndarray,
        elapsed: float,
        origin: np.ndarray,
        guess: LocoPlan,
        bounds0: tuple[float, float],
        continuing: bool,
    ) -> Result:
        """Solve from the measured state; ``guess`` is the shifted previous plan (or ALIP's);
        ``continuing``: the previous solve was this NLP's, earlier in the same step (its
        multipliers then warm-start this one)."""
        S, n_base = self.S, self.n_base
        lbx = np.full(self.n_w, -np.inf)
        ubx = np.full(self.n_w, np.inf)
        T = slice(n_base - S, n_base)
        lbx[T] = [bounds0[0]] + [self.T_bounds[0]] * (S - 1)
        ubx[T] = [bounds0[1]] + [self.T_bounds[1]] * (S - 1)
        base = np.clip(self._pack(guess), lbx[:n_base], ubx[:n_base])
        head = np.concatenate([x, [elapsed], origin[:2]])
        at = guess.x
        messages = []
        for attempt in range(RELINEARISATIONS + 1 if self.lin is not None else 1):
            p, lbg = self._params(head, self.k, at)
            rows = bool(np.isfinite(lbg[self.n_always:]).any())
            args = {"x0": self._start(base, p), "p": p, "lbx": lbx, "ubx": ubx,
                    "lbg": lbg, "ubg": self.ubg}  # fmt: skip
            if not rows:
                args["lbg"], args["ubg"] = lbg[: self.n_always], self.ubg[: self.n_always]
            if self._lam is not None and (continuing or attempt > 0):
                args["lam_x0"], args["lam_g0"] = self._lam[0], self._lam[1][: args["lbg"].size]
            sol, kept, message = self._run(args, rows)
            if kept is None:  # k-continuation: the soft k = 1 problem first, then k from it
                soft_p = self._params(head, CONTINUATION_K, at)[0]
                soft = self._run({**args, "p": soft_p, "x0": self._start(base, soft_p)}, rows)[0]
                retry_start = self._start(ipopt.primal(soft)[:n_base], p)
                sol, kept, retry = self._run({**args, "x0": retry_start}, rows)
                message += f"; after k = {CONTINUATION_K:g} first: {retry}"
            messages.append(message)
            w = ipopt.primal(sol)
            if kept is None or not np.all(np.isfinite(w)):
                self._lam = None
                return Result(None, "; ".join(messages))
            lam_g = np.zeros(self.ubg.size)  # the rows left out have no multipliers
            lam_g[: np.asarray(sol["lam_g"]).size] = np.asarray(sol["lam_g"]).reshape(-1)
            self._lam = (np.asarray(sol["lam_x"]).reshape(-1), lam_g)
            xs, us, Ts = self._unpack(w)
            violation = self._violation(xs)
            if violation <= COLLISION_TOL:
                break
            messages.append(f"collision violated by {violation * 1e3:.1f} mm: re-linearised")
            at, base = xs, w[:n_base]
        else:
            self._lam = None
            return Result(None, "; ".join(messages))
        rho = float(self.rho_fn(w, p))
        message = "; ".join(messages)
        sensitivity = (None if self._sensitivity is None
                       else self._sensitivity(w, p, *self._lam, lbx, ubx, args["lbg"]))  # fmt: skip
        plan = LocoPlan(x=xs, u=us, T=Ts, stance=self.legs, status=kept, message=message,
                        rho=rho, sensitivity=sensitivity)  # fmt: skip
        return Result(plan, message)

    def _params(self, head: np.ndarray, k: float,
                at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The NLP's parameters (measured state, elapsed time, origin, sharpness and, for the
        linear form of (7), the linearisation at knot states ``at``) and the constraints'
        lower bounds: a linearised pair farther than :data:`FAR` from eps is left free (its
        row has no barrier term; the exact check after the solve still sees it)."""
        if self.lin is None:
            return np.append(head, k), self.lbg
        values, jac, xbar = self.lin(at)
        p = np.concatenate([head, [k], values.reshape(-1), jac.transpose(0, 2, 1).reshape(-1),
                            xbar.reshape(-1)])  # fmt: skip
        lbg = self.lbg.copy()
        lbg[self.n_always:][values.reshape(-1) - self.eps > FAR] = -np.inf
        return p, lbg

    def _violation(self, xs: np.ndarray) -> float:
        """How far (m) knot states ``xs`` violate the exact constraint (7) (0 if none)."""
        if self.lin is None:
            return 0.0
        values = self.lin(xs)[0]
        return float(max(self.eps - values.min(), 0.0))

    def _run(self, args: dict[str, Any], rows: bool) -> tuple[Any, str | None, str]:
        """One IPOPT call of the NLP with or without the rows of (7): (solution, kept status
        or None, message)."""
        solver = self._nlps[rows]
        sol = solver(**args)
        g = np.asarray(sol["g"], dtype=float).reshape(-1)
        out = ipopt.outcome(solver, [(args["lbg"], g, args["ubg"])])
        self.timings["iterations"] = self.timings.get("iterations", 0) + out.iterations
        status = out.plan_status(FEASIBILITY_TOL)
        if status not in ("optimal", "feasible"):
            status = "feasible" if out.feasible(FEASIBILITY_TOL) else None
        return sol, status, out.message


class _Sensitivity:
    """d w[:n_base] / d x0[SENSITIVE] at IPOPT's solution: the derivative of the barrier
    problem's solution at IPOPT's last barrier parameter (as sIPOPT computes it), so that a
    bound or a row of (7) that is nearly active gives a smooth, finite sensitivity. The KKT
    system of the equality rows (the first ``n_eq`` of G), each bound and inequality row in as
    its barrier curvature sigma = |multiplier| / slack::

        [ H + Sx + A_I' Si A_I   A_E' ] [ dw   ]     [ H_wp + A_I' Si G_Ip ]
        [ A_E                    0    ] [ dlam ] = -[ G_Ep                ]

    (H the Lagrangian's Hessian, A the rows' Jacobian, H_wp and G_p the derivatives in the
    parameter), assembled by one CasADi function and solved by SuperLU. With ``held`` (the
    index of a variable: T^0, the current step's touchdown time) that variable's row becomes
    d w_held = 0: the derivative of the optimum with it fixed (a re-solve with its bounds
    pinned), what a state change does to the plan if the step keeps its timing."""

    def __init__(self, w: ca.SX, p: ca.SX, objective: ca.SX, G: ca.SX, x0: ca.SX, n_eq: int,
                 n_base: int, held: int | None = None) -> None:  # fmt: skip
        lam = ca.SX.sym("lam", G.numel())
        sx, si = ca.SX.sym("sx", w.numel()), ca.SX.sym("si", G.numel() - n_eq)
        hess, grad = ca.hessian(objective + ca.dot(lam, G), w)
        com = x0[list(SENSITIVE)]
        J, Jp = ca.jacobian(G, w), ca.jacobian(G, com)
        A_E, A_I = J[:n_eq, :], J[n_eq:, :]
        top = hess + ca.diag(sx) + ca.mtimes([A_I.T, ca.diag(si), A_I])
        M = ca.blockcat([[top, A_E.T], [A_E, ca.SX(n_eq, n_eq)]])
        rhs = -ca.vertcat(ca.jacobian(grad, com) + ca.mtimes([A_I.T, ca.diag(si), Jp[n_eq:, :]]),
                          Jp[:n_eq, :])  # fmt: skip
        sp = M.sparsity()
        self.shape, self.n_base, self.n_eq = (sp.size1(), sp.size2()), n_base, n_eq
        self.indices, self.indptr = np.array(sp.row()), np.array(sp.colind())
        self.held = None  # (the held row's entries, its diagonal entry among them, the row)
        if held is not None:
            row = np.flatnonzero(self.indices == held)
            diag = row[(row >= self.indptr[held]) & (row < self.indptr[held + 1])]
            self.held = (row, diag, held)
        self.fn = ca.Function("kkt", [w, p, lam, sx, si], [ca.vertcat(*M.nonzeros()),
                                                             ca.densify(rhs)])  # fmt: skip
        self.g = ca.Function("g", [w, p], [G[n_eq:]])

    def __call__(self, w: np.ndarray, p: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray,
                 lbx: np.ndarray, ubx: np.ndarray,
                 lbg: np.ndarray) -> np.ndarray | None:  # fmt: skip
        """At the solution ``w`` with multipliers ``lam_x``, ``lam_g`` of a solve with these
        bounds (``lbg``: the rows in that solve; a row left out has no curvature); None when
        the KKT system is singular."""
        from scipy.sparse import csc_matrix
        from scipy.sparse.linalg import splu

        slack = np.where(lam_x < 0, w - lbx, ubx - w)  # inf for a free variable
        sx = np.abs(lam_x) / np.maximum(slack, 1e-12)
        si = np.zeros(lam_g.size - self.n_eq)
        lower = lbg[self.n_eq :]
        if lower.size:
            bound = np.isfinite(lower)
            g = np.asarray(self.g(w, p)).reshape(-1)
            slack = np.maximum(g - lower, 1e-12)
            si[bound] = np.abs(lam_g[self.n_eq :][bound]) / slack[bound]
        data, rhs = (np.asarray(v) for v in self.fn(w, p, lam_g, sx, si))
        data = data.reshape(-1)
        if self.held is not None:
            row, diag, held = self.held
            data[row], data[diag], rhs[held] = 0.0, 1.0, 0.0
        kkt = csc_matrix((data, self.indices, self.indptr), shape=self.shape)
        for options in _LU_OPTIONS:
            try:
                d = splu(kkt, **options).solve(rhs)
            except RuntimeError:  # a zero pivot
                continue
            residual = np.abs(kkt @ d - rhs).max() if np.all(np.isfinite(d)) else np.inf
            if residual <= 1e-8 * (1 + np.abs(rhs).max()):
                return d[: self.n_base]
        return None


#: SuperLU's options for the KKT system, tried in turn until the residual is small: its
#: symmetric mode (a symmetric ordering, diagonal pivots unless one is below 1 % of its
#: column's largest; measured on a solve near the nominal walk, N = 2: 3.2 against 5.2 ms for
#: the default partial pivoting; with no threshold the bound curvatures (~5e5) made it
#: inaccurate), then the default.
_LU_OPTIONS: tuple[dict[str, Any], ...] = (
    {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.01, "options": {"SymmetricMode": True}},
    {},
)
