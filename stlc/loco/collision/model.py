"""The collision model: six MLPs approximating Cassie's capsule-pair distances g(x).

Paper Sec. IV-B: one MLP per pair (LSRS, LSRT, LSRA, LTRS, LTRT, LARS), two hidden layers of 24
tanh neurons, from the ROM state to the pair's signed distance (m). The MPC imposes constraint
(7), ``g(x_i) >= EPS`` at every knot.

Input: the ROM state x = [p_com (3), v_com (3), p_sw (3)] in the stance-foot frame
(locomotion.md section 1) and the stance leg. The MLPs read the 6 position features
``[p_com, p_sw]`` (:data:`~stlc.loco.collision.data.FEATURES`); ``v_com`` does not change the
leg configuration and is ignored. The networks are trained for left stance; right stance is its
mirror image: negate the y features and swap the roles of the legs in each pair, so
``g_right(x)[LaRb] = f_left(mirror(x))[LbRa]`` (e.g. LSRT <- LTRS, LSRA <- LARS). Both are
folded into the weights, so either stance costs the same.

Per pair p, with z = (features - x_mean) / x_scale:

    h1 = tanh(W1_p z + b1_p),   h2 = tanh(W2_p h1 + b2_p),
    g_p = y_mean_p + y_scale_p (w3_p . h2 + b3_p)

Evaluators: numpy (one state in float64, or a batch in float32 blocks: 2x faster, differences
below 1e-6 m; never imports torch) and CasADi (:meth:`CollisionModel.casadi`, a function for
the MPC, optionally compiled to C).
"""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from stlc.errors import DataError, StlcError
from stlc.loco._array import is_casadi
from stlc.loco.collision.data import FEATURES
from stlc.loco.collision.pairs import PAIRS, SIDES

#: Collision margin of MPC constraint (7), g(x) >= EPS (m): the paper's value.
EPS = 0.03
#: Hidden layer width (the paper's 24).
HIDDEN = 24
#: State layout of the ROM (locomotion.md section 1) and where the features sit in it.
STATE_SIZE = 9
STATE_FEATURES = (0, 1, 2, 6, 7, 8)
#: Features negated by the left/right mirror (the y components).
MIRROR_SIGN = np.array([-1.0 if name.endswith("_y") else 1.0 for name in FEATURES])
#: For right stance, pair i is the left-stance network's pair MIRROR_PAIRS[i] (LaRb <- LbRa).
MIRROR_PAIRS = tuple(PAIRS.index(f"L{p[3]}R{p[1]}") for p in PAIRS)

_ARRAYS = {
    "w1": ("P", "H", "D"), "b1": ("P", "H"), "w2": ("P", "H", "H"), "b2": ("P", "H"),
    "w3": ("P", "H"), "b3": ("P",), "x_mean": ("D",), "x_scale": ("D",),
    "y_mean": ("P",), "y_scale": ("P",),
}  # fmt: skip
_BATCH = 1024  # rows per block of a batched evaluation (keeps the hidden layers in cache)


def shipped_weights() -> Path:
    """Path of the weights shipped in the package (trained on the full 10^6-sample set)."""
    return Path(str(resources.files(__package__) / "weights.npz"))


class CollisionModel:
    """Six MLPs g(x) >= EPS, evaluated with numpy or CasADi (never torch).

    ``CollisionModel.load()`` reads the shipped weights; ``load(path)`` a file written by
    ``stlc collision train``.
    """

    pairs = PAIRS
    features = FEATURES

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict[str, Any] | None = None):
        P, D = len(PAIRS), len(FEATURES)
        for name, dims in _ARRAYS.items():
            if name not in arrays:
                raise DataError(f"collision weights: missing array {name!r}")
            want = tuple({"P": P, "H": HIDDEN, "D": D}[k] for k in dims)
            if arrays[name].shape != want:
                raise DataError(
                    f"collision weights: {name} has shape {arrays[name].shape}, expected {want}"
                )
            if not np.isfinite(arrays[name]).all():
                raise DataError(f"collision weights: {name} holds NaN or infinite values")
        self.arrays = {k: np.asarray(arrays[k], dtype=float) for k in _ARRAYS}
        self.meta = dict(meta or {})
        self._fused = {side: self._fuse(side) for side in SIDES}

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> CollisionModel:
        """Weights from ``path`` (.npz), or the shipped ones."""
        path = Path(path) if path is not None else shipped_weights()
        if not path.is_file():
            raise DataError(f"{path}: no collision weights (train them: stlc collision train)")
        try:
            with np.load(path) as f:
                arrays = {k: f[k] for k in f.files if k != "meta"}
                meta = json.loads(str(f["meta"])) if "meta" in f.files else {}
        except (OSError, ValueError) as err:
            raise DataError(f"{path}: not a collision weights file: {err}") from err
        return cls(arrays, meta)

    def save(self, path: str | os.PathLike) -> None:
        """Write the weights (.npz) with their metadata."""
        np.savez(path, **self.arrays, meta=np.array(json.dumps(self.meta)))

    # --- evaluation ------------------------------------------------------------------------

    def _fuse(self, stance: str) -> dict[str, np.ndarray]:
        """Stack the six networks into one: normalisation folded into the first and last
        layers, the mirror (right stance) into input signs and output order."""
        a = self.arrays
        sign = MIRROR_SIGN if stance == "right" else np.ones(len(FEATURES))
        order = list(MIRROR_PAIRS) if stance == "right" else list(range(len(PAIRS)))
        w1 = a["w1"][order] * (sign / a["x_scale"])  # (P, H, D)
        b1 = a["b1"][order] - w1 @ (sign * a["x_mean"])
        w3 = a["w3"][order] * a["y_scale"][order, None]
        b3 = a["b3"][order] * a["y_scale"][order] + a["y_mean"][order]
        P, H = len(PAIRS), HIDDEN
        block3 = np.zeros((P, P * H))
        for p in range(P):
            block3[p, p * H : (p + 1) * H] = w3[p]
        w2, b2 = a["w2"][order], a["b2"][order]
        f32 = np.float32
        return {
            # float64, one state at a time (and CasADi)
            "w1": w1.reshape(P * H, -1), "b1": b1.reshape(-1), "w2": w2, "b2": b2,
            "b2col": b2[:, :, None], "w3": w3, "block3": block3, "b3": b3,
            # float32, batches
            "w1T": w1.reshape(P * H, -1).T.astype(f32), "b1_32": b1.reshape(-1).astype(f32),
            "w2T": w2.transpose(0, 2, 1).astype(f32), "b2_32": b2[:, None, :].astype(f32),
            "w3_32": w3[:, :, None].astype(f32),
        }  # fmt: skip

    def predict(self, p_com: Any, p_sw: Any, stance: str = "left") -> np.ndarray:
        """Predicted pair distances (m), shape (..., 6), for CoM and swing-foot positions
        (..., 3) relative to the stance foot."""
        x = np.concatenate(
            np.broadcast_arrays(np.asarray(p_com, float), np.asarray(p_sw, float)), axis=-1
        )
        return self.predict_features(x, stance)

    def __call__(self, x: Any, stance: str = "left") -> Any:
        """g(x): predicted pair distances (..., 6) of ROM states x (..., 9); on a CasADi
        symbol, :meth:`casadi`'s function of it."""
        if is_casadi(x):
            return self.casadi(stance)(x)
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != STATE_SIZE:
            raise DataError(f"collision model: a ROM state has 9 entries, got {x.shape}")
        return self.predict_features(x[..., STATE_FEATURES], stance)

    def linearise(self, x: np.ndarray, stance: str = "left") -> tuple[np.ndarray, np.ndarray]:
        """g and its Jacobian at ROM states ``x`` (n, 9), in float64: (values (n, 6),
        Jacobians (n, 6, 9); the columns of v_com are 0). Per pair p, with the fused layers,
        dg_p/dz = w3_p diag(1 - h2^2) W2_p diag(1 - h1^2) W1_p."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[-1] != STATE_SIZE:
            raise DataError(f"collision model: a ROM state has 9 entries, got {x.shape}")
        f = self._fused[stance]
        P, H = len(PAIRS), HIDDEN
        z = x[:, STATE_FEATURES]
        h1 = np.tanh(z @ f["w1"].T + f["b1"]).reshape(-1, P, H)  # (n, P, H)
        h2 = np.tanh(np.einsum("pij,npj->npi", f["w2"], h1) + f["b2"])  # (n, P, H)
        values = np.einsum("pi,npi->np", f["w3"], h2) + f["b3"]
        d2 = f["w3"] * (1 - h2**2)  # (n, P, H)
        d1 = np.einsum("npi,pij->npj", d2, f["w2"]) * (1 - h1**2)  # (n, P, H)
        dz = np.einsum("npj,pjd->npd", d1, f["w1"].reshape(P, H, -1))  # (n, P, 6)
        jac = np.zeros((len(x), P, STATE_SIZE))
        jac[:, :, STATE_FEATURES] = dz
        return values, jac

    def predict_features(self, x: np.ndarray, stance: str = "left") -> np.ndarray:
        """Predicted distances (..., 6) from feature vectors (..., 6) = [p_com, p_sw]."""
        if stance not in SIDES:
            raise DataError(f"collision model: stance must be 'left' or 'right', got {stance!r}")
        f = self._fused[stance]
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != len(FEATURES):
            raise DataError(f"collision model: expected 6 features per row, got {x.shape}")
        if x.ndim == 1:
            h = np.tanh(f["w1"] @ x + f["b1"]).reshape(len(PAIRS), HIDDEN, 1)
            h = np.tanh(np.matmul(f["w2"], h) + f["b2col"])
            return f["block3"] @ h.ravel() + f["b3"]
        flat = x.reshape(-1, len(FEATURES))
        out = np.empty((len(flat), len(PAIRS)))
        P, H = len(PAIRS), HIDDEN
        for s in range(0, len(flat), _BATCH):
            rows = flat[s : s + _BATCH].astype(np.float32)
            h1 = np.tanh(rows @ f["w1T"] + f["b1_32"]).reshape(len(rows), P, H).transpose(1, 0, 2)
            h2 = np.tanh(np.matmul(h1, f["w2T"]) + f["b2_32"])  # (P, n, H)
            out[s : s + len(rows)] = np.matmul(h2, f["w3_32"])[:, :, 0].T
        out += f["b3"]
        return out.reshape(*x.shape[:-1], len(PAIRS))

    def casadi(self, stance: str = "left", jit: bool = False):
        """CasADi function ``g(x)``: ROM state x (9) -> the six predicted distances (m), for
        MPC constraint (7) ``g(x) >= EPS``.

        An MX function of dense matrix products (one per layer and pair), the fastest form for
        CasADi's virtual machine; called on SX symbols it expands into SX operations, on MX
        symbols it stays one call node, and it takes numbers too. Derivatives by CasADi's AD.
        ``jit=True`` compiles it to C first (needs a C compiler such as gcc on PATH)."""
        import casadi as ca

        if stance not in SIDES:
            raise DataError(f"collision model: stance must be 'left' or 'right', got {stance!r}")
        f = self._fused[stance]
        x = ca.MX.sym("x", STATE_SIZE)
        z = ca.vertcat(*[x[i] for i in STATE_FEATURES])
        h1 = ca.tanh(ca.mtimes(ca.DM(f["w1"]), z) + ca.DM(f["b1"]))
        blocks = ca.vertsplit(h1, [HIDDEN * p for p in range(len(PAIRS) + 1)])
        out = [
            ca.dot(ca.DM(f["w3"][p]), ca.tanh(ca.mtimes(ca.DM(f["w2"][p]), h) + ca.DM(f["b2"][p])))
            + f["b3"][p]
            for p, h in enumerate(blocks)
        ]
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}} if jit else {}
        try:
            return ca.Function(f"g_collision_{stance}", [x], [ca.vertcat(*out)], ["x"], ["g"], opts)
        except RuntimeError as err:
            raise StlcError(
                f"compiling the collision model to C failed (jit=True needs a C compiler such "
                f"as gcc on PATH; use jit=False otherwise): {err}"
            ) from err
