"""Riemannian robustness of a keyframe (paper Def. II.1-II.2; locomotion.md sec. 2).

Coordinates. Per horizontal axis d, with q = CoM position relative to the stance foot and
s = v/w (the LIPM velocity in length units)::

    sigma_d = s^2 - q^2      tangent manifold: constant along every LIPM orbit (orbital energy/w^2)
    zeta_d  = q s            cotangent manifold: grad zeta = (s, q) is orthogonal to
                             grad sigma = (-2q, 2s) in the (q, s) plane

(orthogonal in the normalised phase space (q, v/w); in raw (q, v) only when w = 1).

Nominal keyframes come from the nominal periodic gait (:class:`stlc.loco.rom.NominalGait`):
sagittal q = 0, v = v_apex -> sigma = (v_apex/w)^2, zeta = 0; lateral q = -/+ d, v = 0 (left /
right stance) -> sigma = -d^2, zeta = 0.

The region is the box sigma_d in [nom -/+ dsigma_d], zeta_d in [nom -/+ dzeta_d] on both axes;
its 8 signed distances, normalised by the margins (so 1 at the centre, 0 on a bound)::

    r = ((sigma - (sigma_nom - dsigma)) / dsigma, ((sigma_nom + dsigma) - sigma) / dsigma, ...)

The margins are fractions of each axis' own scale, (v_apex/w)^2 and d^2 (:class:`Margins`).

Branches (an addition to the paper's 8 bounds). sigma and zeta are both even in (q, s), so each
box holds two mirror-image components: (q, s) and (-q, -s). The paper keeps only one lateral
region active, "corresponding with the stance leg"; we make that explicit with two linear
branch distances, s_x / s_apex (walking forward, not backward) and -sign q_y / d (the CoM on the
inner side of the stance foot, not crossed over). On the active component they are >= the
smallest of the 8 distances (with the margin fractions of sigma at most 1: there
|s_x|/s_apex >= sqrt(1 - f (1 - r_sigma_lo)) >= r_sigma_lo, and likewise for q_y with
r_sigma_hi), so they never bind there; on the mirror component they are negative.

    rho_riem = min(8 distances, 2 branches)      > 0 exactly inside the active region.

Every function takes a ROM state (or its first 6 entries, the CoM) as numpy ``(..., n)`` or a
CasADi column, and returns the same kind: the smooth MPC evaluates them symbolically and the
MIP MPC linearises them (CasADi Jacobians of the same expressions).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc.errors import DataError
from stlc.loco._array import components, is_casadi, stack
from stlc.loco.rom import GaitParams, NominalGait, Stance

#: Order of the 8 box distances returned by :meth:`RiemannianBox.distances`.
DISTANCE_NAMES: tuple[str, ...] = (
    "sigma_x_lo", "sigma_x_hi", "zeta_x_lo", "zeta_x_hi",
    "sigma_y_lo", "sigma_y_hi", "zeta_y_lo", "zeta_y_hi",
)
#: Order of the 2 branch distances returned by :meth:`RiemannianBox.branches`.
BRANCH_NAMES: tuple[str, ...] = ("forward", "inner_side")


def coordinates(q: Any, v: Any, omega: float) -> tuple[Any, Any]:
    """(sigma, zeta) = (s^2 - q^2, q s) with s = v/omega, elementwise (numpy or CasADi)."""
    s = v / omega
    return s * s - q * q, q * s


@dataclass(frozen=True)
class Margins:
    """Half-widths of the Riemannian box, as fractions of each axis' nominal scale:
    (v_apex/w)^2 for the sagittal axis, d^2 for the lateral axis. The tuning values of the
    region, kept here and nowhere else (docs/locomotion-rom.md gives the reasons)."""

    sigma_x: float = 0.5
    """Apex speed within [0.71, 1.22] of the nominal at the keyframe."""
    zeta_x: float = 0.5
    """Sagittal timing: zeta_x = q s is 0 at an exact keyframe; half a knot (0.02 s) of
    sampling error costs only 0.07 of this margin."""
    sigma_y: float = 0.5
    """Lateral apex offset within [0.71, 1.22] d."""
    zeta_y: float = 0.5
    """Lateral velocity at the keyframe up to ~0.5 w d = 0.21 m/s (lateral apex out of phase)."""
    keyframe: float = 2.5
    """Tolerance of phi_keyframe, |p_com_x| <= tol, as a multiple of the CoM's travel in one
    nominal knot at the apex, v_apex T_nom / K (11 mm; 2.5: 28 mm): the literal p_com_x == 0
    has robustness -|p_com_x| <= 0 and could never make phi_stable positive. The knot nearest
    to any apex keeps at least 1 - 0.5/2.5 = 0.8 of it. Measured: with 1.0 (half a knot's
    travel at worst) the keyframe term decided which knot the apex falls on, and the MPC in
    MuJoCo jumped between plans whose apex knot differed (step durations 0.41 +/- 0.08 s,
    step lengths +/- 7.6 cm at 0.3 m/s); with 2.5: 0.484 +/- 0.016 s, +/- 1.4 cm. The ROM
    loop's nominal gait is the same with either (keyframes at rho_riem 0.98)."""

    def __post_init__(self) -> None:
        for name in ("sigma_x", "sigma_y"):
            if not 0 < getattr(self, name) < 1:
                raise DataError(
                    f"Margins.{name} must lie in (0, 1), got {getattr(self, name)}: a sigma "
                    "margin of 1 or more joins the two mirror components of the region"
                )
        for name in ("zeta_x", "zeta_y", "keyframe"):
            if not getattr(self, name) > 0:
                raise DataError(f"Margins.{name} must be positive, got {getattr(self, name)}")


@dataclass(frozen=True)
class RiemannianBox:
    """The Riemannian region of a gait: nominal keyframe coordinates and half-widths (m^2)."""

    omega: float
    sigma_nom: tuple[float, float]
    zeta_nom: tuple[float, float]
    dsigma: tuple[float, float]
    dzeta: tuple[float, float]
    s_apex: float
    lateral_offset: float
    keyframe_tol: float
    """Tolerance of phi_keyframe on p_com_x (m), see :attr:`Margins.keyframe`."""

    @classmethod
    def of(cls, gait: GaitParams, margins: Margins | None = None) -> RiemannianBox:
        """The box around the nominal keyframes of ``gait``'s periodic gait."""
        m = Margins() if margins is None else margins
        nom = NominalGait.of(gait)
        if nom.v_apex <= 0:
            raise DataError(
                f"the Riemannian region needs forward walking (GaitParams.v_nom > 0, got "
                f"{gait.v_nom}): the sagittal keyframe p_com_x = 0 is otherwise not an apex"
            )
        key = nom.keyframe(Stance.LEFT)
        sx, zx = coordinates(key[0], key[3], gait.omega)
        sy, zy = coordinates(key[1], key[4], gait.omega)
        scale_x = (nom.v_apex / gait.omega) ** 2
        scale_y = nom.lateral_offset**2
        return cls(
            omega=gait.omega,
            sigma_nom=(float(sx), float(sy)),
            zeta_nom=(float(zx), float(zy)),
            dsigma=(m.sigma_x * scale_x, m.sigma_y * scale_y),
            dzeta=(m.zeta_x * scale_x, m.zeta_y * scale_y),
            s_apex=nom.v_apex / gait.omega,
            lateral_offset=nom.lateral_offset,
            keyframe_tol=m.keyframe * nom.v_apex * gait.dt_nom,
        )

    def spec_params(self) -> dict[str, float]:
        """The parameters of ``specs/loco.stl`` that describe this region (phi_keyframe,
        phi_riem), so that the numbers live here and not in the spec file."""
        return {
            "w": self.omega,
            "sigma_nom_x": self.sigma_nom[0], "sigma_nom_y": self.sigma_nom[1],
            "zeta_nom_x": self.zeta_nom[0], "zeta_nom_y": self.zeta_nom[1],
            "dsigma_x": self.dsigma[0], "dsigma_y": self.dsigma[1],
            "dzeta_x": self.dzeta[0], "dzeta_y": self.dzeta[1],
            "s_apex": self.s_apex, "d": self.lateral_offset, "key_tol": self.keyframe_tol,
        }  # fmt: skip

    def manifold(self, x: Any) -> tuple[Any, Any, Any, Any]:
        """(sigma_x, zeta_x, sigma_y, zeta_y) of a state."""
        px, py, _, vx, vy, _ = components(x, 6)
        sx, zx = coordinates(px, vx, self.omega)
        sy, zy = coordinates(py, vy, self.omega)
        return sx, zx, sy, zy

    def distances(self, x: Any) -> Any:
        """The 8 normalised signed distances to the box bounds (order: DISTANCE_NAMES)."""
        sx, zx, sy, zy = self.manifold(x)
        out = []
        for d, (sig, zet) in enumerate(((sx, zx), (sy, zy))):
            for val, nom, half in ((sig, self.sigma_nom[d], self.dsigma[d]),
                                   (zet, self.zeta_nom[d], self.dzeta[d])):
                out += [(val - (nom - half)) / half, ((nom + half) - val) / half]
        return stack(out)

    def branches(self, x: Any, stance: Stance) -> Any:
        """The 2 branch distances (BRANCH_NAMES): s_x / s_apex and -sign q_y / d."""
        _, py, _, vx, _, _ = components(x, 6)
        return stack([vx / self.omega / self.s_apex, -stance.sign * py / self.lateral_offset])

    def rho(self, x: Any, stance: Stance) -> Any:
        """rho_riem: min of the 8 distances and the 2 branches; > 0 inside the active region."""
        d, b = self.distances(x), self.branches(x, stance)
        if is_casadi(d, b):
            import casadi as ca

            return ca.mmin(ca.vertcat(d, b))
        return np.minimum(d.min(axis=-1), b.min(axis=-1))

    def inside(self, x: Any, stance: Stance) -> Any:
        """True where rho_riem > 0 (numpy only)."""
        return self.rho(x, stance) > 0
