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

Without a ground-speed sensor (realistic sensing) the correction starts with the first
brake torque: before it the car is steady and the loop would steer the sensors' noise.
And the loop sees the car late: the gyro's yaw rate and the
v_y the estimator integrates from the accelerometer pass the IMU's low-pass (3.2 ms at
50 Hz) and hold (2 ms on average at 200 Hz), and the estimate is the step before's:
about 6 ms in all.  At high frequency the steering acts on the yaw rate through the
front tyres' yaw moment, l_f C_f / I_z = 65 rad/s^2 per rad, and on the sideslip through
their side force, C_f / (m v) = 3.2 /s at 25 m/s: with K_p = 2 and K_i w = 25 the loop
crosses over at some 100 rad/s, behind the tyres' relaxation lag (sigma / v = 20 ms),
so 3 ms of delay already make it ring at about 10 Hz, which the rate limit turns into a
growing oscillation.  :class:`DelayCompensator` (a Smith predictor) gives the loop what
the car does now: a single-track model driven by the commands it knows (steering angle,
braking yaw moment) adds what its own yaw rate and v_y changed over the sensors' delay;
the model's errors enter only through those few milliseconds' change.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from ..model.params import Config
from .modes import Mode
from .pid import PID


class DelayCompensator:
    """The yaw rate and v_y now, from the estimate of the IMU's delayed readings.

    The model (states v_y, r and the axles' relaxed slip angles) runs on the road-wheel
    angle (the sensed driver angle plus the correction) and the braking yaw moment; a
    copy of its outputs goes through what the readings go through (the IMU's low-pass,
    then the hold's mean age plus the one step of the estimate), and the difference
    between the model and that copy is what the readings have not seen yet."""

    def __init__(self, config: Config):
        v, p, s = config.vehicle, config.steering, config.sensing
        self.h = config.sim.control_period_s
        self.mass, self.inertia = v.mass_kg, v.yaw_inertia_kgm2
        self.lf, self.lr = v.cg_to_front_axle_m, v.cg_to_rear_axle_m
        self.rear_stiffness = 2.0 * p.rear_cornering_stiffness_npr
        self.relaxation_m = p.relaxation_length_m
        self.min_speed = p.min_speed_mps
        bandwidth = s.imu_bandwidth_hz
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * bandwidth * self.h) if bandwidth else 1.0
        hold_steps = max(1, round(1.0 / (s.imu_rate_hz * self.h)))
        self.delay = 1 + round((hold_steps - 1) / 2)
        self.vy = self.r = self.alpha_f = self.alpha_r = 0.0
        self.seen_vy = self.seen_r = 0.0  # the model's outputs through the IMU's low-pass
        self.history: deque[tuple[float, float]] = deque(maxlen=self.delay + 1)

    def predict(self, vy_est: float, r_est: float) -> tuple[float, float]:
        """(v_y, r) now: the estimate plus what the model did since the readings."""
        self.seen_vy += self.alpha * (self.vy - self.seen_vy)
        self.seen_r += self.alpha * (self.r - self.seen_r)
        self.history.append((self.seen_vy, self.seen_r))
        old_vy, old_r = self.history[0]
        return vy_est + self.vy - old_vy, r_est + self.r - old_r

    def advance(self, vx: float, delta: float, moment: float, front_stiffness: float) -> None:
        """One period of the linear single-track model with first-order tyre lag
        (sigma d alpha'/dt = v (alpha - alpha'), as the plant's tyres)."""
        h, v = self.h, max(vx, self.min_speed)
        slip_f = delta - (self.vy + self.lf * self.r) / v
        slip_r = -(self.vy - self.lr * self.r) / v
        lag = min(h * v / self.relaxation_m, 1.0) if self.relaxation_m > 0.0 else 1.0
        self.alpha_f += lag * (slip_f - self.alpha_f)
        self.alpha_r += lag * (slip_r - self.alpha_r)
        front, rear = front_stiffness * self.alpha_f, self.rear_stiffness * self.alpha_r
        self.vy += h * ((front + rear) / self.mass - self.r * vx)
        self.r += h * (self.lf * front - self.lr * rear + moment) / self.inertia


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
        self.compensator: DelayCompensator | None = None
        #: realistic sensing: the correction starts with the first brake torque (before
        #: it, with the car steady, the loop would only steer the sensors' noise, and the
        #: course it holds is the one the car has when braking starts)
        self.awaiting_brakes = config.sensing.realistic
        if p.delay_compensation and config.sensing.realistic:
            self.compensator = DelayCompensator(config)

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
        if self.awaiting_brakes:
            if max(brake_torque_nm) <= 0.0:
                return 0.0
            self.awaiting_brakes = False
        compensator = self.compensator if ground_velocity is None else None
        if compensator is not None:
            vy, yaw_rate = compensator.predict(vy, yaw_rate)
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
        if compensator is not None:
            delta = driver_angle_rad + self.correction_rad
            compensator.advance(vx, delta, moment, self.front_stiffness_npr)
        return self.correction_rad
