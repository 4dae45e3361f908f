"""PNG figures of the ROM loop: one episode from above, the push-grid polar plot (Fig. 6), one
plan, and stepping-stone walks (Fig. 7a).

matplotlib runs with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from stlc.loco.plan import LocoPlan
from stlc.loco.romsim import Episode, max_recovered
from stlc.loco.stones import Stones


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, png_path: str | Path) -> Path:
    """Lay out, write and close a figure; the PNG's path."""
    fig.tight_layout()
    path = Path(png_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def plot_push_grid(rows: Iterable[dict[str, str]], png_path: str | Path, title: str = "") -> Path:
    """Polar plot of the largest recovered force per direction, one panel per phase and one
    curve per planner (0 deg = forward at the top, 90 deg = the robot's left, as in Fig. 6)."""
    plt = _pyplot()
    rows = list(rows)
    planners = sorted({r["planner"] for r in rows})
    phases = sorted({float(r["phase"]) for r in rows})
    forces = sorted({float(r["force"]) for r in rows})
    fig, axes = plt.subplots(1, len(phases), subplot_kw={"projection": "polar"},
                             figsize=(4.2 * len(phases), 4.6), squeeze=False)
    for ax, phase in zip(axes[0], phases, strict=True):
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(1)
        for name in planners:
            best = max_recovered(r for r in rows if r["planner"] == name)
            dirs = sorted(d for (p, d) in best if p == phase)
            vals = [best[(phase, d)] for d in dirs]
            theta = np.radians(dirs + dirs[:1])
            ax.plot(theta, vals + vals[:1], marker="o", ms=3, label=name)
            ax.fill(theta, vals + vals[:1], alpha=0.15)
        ax.set_ylim(0, max(forces) if forces else 1)
        ax.set_title(f"s = {phase:.0%}")
    axes[0][0].legend(loc="lower left", bbox_to_anchor=(-0.15, -0.15))
    fig.suptitle(title or "largest recovered push (N, 0.1 s) during left stance")
    return _save(fig, png_path)


def plot_push_scatter(rows: Iterable[dict[str, str]], png_path: str | Path,
                      title: str = "") -> Path:  # fmt: skip
    """Pushes off a grid: each push at (direction, force), recovered a dot, not recovered a
    cross, one panel per planner, the phase in [0, 1) as the colour (orientation as in
    :func:`plot_push_grid`)."""
    plt = _pyplot()
    rows = list(rows)
    planners = sorted({r["planner"] for r in rows})
    top = max(float(r["force"]) for r in rows)
    fig, axes = plt.subplots(1, len(planners), subplot_kw={"projection": "polar"},
                             figsize=(4.2 * len(planners), 4.6), squeeze=False)
    for ax, name in zip(axes[0], planners, strict=True):
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(1)
        mine = [r for r in rows if r["planner"] == name]
        for ok, marker in ((True, "o"), (False, "x")):
            sel = [r for r in mine if (r["recovered"] == "1") is ok]
            if not sel:
                continue
            theta = np.radians([float(r["direction"]) for r in sel])
            force = [float(r["force"]) for r in sel]
            phase = [float(r["phase"]) for r in sel]
            ax.scatter(theta, force, c=phase, cmap="viridis", vmin=0, vmax=1, s=28,
                       marker=marker, label="recovered" if ok else "not recovered")
        ax.set_ylim(0, top)
        ax.set_title(f"{name}: {sum(r['recovered'] == '1' for r in mine)} of {len(mine)}")
    axes[0][0].legend(loc="lower left", bbox_to_anchor=(-0.15, -0.15))
    fig.suptitle(title or "pushes (N, 0.1 s) during left stance; colour: phase")
    return _save(fig, png_path)


def plot_episode(ep: Episode, png_path: str | Path) -> Path:
    """Top view of an episode (CoM path, footholds by leg, the push) and the lateral and
    sagittal phase portraits in the stance frame with the keyframes marked."""
    plt = _pyplot()
    fig, (top, sag, lat) = plt.subplots(1, 3, figsize=(15, 4.6))
    com = ep.com
    top.plot(com[:, 0], com[:, 1], "k-", lw=1.2, label="CoM")
    seen = set()
    for foot, stance in zip(ep.foot, ep.stance, strict=True):
        key = (round(foot[0], 9), round(foot[1], 9))
        if key in seen:
            continue
        seen.add(key)
        left = stance.sign > 0
        label = "left foothold" if left else "right foothold"
        top.plot(foot[0], foot[1], "s", color="tab:blue" if left else "tab:red", ms=7,
                 label=None if label in seen else label)  # fmt: skip
        seen.add(label)
    if ep.push is not None and ep.push_window is not None:
        i = int(np.searchsorted(ep.t, ep.push_window[0]))
        i = min(i, len(ep.t) - 1)
        f = ep.push.vector() / max(ep.push.force, 1e-9) * 0.15
        top.annotate("", xy=com[i, :2] + f, xytext=com[i, :2],
                     arrowprops={"arrowstyle": "->", "color": "tab:orange", "lw": 2})
        top.plot([], [], "-", color="tab:orange", lw=2, label="push direction")
    top.legend(loc="best", fontsize=8)
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(f"{ep.planner}: {ep.push or 'no push'} -> {ep.reason}", fontsize=9)
    for ax, i, name in ((sag, 0, "sagittal"), (lat, 1, "lateral")):
        for s in np.unique(ep.step):
            m = ep.step == s
            ax.plot(ep.x[m, i], ep.x[m, 3 + i], lw=1, label=f"step {s}")
        for k in ep.keyframes:
            ax.plot(k.x[i], k.x[3 + i], "o", color="tab:green" if k.rho > 0 else "tab:red")
        ax.legend(loc="best", fontsize=7)
        ax.set_xlabel(f"p_com_{'xy'[i]} (m)")
        ax.set_ylabel(f"v_com_{'xy'[i]} (m/s)")
        ax.set_title(f"{name} phase portrait (keyframes: green inside)", fontsize=9)
    return _save(fig, png_path)


def _stones(ax, stones) -> None:
    for outline in stones.corners():
        ax.fill(outline[:, 0], outline[:, 1], color="0.85", ec="0.5", lw=0.8, zorder=0)


def plot_plan(plan: LocoPlan, png_path: str | Path, stones: Stones | None = None) -> Path:
    """One plan: top view of the CoM and swing-foot paths with the footholds (world frame,
    from the plan's origin), and the CoM position and swing height against time."""
    plt = _pyplot()
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 4.6))
    if stones is not None:
        _stones(top, stones)
    com, swing = plan.com_path() + plan.origin, plan.swing_path() + plan.origin
    feet = plan.footholds + plan.origin
    top.plot(com[:, 0], com[:, 1], "k-", lw=1.2, label="CoM")
    top.plot(swing[:, 0], swing[:, 1], "-", color="tab:gray", lw=0.8, label="swing foot")
    for foot, stance in zip(feet, plan.stance, strict=True):
        top.plot(foot[0], foot[1], "s", color="tab:blue" if stance.sign > 0 else "tab:red", ms=7)
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.legend(loc="best", fontsize=8)
    rho = "" if plan.rho is None else f"rho {plan.rho:.3f}, "
    top.set_title(f"{plan.planner} [{plan.spec}] {plan.status}: {rho}rho_check "
                  f"{plan.rho_check:.3f}", fontsize=9)  # fmt: skip
    t = plan.times()
    y = plan.y()
    side.plot(t, y[:, 0], label="p_com_x (stance frame)")
    side.plot(t, y[:, 1], label="p_com_y (stance frame)")
    side.plot(t, y[:, 8], label="p_sw_z")
    for tc in np.cumsum(plan.T)[:-1]:
        side.axvline(tc, color="0.6", lw=0.8, ls="--")
    side.set_xlabel("time from now (s)")
    side.set_ylabel("m")
    side.set_title("T = " + ", ".join(f"{T:.3f}" for T in plan.T) + " s", fontsize=9)
    side.legend(loc="best", fontsize=8)
    return _save(fig, png_path)


def plot_stones_episode(episodes: dict[str, Episode], stones: Stones, png_path: str | Path
                        ) -> Path:  # fmt: skip
    """Top view of stepping-stone walks (one panel per planner): stones, CoM path, footholds
    with their normalised margin to the stone's edges."""
    from stlc.loco.stones import foothold_sequence

    plt = _pyplot()
    fig, axes = plt.subplots(len(episodes), 1, figsize=(12, 3.2 * len(episodes)), squeeze=False)
    for ax, (name, ep) in zip(axes[:, 0], episodes.items(), strict=True):
        _stones(ax, stones)
        ax.plot(ep.com[:, 0], ep.com[:, 1], "k-", lw=1.0, label="CoM")
        feet = foothold_sequence(ep)
        margin = stones.margin(feet)
        for i, (foot, m) in enumerate(zip(feet, margin, strict=True)):
            ax.plot(foot[0], foot[1], "s", color="tab:red" if i % 2 == 0 else "tab:blue", ms=6)
            ax.annotate(f"{m:.2f}", foot, textcoords="offset points", xytext=(0, 7),
                        ha="center", fontsize=7)  # fmt: skip
        ax.set_aspect("equal")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{name}: {ep.reason}; smallest foothold margin {margin.min():.3f}",
                     fontsize=9)  # fmt: skip
    axes[-1, 0].set_xlabel("x (m)")
    return _save(fig, png_path)
