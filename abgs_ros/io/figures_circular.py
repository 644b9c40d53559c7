"""The steady-state circular test's figure (docs/model.md section 5.4): road-wheel angle
and steering-wheel angle against lateral acceleration, up to the limit.

Drawing only; the test is :func:`abgs_ros.sim.circular.circular_test`
(``scripts/circular_test.py`` runs both and writes docs/figures/circular_test.png).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sim.circular import CircularTest
from .figures_common import new_figure, rc_style, save


def fig_circular_test(result: CircularTest, path: Path, gravity_mps2: float = 9.81) -> Path:
    """delta and delta_sw = i_s delta against a_y: the measured points, the least-squares
    line of the linear range (slope K_us) and the neutral car's L / R."""
    rows = result.table()
    a_y = np.array([r["lateral_accel_mps2"] for r in rows])
    delta = np.array([r["road_wheel_angle_deg"] for r in rows])
    linear = a_y <= result.linear_range_mps2 * (1 + 1e-6)
    slope, intercept = np.polyfit(a_y[linear], delta[linear], 1)
    neutral = math.degrees(result.wheelbase_m / result.radius_m)
    with rc_style():
        fig = new_figure(8.0, 5.0)
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(a_y, delta, "o-", color="#1f77b4", label="measured (steady, speed held)")
        span = np.array([0.0, a_y.max()])
        ax.plot(
            span,
            intercept + slope * span,
            "--",
            color="#d62728",
            label=(
                f"linear range fit: K_us = {result.understeer_gradient_deg_per_g:.2f} deg/g "
                f"({result.understeer_gradient_s2pm * 1e3:.2f} mrad per m/s^2)"
            ),
        )
        ax.axhline(neutral, color="#7f7f7f", linestyle=":", label="neutral steer (L / R)")
        ax.axvspan(0.0, result.linear_range_mps2, color="#2ca02c", alpha=0.08, label="linear range")
        ax.set_xlabel("lateral acceleration a_y (m/s^2)")
        ax.set_ylabel("road-wheel angle delta (deg)")
        ax.set_xlim(0.0, a_y.max() * 1.05)
        right = ax.secondary_yaxis(
            "right",
            functions=(lambda d: d * result.steering_ratio, lambda s: s / result.steering_ratio),
        )
        right.set_ylabel(f"steering-wheel angle (deg, i_s = {result.steering_ratio:g})")
        top = ax.secondary_xaxis(
            "top", functions=(lambda a: a / gravity_mps2, lambda g: g * gravity_mps2)
        )
        top.set_xlabel("a_y (g)")
        ax.set_title(
            f"Steady-state circular test, R = {result.radius_m:g} m on {result.surface} "
            f"(ISO 4138, constant radius); limit {result.limit_lateral_accel_mps2:.2f} m/s^2"
        )
        ax.legend(loc="upper left")
        return save(fig, path)
