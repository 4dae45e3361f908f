"""Fig. 4(b) of the paper: the collision-free range of the right swing foot in left stance.

The left (stance) foot is fixed under the pelvis with the CoM over it at the ROM height
(:data:`COM`: the keyframe p_com,x = 0, and p_com,y = 0); the right foot moves over an xy grid
at the stance foot's height (p_sw,z = 0). At each point: the minimum of the six MLP distances,
and the same minimum from MuJoCo (IK + ``mj_geomDistance``). The boundary is the contour at
:data:`~stlc.loco.collision.model.EPS`; ``agreement`` is the fraction of reachable grid points
on the same side of it in both.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np

from stlc.loco.collision.data import GroundTruth
from stlc.loco.collision.model import EPS, CollisionModel
from stlc.loco.collision.pairs import PAIRS

#: CoM relative to the stance foot (m): over the foot, at the ROM's h = 0.8 m (locomotion.md).
COM = (0.0, 0.0, 0.8)
#: Grid extent (m): right-foot x and y relative to the left foot (and so to the pelvis), inside
#: the sampling box of the data set.
X_RANGE = (-0.45, 0.45)
Y_RANGE = (-0.5, 0.2)


@dataclass(frozen=True)
class HeatMap:
    """Grid values: ``predicted`` and ``truth`` are (ny, nx, 6) pair distances (m); ``truth``
    is NaN where the IK cannot reach (``valid`` False there)."""

    xs: np.ndarray
    ys: np.ndarray
    predicted: np.ndarray
    truth: np.ndarray
    valid: np.ndarray
    com: tuple[float, float, float]
    eps: float

    @property
    def agreement(self) -> float:
        """Fraction of reachable grid points where both say the same about ``min >= eps``."""
        pred = self.predicted.min(-1) >= self.eps
        true = np.nan_to_num(self.truth.min(-1), nan=-np.inf) >= self.eps
        return float((pred == true)[self.valid].mean())


def compute(
    model: CollisionModel,
    n: int = 61,
    com: tuple[float, float, float] = COM,
    truth: GroundTruth | None = None,
) -> HeatMap:
    """Evaluate the model and MuJoCo's ground truth on an n x n grid."""
    xs, ys = np.linspace(*X_RANGE, n), np.linspace(*Y_RANGE, n)
    gx, gy = np.meshgrid(xs, ys)
    swing = np.stack([gx, gy, np.zeros_like(gx)], axis=-1)
    predicted = model.predict(np.broadcast_to(com, swing.shape), swing, "left")
    truth = truth or GroundTruth()
    coms = np.broadcast_to(com, swing.shape).reshape(-1, 3)
    dist, ok, _ = truth.batch(coms, swing.reshape(-1, 3))
    return HeatMap(
        xs, ys, predicted, dist.reshape(n, n, len(PAIRS)), ok.reshape(n, n), tuple(com), EPS
    )


def plot(hm: HeatMap, path: str | os.PathLike) -> None:
    """Two panels (MLP, MuJoCo): min pair distance, the eps contour of both, the active pair
    where the minimum is below eps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2), sharey=True, constrained_layout=True)
    ext = (hm.xs[0], hm.xs[-1], hm.ys[0], hm.ys[-1])
    pair_colors = ListedColormap(["#d62728", "#ff7f0e", "#e377c2", "#8c564b", "#9467bd", "#bcbd22"])
    true_min = np.where(hm.valid, hm.truth.min(-1), np.nan)
    for ax, values, title in (
        (axes[0], hm.predicted, "MLP prediction"),
        (axes[1], np.where(hm.valid[..., None], hm.truth, np.nan), "MuJoCo ground truth"),
    ):
        low = values.min(-1)
        im = ax.imshow(low, origin="lower", extent=ext, cmap="viridis", vmin=-0.05, vmax=0.3)
        active = np.where(low < hm.eps, np.argmin(np.nan_to_num(values, nan=np.inf), -1), np.nan)
        ax.imshow(active, origin="lower", extent=ext, cmap=pair_colors, vmin=-0.5, vmax=5.5,
                  alpha=0.55, interpolation="nearest")  # fmt: skip
        ax.contour(hm.xs, hm.ys, low, levels=[hm.eps], colors="k", linewidths=1.5)
        ax.contour(hm.xs, hm.ys, true_min, levels=[hm.eps], colors="w", linewidths=1.0,
                   linestyles="--")  # fmt: skip
        ax.plot(0, 0, "k^", ms=9, label="left (stance) foot")
        ax.set_title(title)
        ax.set_xlabel("right foot x relative to the left foot, under the pelvis (m)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("right foot y relative to the left foot (m)")
    axes[0].legend(loc="upper right", fontsize=8)
    bar = fig.colorbar(im, ax=axes, shrink=0.8)
    bar.set_label("minimum of the six pair distances (m)")
    handles = [
        plt.Rectangle((0, 0), 1, 1, color=pair_colors(i), alpha=0.55) for i in range(len(PAIRS))
    ]
    fig.legend(handles, PAIRS, loc="lower center", ncol=6, fontsize=8, title="active pair (< eps)",
               bbox_to_anchor=(0.45, -0.12))  # fmt: skip
    fig.suptitle(
        f"Left stance, CoM {hm.com} m over the stance foot; contour eps = {hm.eps} m "
        f"(black: this panel, white dashed: MuJoCo); agreement {hm.agreement:.1%}"
    )
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def write_csv(hm: HeatMap, path: str | os.PathLike) -> None:
    """One row per grid point: x, y, reachable, then predicted and true distances per pair."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y", "reachable", *(f"pred_{p}" for p in PAIRS),
                    *(f"true_{p}" for p in PAIRS)])  # fmt: skip
        for j, y in enumerate(hm.ys):
            for i, x in enumerate(hm.xs):
                w.writerow([f"{x:.4f}", f"{y:.4f}", int(hm.valid[j, i]),
                            *(f"{v:.6f}" for v in hm.predicted[j, i]),
                            *(f"{v:.6f}" for v in hm.truth[j, i])])  # fmt: skip
