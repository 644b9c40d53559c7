"""The reference-speed estimator: the vehicle's velocity from the wheel speeds and the IMU
when no ground-speed sensor is fitted (docs/model.md "Sensors and the speed estimator";
parameters ``speed_estimator.*`` in config/controllers.yaml).

With a ground-speed sensor (ideal sensing) :meth:`SpeedEstimator.step` returns its
reading and the gyro's yaw rate unchanged.  Otherwise, once per control period h:

* Yaw rate r = r_gyro - b_r.  While the car rolls freely the rear wheels give the yaw
  rate, (omega_RR - omega_RL) r_w / t_w, and b_r is the running mean of the difference
  (over at most ``gyro_bias_time_constant_s``).
* Wheel speeds at the CG: omega_i r_w, low-passed against the tone wheels' jitter, is
  the speed of wheel i's centre along its heading, v_x - r y_i; so v_i = omega_i r_w +
  r y_i.  The front wheels' steer angle is left out: it changes v_i by v_x delta
  (alpha_f - delta / 2), under 0.05 % in a turn, while the angle the steering-wheel
  sensor gives is not the road wheels' (compliance steer) by about as much as delta.
* Longitudinal speed: a state z integrates the accelerometer less its bias b_x, and the
  output adds back the IMU's delay tau_d (hold and low-pass)::

      z <- z + h (a_x - b_x + r v_y),     v_x = z + tau_d (a_x - b_x)

  Brakes off (no wheel's torque command, the slip controller's of the period before,
  above ``brake_threshold_nm`` for ``release_hold_s``: ABS may have released every wheel
  while the driver still brakes) every wheel rolls freely: a Kalman
  filter of (d, z, b_x) takes the distance the wheels' mean speed covers as its
  measurement of d, z's distance (the integral of the held readings, in which the
  tone wheels' edge jitter telescopes), which calibrates the accelerometer in the first
  few hundred milliseconds of driving.  Braking, the wheels slip and the calibrated
  integral carries the estimate.  A braked wheel turns no faster than the car goes, on
  average over an ABS cycle (spinning back up it overshoots briefly: tyre relaxation),
  so a wheel low-passed over ``wheel_rise_filter_s`` that is faster than the estimate
  by ``wheel_rise_margin`` pulls it up, after what the car has lost since that reading
  (its age: the low-passes' lags and an edge period) is taken off.
* Standstill: every wheel reads 0 (below the tone wheels' floor) and |a_x| stays under
  ``standstill_accel_mps2`` (a sliding locked wheel decelerates the car by mu g): after
  ``standstill_time_s`` the estimate decays to 0 with that time constant.
* Lateral speed: the kinematic integral, v_y <- v_y + h (a_y - b_y - r v_x).  Brakes off,
  b_y is the running mean of a_y - r v_x (over at most ``lateral_bias_time_constant_s``):
  v_y' averages 0 while the car drives (in a steady turn a_y = r v_x whatever the tyres),
  which calibrates the lateral accelerometer within the first half second.  The integral
  is pulled towards the single-track steady state of the rear axle (the rear tyres carry
  l_f / L of m a_y = m r v_x on l_f / L of the weight, at slip angle a_y / (kappa_r g))::

      v_y,ss = r (l_r - v_x^2 / (kappa_r g))

  only with ``lateral_model_time_constant_s`` (20 s): the tyres' stiffness is not the
  model's, and a calibration that took the model's steady state as a measurement read
  every change of r as an accelerometer bias (0.3 m/s^2 of it in a turn, 0.5 m/s of v_y
  drift over a stop).

The per-period work is compiled (:mod:`abgs_ros.jit`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..jit import njit
from ..model.layout import Slots
from ..model.sections import Config

# configuration vector c
_slots = Slots(globals())
E_RW, E_TRACK, E_H = _slots.take(3)  # r_w, t_w, control period
E_WHEEL_Y = _slots.block(4)  # wheel positions y_i (m)
E_BRAKE_THRESHOLD, E_RELEASE_HOLD = _slots.take(2)  # N m, s
E_SPEED_PRIOR, E_Q_SPEED, E_R_DISTANCE = _slots.take(3)  # v_x filter: variances
E_BIAS_PRIOR, E_Q_BIAS, E_MAX_BIAS = _slots.take(3)  # bias variance, its growth per period
E_GYRO_WINDOW, E_MAX_GYRO_BIAS = _slots.take(2)  # periods of the running mean; limit
E_WHEEL_ALPHA, E_WHEEL_LAG = _slots.take(2)  # the wheel low-pass: weight, lag (s)
E_K_RISE, E_RISE_MARGIN, E_TOOTH = _slots.take(3)  # braking: pull-up; tooth angle (rad)
E_RISE_ALPHA, E_RISE_LAG = _slots.take(2)  # the pull-up's wheel low-pass: weight, lag (s)
E_IMU_DELAY = _slots.one()  # tau_d
E_STILL_ACCEL, E_STILL_TIME = _slots.take(2)  # standstill: |a_x| bound, time (s)
E_LATERAL_WINDOW = _slots.one()  # periods of b_y's running mean
E_LATERAL_RATE, E_LR, E_LATERAL_GAIN = _slots.take(3)  # 1/tau, l_r, 1/(kappa_r g)
E_MIN_SPEED, E_REFERENCE_ACCEL = _slots.take(2)  # m/s; a reference wheel's |a - a_x|
CONFIG = _slots.layout("E_")

# state vector s
_slots = Slots(globals())
Z_STARTED, Z_REFERENCES = _slots.take(2)  # 1.0 after the first step; the wheels tracked
Z_RELEASED = _slots.block(4)  # each wheel's time with its brake off
Z_STILL = _slots.one()  # time every wheel has read 0 with the car not decelerating
Z_SPEED, Z_VX, Z_VY = _slots.take(3)  # z, v_x, v_y
Z_BIAS_AX, Z_BIAS_AY, Z_BIAS_R = _slots.take(3)  # b_x, b_y, b_r
Z_GYRO_COUNT, Z_LATERAL_COUNT = _slots.take(2)  # samples in b_r's, b_y's running mean
Z_DISTANCE = _slots.one()  # the reference wheels' distance less z's
Z_COV_X = _slots.block(6)  # covariance of (distance, z, b_x): P00 P01 P02 P11 P12 P22
Z_WHEEL = _slots.block(4)  # low-passed omega_i r_w
Z_SLOW = _slots.block(4)  # the pull-up's low-passed v_i
Z_WHEEL_ACCEL = _slots.block(4)  # d/dt of Z_WHEEL, low-passed as Z_SLOW
STATE = _slots.layout("Z_")

# inputs u: omega FL..RR, a_x, a_y, r, delta (unused, see above), torque FL..RR
U_OMEGA, U_AX, U_AY, U_R, U_STEER, U_TORQUE = 0, 4, 5, 6, 7, 8
INPUT_SIZE = 12


@njit(cache=True)
def _predict3(s, cov, q_v, q_b, h):
    """Covariance of (d, v, b) through d <- d + h v, v <- v + h (a - b): P <- F P F' + Q."""
    p00, p01, p02 = s[cov], s[cov + 1], s[cov + 2]
    p11, p12, p22 = s[cov + 3], s[cov + 4], s[cov + 5]
    s[cov] = p00 + 2.0 * h * p01 + h * h * p11
    s[cov + 1] = p01 + h * p11 - h * p02 - h * h * p12
    s[cov + 2] = p02 + h * p12
    s[cov + 3] = p11 - 2.0 * h * p12 + h * h * p22 + q_v
    s[cov + 4] = p12 - h * p22
    s[cov + 5] = p22 + q_b


@njit(cache=True)
def _update3(s, cov, error, r, limit):
    """Kalman update of (d, z, b_x) with the wheels' distance, ``error`` ahead of d."""
    p00, p01, p02 = s[cov], s[cov + 1], s[cov + 2]
    p11, p12, p22 = s[cov + 3], s[cov + 4], s[cov + 5]
    k0, k1, k2 = p00 / (p00 + r), p01 / (p00 + r), p02 / (p00 + r)
    s[Z_DISTANCE] -= k0 * error
    s[Z_SPEED] += k1 * error
    s[Z_BIAS_AX] = min(max(s[Z_BIAS_AX] + k2 * error, -limit), limit)
    s[cov], s[cov + 1], s[cov + 2] = p00 - k0 * p00, p01 - k0 * p01, p02 - k0 * p02
    s[cov + 3], s[cov + 4], s[cov + 5] = p11 - k1 * p01, p12 - k1 * p02, p22 - k2 * p02


@njit(cache=True)
def _update(s, x, b, cov, error, r, limit):
    """Kalman update of (x, b) with a measurement of x that differs by ``error``."""
    p00, p01, p11 = s[cov], s[cov + 1], s[cov + 2]
    k0, k1 = p00 / (p00 + r), p01 / (p00 + r)
    s[x] += k0 * error
    s[b] = min(max(s[b] + k1 * error, -limit), limit)
    s[cov], s[cov + 1], s[cov + 2] = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01


@njit(cache=True)
def _wheel_speeds_at_cg(c, s, r, out):
    """v_i: each low-passed wheel speed taken to the CG (see the module's docstring)."""
    for i in range(4):
        out[i] = s[Z_WHEEL + i] + r * c[E_WHEEL_Y + i]


@njit(cache=True)
def _start(c, s, u, refs):
    """The first period: the wheels' mean (the fastest wheel if braking) and the
    single-track v_y; the biases unknown, with their prior covariance."""
    braking = False
    for i in range(4):
        braking = braking or u[U_TORQUE + i] > c[E_BRAKE_THRESHOLD]
    for i in range(4):
        s[Z_WHEEL + i] = u[U_OMEGA + i] * c[E_RW]
    _wheel_speeds_at_cg(c, s, u[U_R], refs)
    for i in range(4):
        s[Z_SLOW + i] = refs[i]
    fastest = max(max(refs[0], refs[1]), max(refs[2], refs[3]))
    s[Z_SPEED] = fastest if braking else 0.25 * (refs[0] + refs[1] + refs[2] + refs[3])
    s[Z_VY] = u[U_R] * (c[E_LR] - c[E_LATERAL_GAIN] * s[Z_SPEED] * s[Z_SPEED])
    s[Z_COV_X + 3], s[Z_COV_X + 5] = c[E_SPEED_PRIOR], c[E_BIAS_PRIOR]
    for i in range(4):
        s[Z_RELEASED + i] = c[E_RELEASE_HOLD]
    s[Z_STARTED] = 1.0


@njit(cache=True)
def _lateral(c, s, ay, r, speed, free):
    """v_y: the kinematic integral, pulled slowly towards the single-track steady state;
    brakes off, b_y is the running mean of a_y - r v_x."""
    h = c[E_H]
    model = r * (c[E_LR] - c[E_LATERAL_GAIN] * speed * speed)
    if speed > c[E_MIN_SPEED]:
        if free:
            s[Z_LATERAL_COUNT] = min(s[Z_LATERAL_COUNT] + 1.0, c[E_LATERAL_WINDOW])
            mean = s[Z_BIAS_AY] + (ay - r * speed - s[Z_BIAS_AY]) / s[Z_LATERAL_COUNT]
            s[Z_BIAS_AY] = min(max(mean, -c[E_MAX_BIAS]), c[E_MAX_BIAS])
        s[Z_VY] += h * (ay - s[Z_BIAS_AY] - r * speed)
    s[Z_VY] += h * c[E_LATERAL_RATE] * (model - s[Z_VY])


@njit(cache=True)
def _free_rolling(c, s, u, refs, references):
    """The wheels whose brakes are off (bit i of ``references`` for wheel i) roll freely:
    the distance of their mean speed measures z's (and so z and b_x); with both rear
    wheels among them, their speed difference measures the yaw rate (and so b_r)."""
    if s[Z_REFERENCES] == 0.0:  # a new stretch of free rolling: the distances start equal
        s[Z_DISTANCE] = 0.0
        s[Z_COV_X], s[Z_COV_X + 1], s[Z_COV_X + 2] = c[E_R_DISTANCE], 0.0, 0.0
    total, count = 0.0, 0
    for i in range(4):
        if int(references) >> i & 1:
            total += refs[i]
            count += 1
    s[Z_REFERENCES] = references
    s[Z_DISTANCE] += c[E_H] * (total / count - s[Z_VX])
    _update3(s, Z_COV_X, s[Z_DISTANCE], c[E_R_DISTANCE], c[E_MAX_BIAS])
    left, right = s[Z_WHEEL + 2], s[Z_WHEEL + 3]
    if int(references) & 12 == 12 and min(left, right) > c[E_MIN_SPEED]:
        s[Z_GYRO_COUNT] = min(s[Z_GYRO_COUNT] + 1.0, c[E_GYRO_WINDOW])
        offset = u[U_R] - (right - left) / c[E_TRACK]
        gyro = s[Z_BIAS_R] + (offset - s[Z_BIAS_R]) / s[Z_GYRO_COUNT]
        s[Z_BIAS_R] = min(max(gyro, -c[E_MAX_GYRO_BIAS]), c[E_MAX_GYRO_BIAS])


@njit(cache=True)
def _rise(c, s, refs, ax):
    """Braking: pull the estimate up to the fastest wheel when that is faster, each wheel
    low-passed over about an ABS cycle.  A reading is as old as the low-passes' lags plus
    about one edge period (theta_t / omega): what the car has lost since (ax < 0) is
    taken off it first."""
    fastest = 0.0
    for i in range(4):
        omega = s[Z_WHEEL + i] / c[E_RW]
        age = c[E_RISE_LAG] + c[E_WHEEL_LAG] + (c[E_TOOTH] / omega if omega > 0.0 else 0.0)
        fastest = max(fastest, s[Z_SLOW + i] + min(ax, 0.0) * age)
    rise = fastest - s[Z_VX] * (1.0 + c[E_RISE_MARGIN])
    if rise > 0.0:
        s[Z_SPEED] += min(c[E_H] * c[E_K_RISE], 1.0) * rise


@njit(cache=True)
def _standstill(c, s, u, ax):
    """Every wheel reads 0 and the car does not decelerate: after ``standstill_time_s``
    the car is taken to stand (or crawl below the tone wheels' floor): z decays to 0."""
    still = abs(ax) < c[E_STILL_ACCEL]
    for i in range(4):
        still = still and u[U_OMEGA + i] == 0.0
    s[Z_STILL] = s[Z_STILL] + c[E_H] if still else 0.0
    if s[Z_STILL] >= c[E_STILL_TIME]:
        decay = min(c[E_H] / c[E_STILL_TIME], 1.0)
        s[Z_SPEED] -= decay * s[Z_SPEED]
        s[Z_VY] -= decay * s[Z_VY]


@njit(cache=True)
def _references(c, s, u):
    """Which wheels roll freely (bit i for wheel i): all four once no brake has been on
    for ``release_hold_s``; while some brake, a wheel released that long once it has
    spun back up (its acceleration within ``reference_accel_tolerance_mps2`` of the
    car's)."""
    released = 0
    for i in range(4):
        braked = u[U_TORQUE + i] > c[E_BRAKE_THRESHOLD]
        s[Z_RELEASED + i] = 0.0 if braked else s[Z_RELEASED + i] + c[E_H]
        released += s[Z_RELEASED + i] >= c[E_RELEASE_HOLD]
    if released == 4:
        return 15.0
    ax = u[U_AX] - s[Z_BIAS_AX]
    references = 0.0
    for i in range(4):
        spun_up = abs(s[Z_WHEEL_ACCEL + i] - ax) < c[E_REFERENCE_ACCEL]
        if s[Z_RELEASED + i] >= c[E_RELEASE_HOLD] and spun_up:
            references += 2.0**i
    return references


@njit(cache=True)
def estimate_step(c, s, u, refs, out):
    """One control period: (v_x, v_y, r) into ``out``; ``refs`` is scratch for v_i."""
    if s[Z_STARTED] == 0.0:
        _start(c, s, u, refs)
    h = c[E_H]
    references = _references(c, s, u)
    free = references == 15.0
    alpha = c[E_WHEEL_ALPHA]
    for i in range(4):
        change = alpha * (u[U_OMEGA + i] * c[E_RW] - s[Z_WHEEL + i])
        s[Z_WHEEL + i] += change
        s[Z_WHEEL_ACCEL + i] += c[E_RISE_ALPHA] * (change / h - s[Z_WHEEL_ACCEL + i])
    r = u[U_R] - s[Z_BIAS_R]
    ax = u[U_AX] - s[Z_BIAS_AX]
    s[Z_SPEED] += h * (ax + r * s[Z_VY])
    _predict3(s, Z_COV_X, c[E_Q_SPEED], c[E_Q_BIAS], h)
    s[Z_VX] = s[Z_SPEED] + c[E_IMU_DELAY] * ax
    _lateral(c, s, u[U_AY], r, s[Z_VX], free)
    _wheel_speeds_at_cg(c, s, r, refs)
    for i in range(4):
        s[Z_SLOW + i] += c[E_RISE_ALPHA] * (refs[i] - s[Z_SLOW + i])
    if references > 0.0:
        _free_rolling(c, s, u, refs, references)
    else:
        s[Z_REFERENCES] = 0.0
    if not free:
        _rise(c, s, refs, ax)
    _standstill(c, s, u, ax)
    s[Z_VX] = max(s[Z_SPEED] + c[E_IMU_DELAY] * (u[U_AX] - s[Z_BIAS_AX]), 0.0)
    out[0] = s[Z_VX]
    out[1] = s[Z_VY]
    out[2] = u[U_R] - s[Z_BIAS_R]


_WARM = False  # the kernel is compiled (or loaded) in this process


class SpeedEstimator:
    """(v_x, v_y, r) in base_link once per control period (see the module's docstring)."""

    def __init__(self, config: Config):
        p, v = config.speed_estimator, config.vehicle
        h = config.sim.control_period_s
        positions = v.wheel_positions()
        self.config_vector = CONFIG.pack(
            {
                "RW": v.wheel_radius_m,
                "TRACK": v.track_width_m,
                "H": h,
                "WHEEL_Y": [y for _, y in positions],
                "BRAKE_THRESHOLD": p.brake_threshold_nm,
                "RELEASE_HOLD": p.release_hold_s,
                "SPEED_PRIOR": p.speed_prior_mps**2,
                "Q_SPEED": p.speed_process_noise_mps**2 * h,
                "R_DISTANCE": p.wheel_distance_noise_m**2,
                "BIAS_PRIOR": p.accel_bias_prior_mps2**2,
                "Q_BIAS": p.accel_bias_drift_mps2**2 * h,
                "MAX_BIAS": p.max_accel_bias_mps2,
                "GYRO_WINDOW": max(1.0, round(p.gyro_bias_time_constant_s / h)),
                "MAX_GYRO_BIAS": p.max_gyro_bias_rps,
                "WHEEL_ALPHA": 1.0 - math.exp(-h / p.wheel_filter_s) if p.wheel_filter_s else 1.0,
                "WHEEL_LAG": p.wheel_filter_s,
                "RISE_ALPHA": 1.0 - math.exp(-h / p.wheel_rise_filter_s),
                "RISE_LAG": p.wheel_rise_filter_s,
                "K_RISE": p.wheel_rise_gain_per_s,
                "RISE_MARGIN": p.wheel_rise_margin,
                "TOOTH": 2.0 * math.pi / config.sensing.tone_wheel_teeth,
                "IMU_DELAY": p.imu_delay_s,
                "STILL_ACCEL": p.standstill_accel_mps2,
                "STILL_TIME": p.standstill_time_s,
                "LATERAL_WINDOW": max(1.0, round(p.lateral_bias_time_constant_s / h)),
                "LATERAL_RATE": 1.0 / p.lateral_model_time_constant_s,
                "LR": v.cg_to_rear_axle_m,
                "LATERAL_GAIN": 1.0 / (p.rear_cornering_stiffness_per_load * v.gravity_mps2),
                "MIN_SPEED": p.min_speed_mps,
                "REFERENCE_ACCEL": p.reference_accel_tolerance_mps2,
            }
        )
        self.state = np.zeros(STATE.size)
        self._input = np.zeros(INPUT_SIZE)
        self._refs = np.zeros(4)
        self._output = np.zeros(3)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernel now, on a copy of the state."""
        global _WARM
        if not _WARM:
            estimate_step(
                self.config_vector,
                self.state.copy(),
                np.zeros(INPUT_SIZE),
                self._refs,
                self._output,
            )
            _WARM = True

    @property
    def accel_bias(self) -> float:
        """The accelerometer's x bias as estimated so far (m/s^2)."""
        return float(self.state[Z_BIAS_AX])

    @property
    def gyro_bias(self) -> float:
        """The gyro's bias as estimated so far (rad/s)."""
        return float(self.state[Z_BIAS_R])

    def step(
        self,
        wheel_speeds: Sequence[float],
        accel: tuple[float, float],
        yaw_rate: float,
        steering_angle: float,
        ground_velocity: Sequence[float] | None,
        brake_torque_nm: Sequence[float] | np.ndarray,
    ) -> tuple[float, float, float]:
        """(v_x, v_y, r) in base_link for this period; with a ground-speed sensor its
        reading and the gyro's yaw rate, unchanged.  ``brake_torque_nm``: the slip
        controller's torque commands of the period before (what says whether a wheel
        is braked: the driver's request does not, once ABS has released it)."""
        if ground_velocity is not None:
            return (ground_velocity[0], ground_velocity[1], yaw_rate)
        u = self._input
        u[0], u[1], u[2], u[3] = wheel_speeds
        u[4], u[5] = accel
        u[6] = yaw_rate
        u[7] = steering_angle
        u[8], u[9], u[10], u[11] = brake_torque_nm
        out = self._output
        estimate_step(self.config_vector, self.state, u, self._refs, out)
        return (float(out[0]), float(out[1]), float(out[2]))
