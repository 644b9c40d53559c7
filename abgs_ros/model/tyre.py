"""Tyre-road friction: Burckhardt's curve (paper Eq. 26), combined slip and the linear tyre.

Burckhardt (Eq. 26, Table 1)::

    mu(s, v) = k [C1 (1 - exp(-C2 s)) - C3 s] exp(-C4 s v)

with ``k = 1`` or, for ``scale_to_peak``, the factor that puts the peak at v = 0 on a
given value.  Combined slip (MODEL.md section 3, the resultant-slip form of Kiencke
and Nielsen)::

    s_x = (v_wx - omega r_w) / max(v_w, v_eps),   s_y = v_wy / max(v_w, v_eps)
    s   = hypot(s_x, s_y)
    F_x = -mu(s, v_w) F_z s_x / s,   F_y = -k_y mu(s, v_w) F_z s_y / s

and the linear lateral tyre of Eq. 4, ``F_y = -C_a alpha``, are evaluated per wheel
inside ``VehicleModel.derivative`` (model/vehicle.py), written out there because
it is the innermost loop of the simulation; this module holds the curve itself,
its peak and its slope, which the controllers and the oracle use too.
test/test_tyre.py checks the plant's own forces against this curve.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from .params import SurfaceParams

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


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
    def from_params(cls, p: SurfaceParams) -> "Surface":
        raw = cls(p.name, p.c1, p.c2, p.c3, p.c4, 1.0)
        scale = p.scale_to_peak / raw.peak(0.0)[1] if p.scale_to_peak > 0 else 1.0
        return cls(p.name, p.c1, p.c2, p.c3, p.c4, scale)

    def mu(self, slip: float, speed_mps: float = 0.0) -> float:
        """Eq. 26: friction coefficient at resultant slip ``slip`` and speed ``speed_mps``."""
        return self.scale * (self.c1 * (1.0 - math.exp(-self.c2 * slip)) - self.c3 * slip) \
            * math.exp(-self.c4 * slip * speed_mps)

    def slope_at_zero(self) -> float:
        """d mu / d s at s = 0: the free-rolling slip stiffness per unit load, k (C1 C2 - C3)."""
        return self.scale * (self.c1 * self.c2 - self.c3)

    def peak(self, speed_mps: float = 0.0) -> tuple[float, float]:
        """(lambda*, mu_max) at ``speed_mps``: the maximum of Eq. 26 for slip in [0, 1].

        At v = 0 the maximum is closed-form, ln(C1 C2 / C3) / C2; at v > 0 the curve is
        unimodal on [0, 1] and a golden-section search finds it to 1e-10.
        """
        return _peak(self.c1, self.c2, self.c3, self.c4, self.scale, round(speed_mps, 9))


@lru_cache(maxsize=4096)
def _peak(c1, c2, c3, c4, scale, v):
    surface = Surface("", c1, c2, c3, c4, scale)
    if v == 0.0:
        s = 1.0 if c3 <= 0.0 or c1 * c2 <= c3 else min(1.0, math.log(c1 * c2 / c3) / c2)
        return s, surface.mu(s, 0.0)
    lo, hi = 0.0, 1.0
    a, b = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    fa, fb = surface.mu(a, v), surface.mu(b, v)
    while hi - lo > 1e-10:
        if fa < fb:
            lo, a, fa = a, b, fb
            b = lo + _GOLDEN * (hi - lo)
            fb = surface.mu(b, v)
        else:
            hi, b, fb = b, a, fa
            a = hi - _GOLDEN * (hi - lo)
            fa = surface.mu(a, v)
    s = 0.5 * (lo + hi)
    return s, surface.mu(s, v)
