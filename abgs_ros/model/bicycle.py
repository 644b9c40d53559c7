"""Linear single-track (bicycle) reference: the paper's Eq. 14 and 16, and the yaw-rate gain.

With per-axle stiffness 2 C_af and 2 C_ar (Eq. 13-16, I_zz for the paper's I_yy)::

    v_y' = 2 C_af delta / m - (2 C_af + 2 C_ar) / (m V_x) v_y
           + ((2 C_ar l_r - 2 C_af l_f) / (m V_x) - V_x) r
    r'   = [2 l_f C_af delta + (2 C_ar l_r - 2 C_af l_f) / V_x v_y
            - (2 C_af l_f^2 + 2 C_ar l_r^2) / V_x r] / I_zz

and the steady state r_ss = V delta / (L + K_us V^2),
K_us = m (l_r C_ar - l_f C_af) / (2 L C_af C_ar)  (Rajamani ch. 3; Gillespie ch. 6).
"""

from __future__ import annotations

from .params import Config
from .tyre import Surface


def free_rolling_cornering_stiffness(config: Config, surface: Surface) -> tuple[float, float]:
    """(C_af, C_ar) per tyre that the configured tyre model has when rolling freely.

    The linear model returns its parameters; the combined-slip model's lateral slope
    at zero slip is k_y k (C1 C2 - C3) F_z with the static load of each axle's tyres.
    """
    v, t = config.vehicle, config.tyre
    if t.lateral_model == "linear":
        return t.cornering_stiffness_front_npr, t.cornering_stiffness_rear_npr
    fz_front = v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m / 2.0
    fz_rear = v.mass_kg * v.gravity_mps2 * v.cg_to_front_axle_m / v.wheelbase_m / 2.0
    slope = t.lateral_force_factor * surface.slope_at_zero()
    return slope * fz_front, slope * fz_rear


def understeer_gradient(mass_kg: float, lf: float, lr: float, c_af: float, c_ar: float) -> float:
    """K_us in s^2/m (rad per (m/s^2) of lateral acceleration, divided by L)."""
    wheelbase = lf + lr
    return mass_kg * (lr * c_ar - lf * c_af) / (2.0 * wheelbase * c_af * c_ar)


def steady_yaw_rate(speed_mps: float, delta_rad: float, wheelbase_m: float, k_us: float) -> float:
    """r_ss = V delta / (L + K_us V^2)."""
    return speed_mps * delta_rad / (wheelbase_m + k_us * speed_mps * speed_mps)


def lateral_matrices(mass_kg, yaw_inertia, lf, lr, c_af, c_ar, speed_mps):
    """A (2x2) and B (2x1) of Eq. 14/16 for the state (v_y, r) and input delta."""
    m, iz, v = mass_kg, yaw_inertia, speed_mps
    a = [
        [-(2 * c_af + 2 * c_ar) / (m * v), (2 * c_ar * lr - 2 * c_af * lf) / (m * v) - v],
        [
            (2 * c_ar * lr - 2 * c_af * lf) / (iz * v),
            -(2 * c_af * lf**2 + 2 * c_ar * lr**2) / (iz * v),
        ],
    ]
    b = [[2 * c_af / m], [2 * lf * c_af / iz]]
    return a, b
