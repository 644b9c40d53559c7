"""Tyre-road friction: Burckhardt's curve (paper Eq. 26), combined slip and the linear tyre.

Burckhardt (Eq. 26, Table 1)::

    mu(s, v) = k [C1 (1 - exp(-C2 s)) - C3 s] exp(-C4 s v)

with ``k = 1`` or, for ``scale_to_peak``, the factor that puts the peak at v = 0 on a
given value.  Combined slip (docs/model.md section 3, the resultant-slip form of Kiencke
and Nielsen)::

    s_x = (v_wx - omega r_w) / max(v_w, v_eps),   s_y = v_wy / max(v_w, v_eps)
    s   = hypot(s_x, s_y)
    F_x = -mu(s, v_w) F_z s_x / s,   F_y = -k_y mu(s, v_w) F_z s_y / s

and the linear lateral tyre of Eq. 4, ``F_y = -C_a alpha``, are evaluated per wheel
inside the plant's derivative (model/kernel.py), written out there because it is the
innermost loop of the simulation.  There, with ``tyre.load_sensitivity``, the lateral
slip is scaled by f_K / f_D and the lateral force by f_D (Pacejka's load-degressive
cornering stiffness and peak, docs/model.md section 3.2), and with relaxation lengths
the forces see a lagged slip (section 3.3).  This module holds the curve itself, its
peak and its slope, which the controllers' fitted curves and the oracle use too.
test/test_tyre.py checks the plant's own forces against this curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..jit import hypot, njit
from .params import SurfaceParams


@dataclass(frozen=True)
class Surface:
    """A Burckhardt curve; ``scale`` already folds in ``scale_to_peak``."""

    name: str
    c1: float
    c2: float
    c3: float
    c4: float
    scale: float = 1.0

    @classmethod
    def from_params(cls, p: SurfaceParams) -> Surface:
        raw = cls(p.name, p.c1, p.c2, p.c3, p.c4, 1.0)
        scale = p.scale_to_peak / raw.peak(0.0)[1] if p.scale_to_peak > 0 else 1.0
        return cls(p.name, p.c1, p.c2, p.c3, p.c4, scale)

    def mu(self, slip: float, speed_mps: float = 0.0) -> float:
        """Eq. 26: friction coefficient at resultant slip ``slip`` and speed ``speed_mps``."""
        return self.scale * curve_mu(self.c1, self.c2, self.c3, self.c4, slip, speed_mps)

    def slope_at_zero(self) -> float:
        """d mu / d s at s = 0: the free-rolling slip stiffness per unit load, k (C1 C2 - C3)."""
        return self.scale * (self.c1 * self.c2 - self.c3)

    def peak(self, speed_mps: float = 0.0) -> tuple[float, float]:
        """(lambda*, mu_max) at ``speed_mps``: the maximum of Eq. 26 for slip in [0, 1]
        (:func:`curve_peak`; the scale moves mu_max, not lambda*)."""
        s, mu = curve_peak(self.c1, self.c2, self.c3, self.c4, speed_mps, 0.1)
        return s, self.scale * mu


@njit(cache=True)
def curve_mu(c1, c2, c3, c4, slip, speed_mps):
    """Eq. 26: mu(s, v) = [C1 (1 - e^(-C2 s)) - C3 s] e^(-C4 s v)."""
    return (c1 * (1.0 - math.exp(-c2 * slip)) - c3 * slip) * math.exp(-c4 * slip * speed_mps)


@njit(cache=True)
def curve_peak(c1, c2, c3, c4, speed_mps, guess):
    """(lambda*, mu_max) of Eq. 26 at ``speed_mps``: the root of dmu/ds in [0, 1] by Newton's
    method from ``guess``, kept inside a bisection bracket (dmu/ds > 0 left of the peak;
    the curve is unimodal on [0, 1])."""
    k = c4 * speed_mps
    lo, hi = 0.0, 1.0
    s = min(max(guess, 1e-6), 1.0)
    for _ in range(60):
        e = math.exp(-c2 * s)
        p = c1 * (1.0 - e) - c3 * s
        dp = c1 * c2 * e - c3
        d1 = dp - k * p  # dmu/ds divided by exp(-k s)
        if d1 > 0.0:
            lo = s
        else:
            hi = s
        d2 = -c1 * c2 * c2 * e - 2.0 * k * dp + k * k * p
        step = d1 / d2 if d2 < 0.0 else 0.0
        new = s - step
        if not (lo < new < hi) or step == 0.0:
            new = 0.5 * (lo + hi)
        if abs(new - s) < 1e-12 or hi - lo < 1e-12:
            s = new
            break
        s = new
    return s, curve_mu(c1, c2, c3, c4, s, speed_mps)


@njit(cache=True)
def combined_fx(c1, c2, c3, c4, sx, sy, speed_mps):
    """Longitudinal force coefficient F_x / F_z at slip (sx, sy) on a curve (combined slip:
    mu(s, v) s_x / s at the resultant slip s, full slide beyond s = 1)."""
    s = hypot(sx, sy)
    if s <= 1e-9:
        return 0.0
    return curve_mu(c1, c2, c3, c4, s if s < 1.0 else 1.0, speed_mps) * sx / s
