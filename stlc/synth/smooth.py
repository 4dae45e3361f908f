"""Trajectory planning with IPOPT on smooth robustness (``plan(..., backend="smooth")``).

:class:`SmoothPlanner` builds the NLP once (the spec compiled by
:func:`stlc.backends.smooth.compile_smooth`) and re-solves it from new initial states and warm
starts; :func:`solve` is the entry point of :func:`stlc.synth.plan`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from stlc.backends.smooth import compile_smooth
from stlc.backends.smooth.compile import positive
from stlc.errors import DataError
from stlc.synth import ipopt
from stlc.synth.problem import LinearSystem, NonlinearSystem, Plan, PlanProblem, check

INF = float("inf")

#: Options of ``plan(..., backend="smooth")`` with their defaults.
OPTIONS: dict[str, Any] = {
    "method": "lse",      # smooth semantics, see METHODS
    "k": 10.0,            # sharpness of the smooth operators
    "scale": None,        # per-predicate units, see compile_smooth
    "rho_weight": 1.0,    # objective cost - rho_weight * rho~; 0 with rho_min: a constraint only
    "guess": None,        # initial guess: {"x": (T+1, n), "u": (T+1, m)} (either), or a Plan
    "continuation": "auto",  # k values solved first, each warm-starting the next (see solve)
    "max_iter": 3000,     # IPOPT's iteration limit
    "ipopt": {},          # further IPOPT options, e.g. {"hessian_approximation": "limited-memory"}
}  # fmt: skip

#: The k of the first stage of the default continuation (from the zero-input guess).
CONTINUATION_K = 1.0

#: Largest constraint violation of a point taken as feasible (IPOPT's constr_viol_tol).
FEASIBILITY_TOL = 1e-4


def _bounds(bounds: tuple[np.ndarray, np.ndarray] | None, size: int, rows: int):
    """The system's (lo, hi) per component as arrays (rows, size); None: unbounded."""
    lo, hi = (np.full(size, -INF), np.full(size, INF)) if bounds is None else bounds
    return np.tile(lo, (rows, 1)), np.tile(hi, (rows, 1))


def _options(options: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise DataError(f"unknown option(s) {', '.join(unknown)} for the smooth backend; "
                        f"valid: {', '.join(OPTIONS)}")
    return {**OPTIONS, **options}


def _vec(a: np.ndarray) -> np.ndarray:
    """Column-major flattening, as casadi.vec."""
    return np.asarray(a, dtype=float).reshape(-1, order="F")


class SmoothPlanner:
    """IPOPT on smooth robustness, built once and re-solved without rebuilding.

    Solves, over x (T+1, n) and u (T+1, m) ::

        minimise    cost(x, u) - rho_weight * rho~(phi, y)
        subject to  x_0 = x0,  x_{k+1} = A x_k + B u_k  (or f(x_k, u_k)),  k = 0..T-1
                    y_k = C x_k + D u_k  (or g(x_k, u_k)),  k = 0..T
                    state and input bounds,  rho~ >= rho_min (if given)

    (the paper's form, eq. 4: robustness in the objective allows minimally violating plans;
    ``rho_weight=0`` with ``rho_min`` keeps it as a constraint only). An l1 cost is written
    with slack variables s >= |u| so that the problem stays smooth. x0 and k are parameters
    of the NLP: :meth:`solve` with a new x0 (or k) and a warm start (e.g. the previous plan
    shifted) reuses the expression, its derivatives and the IPOPT instance.
    """

    def __init__(self, problem: PlanProblem) -> None:
        self.problem = problem
        self.opts = opts = _options(problem.options)
        if problem.solver not in (None, "ipopt"):
            raise DataError(f"the smooth backend solves with IPOPT, not {problem.solver!r}")
        system = problem.system
        if not isinstance(system, LinearSystem | NonlinearSystem):
            raise DataError(f"the smooth backend needs a LinearSystem or NonlinearSystem, got "
                            f"{type(system).__name__}")
        start = time.perf_counter()
        steps, n, m = problem.horizon, system.n_states, system.n_inputs
        rows = steps + 1
        self.X, self.U = ca.SX.sym("x", rows, n), ca.SX.sym("u", rows, m)
        x0, k = ca.SX.sym("x0", n), ca.SX.sym("k")
        self.k = positive(opts["k"], "k")
        x_next, y = self._model(self.X, self.U)
        t = time.perf_counter()
        rho = compile_smooth(
            problem.formula,
            {name: y[:, i] for i, name in enumerate(problem.outputs)},
            dt=problem.dt,
            method=opts["method"],
            k=k,
            scale=opts["scale"],
        )
        self.compile_time = time.perf_counter() - t
        self.rho_constant = float(rho) if rho.is_constant() else None
        cost, slacks, slack_g = self._cost(problem.cost)
        w = ca.vertcat(ca.vec(self.X), ca.vec(self.U), *[ca.vec(s) for s in slacks])
        g = [self.X[0, :].T - x0, ca.vec(self.X[1:, :] - x_next), *slack_g]
        lbg = [np.zeros(n + steps * n), np.zeros(sum(e.numel() for e in slack_g))]
        ubg = [np.zeros(n + steps * n), np.full(sum(e.numel() for e in slack_g), INF)]
        objective = cost
        if self.rho_constant is None:
            objective = objective - opts["rho_weight"] * rho
            if problem.rho_min is not None:
                g.append(rho)
                lbg.append(np.array([float(problem.rho_min)]))
                ubg.append(np.array([INF]))
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        xlo, xhi = _bounds(system.x_bounds, n, rows)
        ulo, uhi = _bounds(system.u_bounds, m, rows)
        self.u_bounds = (ulo, uhi)
        n_slack = sum(s.numel() for s in slacks)
        self.lbx = np.concatenate([_vec(xlo), _vec(ulo), np.zeros(n_slack)])
        self.ubx = np.concatenate([_vec(xhi), _vec(uhi), np.full(n_slack, INF)])
        options = {"print_level": 0, "sb": "yes", "max_iter": int(opts["max_iter"])}
        if problem.time_limit is not None:
            options["max_wall_time"] = float(problem.time_limit)
        options.update(opts["ipopt"])
        g_all = ca.vertcat(*g)
        nlp = {"x": w, "p": ca.vertcat(x0, k), "f": objective, "g": g_all}
        try:
            self.solver = ipopt.nlpsol("plan", nlp, options)
        except RuntimeError as err:
            raise DataError(f"cannot build the IPOPT problem: {err}") from None
        self.outputs = ca.Function(
            "outputs", [w, ca.vertcat(x0, k)], [self.X, self.U, y, rho, g_all]
        )
        self.sizes = {
            "variables": w.numel(),
            "constraints": g_all.numel(),
            "rho_nodes": ca.n_nodes(rho),
        }
        self.build_time = time.perf_counter() - start

    # ------------------------------------------------------------------ the model
    def _model(self, X: ca.SX, U: ca.SX) -> tuple[ca.SX, ca.SX]:
        """x_{k+1} for k = 0..T-1 and y_k for k = 0..T, as SX matrices (rows = time)."""
        system = self.problem.system
        steps = X.shape[0] - 1
        if hasattr(system, "A"):
            x_next = ca.mtimes(X[:-1, :], system.A.T) + ca.mtimes(U[:-1, :], system.B.T)
            return x_next, ca.mtimes(X, system.C.T) + ca.mtimes(U, system.D.T)
        x_next = system.f.map(steps)(X[:-1, :].T, U[:-1, :].T).T if steps else X[:0, :]
        return x_next, system.g.map(steps + 1)(X.T, U.T).T

    def _cost(self, cost: Any) -> tuple[Any, list[ca.SX], list[ca.SX]]:
        """The cost, slack variables and their constraints (s - v >= 0, s + v >= 0)."""
        if cost is None:
            return 0, [], []
        terms = [(cost.weight, self.U), (cost.state_weight, self.X)]
        if cost.norm == "quadratic":
            return sum(wt * ca.sumsqr(v) for wt, v in terms if wt), [], []
        if cost.norm != "l1":
            raise DataError(f"unknown cost norm {cost.norm!r}; choose 'l1' or 'quadratic'")
        total, slacks, g = 0, [], []
        for i, (wt, v) in enumerate(terms):
            if wt:
                s = ca.SX.sym(f"s{i}", *v.shape)
                total += wt * ca.sum1(ca.vec(s))
                slacks.append(s)
                g += [ca.vec(s - v), ca.vec(s + v)]
        return total, slacks, g

    def _rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        system = self.problem.system
        x = np.empty((u.shape[0], x0.size))
        x[0] = x0
        for i in range(u.shape[0] - 1):
            if hasattr(system, "A"):
                x[i + 1] = system.A @ x[i] + system.B @ u[i]
            else:
                x[i + 1] = np.asarray(system.f(x[i], u[i])).reshape(-1)
        return x

    def _guess(self, x0: np.ndarray, guess: Any) -> tuple[np.ndarray, np.ndarray, Any]:
        """Initial states and inputs, and the multipliers of a previous plan if given.

        The default guess is the zero input (clipped into the input bounds) and the states it
        gives from x0.
        """
        rows = self.problem.horizon + 1
        n, m = self.X.shape[1], self.U.shape[1]
        lam = None
        if guess is not None and hasattr(guess, "status"):  # a Plan
            lam = guess.info.get("multipliers")
            guess = {"x": guess.x, "u": guess.u} if guess.x is not None else None
        guess = {} if guess is None else dict(guess)
        unknown = sorted(set(guess) - {"x", "u"})
        if unknown:
            raise DataError(f"initial guess: unknown key(s) {', '.join(unknown)}; give x, u")
        for key, shape in {"x": (rows, n), "u": (rows, m)}.items():
            if guess.get(key) is None:
                continue
            arr = np.asarray(guess[key], dtype=float)
            if arr.shape == (rows,) and shape[1] == 1:
                arr = arr[:, None]
            if arr.shape != shape:
                raise DataError(f"initial guess {key} has shape {arr.shape}, expected {shape}")
            guess[key] = arr
        u = guess.get("u")
        if u is None:
            u = np.clip(np.zeros((rows, m)), *self.u_bounds)
        x = guess.get("x")
        if x is None:
            x = self._rollout(x0, u)
        return x, u, lam

    # ------------------------------------------------------------------ solving
    def solve(self, x0: Any = None, guess: Any = None, k: float | None = None) -> Any:
        """Solve from ``x0`` (default: the problem's) and ``guess`` (default: the ``guess``
        option, else the zero input) with sharpness ``k`` (default: the ``k`` option).

        Continuation: the NLP is first solved at the smaller k of the ``continuation`` option,
        each stage warm-starting the next; at small k the smooth operators average more and
        IPOPT finds the basin of a good plan that a sharp k can hide (a local optimum).
        ``"auto"`` is one stage at CONTINUATION_K from the default guess and none when a guess
        is given (a warm start is already in its basin); ``()`` turns it off. Returns a
        :class:`~stlc.synth.Plan` checked by the monitor; ``info["stages"]`` lists each stage.
        """
        problem = self.problem
        x0 = problem.x0 if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != problem.x0.shape:
            raise DataError(
                f"x0 has {x0.size} entries, the system has {problem.x0.size} states"
            )
        k = self.k if k is None else positive(k, "k")
        guess = self.opts["guess"] if guess is None else guess
        stages = self.opts["continuation"]
        if stages == "auto":
            stages = (CONTINUATION_K,) if guess is None else ()
        stages = [positive(s, "continuation k") for s in stages]
        stages = [s for s in stages if s < k] + [k]
        x_guess, u_guess, lam = self._guess(x0, guess)
        base = {
            "backend": "smooth",
            "solver": "ipopt",
            "build_time": self.build_time,
            "sizes": dict(self.sizes),
        }
        info: dict[str, Any] = {
            "method": self.opts["method"],
            "k": k,
            "compile_time": self.compile_time,
        }
        rho_min = problem.rho_min
        if self.rho_constant is not None and rho_min is not None and self.rho_constant < rho_min:
            message = (
                f"the formula's robustness is the constant {self.rho_constant} < rho_min = "
                f"{rho_min}"
            )
            return Plan(
                status="infeasible", rho=self.rho_constant, info=info, message=message, **base
            )
        w0 = [_vec(x_guess), _vec(u_guess)]
        if problem.cost is not None and problem.cost.norm == "l1":
            terms = ((problem.cost.weight, u_guess), (problem.cost.state_weight, x_guess))
            w0 += [_vec(np.abs(v)) for wt, v in terms if wt]
        first = {"x0": np.concatenate(w0)}
        if lam is not None and lam[0].size == self.lbx.size and lam[1].size == self.lbg.size:
            first["lam_x0"], first["lam_g0"] = lam
        start, start_args, runs = time.perf_counter(), first, []
        for stage_k in stages:
            run = self._run(np.concatenate([x0, [stage_k]]), start_args)
            runs.append(run)
            if run["status"] in ("optimal", "feasible"):  # warm-start the next stage
                start_args = {"x0": run["w"], "lam_x0": run["lam"][0], "lam_g0": run["lam"][1]}
        solve_time = time.perf_counter() - start
        run = runs[-1]
        info.update({
            "ipopt_status": run["ipopt_status"],
            "iterations": sum(r["iterations"] for r in runs),
            "objective": run["objective"],
            "constraint_violation": run["violation"],
            "multipliers": run["lam"],
            "stages": [
                {"k": s, "status": r["status"], "iterations": r["iterations"]}
                for s, r in zip(stages, runs, strict=True)
            ],
        })
        status, message = run["status"], run["message"]
        if status not in ("optimal", "feasible"):
            if run["x"] is not None:
                info["last_iterate"] = {"x": run["x"], "u": run["u"]}
            return Plan(status, message, info=info, solve_time=solve_time, **base)
        result = Plan(
            status,
            message,
            x=run["x"],
            u=run["u"],
            y=run["y"],
            rho=run["rho"],
            solve_time=solve_time,
            info=info,
            **base,
        )
        return check(result, problem)

    def _run(self, p: np.ndarray, start: dict[str, Any]) -> dict[str, Any]:
        """One IPOPT solve with parameters p = (x0, k) from a start point."""
        args = {"p": p, "lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": self.ubg}
        try:
            sol = self.solver(**args, **start)
        except RuntimeError as err:
            return {
                "status": "error",
                "message": f"IPOPT: {err}",
                "ipopt_status": "exception",
                "iterations": 0,
                "objective": float("nan"),
                "violation": INF,
                "lam": None,
                "x": None,
            }
        w = ipopt.primal(sol)
        x, u, y, rho, g = (np.asarray(v, dtype=float) for v in self.outputs(w, p))
        bounds = [(self.lbx, w, self.ubx), (self.lbg, g.reshape(-1), self.ubg)]
        out = ipopt.outcome(self.solver, bounds)
        message = out.message
        if out.status == "Invalid_Number_Detected":
            message += (
                " (NaN or inf in an evaluation: check the system data, bounds and initial "
                "guess for NaN, and the dynamics for overflow)"
            )
        return {
            "status": out.plan_status(FEASIBILITY_TOL),
            "message": message,
            "ipopt_status": out.status,
            "iterations": out.iterations,
            "objective": float(sol["f"]),
            "violation": out.violation,
            "w": w,
            "lam": (np.asarray(sol["lam_x"]).reshape(-1), np.asarray(sol["lam_g"]).reshape(-1)),
            "x": x,
            "u": u,
            "y": y,
            "rho": float(rho.item()),
        }


def solve(problem: PlanProblem) -> Plan:
    """The smooth backend's entry point for :func:`stlc.synth.plan`."""
    return SmoothPlanner(problem).solve()
