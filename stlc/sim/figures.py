"""The paper's MuJoCo figures from episodes: self-collision distances along an executed
trajectory (Fig. 5b) and the overhead view of a pushed and an unpushed walk (Fig. 5c).

:func:`collision_trace` evaluates the six collision MLPs (the MPC's constraint (7)) on the ROM
states the loop logged, next to MuJoCo's ground truth for the same poses
(``Cassie.pair_distances``: ``mj_geomDistance`` over the links' capsules).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stlc.sim.cassie import PAIRS
from stlc.sim.episode import EpisodeResult
from stlc.sim.report import draw_push


@dataclass(frozen=True)
class CollisionTrace:
    """Pair distances (m) at the logged times: ``predicted`` by the MLPs and ``truth`` from
    MuJoCo, each (n, 6) in the order of :data:`stlc.sim.cassie.PAIRS`."""

    t: np.ndarray
    predicted: np.ndarray
    truth: np.ndarray


def collision_trace(result: EpisodeResult, model=None) -> CollisionTrace:
    """The MLPs' and MuJoCo's pair distances along ``result``'s logged trajectory."""
    from stlc.loco.collision import CollisionModel
    from stlc.sim.scene import Scene

    model = CollisionModel.load() if model is None else model
    log = result.log
    p_com = np.stack([log[f"p_com_{a}"] for a in "xyz"], axis=1)
    p_sw = np.stack([log[f"p_sw_{a}"] for a in "xyz"], axis=1)
    left = log["stance"] > 0
    predicted = np.empty((log["t"].size, len(PAIRS)))
    for stance, rows in (("left", left), ("right", ~left)):
        if rows.any():
            predicted[rows] = model.predict(p_com[rows], p_sw[rows], stance)
    scene = Scene()
    truth = np.empty_like(predicted)
    for i, q in enumerate(result.qpos):
        scene.data.qpos[:] = q
        mujoco.mj_kinematics(scene.model, scene.data)
        truth[i] = scene.robot.pair_distances(scene.data)
    return CollisionTrace(log["t"], predicted, truth)


def plot_crossed(pushed: EpisodeResult, unpushed: EpisodeResult, trace: CollisionTrace,
                 eps: float, path: str, window: tuple[float, float] | None = None) -> None:
    """Fig. 5 (b, c): the six pair distances along the pushed episode (MLP solid, MuJoCo
    dashed, the threshold eps), and the pushed and unpushed CoM paths and footholds from
    above. ``window`` limits the distance panel to a time range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, top) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [1, 1.3]})
    t = trace.t
    sel = np.ones(t.size, bool) if window is None else (t >= window[0]) & (t <= window[1])
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, name in enumerate(PAIRS):
        c = colours[i % len(colours)]
        ax.plot(t[sel], trace.predicted[sel, i], color=c, lw=1.3, label=f"{name} (MLP)")
        ax.plot(t[sel], trace.truth[sel, i], color=c, lw=1.0, ls="--")
    ax.axhline(eps, color="k", lw=1.0, ls=":", label=f"epsilon = {eps:g} m")
    if pushed.push_time is not None:
        ax.axvspan(pushed.push_time, pushed.push_time + pushed.config.push.duration,
                   color="red", alpha=0.15, label="push")  # fmt: skip
    ax.plot([], [], color="grey", ls="--", label="MuJoCo (mj_geomDistance)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("pair distance (m)")
    ax.set_title("(b) self-collision distances along the executed trajectory")
    ax.legend(fontsize=7, ncol=2, loc="upper right")
    for result, style, label in ((unpushed, ":", "unpushed"), (pushed, "-", "pushed")):
        L = result.log
        top.plot(L["com_x"], L["com_y"], ls=style, lw=1.3, label=f"CoM, {label}")
        for side, mark in (("LEFT", "^"), ("RIGHT", "v")):
            f = np.array([s.foothold for s in result.steps if s.stance.name == side])
            if f.size:
                top.plot(f[:, 0], f[:, 1], mark, ms=7 if label == "pushed" else 5, ls="none",
                         mfc="none" if label == "unpushed" else None,
                         label=f"{side.lower()} foot, {label}")  # fmt: skip
    draw_push(top, pushed)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(f"(c) {pushed.config.controller}: {pushed.outcome.reason}")
    top.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
