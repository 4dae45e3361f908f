"""Episodes: a planner and the whole-body controller walking Cassie in MuJoCo, with an optional
push, and the verdict.

One control tick per physics step (0.5 ms)::

    mj_step1 -> estimate (step clock, ROM state) -> the reference in use (the planning-latency
    rule of :mod:`stlc.sim.schedule`) -> whole-body torques -> push force -> mj_step2 ->
    contacts -> checks -> log

Outcome of an episode (:class:`Outcome`), the first of these to happen:

- ``fall``: the pelvis below ``pelvis_min`` or a body other than a foot touching the floor;
- ``self-collision``: one of the six capsule pairs (LSRS, LSRT, LSRA, LTRS, LTRT, LARS) at
  distance <= 0 (``Cassie.pair_distances``);
- ``joint-limit``: a joint beyond its range by more than ``joint_tolerance`` (MuJoCo's limits
  are soft constraints: this is the paper's "virtual joint limits enforced");
- ``nan``: the simulation diverged (non-finite state, or a MuJoCo bad-acceleration warning);
- ``ik``: the swing-foot target is out of the leg's reach (the controller's IK fails), or the
  initial pose cannot be built;
- ``not-steady`` (pushed episodes): not back to a steady gait within ``recovery_steps`` steps.
  With k the pushed step, the keyframes (sagittal apex, p_com,x = 0, as in the specs) of step
  k + recovery_steps and of the step after it must lie inside the Riemannian region of the
  nominal gait (:mod:`stlc.loco.riemannian`): what phi_stable asks of the MPC's last step, and
  the recovery test of the ROM loop, applied to the measured robot.
- ``off-stone`` (pushed episodes on stepping stones): a foothold on no stone. On stones there
  is no steady gait to return to: a pushed episode there is ``recovered`` when it walks to its
  end with every foothold on a stone (and at least ``recovery_steps`` + 2 steps after the
  pushed one).

Otherwise ``ok`` (walked the whole duration) or ``recovered``. A pushed episode stops as soon as
the verdict is known when ``stop_when_decided`` is set (the push sweeps). The verdict is
:func:`stlc.loco.romsim.recovery_verdict`, the ROM loop's.

The loop (:class:`_Loop`) is in parts: the push (:class:`_Push`), the failure checks
(:class:`stlc.sim.checks.Checks`), the step records with their keyframes and the verdict
(:class:`_Steps`) and the log (:class:`_Log`). :func:`walk_to_push` walks a pushed
configuration up to the pushed step once and returns a :class:`~stlc.sim.snapshot.Snapshot`,
from which :func:`run_episode` starts every push of those settings (the same episode, bit for
bit). Sweeps over many episodes are :mod:`stlc.sweep`'s.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from stlc.errors import DataError
from stlc.loco.push import Push
from stlc.loco.reference import GaitReference
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams, Stance
from stlc.loco.romsim import JUDGED_STEPS, recovery_verdict
from stlc.loco.stones import LAYOUTS, Stones
from stlc.sim.cassie import SIDES
from stlc.sim.checks import Checks
from stlc.sim.estimator import Estimator, RomEstimate, StepClock
from stlc.sim.ik import IKError
from stlc.sim.planners import PLANNERS
from stlc.sim.scene import Scene
from stlc.sim.schedule import PlanningStats, PlanSchedule, parse_latency
from stlc.sim.snapshot import Snapshot, capture, get_state, is_object, restore, set_state
from stlc.sim.snapshot import snapshot_key as _snapshot_key
from stlc.sim.wbc import WholeBodyController

#: Time (s) a pushed episode needs after ``push_after`` to reach its verdict: up to two steps
#: until the pushed left-stance step begins, then that step and four more.
PUSH_VERDICT_TIME = 3.0

#: Rows of stepping stones of a ``stones`` episode (:meth:`EpisodeConfig.stone_field`).
STONES = 18


@dataclass(frozen=True)
class EpisodeConfig:
    """What to run. Times in s, speed in m/s (forward, the robot's x)."""

    controller: str = "alip"
    duration: float = 20.0
    speed: float = 0.0
    push: Push | None = None
    push_after: float = 3.0
    """Walking time before the pushed left-stance step may begin."""
    recovery_steps: int = 2
    stop_when_decided: bool = False
    plan_every: int = 10
    """Shortest planner period in control ticks (10 = 200 Hz): a planner re-plans as soon as
    its last plan has arrived, at most this often (:mod:`stlc.sim.schedule`)."""
    latency: str | float = "cpu"
    """When a plan reaches the controller after the estimate it was made from: its measured
    ``"cpu"`` time (the default: what the solve takes on an unloaded core, whatever else the
    machine runs) or ``"wall"`` time, or a fixed number of seconds (reproducible runs)."""
    check_every: int = 10
    """Period of the self-collision and joint-limit checks in ticks (10 = 5 ms)."""
    log_every: int = 10
    """Log period in ticks (10 = 200 Hz)."""
    pelvis_min: float = 0.55
    """Pelvis height (m) below which the robot has fallen."""
    joint_tolerance: float = 0.02
    """How far (rad) a joint may sit beyond its range (MuJoCo's soft limit) before it counts."""
    stones: int | None = None
    """Seed of stepping stones for the STL-MPC's stones specs; None: flat ground, no stones."""
    stone_layout: str = "path"
    """The stones of a seed (:data:`stlc.loco.stones.LAYOUTS`): ``"path"``, one under each nominal
    foothold (:meth:`stlc.loco.stones.Stones.scenario`, Fig. 7a), or ``"lattice"``, a jittered
    grid of them around the path (:meth:`~stlc.loco.stones.Stones.lattice`, Fig. 7b); both
    mirrored for the left first stance."""

    def __post_init__(self) -> None:
        if self.controller not in PLANNERS:
            raise DataError(
                f"unknown controller {self.controller!r}: expected one of {', '.join(PLANNERS)}"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise DataError(f"duration must be positive, got {self.duration} s")
        if not math.isfinite(self.speed):
            raise DataError(f"speed must be a finite number, got {self.speed}")
        if self.push is not None and self.speed <= 0:
            raise DataError(
                "a pushed episode needs forward walking (--speed > 0): recovery is judged on the "
                "keyframe (sagittal apex) of the forward gait"
            )
        if self.push is not None and self.duration < self.push_after + PUSH_VERDICT_TIME:
            raise DataError(
                f"a pushed episode needs --duration >= {self.push_after + PUSH_VERDICT_TIME:g} s "
                f"(the push comes after {self.push_after:g} s of walking, the verdict "
                f"{PUSH_VERDICT_TIME:g} s later), got {self.duration:g} s"
            )
        for name in ("plan_every", "check_every", "log_every", "recovery_steps"):
            if getattr(self, name) < 1:
                raise DataError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.stones is not None and (self.stones < 0 or "mpc" not in self.controller):
            raise DataError(f"stones need an STL-MPC controller and a seed >= 0, got "
                            f"{self.controller!r} with seed {self.stones}")  # fmt: skip
        if self.stone_layout not in LAYOUTS:
            raise DataError(f"unknown stone layout {self.stone_layout!r}: expected one of "
                            f"{', '.join(LAYOUTS)}")  # fmt: skip
        if isinstance(self.latency, str):
            parse_latency(self.latency)
        elif not (math.isfinite(self.latency) and self.latency >= 0):
            raise DataError(f"latency must be >= 0 s, got {self.latency}")

    def gait(self, mass: float) -> GaitParams:
        """The gait parameters of the episode (the model's mass, the commanded speed)."""
        return GaitParams(mass=mass, v_nom=self.speed)

    def stone_field(self) -> Stones | None:
        """The stepping stones of the episode: :data:`STONES` footholds' worth (rows) of them
        from the left stance foot at the world origin (the layout depends on the count, so it
        is fixed: a seed is one field whatever the duration; they last ~6 s at 0.3 m/s)."""
        if self.stones is None:
            return None
        return LAYOUTS[self.stone_layout](seed=self.stones, n=STONES,
                                          start=(0.0, 0.0)).mirrored()  # fmt: skip


@dataclass(frozen=True)
class Outcome:
    """The verdict: ``kind`` is ok | recovered | fall | self-collision | joint-limit | nan | ik |
    not-steady | off-stone | error; ``reason`` says what happened in words; ``t`` when it was
    decided."""

    kind: str
    reason: str
    t: float

    @property
    def success(self) -> bool:
        return self.kind in ("ok", "recovered")


@dataclass
class StepRecord:
    """One step: stance leg, start/end times, stance foot point (world) and its keyframe."""

    index: int
    stance: Stance
    t_start: float
    foothold: np.ndarray
    t_end: float = math.nan
    keyframe: np.ndarray | None = None  #: ROM state at the sagittal apex (9), if reached
    rho: float = math.nan  #: rho_riem of the keyframe (pushed episodes)


#: Columns of the episode log (one row every ``log_every`` ticks).
LOG_COLUMNS: tuple[str, ...] = (
    "t", "stance", "phase", "step",
    "p_com_x", "p_com_y", "p_com_z", "v_com_x", "v_com_y", "v_com_z",
    "p_sw_x", "p_sw_y", "p_sw_z", "v_sw_x", "v_sw_y", "v_sw_z",
    "ref_sw_x", "ref_sw_y", "ref_sw_z", "foothold_x", "foothold_y",
    "L_x", "L_y", "L_z",
    "com_x", "com_y", "com_z", "stance_x", "stance_y", "stance_z",
    "pelvis_x", "pelvis_y", "pelvis_z", "roll", "pitch", "yaw",
    "force_left", "force_right", "push_x", "push_y", "ik_error",
    *(f"tau_{i}" for i in range(10)),
)  # fmt: skip


@dataclass
class EpisodeResult:
    """An episode's verdict, log (columns :data:`LOG_COLUMNS`), logged qpos (for snapshots),
    steps, and timing."""

    config: EpisodeConfig
    outcome: Outcome
    log: dict[str, np.ndarray] = field(default_factory=dict)
    qpos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    steps: list[StepRecord] = field(default_factory=list)
    push_step: int | None = None
    push_time: float | None = None
    sim_time: float = 0.0
    wall_time: float = 0.0
    cpu_time: float = 0.0
    """Process CPU time of the control loop (ticks only: the builds below excluded)."""
    build_cpu: float = 0.0
    """Process CPU time of building the episode (scene, planner and its problems)."""
    t_start: float = 0.0
    """Simulated time the loop started from (a snapshot's, else 0)."""
    planning: PlanningStats = field(default_factory=PlanningStats)
    """Solve times and plan ages (:mod:`stlc.sim.schedule`)."""
    from_snapshot: bool = False

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan

    @property
    def rtf_cpu_loop(self) -> float:
        """The control loop's real-time factor on CPU time: simulated seconds per CPU second
        of the loop (one core; the one-off builds excluded, see :attr:`build_cpu`)."""
        ran = self.sim_time - self.t_start
        return ran / self.cpu_time if self.cpu_time > 0 else math.nan

    @property
    def distance(self) -> float:
        """Forward CoM displacement over the episode (m)."""
        x = self.log.get("com_x")
        return float(x[-1] - x[0]) if x is not None and x.size else 0.0

    def summary(self) -> dict[str, object]:
        """One row for tables: configuration, verdict, distance and speed."""
        p = self.config.push
        return {
            "controller": self.config.controller,
            "speed": self.config.speed,
            "force": p.force if p else 0.0,
            "direction": p.direction if p else math.nan,
            "phase": p.phase if p else math.nan,
            "outcome": self.outcome.kind,
            "reason": self.outcome.reason,
            "t_end": self.outcome.t,
            "steps": len(self.steps),
            "distance": self.distance,
            "mean_speed": self.distance / self.sim_time if self.sim_time > 0 else math.nan,
            "rtf": self.rtf,
            **self.planning.summary(),
        }


def _rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (z-y-x Euler angles) of a rotation matrix."""
    return (
        math.atan2(rot[2, 1], rot[2, 2]),
        -math.asin(max(-1.0, min(1.0, rot[2, 0]))),
        math.atan2(rot[1, 0], rot[0, 0]),
    )


def make_planner(config: EpisodeConfig, gait: GaitParams):
    """The planner named by ``config.controller`` for the commanded speed (and the stones)."""
    stones = config.stone_field()
    extra = {} if stones is None else {"stones": stones}
    return PLANNERS[config.controller](gait, (config.speed, 0.0), **extra)


class _Push:
    """The push: from phase ``push.phase`` of the first left-stance step that begins after
    ``push_after`` seconds, for ``push.duration``, in the pelvis heading's frame."""

    def __init__(self, scene: Scene, config: EpisodeConfig) -> None:
        self.scene, self.config, self.push = scene, config, config.push
        self.step: int | None = None  #: index of the pushed step, once the push began
        self.t = math.nan  #: when it began
        self.on = False
        self.force = np.zeros(2)

    def waiting_in(self, est: RomEstimate) -> bool:
        """``est`` lies in the step to be pushed, before the push."""
        return (self.push is not None and self.step is None and est.stance is Stance.LEFT
                and est.t_touchdown >= self.config.push_after)  # fmt: skip

    def update(self, est: RomEstimate, step: int) -> None:
        """Start or end the push force for the tick of ``est`` (``step``: the current step)."""
        if self.waiting_in(est) and est.phase >= self.push.phase:
            self.step, self.t, self.on = step, est.t, True
            self.force = self.push.vector(est.pelvis_yaw)
            self.scene.set_pelvis_force(self.force)
        if self.on and est.t >= self.t + self.push.duration:
            self.on, self.force = False, np.zeros(2)
            self.scene.set_pelvis_force(self.force)


class _Steps:
    """The step records with their keyframes (sagittal apex p_com,x = 0) and, for pushed
    episodes, the keyframes' rho_riem in the nominal gait's region."""

    def __init__(self, config: EpisodeConfig, gait: GaitParams, origin: np.ndarray,
                 t0: float) -> None:  # fmt: skip
        self.box = RiemannianBox.of(gait) if config.push is not None else None
        self.records = [StepRecord(0, Stance.LEFT, t0, origin)]
        self._prev_x = math.nan

    def begin(self, est: RomEstimate) -> None:
        """A touchdown: close the current step, open the next."""
        self.records[-1].t_end = est.t
        self.records.append(StepRecord(len(self.records), est.stance, est.t, est.origin.copy()))
        self._prev_x = math.nan  # a step that starts with the CoM ahead has no keyframe

    def observe(self, est: RomEstimate) -> None:
        """Record the keyframe of the current step when the CoM passes over the foot."""
        last = self.records[-1]
        if last.keyframe is None and self._prev_x < 0.0 <= est.p_com[0]:
            last.keyframe = est.x
            if self.box is not None:
                last.rho = float(self.box.rho(est.x, est.stance))
        self._prev_x = est.p_com[0]

    def verdict(self, config: EpisodeConfig, push_step: int | None, t: float,
                final: bool = False) -> Outcome | None:  # fmt: skip
        """The recovery verdict once the keyframes it needs exist (None: not yet decided):
        :func:`stlc.loco.romsim.recovery_verdict` on the steps ``recovery_steps`` and
        ``recovery_steps + 1`` after the pushed one (the configuration is the caller's: a
        snapshot's step table serves every push)."""
        if config.push is None:
            return None
        stones = config.stone_field()
        if stones is not None:
            return self._on_stones(config, stones, push_step, t, final)
        if push_step is None:
            if not final:
                return None
            return Outcome("not-steady", "not-steady: the episode ended before the push", t)
        first = push_step + config.recovery_steps
        ended = [s for s in self.records[first : first + JUDGED_STEPS] if not math.isnan(s.t_end)]
        rhos = [None if s.keyframe is None else s.rho for s in ended]
        recovered, reason = recovery_verdict(rhos, config.recovery_steps, JUDGED_STEPS)
        if recovered is False:
            return Outcome("not-steady", f"not-steady: {reason}", t)
        if recovered is None:
            if not final:
                return None
            return Outcome("not-steady", "not-steady: the episode ended before the verdict", t)
        if config.stop_when_decided or final:
            return Outcome("recovered", f"recovered from {config.push}", t)
        return None

    def _on_stones(self, config: EpisodeConfig, stones: Stones, push_step: int | None,
                   t: float, final: bool) -> Outcome | None:  # fmt: skip
        """The verdict of a pushed episode on stepping stones, where no steady gait is there to
        return to: ``off-stone`` at the first foothold off every stone, else ``recovered`` when
        the episode walks to its end ``recovery_steps + JUDGED_STEPS`` steps or more after the
        pushed one."""
        feet = np.array([s.foothold[:2] for s in self.records])
        off = np.flatnonzero(stones.margin(feet) <= 0)
        if off.size:
            j = int(off[0])
            return Outcome("off-stone", f"off-stone: the foothold of step {j} at "
                           f"({feet[j, 0]:.3f}, {feet[j, 1]:.3f}) m is on no stone", t)  # fmt: skip
        if not final:
            return None
        if push_step is None:
            return Outcome("not-steady", "not-steady: the episode ended before the push", t)
        if len(self.records) - 1 - push_step < config.recovery_steps + JUDGED_STEPS:
            return Outcome("not-steady", "not-steady: the episode ended before the verdict", t)
        return Outcome("recovered", f"recovered from {config.push}: walked on, every foothold "
                       "on a stone", t)  # fmt: skip


class _Log:
    """The episode log (:data:`LOG_COLUMNS`) and the logged qpos."""

    def __init__(self) -> None:
        self.rows: list[list[float]] = []
        self.qpos: list[np.ndarray] = []

    def add(self, row: list[float], qpos: np.ndarray) -> None:
        self.rows.append(row)
        self.qpos.append(qpos.copy())

    def store(self, result: EpisodeResult) -> None:
        rows = self.rows
        result.log = {c: np.array([r[k] for r in rows]) for k, c in enumerate(LOG_COLUMNS)}
        result.qpos = np.array(self.qpos)


class _Loop:
    """One episode in progress: the scene, the planner, the controller and everything the loop
    carries from tick to tick (what a :class:`~stlc.sim.snapshot.Snapshot` saves)."""

    #: The loop's attributes a snapshot captures (the clock first: it is saved as it was
    #: before the tick's estimate).
    STATE = ("clock", "estimator", "wbc", "planner", "schedule", "steps", "log", "ref")

    def __init__(self, config: EpisodeConfig, planner=None, scene: Scene | None = None,
                 hook: Callable[[Scene, RomEstimate], None] | None = None) -> None:  # fmt: skip
        self.config, self.hook = config, hook
        self.scene = scene = Scene() if scene is None else scene
        d = scene.data
        gait = config.gait(scene.robot.mass)
        scene.reset_on_gait(gait, Stance.LEFT)  # raises IKError
        self.planner = make_planner(config, gait) if planner is None else planner
        self.planner.reset()
        self.schedule = PlanSchedule(self.planner, gait, config.latency,
                                     config.plan_every * scene.model.opt.timestep)
        self.clock = StepClock(Stance.LEFT, float(d.time), gait.T_nom)
        self.estimator = Estimator(scene, self.clock)
        self.wbc = WholeBodyController(scene)
        self.checks = Checks(scene, config.pelvis_min, config.joint_tolerance)
        self.push = _Push(scene, config)
        self.steps = _Steps(config, gait, scene.robot.foot_point(d, "left"), float(d.time))
        self.log = _Log()
        self.ref: GaitReference | None = None
        self.tick = 0
        self.n = round(config.duration / scene.model.opt.timestep)

    # --- snapshots --------------------------------------------------------------------------

    def snapshot(self, clock_state: dict) -> Snapshot:
        """The loop's state now, at the start of tick ``self.tick`` (``clock_state``: the
        clock's capture from before this tick's estimate)."""
        seen = {id(self.clock)}
        parts = {"clock": clock_state}
        for name in self.STATE[1:]:
            value = getattr(self, name)
            parts[name] = capture(value, seen) if is_object(value) else copy.deepcopy(value)
        return Snapshot(key=_snapshot_key(self.config), tick=self.tick,
                        mj_state=get_state(self.scene.model, self.scene.data), parts=parts)

    def restore(self, snapshot: Snapshot) -> None:
        """Continue from a snapshot of the same settings."""
        if snapshot.key != _snapshot_key(self.config):
            raise DataError("the snapshot was made for other settings (controller, speed, config "
                            "or code version) than this episode's")  # fmt: skip
        set_state(self.scene.model, self.scene.data, snapshot.mj_state)
        for name, value in snapshot.parts.items():
            if name in self.STATE and is_object(getattr(self, name)):
                restore(getattr(self, name), value)
            else:
                setattr(self, name, copy.deepcopy(value))
        self.tick = snapshot.tick

    # --- the loop ---------------------------------------------------------------------------

    def run(self, bar=None, walk_to_push: bool = False) -> Outcome | Snapshot | None:
        """Run ticks until an outcome (returned), the end of the episode (None) or, with
        ``walk_to_push``, the start of the step to be pushed (its :class:`Snapshot`)."""
        m, d, config = self.scene.model, self.scene.data, self.config
        for i in range(self.tick, self.n):
            self.tick = i
            clock_state = capture(self.clock) if walk_to_push else None
            mujoco.mj_step1(m, d)
            est = self.estimator.estimate()
            if walk_to_push and self.push.waiting_in(est):
                return self.snapshot(clock_state)
            if est.switched:
                self.steps.begin(est)
                outcome = self.steps.verdict(config, self.push.step, est.t)
                if outcome is not None:
                    return outcome
            self.steps.observe(est)
            current = len(self.steps.records) - 1
            self.push.update(est, current)
            ref = self.schedule.reference(est)
            if ref is not self.ref:
                self.ref = ref
                self.clock.duration = max(ref.touchdown_time - self.clock.t_touchdown, 1e-3)
            tau = self.wbc.torques(est, self.ref)
            if self.hook is not None:
                self.hook(self.scene, est)
            mujoco.mj_step2(m, d)
            outcome = self._check(i)
            if outcome is not None:
                return outcome
            if i % config.log_every == 0:
                self.log.add(_row(est, self.ref, self.push.force, self.wbc, tau, current), d.qpos)
                if bar is not None and i % 1000 == 0:
                    bar.update(round(float(d.time), 3) - bar.n)
        self.tick = self.n
        return None

    def _check(self, i: int) -> Outcome | None:
        """The failure checks after a physics step (fall and NaN every tick, self-collision
        and joint limits every ``check_every``)."""
        d, checks = self.scene.data, self.checks
        contacts = self.estimator.observe_contacts()
        if checks.diverged(full=i % self.config.check_every == 0):
            return Outcome("nan", f"nan: the simulation diverged at t = {d.time:.3f} s",
                           float(d.time))  # fmt: skip
        failure = checks.fall(contacts.fall_contact)
        if failure is None and i % self.config.check_every == 0:
            failure = checks.self_collision() or checks.joint_limit()
        if failure is not None:
            return Outcome(failure.split(":")[0], failure, float(d.time))
        return None

    def result(self, outcome: Outcome | None, wall_time: float) -> EpisodeResult:
        """The episode's result once the loop stopped (``outcome`` None: it ran to the end)."""
        t = float(self.scene.data.time)
        if outcome is None:
            self.steps.records[-1].t_end = t
            outcome = self.steps.verdict(self.config, self.push.step, t, final=True)
        result = EpisodeResult(self.config, outcome or Outcome("ok", "walked", t))
        result.steps, result.push_step = self.steps.records, self.push.step
        result.push_time = None if self.push.step is None else self.push.t
        result.sim_time, result.wall_time = t, wall_time
        result.planning = self.schedule.stats
        self.log.store(result)
        return result


def run_episode(
    config: EpisodeConfig,
    planner=None,
    scene: Scene | None = None,
    hook: Callable[[Scene, RomEstimate], None] | None = None,
    progress: bool = False,
    snapshot: Snapshot | None = None,
) -> EpisodeResult:
    """Run one episode and return its verdict and log (never raises for a failure of the robot
    or of the controller: those are outcomes).

    ``planner`` (a :class:`stlc.sim.schedule.ReferencePlanner`) defaults to
    ``config.controller``; ``hook(scene, estimate)`` runs every tick before the physics step
    (tests inject faults with it). ``snapshot`` (from :func:`walk_to_push` for the same
    settings) starts the episode where the snapshot was taken instead of walking there; the
    result is the same, the walk's log included, and ``wall_time`` counts only this run.
    """
    tic, cpu = time.perf_counter(), time.process_time()
    try:
        loop = _Loop(config, planner, scene, hook)
    except IKError as err:
        return EpisodeResult(config, Outcome("ik", f"ik: initial pose: {err}", 0.0))
    if snapshot is not None:
        loop.restore(snapshot)
    t_start, built = float(loop.scene.data.time), time.process_time()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(config.duration, 3), unit="sim s", leave=False, mininterval=0.5)
    try:
        outcome = loop.run(bar)
    except IKError as err:
        outcome = Outcome("ik", str(err), float(loop.scene.data.time))
    finally:
        if bar is not None:
            bar.close()
    result = loop.result(outcome, time.perf_counter() - tic)
    result.cpu_time, result.build_cpu = time.process_time() - built, built - cpu
    result.t_start, result.from_snapshot = t_start, snapshot is not None
    return result


def walk_to_push(config: EpisodeConfig, scene: Scene | None = None) -> Snapshot:
    """Walk a pushed configuration's unpushed gait up to the step to be pushed and return the
    loop's state there (see :mod:`stlc.sim.snapshot`). Raises :class:`DataError` if the
    walk fails or ends before that step (no pushed episode of these settings could start)."""
    if config.push is None:
        raise DataError("walk_to_push needs a pushed configuration")
    tic = time.perf_counter()
    try:
        loop = _Loop(config, scene=scene)
        out = loop.run(walk_to_push=True)
    except IKError as err:
        raise DataError(f"the walk to the pushed step failed: {err}") from None
    if not isinstance(out, Snapshot):
        why = "it ended" if out is None else out.reason
        raise DataError(f"the walk to the pushed step did not get there: {why}")
    out.walk_time = time.perf_counter() - tic
    return out


def _row(
    est: RomEstimate, ref: GaitReference, force: np.ndarray, wbc: WholeBodyController,
    tau: np.ndarray, step: int,
) -> list[float]:  # fmt: skip
    p_ref = ref.swing.at(est.t)[0]
    com = est.origin + est.p_com
    return [
        est.t, est.stance.sign, est.phase, step,
        *est.p_com, *est.v_com, *est.p_sw, *est.v_sw, *p_ref, *ref.footholds[0, :2], *est.L,
        *com, *est.origin, *est.pelvis_pos, *_rpy(est.pelvis_rot),
        est.foot_force[SIDES[0]], est.foot_force[SIDES[1]], *force, wbc.ik_error, *tau,
    ]  # fmt: skip
