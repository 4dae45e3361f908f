"""The STL-MPC of Walking-by-Logic (paper eq. 4-9) on the ROM, with either backend.

Over the rest of the current step and N further steps (S = N + 1 segments of K knots, the
plan layout of :mod:`stlc.loco.plan`) it solves::

    min_{X, U, T}  w sum_i ||u_i||^2 - rho(phi, y)                              (4)
    s.t.  x^j_{k+1} = taylor_step(x^j_k, u^j_k, T^j)      within each segment    (5)
          x^{j+1}_0 = reset(x^j_K)                        at each touchdown      (6)
          g(x_i) >= eps                     every knot but the measured one (optional)  (7)
          T_min <= T^j <= T_max  (T^0: the remainder, see :func:`first_step_bounds`)  (8)
          x^0_0 = measured state;  p_sw,z = 0 at every touchdown (the guard)     (9)

and pins the swing-foot height to ``swing_height * swing_profile(phase)`` at every other knot
(the ROM has no ground; the same profile as the ALIP baseline, so the two differ only where
they decide). phi is a spec of ``specs/loco.stl`` / ``specs/stones.stl`` (default ``mpc``:
phi_loco within the legs' reach), bound once (:mod:`stlc.loco.specs`) with the numbers of
:class:`GaitParams`, :class:`~stlc.loco.riemannian.Margins` and the stones: the spec compilers
(``stlc.backends``) see nothing of locomotion.

Backends (the modules :mod:`stlc.loco.mpc_smooth` and :mod:`stlc.loco.mpc_mip`) are built from
an :class:`~stlc.loco.mpc_problem.MpcProblem` (one per spec and stance leg of segment 0) and
share the transcription of :mod:`stlc.loco.transcription` (the knot signals, the swing-height
pin, the collision knots):

- ``"smooth"``: IPOPT on the smooth robustness rho~ (``stlc.compile_smooth``), T free. The NLP
  is built once per stance leg of segment 0 and re-solved with the measured state, the elapsed
  time and the stance foot's world position as parameters, warm-started from the shifted
  previous plan (and its multipliers).
- ``"mip"``: the exact robustness as a mixed-integer linear program (``stlc.compile_mip``),
  T fixed (see that module), the nonlinear predicates (sigma, zeta, reach) and the collision
  function linearised at the shifted previous plan.

Every plan is checked by the exact monitor: ``rho_check`` is the robustness of the same bound
formula on the plan's signals (:meth:`LocoPlan.signals`). A solve that fails returns the
shifted previous plan with ``status="fallback"`` (or the ALIP plan when there is none); an
unrecoverable state gives the least-violating plan (rho < 0), never an exception.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from stlc.errors import DataError
from stlc.formula import Formula
from stlc.loco.alip import RomAlipPlanner
from stlc.loco.mpc_problem import (
    COLLISION_TOL,
    SENSITIVITIES,
    MpcBackend,
    MpcProblem,
    meets_required,
)
from stlc.loco.plan import LocoPlan
from stlc.loco.riemannian import Margins, RiemannianBox
from stlc.loco.rom import N_STATE, GaitParams, Stance, reset
from stlc.loco.specs import DEFAULT_SPECS, REACH_MARGIN, STONE_SPECS, bind_spec
from stlc.loco.stones import Stones
from stlc.loco.transcription import CollisionLinearisation, Knots
from stlc.loco.warm_start import first_step_bounds, shift_plan

#: Backend name -> module with a ``Backend(problem: MpcProblem)`` class (an MpcBackend).
BACKENDS = {"smooth": "stlc.loco.mpc_smooth", "mip": "stlc.loco.mpc_mip"}

#: How the smooth backend imposes constraint (7) (see :mod:`stlc.loco.mpc_smooth`).
COLLISION_FORMS = ("linear", "exact")

#: The collision threshold eps of constraint (7) (m), the paper's value.
COLLISION_EPS = 0.03


class StlMpc:
    """The STL-MPC planner (see the module docstring); a :class:`~stlc.loco.plan.Planner`.

    ``spec`` names a spec of the locomotion specs, or several in priority order (default
    :data:`~stlc.loco.specs.DEFAULT_SPECS`, or :data:`~stlc.loco.specs.STONE_SPECS` when
    ``stones`` are given): each solve plans for the first, and moves on to the next only when
    the plan for the current one does not satisfy it (rho_check <= 0), so the plan is for the
    strongest spec that could be met, or the least-violating plan of the last; with
    ``stones`` every solve also requires the footholds on stones (``stones.stl``'s ``stones``
    >= 0 a constraint, :attr:`MpcProblem.required`), so a least-violating plan violates the
    keyframe, never a stone (a solve that cannot keep them fails: the fallback). ``N`` steps
    after the current one, ``knots`` per step (default ``gait.knots``), ``w`` the input weight
    of eq. 4, ``T_bounds`` (T_min, T_max) (default the gait's). ``collision`` is any function
    g(x) -> vector of distances (CasADi-callable on a 9-vector state of a LEFT-stance step;
    right-stance knots are mirrored first) constrained to g >= ``eps`` at every knot, in the
    smooth backend linearised (``collision_form="linear"``, the default) or exactly
    (``"exact"``; :mod:`stlc.loco.mpc_smooth` says what each costs). ``k`` and ``method`` set
    the smooth robustness; ``options`` go to the backend (smooth: IPOPT
    options; mip: see :mod:`stlc.loco.mpc_mip`). ``sensitivity``: each smooth plan carries
    its derivative in the measured CoM state (:attr:`LocoPlan.sensitivity`; the MuJoCo loop's
    refinement reads it): ``True`` or ``"free"``, or ``"held"`` with the current step's
    touchdown time held (the derivative of the optimum at a fixed T^0). ``budget`` (CPU
    seconds, optional): once a solve has spent it and has a plan, the later specs of the chain
    are not tried (a real-time loop's deadline; the backend's own limit, e.g. IPOPT's
    ``max_cpu_time``, bounds each call). ``sticky``: within a step, a solve starts the chain
    at the spec the step's last plan was for (a stronger spec that could not be met earlier in
    the step is not tried again until the next step; after a push this halves the solves of
    the MuJoCo loop).
    ``keep`` (default on): when the previous plan (shifted to the present, as it was or
    steered: :func:`~stlc.loco.warm_start.shift_plan`) has a higher exact robustness than the
    new solve's plan, the previous plan is kept (``status="kept"``): a
    re-solve then never trades the plan being executed for a worse one (the solver's local
    optimum near the start is not always better than the start). On the ROM grid with the
    MLPs it recovers 371 of 432 pushes (306 before the steered shift, 242 without keep; ALIP
    177; docs/sim-mpc.md).
    ``smooth_start`` (MIP backend only): each solve first runs the smooth MPC of the same specs,
    horizon, gait, collision function and stones (k, keep, sticky, sensitivity as given; its
    own warm start) and adds its plan to the starts, so that the MIP linearises at it and takes
    its step durations as the timing's start when it scores best: the NLP as the MILP's primal
    heuristic for the durations it cannot choose. Where the smooth plan already meets a spec
    of the chain (exact robustness > 0) it is the plan for that spec and no MILP is solved
    (nor is ``keep``'s previous plan weighed against it; satisfy first: an incumbent that
    meets the spec ends the search, as ``timing_stop`` ends the timing search; the message
    says so); elsewhere the MILPs repair it, and the MIP keeps its start when they do not
    improve the exact objective. On the ROM grid this recovers 396 of 432 against 370 with
    the MILP always solved (docs/locomotion-mpc.md).
    """

    def __init__(
        self,
        spec: str | Sequence[str] | None = None,
        backend: str = "smooth",
        N: int = 2,
        knots: int | None = None,
        w: float = 0.01,
        T_bounds: tuple[float, float] | None = None,
        collision: Callable[[Any], Any] | None = None,
        eps: float = COLLISION_EPS,
        collision_form: str = "linear",
        gait: GaitParams | None = None,
        margins: Margins | None = None,
        stones: Stones | None = None,
        k: float = 10.0,
        method: str = "lse",
        reach_margin: float = REACH_MARGIN,
        options: Mapping[str, Any] | None = None,
        name: str | None = None,
        budget: float | None = None,
        sensitivity: bool | str = False,
        sticky: bool = False,
        keep: bool = True,
        smooth_start: bool = False,
    ) -> None:
        if backend not in BACKENDS:
            choices = ", ".join(BACKENDS)
            raise DataError(f"unknown MPC backend {backend!r}; choose one of {choices}")
        if int(N) != N or N < 1:
            raise DataError(f"StlMpc: N must be an integer >= 1, got {N}")
        gait = gait or GaitParams()
        if knots is not None and knots != gait.knots:
            gait = dataclasses.replace(gait, knots=int(knots))
        self.gait, self.N, self.w = gait, int(N), float(w)
        if T_bounds is None:
            T_bounds = (gait.T_min, gait.T_max)
        self.T_bounds = tuple(float(b) for b in T_bounds)
        if not 0 < self.T_bounds[0] <= self.T_bounds[1]:
            raise DataError(
                f"StlMpc: T_bounds must satisfy 0 < T_min <= T_max, got {self.T_bounds}"
            )
        self.box = RiemannianBox.of(gait, margins)
        self.stones = stones
        if spec is None:
            spec = STONE_SPECS if stones is not None else DEFAULT_SPECS
        self.specs = (spec,) if isinstance(spec, str) else tuple(spec)
        if not self.specs:
            raise DataError("StlMpc: give at least one spec")
        self.formulas = {
            name: bind_spec(name, gait, self.box, self.N, stones, reach_margin)
            for name in self.specs
        }
        # on stones the footholds' stones are a constraint of every solve (MpcProblem.required)
        self.required = (None if stones is None else
                         bind_spec("stones", gait, self.box, self.N, stones, reach_margin))
        if collision_form not in COLLISION_FORMS:
            raise DataError(f"StlMpc: collision_form must be one of {', '.join(COLLISION_FORMS)}, "
                            f"got {collision_form!r}")  # fmt: skip
        self.collision, self.eps = collision, float(eps)
        self._collision_checks: dict[tuple[Stance, ...], CollisionLinearisation] = {}
        self.collision_form = collision_form
        self.k, self.method = float(k), method
        self.backend = backend
        self.options = dict(options or {})
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            raise DataError(f"StlMpc: budget must be a time > 0 s, got {budget}")
        self.budget = budget
        if sensitivity is True:
            sensitivity = "free"
        if sensitivity not in (False, None, *SENSITIVITIES):
            raise DataError(f"StlMpc: sensitivity must be True, False or one of "
                            f"{', '.join(SENSITIVITIES)}, got {sensitivity!r}")  # fmt: skip
        self.sensitivity = sensitivity or None
        self.sticky = bool(sticky)
        self.keep = bool(keep)
        self.name = name or f"{backend}-mpc"
        self._module = importlib.import_module(BACKENDS[backend])
        self._backends: dict[tuple[str, Stance], MpcBackend] = {}
        self._prev: LocoPlan | None = None
        if smooth_start and backend == "smooth":
            raise DataError("StlMpc: smooth_start is for the MIP backend (the smooth MPC would "
                            "start from itself)")  # fmt: skip
        self._smooth = StlMpc(
            self.specs, "smooth", N=N, w=w, T_bounds=self.T_bounds, collision=collision,
            eps=eps, collision_form=collision_form, gait=gait, margins=margins, stones=stones,
            k=k, method=method, reach_margin=reach_margin, sticky=sticky, keep=keep,
            sensitivity=sensitivity, name="smooth-start",
        ) if smooth_start else None  # fmt: skip

    @property
    def formula(self) -> Formula:
        """The first (strongest) of the MPC's bound specs."""
        return self.formulas[self.specs[0]]

    def problem(self, spec: str, stance: Stance) -> MpcProblem:
        """The backend program for the spec ``spec`` with segment 0 on the ``stance`` leg."""
        return MpcProblem(
            formula=self.formulas[spec],
            legs=self.legs(stance),
            gait=self.gait,
            T_bounds=self.T_bounds,
            w=self.w,
            collision=self.collision,
            eps=self.eps,
            collision_form=self.collision_form,
            k=self.k,
            method=self.method,
            options=self.options,
            on_stones=self.stones is not None,
            required=self.required,
            sensitivity=self.sensitivity,
        )

    # ------------------------------------------------------------------ Planner
    def reset(self) -> None:
        """Forget the previous plan (the warm start) before a new episode."""
        self._prev = None
        if self._smooth is not None:
            self._smooth.reset()

    def solve(
        self, x: np.ndarray, stance: Stance, elapsed: float, foot: np.ndarray | None = None
    ) -> LocoPlan:
        """Plan from the ROM state ``x`` (stance frame), the stance leg and the time elapsed
        since its touchdown; ``foot`` is the stance foot's world position (only specs over
        world positions, the stones, read it; default the origin)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
            raise DataError(f"StlMpc.solve: the state must be {N_STATE} finite numbers, got {x}")
        if not (math.isfinite(elapsed) and elapsed >= 0):
            raise DataError(f"StlMpc.solve: elapsed must be a time >= 0, got {elapsed}")
        origin = np.zeros(3) if foot is None else np.asarray(foot, dtype=float).reshape(-1)
        if origin.size == 2:
            origin = np.append(origin, 0.0)
        start, cpu = time.perf_counter(), time.process_time()
        bounds0 = first_step_bounds(elapsed, self.gait, self.T_bounds)
        prev = self._prev
        # the previous plan moved to the present, as it was (the fallback: footholds the
        # solve chose under the constraints) and steered (the capture point's error at each
        # touchdown moves the foothold: over a long horizon the unstable CoM otherwise runs
        # away from a plan made from a slightly different state), the latter only where its
        # moved footholds still meet the collision constraint
        moved: list[LocoPlan] = []
        cleared: list[bool] = []  # whether each moved plan is known to meet (7)
        if prev is not None:
            for steer in (False, True):
                shifted = shift_plan(prev, x, stance, elapsed, bounds0, self.gait, steer=steer)
                if shifted is not None and (not steer or self._collision_free(shifted)):
                    moved.append(dataclasses.replace(shifted, origin=origin))
                    cleared.append(steer)
        starts = [*moved, self.alip_guess(x, stance, elapsed, origin, bounds0)]
        smooth = None  # the smooth start's index in starts
        if self._smooth is not None:
            starts.append(self._smooth.solve(x, stance, elapsed, foot))
            smooth = len(starts) - 1
        chosen: LocoPlan | None = None
        messages = []
        same_step = prev is not None and prev.stance[0] is stance and elapsed > prev.elapsed
        sticks = self.sticky and same_step and prev.ok and prev.spec in self.specs
        first = self.specs.index(prev.spec) if sticks else 0
        for name in self.specs[first:]:
            formula = self.formulas[name]
            scores = [self.check(s, formula) for s in starts]
            if smooth is not None and scores[smooth] > 0:  # no MILP needed
                messages.append(f"{name}: the smooth start meets it")
                incumbent = starts[smooth]  # its own previous plan is not this MPC's: not kept
                status = "feasible" if incumbent.status == "kept" else incumbent.status
                chosen = dataclasses.replace(incumbent, status=status, planner=self.name,
                                             spec=name, rho_check=scores[smooth])  # fmt: skip
                break
            guess = starts[int(np.argmax(scores))]
            backend = self._backend(name, stance)
            continuing = any(guess is m for m in moved) and same_step and prev.ok \
                and prev.spec == name
            result = backend.solve(x, elapsed, origin, guess, bounds0, continuing)
            messages.append(f"{name}: {result.message}")
            if result.plan is None:
                continue
            plan = dataclasses.replace(
                result.plan,
                planner=self.name,
                elapsed=elapsed,
                origin=origin,
                stance=guess.stance,
                spec=name,
            )
            plan = dataclasses.replace(plan, rho_check=self.check(plan, formula))
            better = [i for i in np.argsort(scores[: len(moved)])[::-1]
                      if scores[i] > plan.rho_check] if self.keep else []  # fmt: skip
            kept = next((i for i in better if (cleared[i] or self._collision_free(moved[i]))
                         and meets_required(moved[i], self.required)), None)  # fmt: skip
            if kept is not None:
                plan = dataclasses.replace(moved[kept], status="kept", planner=self.name,
                                           spec=name, rho_check=scores[kept])  # fmt: skip
            chosen = plan
            if plan.rho_check > 0:
                break
            if self.budget is not None and time.process_time() - cpu >= self.budget:
                messages.append(f"the {self.budget * 1e3:.0f} ms budget is spent")
                break
            starts.append(plan)
        message = "; ".join(messages)
        if chosen is None:  # every solve failed
            last = self.specs[-1]
            base = moved[0] if moved else starts[-1]
            chosen = dataclasses.replace(
                base, status="fallback", planner=self.name, spec=last, rho=None
            )
            chosen = dataclasses.replace(chosen, rho_check=self.check(chosen, self.formulas[last]))
        chosen = dataclasses.replace(
            chosen, message=message, solve_time=time.perf_counter() - start
        )
        self._prev = chosen
        return chosen

    def _collision_free(self, plan: LocoPlan) -> bool:
        """Whether ``plan`` meets the collision constraint (7) to :data:`COLLISION_TOL` at every
        constrained knot, as a solve's plan must (always, without a collision function)."""
        if self.collision is None:
            return True
        values = self._collision_check(plan.stance)(plan.x)[0]
        return float(values.min()) >= self.eps - COLLISION_TOL

    def _collision_check(self, legs: tuple[Stance, ...]) -> CollisionLinearisation:
        """The collision function at the constrained knots of a plan with stance legs ``legs``
        (built once per pattern)."""
        if legs not in self._collision_checks:
            knots = Knots(len(legs), self.gait.knots)
            self._collision_checks[legs] = CollisionLinearisation(self.collision, knots, legs)
        return self._collision_checks[legs]

    def prepare(self) -> None:
        """Build every problem now (one per spec and stance leg), so that no solve pays for a
        build: a closed loop with planning latency calls this before it starts."""
        for name in self.specs:
            for stance in Stance:
                self._backend(name, stance)
        if self._smooth is not None:
            self._smooth.prepare()

    def _backend(self, name: str, stance: Stance) -> MpcBackend:
        backend = self._backends.get((name, stance))
        if backend is None:
            backend = self._backends[(name, stance)] = self._module.Backend(
                self.problem(name, stance)
            )
        return backend

    # ------------------------------------------------------------------ helpers
    def check(self, plan: LocoPlan, formula: Formula | None = None) -> float:
        """The exact monitor's robustness of a bound spec (default: the plan's own spec, else
        the first) on ``plan``."""
        if formula is None:
            formula = self.formulas.get(plan.spec, self.formula)
        return plan.robustness(formula)

    def legs(self, stance: Stance) -> tuple[Stance, ...]:
        """Stance leg of each segment when segment 0 is ``stance``."""
        out = [stance]
        for _ in range(self.N):
            out.append(out[-1].other)
        return tuple(out)

    def alip_guess(
        self,
        x: np.ndarray,
        stance: Stance,
        elapsed: float,
        origin: np.ndarray,
        bounds0: tuple[float, float],
    ) -> LocoPlan:
        """The ALIP baseline's plan from this state (its remaining time clipped into the
        bounds of T^0): the initial guess when there is no previous plan."""
        g = self.gait
        t_rem = float(np.clip(g.T_nom - elapsed, *bounds0))
        T_nom = float(np.clip(g.T_nom, *self.T_bounds))
        alip_gait = dataclasses.replace(
            g,
            T_nom=elapsed + t_rem,
            T_min=min(g.T_min, T_nom),
            T_max=max(g.T_max, elapsed + t_rem),
        )
        first = RomAlipPlanner(alip_gait, n_steps=0).solve(x, stance, elapsed)
        rest = RomAlipPlanner(dataclasses.replace(g, T_nom=T_nom), n_steps=self.N - 1).solve(
            reset(first.x[0, -1]), stance.other, 0.0
        )
        # the exact flow's states (a Taylor rollout of the ALIP footholds would drift away from
        # the gait within a few steps: the LIPM is unstable); eq. 5 holds to about a millimetre
        return LocoPlan(
            x=np.concatenate([first.x, rest.x]),
            u=np.concatenate([first.u, rest.u]),
            T=np.concatenate([first.T, rest.T]),
            stance=self.legs(stance),
            elapsed=elapsed,
            planner=self.name,
            status="alip",
            origin=origin,
        )
