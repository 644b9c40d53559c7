"""The schema of the reference-speed estimator (``speed_estimator.*``,
:mod:`abgs_ros.control.speed_estimator`): the vehicle's velocity from the wheel speeds
and the IMU when no ground-speed sensor is fitted.

Every entry is a :class:`~.schema.ParamSpec` (type, range, unit, description); the values
are in ``config/controllers.yaml``.
"""

from __future__ import annotations

from .schema import ParamSpec, positive, real

ESTIMATOR_SPECS: tuple[ParamSpec, ...] = (
    real(
        "speed_estimator.brake_threshold_nm",
        "N m",
        "a torque command above this on any wheel: braking (the wheels may slip)",
        0.0,
        1e5,
    ),
    real(
        "speed_estimator.release_hold_s",
        "s",
        "after the brakes are released, the wheels are trusted again after this long",
        0.0,
        10.0,
    ),
    positive(
        "speed_estimator.speed_prior_mps",
        "m/s",
        "Kalman filter of v_x: std of the first estimate, the wheels' mean (initial covariance)",
        100.0,
    ),
    positive(
        "speed_estimator.speed_process_noise_mps",
        "m/s/sqrt(s)",
        "Kalman filter of v_x: random walk of the accelerometer's integral (noise, model)",
        100.0,
    ),
    positive(
        "speed_estimator.wheel_distance_noise_m",
        "m",
        "Kalman filter of v_x: error of the distance the free-rolling wheels' mean speed "
        "gives, each period",
        100.0,
    ),
    positive(
        "speed_estimator.accel_bias_prior_mps2",
        "m/s^2",
        "std of the accelerometers' bias before any calibration (initial covariance)",
        10.0,
    ),
    real(
        "speed_estimator.accel_bias_drift_mps2",
        "m/s^2/sqrt(s)",
        "random walk of the accelerometers' bias (0: a constant)",
        0.0,
        10.0,
    ),
    real(
        "speed_estimator.max_accel_bias_mps2",
        "m/s^2",
        "limit of the accelerometers' bias estimates",
        0.0,
        10.0,
    ),
    positive(
        "speed_estimator.gyro_bias_time_constant_s",
        "s",
        "yaw-rate bias: running mean of gyro minus rear-wheel yaw rate, over at most this long",
        1e4,
    ),
    real(
        "speed_estimator.max_gyro_bias_rps",
        "rad/s",
        "limit of the yaw-rate bias estimate",
        0.0,
        1.0,
    ),
    real(
        "speed_estimator.wheel_filter_s",
        "s",
        "low-pass time constant on the wheel speeds (tone-wheel jitter; 0: none)",
        0.0,
        1.0,
    ),
    positive(
        "speed_estimator.wheel_rise_filter_s",
        "s",
        "braking: low-pass time constant on the wheel speeds compared with the estimate "
        "(about an ABS cycle: a wheel spinning up may overshoot the car's speed briefly)",
        10.0,
    ),
    real(
        "speed_estimator.wheel_rise_gain_per_s",
        "1/s",
        "braking: gain pulling the estimate up to the fastest wheel when that is faster",
        0.0,
        1e4,
    ),
    real(
        "speed_estimator.wheel_rise_margin",
        "-",
        "braking: the fastest wheel must exceed the estimate by this share first (noise)",
        0.0,
        0.5,
    ),
    real(
        "speed_estimator.imu_delay_s",
        "s",
        "delay of the IMU's accelerations (sample hold and low-pass), compensated",
        0.0,
        1.0,
    ),
    real(
        "speed_estimator.standstill_accel_mps2",
        "m/s^2",
        "standstill: every wheel reads 0 and |a_x| stays below this (0: never)",
        0.0,
        10.0,
    ),
    positive(
        "speed_estimator.standstill_time_s",
        "s",
        "standstill: for this long first; then the estimate decays to 0 with this time constant",
        10.0,
    ),
    positive(
        "speed_estimator.reference_accel_tolerance_mps2",
        "m/s^2",
        "while other wheels brake, a wheel released for release_hold_s is a reference once "
        "its acceleration is within this of the car's (it has spun back up)",
        100.0,
    ),
    positive(
        "speed_estimator.lateral_bias_time_constant_s",
        "s",
        "lateral accelerometer bias: running mean of a_y - r v_x while no wheel is braked, "
        "over at most this long",
        1e4,
    ),
    positive(
        "speed_estimator.lateral_model_time_constant_s",
        "s",
        "v_y: time constant of the pull of the kinematic integral towards the "
        "single-track steady state",
        1e4,
    ),
    positive(
        "speed_estimator.rear_cornering_stiffness_per_load",
        "1/rad",
        "v_y: the rear tyres' cornering stiffness per unit normal load, C_r / F_zr, of the "
        "single-track steady state",
        100.0,
    ),
    real(
        "speed_estimator.min_speed_mps",
        "m/s",
        "below this estimated speed v_y is not integrated, and the rear wheels do not "
        "calibrate the gyro",
        0.0,
        20.0,
    ),
)
