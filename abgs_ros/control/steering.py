"""Steering correction: yaw-rate PID plus a split-mu feed-forward (MODEL.md section 7).

Reference yaw rate, the driver's intent, bounded by what friction allows::

    r_ref = v delta_driver / (L + K_us v^2),    |r_ref| <= mu g / v

Tracking r alone leaves the path free to turn with the sideslip beta (the course
angle is psi + beta), so the integral acts on the course error instead::

    e_r = r_ref - r,     E = integral(e_r) dt - w (beta - beta_0)
    delta_fb = K_p e_r + K_i E + K_d de_r/dt

w = 1 holds the course (the path), w = 0 the heading; a car on split-mu needs
some sideslip for rear cornering force, so the default weighs both.

Feed-forward: the yaw moment of unequal braking, from the commanded torques
(F_x,i ~ -T_i / r_w)::

    M_b = t_w / (2 r_w) [(T_FL + T_RL) - (T_FR + T_RR)]

is balanced in the steady state when the front axle gives -M_b / L and the rear
+M_b / L of lateral force, which with stiffness C per tyre needs
delta_ff = -M_b / (L C).  The correction is the PID on (r_ref - r) plus
``feedforward_gain`` delta_ff, limited in size and rate.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..model.params import Config
from .modes import Mode
from .pid import PID


class SteeringController:
    def __init__(self, config: Config, mode: str, understeer_gradient: float):
        self.mode = Mode(mode)
        p = self.params = config.steering
        v = config.vehicle
        self.period_s = config.sim.control_period_s
        self.wheelbase_m = v.wheelbase_m
        self.k_us = understeer_gradient
        self.gravity_mps2 = v.gravity_mps2
        self.moment_arm = v.track_width_m / (2.0 * v.wheel_radius_m)
        self.pid = PID(p.kp, 0.0, p.kd, p.derivative_filter_s, self.period_s)
        self.correction_rad = 0.0
        self.yaw_rate_reference = 0.0
        self.yaw_integral_rad = 0.0
        self.initial_sideslip_rad: float | None = None

    def reference_yaw_rate(self, speed_mps: float, driver_angle_rad: float) -> float:
        v = max(speed_mps, 0.1)
        r_ref = v * driver_angle_rad / (self.wheelbase_m + self.k_us * v * v)
        bound = self.params.assumed_mu * self.gravity_mps2 / v
        return min(max(r_ref, -bound), bound)

    def step(self, twist: Sequence[float], driver_angle_rad: float, wheel_slip: Sequence[float],
             brake_torque_nm: Sequence[float]) -> float:
        """One control period: the added road-wheel angle (rad)."""
        vx, vy, yaw_rate = twist
        self.yaw_rate_reference = self.reference_yaw_rate(vx, driver_angle_rad)
        if not self.mode.steer or vx < 1.0:
            self.correction_rad = 0.0
            return 0.0
        p = self.params
        sideslip = math.atan2(vy, vx)
        if self.initial_sideslip_rad is None:
            self.initial_sideslip_rad = sideslip
        t = brake_torque_nm
        moment = self.moment_arm * ((t[0] + t[2]) - (t[1] + t[3]))
        feedforward = -p.feedforward_gain * moment / (self.wheelbase_m * p.front_cornering_stiffness_npr)
        limit = p.max_correction_rad
        error = self.yaw_rate_reference - yaw_rate
        course_error = self.yaw_integral_rad - p.course_weight * (sideslip - self.initial_sideslip_rad)
        feedback = self.pid.update(error, -2.0 * limit, 2.0 * limit) + p.ki * course_error
        unclipped = feedforward + feedback
        wanted = min(max(unclipped, -limit), limit)
        if wanted == unclipped or (unclipped > limit) != (error > 0.0):
            self.yaw_integral_rad += error * self.period_s  # conditional integration
        step_limit = p.max_rate_radps * self.period_s
        self.correction_rad += min(max(wanted - self.correction_rad, -step_limit), step_limit)
        return self.correction_rad
