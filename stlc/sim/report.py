"""Episode outputs: CSV log, step table, JSON summary, PNG plots and snapshots.

Files written by :func:`write_episode` into a directory:

- ``log.csv``: the episode log (:data:`stlc.sim.episode.LOG_COLUMNS`, 200 Hz by default);
- ``steps.csv``: one row per step (stance, times, foothold, keyframe, rho_riem);
- ``summary.json``: configuration, outcome, distance, mean speed, real-time factor;
- ``top.png``: CoM path and footholds seen from above (the push as an arrow);
- ``height.png``: pelvis height and CoM height above the stance foot, steps and push marked;
- ``phase.png``: sagittal and lateral phase portraits in the stance-foot frame, keyframes marked;
- ``snapshot_*.png``: a few rendered frames, when offscreen rendering works (MUJOCO_GL=egl or
  osmesa); otherwise the reason is returned instead.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import asdict

import numpy as np

from stlc.loco.riemannian import RiemannianBox
from stlc.sim.episode import LOG_COLUMNS, EpisodeResult


def write_episode(result: EpisodeResult, out: str, snapshots: int = 4) -> list[str]:
    """Write every output of an episode into directory ``out``; returns the notes to print
    (e.g. why snapshots were skipped)."""
    os.makedirs(out, exist_ok=True)
    write_log(result, os.path.join(out, "log.csv"))
    write_steps(result, os.path.join(out, "steps.csv"))
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary(result), f, indent=2)
    notes = []
    if result.log.get("t") is not None and result.log["t"].size:
        plot_top(result, os.path.join(out, "top.png"))
        plot_height(result, os.path.join(out, "height.png"))
        plot_phase(result, os.path.join(out, "phase.png"))
        if snapshots > 0:
            note = render_snapshots(result, out, snapshots)
            if note:
                notes.append(note)
    return notes


def summary(result: EpisodeResult) -> dict[str, object]:
    """JSON-ready summary of an episode."""
    cfg = asdict(result.config)
    cfg["push"] = str(result.config.push) if result.config.push else None
    row = result.summary()
    return {
        "config": cfg,
        "outcome": result.outcome.kind,
        "reason": result.outcome.reason,
        "t_end": result.outcome.t,
        "steps": row["steps"],
        "distance_m": row["distance"],
        "mean_speed_mps": row["mean_speed"],
        "push_time": result.push_time,
        "sim_time_s": result.sim_time,
        "wall_time_s": result.wall_time,
        "real_time_factor": result.rtf,
        "planning": result.planning.summary(),
        "stones_rho": stones_rho(result),
    }


def gait_figures(result: EpisodeResult, settle: float) -> dict[str, object]:
    """The figures of an unpushed walk (issue 13's acceptance 1; ``bench/sim_walk.py``): after
    ``settle`` seconds the mean forward speed and lateral drift (CoM fits), the whole steps'
    lengths, widths and durations (mean, std), every keyframe's rho_riem in the nominal box
    (min, mean), the real-time factors on CPU time (the loop's, ``rtf_cpu_loop``; with the
    one-off builds, ``rtf_cpu``) and the planning statistics."""
    log, steps = result.log, result.steps
    t = log["t"]
    late = t >= settle
    speed = float(np.polyfit(t[late], log["com_x"][late], 1)[0]) if late.sum() > 2 else math.nan
    drift = float(np.polyfit(t[late], log["com_y"][late], 1)[0]) if late.sum() > 2 else math.nan
    # whole steps only: the last one is cut by the end of the episode
    done = [s for s in steps[:-1] if s.t_start >= settle]
    feet = np.array([s.foothold for s in done])
    d = np.diff(feet, axis=0) if len(feet) > 1 else np.zeros((0, 3))
    durations = np.array([s.t_end - s.t_start for s in done])
    box = RiemannianBox.of(result.config.gait(mass=1.0))  # the box does not depend on the mass
    rho = [float(box.rho(s.keyframe, s.stance)) for s in done if s.keyframe is not None]
    cpu = result.cpu_time + result.build_cpu
    out = {
        "outcome": result.outcome.kind,
        "steps": len(done),
        "speed": speed,
        "lateral_drift": drift,
        "length_mean": float(d[:, 0].mean()) if len(d) else math.nan,
        "length_std": float(d[:, 0].std()) if len(d) else math.nan,
        "width_mean": float(np.abs(d[:, 1]).mean()) if len(d) else math.nan,
        "width_std": float(np.abs(d[:, 1]).std()) if len(d) else math.nan,
        "T_mean": float(durations.mean()) if durations.size else math.nan,
        "T_std": float(durations.std()) if durations.size else math.nan,
        "rho_min": min(rho) if rho else math.nan,
        "rho_mean": float(np.mean(rho)) if rho else math.nan,
        "keyframes": len(rho),
        "rtf_cpu": result.sim_time / cpu if cpu > 0 else math.nan,
        "rtf_cpu_loop": result.rtf_cpu_loop,
        "build_cpu": result.build_cpu,
    }
    out.update(result.planning.summary())
    return out


def stones_rho(result: EpisodeResult) -> float | None:
    """The monitor's ``on_stones`` robustness of the episode's footholds (> 0: every stance
    foot on a stone), None without stones."""
    stones = result.config.stone_field()
    if stones is None or not result.steps:
        return None
    from stlc.loco.specs import on_stones

    return on_stones(np.array([s.foothold[:2] for s in result.steps]), stones)


def write_log(result: EpisodeResult, path: str) -> None:
    """The episode log as CSV."""
    cols = [result.log.get(c, np.zeros(0)) for c in LOG_COLUMNS]  # empty: failed at t = 0
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(LOG_COLUMNS)
        for row in zip(*cols, strict=True):
            w.writerow([f"{v:.6g}" for v in row])


def write_steps(result: EpisodeResult, path: str) -> None:
    """One row per step: index, stance, t_start, t_end, foothold (world), keyframe, rho."""
    names = ("p_com_x", "p_com_y", "p_com_z", "v_com_x", "v_com_y", "v_com_z",
             "p_sw_x", "p_sw_y", "p_sw_z")  # fmt: skip
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "stance", "t_start", "t_end", "foot_x", "foot_y", "foot_z",
                    *(f"key_{n}" for n in names), "rho_riem", "pushed"])  # fmt: skip
        for s in result.steps:
            key = s.keyframe if s.keyframe is not None else np.full(9, math.nan)
            w.writerow([s.index, s.stance.name.lower(), f"{s.t_start:.4f}", f"{s.t_end:.4f}",
                        *(f"{v:.4f}" for v in s.foothold), *(f"{v:.4f}" for v in key),
                        f"{s.rho:.4f}", int(s.index == result.push_step)])  # fmt: skip


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_push(ax, result: EpisodeResult) -> None:
    """The push as a red arrow (0.3 m long, in its direction) from the CoM where it began."""
    if result.push_time is None:
        return
    L = result.log
    i = min(int(np.searchsorted(L["t"], result.push_time)), L["t"].size - 1)
    p = result.config.push
    v = p.vector(float(L["yaw"][i])) / max(p.force, 1e-9) * 0.3
    ax.annotate("", xy=(L["com_x"][i] + v[0], L["com_y"][i] + v[1]),
                xytext=(L["com_x"][i], L["com_y"][i]),
                arrowprops={"arrowstyle": "->", "color": "red", "lw": 2})  # fmt: skip
    ax.plot([], [], color="red", label=f"push {p}")


def plot_top(result: EpisodeResult, path: str) -> None:
    """CoM path and footholds from above; the push as an arrow at the CoM where it began."""
    plt = _plt()
    L = result.log
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(L["com_x"], L["com_y"], lw=1.2, label="CoM")
    stones = result.config.stone_field()
    if stones is not None:
        for i, c in enumerate(stones.corners()):
            ax.fill(c[:, 0], c[:, 1], color="0.8", zorder=0, label="stones" if i == 0 else None)
    for side, mark in (("LEFT", "^"), ("RIGHT", "v")):
        f = np.array([s.foothold for s in result.steps if s.stance.name == side])
        if f.size:
            ax.plot(f[:, 0], f[:, 1], mark, ms=7, ls="none", label=f"{side.lower()} foothold")
    draw_push(ax, result)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{result.config.controller}: {result.outcome.reason}")
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_height(result: EpisodeResult, path: str) -> None:
    """Pelvis height and CoM height above the stance foot over time."""
    plt = _plt()
    L = result.log
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(L["t"], L["pelvis_z"], label="pelvis height (m)")
    ax.plot(L["t"], L["p_com_z"], label="CoM above stance foot (m)")
    for s in result.steps[1:]:
        ax.axvline(s.t_start, color="0.85", lw=0.6, zorder=0)
    if result.push_time is not None:
        ax.axvspan(result.push_time, result.push_time + result.config.push.duration,
                   color="red", alpha=0.2, label="push")  # fmt: skip
    ax.axhline(result.config.pelvis_min, color="k", ls=":", lw=0.8, label="fall threshold")
    ax.set_xlabel("t (s)")
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_phase(result: EpisodeResult, path: str) -> None:
    """Phase portraits (stance-foot frame): p_com,x vs v_com,x and p_com,y vs v_com,y."""
    plt = _plt()
    L = result.log
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    left = L["stance"] > 0
    keys = [s for s in result.steps if s.keyframe is not None]
    portraits = (("p_com_x", "v_com_x", "sagittal"), ("p_com_y", "v_com_y", "lateral"))
    for ax, (p, v, name) in zip(axes, portraits, strict=True):
        for mask, label in ((left, "left stance"), (~left, "right stance")):
            ax.plot(np.where(mask, L[p], np.nan), np.where(mask, L[v], np.nan), lw=0.8,
                    label=label)  # fmt: skip
        k = 0 if name == "sagittal" else 1
        if keys:
            kf = np.array([s.keyframe for s in keys])
            ax.plot(kf[:, k], kf[:, 3 + k], "k.", ms=5, label="keyframes")
        ax.set_xlabel(f"{p} (m)")
        ax.set_ylabel(f"{v} (m/s)")
        ax.set_title(name)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


class _Frames:
    """Offscreen renderer of logged poses (the floor and the meshes, the tracking camera)."""

    def __init__(self, result: EpisodeResult, height: int = 480, width: int = 640) -> None:
        import mujoco

        from stlc.sim.scene import build_model

        self.mujoco, self.result = mujoco, result
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 0, 1, 0, 0, 0]  # the floor and the meshes, no capsules

    def at(self, t: float) -> np.ndarray:
        """The frame (height, width, 3) of the logged pose nearest after time ``t``."""
        times = self.result.log["t"]
        i = min(int(np.searchsorted(times, t)), times.size - 1)
        self.data.qpos[:] = self.result.qpos[i]
        self.mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera="track", scene_option=self.option)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def _open_frames(result: EpisodeResult) -> tuple[_Frames | None, str]:
    """A renderer, or why there is none (no offscreen GL context)."""
    try:
        return _Frames(result), ""
    except Exception as err:  # no GL context: MUJOCO_GL unset or unusable
        return None, (
            f"offscreen rendering failed ({type(err).__name__}: {err}); set MUJOCO_GL=egl or "
            "MUJOCO_GL=osmesa"
        )


def render_snapshots(result: EpisodeResult, out: str, count: int) -> str | None:
    """Render ``count`` frames (spread over the episode, the push included) as PNGs.

    Returns None on success, else why rendering was skipped (no offscreen GL)."""
    if result.qpos.size == 0:
        return None
    t = result.log["t"]
    times = list(np.linspace(t[0], t[-1], count))
    if result.push_time is not None:
        times[min(range(count), key=lambda k: abs(times[k] - result.push_time))] = (
            result.push_time + result.config.push.duration
        )
    frames, why = _open_frames(result)
    if frames is None:
        return f"snapshots skipped: {why}"
    plt = _plt()
    try:
        for k, tk in enumerate(sorted(times)):
            i = min(int(np.searchsorted(t, tk)), t.size - 1)
            plt.imsave(os.path.join(out, f"snapshot_{k}_t{t[i]:.2f}.png"), frames.at(tk))
    finally:
        frames.close()
    return None


def render_video(result: EpisodeResult, path: str, fps: int = 30, slowdown: float = 1.0) -> str:
    """The episode as an MP4 video (``fps`` frames per second of video, ``slowdown`` times
    slower than real time). Needs offscreen GL and the ``video`` extra (imageio-ffmpeg).
    Returns a line saying what was written; raises DataError when it cannot be written."""
    from stlc.errors import DataError

    try:
        import imageio_ffmpeg
    except ImportError:
        raise DataError("--video needs imageio-ffmpeg: pip install 'stlc[video]'") from None
    if result.qpos.size == 0:
        raise DataError("--video: the episode has no logged poses")
    frames, why = _open_frames(result)
    if frames is None:
        raise DataError(f"--video: {why}")
    t = result.log["t"]
    times = np.arange(t[0], t[-1], 1.0 / (fps * slowdown))
    writer = imageio_ffmpeg.write_frames(path, (640, 480), fps=fps, macro_block_size=1)
    try:
        writer.send(None)
        for tk in times:
            writer.send(np.ascontiguousarray(frames.at(tk)))
    finally:
        writer.close()
        frames.close()
    return f"wrote {path}: {times.size} frames, {times.size / fps:.1f} s of video"
