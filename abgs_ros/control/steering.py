"""Steering correction (docs/model.md section 7.9): yaw-rate PID, course hold, split-mu feed-forward

Inputs are measured or estimated, never the ground truth: the IMU's yaw rate, the
steering-wheel angle sensor's reading and the velocity of a ground-speed sensor (ideal
sensing) or of the slip controller's speed estimator.

Reference yaw rate, the driver's intent, bounded by what friction allows::

    r_ref = v delta_driver / (L + K_us v^2),    |r_ref| <= mu g / v

Tracking r alone leaves the path free to turn with the sideslip beta (the course
angle is psi + beta), so the integral acts on the course error instead::

    e_r = r_ref - r,     E = integral(e_r) dt - w (beta - beta_0)
    delta_fb = K_p e_r + K_i E + K_d de_r/dt

w = 1 holds the course (the path), w = 0 the heading.  On split-mu the car needs a
sideslip for the rear's cornering force, so holding the course puts the heading off
by that sideslip; it comes back when the yaw moment goes (the slip controller tapers
it before the stop).

Feed-forward (AB-GS coordination through the signals the slip controller publishes):
the yaw moment of unequal braking, from the commanded torques (F_x,i ~ T_i / r_w)::

    M_b = t_w / (2 r_w) [(T_FL + T_RL) - (T_FR + T_RR)]

is balanced in the steady state when the front axle gives -M_b / L of lateral force.
A braked tyre's lateral stiffness is not its free-rolling one: with the combined-slip
model (docs/model.md section 3) F_y / F_x = k_y s_y / s_x, so at small slip angle its
cornering stiffness is about k_y F_x / lambda = k_y T / (r_w lambda), from the slip
estimate and the torque the steering controller receives; it is capped by the
free-rolling ``front_cornering_stiffness_npr`` per tyre.  So
delta_ff = -M_b / (L C_f),  C_f = sum over the front tyres of
min(C_0, k_y T_i / (r_w max(lambda_i, lambda_min))), scaled by ``feedforward_gain``.
The correction is the PID plus the feed-forward, limited in size and rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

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
        self.wheel_radius_m = v.wheel_radius_m
        self.moment_arm = v.track_width_m / (2.0 * v.wheel_radius_m)
        self.lateral_factor = config.tyre.lateral_force_factor
        self.pid = PID(p.kp, 0.0, p.kd, p.derivative_filter_s, self.period_s)
        self.correction_rad = 0.0
        self.yaw_rate_reference = 0.0
        self.yaw_integral_rad = 0.0
        self.feedforward_rad = 0.0
        self.front_stiffness_npr = 2.0 * p.front_cornering_stiffness_npr
        self.initial_sideslip_rad: float | None = None

    def reference_yaw_rate(self, speed_mps: float, driver_angle_rad: float) -> float:
        v = max(speed_mps, 0.1)
        r_ref = v * driver_angle_rad / (self.wheelbase_m + self.k_us * v * v)
        bound = self.params.assumed_mu * self.gravity_mps2 / v
        return min(max(r_ref, -bound), bound)

    def braked_stiffness(self, torque_nm: float, slip: float) -> float:
        """Cornering stiffness (N/rad) of one front tyre braked with ``torque_nm`` at ``slip``."""
        p = self.params
        nominal = p.front_cornering_stiffness_npr
        if torque_nm <= 0.0:
            return nominal
        braked = (
            self.lateral_factor
            * torque_nm
            / (self.wheel_radius_m * max(slip, p.min_stiffness_slip))
        )
        return min(nominal, braked)

    def step(
        self,
        imu: Sequence[float],
        ground_velocity: Sequence[float] | None,
        estimate: Sequence[float],
        driver_angle_rad: float,
        wheel_slip: Sequence[float],
        brake_torque_nm: Sequence[float],
    ) -> float:
        """One control period: the added road-wheel angle (rad).

        With a ground-speed sensor (ideal sensing) the velocity is its reading and the
        yaw rate the IMU's (a_x, a_y, r); else both are the slip controller's estimate of
        the step before (the yaw rate with the gyro's bias calibrated out)."""
        if ground_velocity is not None:
            vx, vy, yaw_rate = ground_velocity[0], ground_velocity[1], imu[2]
        else:
            # the estimator's yaw rate: the gyro's less the bias it calibrated (a raw
            # gyro's bias integrates into a heading error the course hold would steer out)
            vx, vy, yaw_rate = estimate[0], estimate[1], estimate[2]
        self.yaw_rate_reference = self.reference_yaw_rate(vx, driver_angle_rad)
        if not self.mode.steer or vx < self.params.min_speed_mps:
            self.correction_rad = 0.0
            return 0.0
        p = self.params
        sideslip = math.atan2(vy, vx)
        if self.initial_sideslip_rad is None:
            self.initial_sideslip_rad = sideslip
        t = brake_torque_nm
        moment = self.moment_arm * ((t[0] + t[2]) - (t[1] + t[3]))
        if p.combined_slip_stiffness:
            stiffness = sum(self.braked_stiffness(t[i], wheel_slip[i]) for i in (0, 1))
        else:
            stiffness = 2.0 * p.front_cornering_stiffness_npr
        # a low-pass on the stiffness: the slip of an ABS wheel moves faster than the yaw
        a = self.period_s / (self.period_s + p.stiffness_filter_s)
        self.front_stiffness_npr += a * (stiffness - self.front_stiffness_npr)
        feedforward = -p.feedforward_gain * moment / (self.wheelbase_m * self.front_stiffness_npr)
        self.feedforward_rad = feedforward
        limit = p.max_correction_rad
        error = self.yaw_rate_reference - yaw_rate
        course_error = self.yaw_integral_rad - p.course_weight * (
            sideslip - self.initial_sideslip_rad
        )
        feedback = self.pid.update(error, -2.0 * limit, 2.0 * limit) + p.ki * course_error
        unclipped = feedforward + feedback
        wanted = min(max(unclipped, -limit), limit)
        if wanted == unclipped or (unclipped > limit) != (error > 0.0):
            self.yaw_integral_rad += error * self.period_s  # conditional integration
        step_limit = p.max_rate_radps * self.period_s
        self.correction_rad += min(max(wanted - self.correction_rad, -step_limit), step_limit)
        return self.correction_rad
