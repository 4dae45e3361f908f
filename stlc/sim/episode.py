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

Otherwise ``ok`` (walked the whole duration) or ``recovered``. A pushed episode stops as soon as
the verdict is known when ``stop_when_decided`` is set (the push sweeps).

:func:`run_batch` runs many episodes (optionally in worker processes); an episode that raises
anything becomes an ``error`` outcome and the batch goes on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from stlc.errors import DataError
from stlc.loco.push import Push
from stlc.loco.reference import GaitReference
from stlc.loco.riemannian import RiemannianBox
from stlc.loco.rom import GaitParams, Stance
from stlc.sim.cassie import PAIRS, SIDES
from stlc.sim.estimator import Estimator, RomEstimate, StepClock
from stlc.sim.ik import IKError
from stlc.sim.planners import PLANNERS
from stlc.sim.scene import Scene
from stlc.sim.schedule import PlanningStats, PlanSchedule, parse_latency
from stlc.sim.wbc import WholeBodyController

#: Time (s) a pushed episode needs after ``push_after`` to reach its verdict: up to two steps
#: until the pushed left-stance step begins, then that step and four more.
PUSH_VERDICT_TIME = 3.0

_BAD_STATE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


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
        if isinstance(self.latency, str):
            parse_latency(self.latency)
        elif not (math.isfinite(self.latency) and self.latency >= 0):
            raise DataError(f"latency must be >= 0 s, got {self.latency}")

    def gait(self, mass: float) -> GaitParams:
        """The gait parameters of the episode (the model's mass, the commanded speed)."""
        return GaitParams(mass=mass, v_nom=self.speed)


@dataclass(frozen=True)
class Outcome:
    """The verdict: ``kind`` is ok | recovered | fall | self-collision | joint-limit | nan | ik |
    not-steady | error; ``reason`` says what happened in words; ``t`` when it was decided."""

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
    planning: PlanningStats = field(default_factory=PlanningStats)
    """Solve times and plan ages (:mod:`stlc.sim.schedule`)."""

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan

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


class _Checks:
    """The failure checks on the scene's current state."""

    def __init__(self, scene: Scene, config: EpisodeConfig) -> None:
        m = scene.model
        self.scene, self.config = scene, config
        self.limited = [
            (m.joint(j).name, m.jnt_qposadr[j], *m.jnt_range[j])
            for j in range(m.njnt)
            if m.jnt_limited[j] and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ]
        self.warnings = self._warning_count()

    def _warning_count(self) -> int:
        return sum(self.scene.data.warning[w].number for w in _BAD_STATE)

    def diverged(self, full: bool = True) -> bool:
        """MuJoCo's bad-state warnings (set, with a reset of the data, the moment the state goes
        non-finite); with ``full`` also a finiteness check of qpos and qvel."""
        if self._warning_count() > self.warnings:
            return True
        d = self.scene.data
        return full and not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def fall(self, fall_contact: str | None) -> str | None:
        if fall_contact is not None:
            return f"fall: {fall_contact} touched the ground"
        z = self.scene.data.xpos[self.scene.robot.pelvis][2]
        if z < self.config.pelvis_min:
            return f"fall: pelvis at {z:.2f} m, below {self.config.pelvis_min} m"
        return None

    def self_collision(self) -> str | None:
        dist = self.scene.robot.pair_distances(self.scene.data)
        i = int(np.argmin(dist))
        if dist[i] > 0:
            return None
        return f"self-collision: {PAIRS[i]} (distance {dist[i] * 1e3:.1f} mm)"

    def joint_limit(self) -> str | None:
        q, tol = self.scene.data.qpos, self.config.joint_tolerance
        for name, adr, lo, hi in self.limited:
            if q[adr] < lo - tol or q[adr] > hi + tol:
                return (
                    f"joint-limit: {name} at {math.degrees(q[adr]):.1f} deg, range "
                    f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}]"
                )
        return None


def make_planner(config: EpisodeConfig, gait: GaitParams):
    """The planner named by ``config.controller`` for the commanded speed."""
    return PLANNERS[config.controller](gait, (config.speed, 0.0))


def run_episode(
    config: EpisodeConfig,
    planner=None,
    scene: Scene | None = None,
    hook: Callable[[Scene, RomEstimate], None] | None = None,
    progress: bool = False,
) -> EpisodeResult:
    """Run one episode and return its verdict and log (never raises for a failure of the robot
    or of the controller: those are outcomes).

    ``planner`` (a :class:`stlc.sim.schedule.ReferencePlanner`) defaults to
    ``config.controller``; ``hook(scene, estimate)`` runs every tick before the physics step
    (tests inject faults with it).
    """
    scene = Scene() if scene is None else scene
    m, d = scene.model, scene.data
    gait = config.gait(scene.robot.mass)
    result = EpisodeResult(config, Outcome("ok", "walked", 0.0))
    try:
        scene.reset_on_gait(gait, Stance.LEFT)
    except IKError as err:
        result.outcome = Outcome("ik", f"ik: initial pose: {err}", 0.0)
        return result
    planner = make_planner(config, gait) if planner is None else planner
    planner.reset()
    schedule = PlanSchedule(planner, gait, config.latency, config.plan_every * m.opt.timestep)
    box = RiemannianBox.of(gait) if config.push is not None else None
    clock = StepClock(Stance.LEFT, float(d.time), gait.T_nom)
    estimator = Estimator(scene, clock)
    wbc = WholeBodyController(scene)
    checks = _Checks(scene, config)
    origin0 = scene.robot.foot_point(d, "left")
    steps = [StepRecord(0, Stance.LEFT, float(d.time), origin0)]
    rows: list[list[float]] = []
    qpos: list[np.ndarray] = []
    push = config.push
    push_step: int | None = None
    push_on = False
    push_t = math.nan
    force = np.zeros(2)
    ref: GaitReference | None = None
    prev_x = math.nan
    n = round(config.duration / m.opt.timestep)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(config.duration, 3), unit="sim s", leave=False, mininterval=0.5)
    outcome: Outcome | None = None
    tic = time.perf_counter()
    try:
        for i in range(n):
            mujoco.mj_step1(m, d)
            est = estimator.estimate()
            if est.switched:
                steps[-1].t_end = est.t
                steps.append(StepRecord(len(steps), est.stance, est.t, est.origin.copy()))
                prev_x = math.nan  # a step that starts with the CoM ahead has no keyframe
                outcome = _verdict(config, steps, push_step, box, est.t)
                if outcome is not None:
                    break
            if steps[-1].keyframe is None and prev_x < 0.0 <= est.p_com[0]:
                steps[-1].keyframe = est.x
                if box is not None:
                    steps[-1].rho = float(box.rho(est.x, est.stance))
            prev_x = est.p_com[0]
            # the push
            if (
                push is not None
                and push_step is None
                and est.stance is Stance.LEFT
                and est.t_touchdown >= config.push_after
                and est.phase >= push.phase
            ):
                push_step, push_t, push_on = len(steps) - 1, est.t, True
                force = push.vector(est.pelvis_yaw)
                scene.set_pelvis_force(force)
            if push_on and est.t >= push_t + push.duration:
                push_on, force = False, np.zeros(2)
                scene.set_pelvis_force(force)
            new = schedule.reference(est)
            if new is not ref:
                ref = new
                clock.duration = max(ref.touchdown_time - clock.t_touchdown, 1e-3)
            tau = wbc.torques(est, ref)
            if hook is not None:
                hook(scene, est)
            mujoco.mj_step2(m, d)
            contacts = estimator.observe_contacts()
            if checks.diverged(full=i % config.check_every == 0):
                outcome = Outcome(
                    "nan", f"nan: the simulation diverged at t = {d.time:.3f} s", float(d.time)
                )
                break
            failure = checks.fall(contacts.fall_contact)
            if failure is None and i % config.check_every == 0:
                failure = checks.self_collision() or checks.joint_limit()
            if failure is not None:
                outcome = Outcome(failure.split(":")[0], failure, float(d.time))
                break
            if i % config.log_every == 0:
                rows.append(_row(est, ref, force, wbc, tau, len(steps) - 1))
                qpos.append(d.qpos.copy())
                if bar is not None and i % 1000 == 0:
                    bar.update(round(float(d.time), 3) - bar.n)
    except IKError as err:
        outcome = Outcome("ik", str(err), float(d.time))
    finally:
        if bar is not None:
            bar.close()
    result.wall_time = time.perf_counter() - tic
    result.sim_time = float(d.time)
    if outcome is None:
        steps[-1].t_end = float(d.time)
        outcome = _verdict(config, steps, push_step, box, float(d.time), final=True)
    result.outcome = outcome or Outcome("ok", "walked", float(d.time))
    result.steps, result.push_step = steps, push_step
    result.push_time = None if push_step is None else push_t
    result.log = {c: np.array([r[k] for r in rows]) for k, c in enumerate(LOG_COLUMNS)}
    result.qpos = np.array(qpos)
    result.planning = schedule.stats
    return result


def _verdict(
    config: EpisodeConfig,
    steps: list[StepRecord],
    push_step: int | None,
    box: RiemannianBox | None,
    t: float,
    final: bool = False,
) -> Outcome | None:
    """The recovery verdict once the keyframes it needs exist (None: not yet decided)."""
    if config.push is None:
        return None
    if push_step is None:
        if not final:
            return None
        return Outcome("not-steady", "not-steady: the episode ended before the push", t)
    first = push_step + config.recovery_steps
    judged = [s for s in steps[first : first + 2] if not math.isnan(s.t_end)]
    if len(judged) < 2 and not final:
        return None
    for s in judged:
        if s.keyframe is None:
            return Outcome(
                "not-steady",
                f"not-steady: step {s.index - push_step} after the push has no keyframe (the CoM "
                "never passed over the stance foot)",
                t,
            )
        if not s.rho > 0:
            return Outcome(
                "not-steady",
                f"not-steady: keyframe of step {s.index - push_step} after the push is outside "
                f"the Riemannian region (rho = {s.rho:.2f})",
                t,
            )
    if len(judged) < 2:
        return Outcome("not-steady", "not-steady: the episode ended before the verdict", t)
    if config.stop_when_decided or final:
        return Outcome("recovered", f"recovered from {config.push}", t)
    return None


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


def _run_one(config: EpisodeConfig) -> EpisodeResult:
    try:
        return run_episode(config)
    except Exception as err:  # a batch never dies because one episode failed
        return EpisodeResult(config, Outcome("error", f"error: {type(err).__name__}: {err}", 0.0))


def run_batch(
    configs: Sequence[EpisodeConfig], workers: int = 1, progress: bool = True
) -> list[EpisodeResult]:
    """Run episodes (in ``workers`` processes when > 1); results in the order of ``configs``.
    An episode that raises becomes an ``error`` outcome; the others are unaffected."""
    from tqdm import tqdm

    configs = list(configs)
    if workers <= 1:
        it = map(_run_one, configs)
        return list(tqdm(it, total=len(configs), disable=not progress, unit="episode"))
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(workers) as pool:
        it = pool.imap(_run_one, configs)
        return list(tqdm(it, total=len(configs), disable=not progress, unit="episode"))
