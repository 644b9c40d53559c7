"""The schema of the car's sensors (``sensing.*``): what the controllers are given
instead of the ground truth (:mod:`.sensors`, docs/model.md "Sensors and the speed
estimator").

Every entry is a :class:`~.schema.ParamSpec` (type, range, unit, description); the values,
and why they are what a production car has, are in ``config/sensors.yaml``.
"""

from __future__ import annotations

from .schema import ParamSpec, positive, real, string

SENSING_SPECS: tuple[ParamSpec, ...] = (
    string(
        "sensing.model",
        "ideal: the controllers read the true values (and a perfect ground-speed sensor); "
        "realistic: tone wheels, a MEMS IMU and a steering-angle sensor",
        ("ideal", "realistic"),
    ),
    ParamSpec(
        "sensing.seed",
        "int",
        "",
        "seed of the sensors' noise, biases and tone-wheel phases (same seed, same run)",
        0,
        2**63 - 1,
    ),
    ParamSpec(
        "sensing.ground_speed_sensor",
        "bool",
        "",
        "realistic: an optical ground-speed sensor is fitted (ideal sensing always has one)",
    ),
    real(
        "sensing.ground_speed_noise_mps",
        "m/s",
        "realistic: noise std of each ground-speed sensor component",
        0.0,
        10.0,
    ),
    ParamSpec(
        "sensing.tone_wheel_teeth",
        "int",
        "",
        "teeth (or pole pairs) of each wheel's tone wheel: one edge per tooth",
        1,
        1000,
    ),
    real(
        "sensing.tone_wheel_jitter_s",
        "s",
        "std of the timing error of each tooth edge (sensor switching, timer capture)",
        0.0,
        1e-3,
    ),
    positive(
        "sensing.tone_wheel_timeout_s",
        "s",
        "no edge for this long: the wheel speed reads 0 (standstill, locked wheel)",
        10.0,
    ),
    positive("sensing.imu_rate_hz", "Hz", "IMU output rate (zero-order hold between)", 1e5),
    real(
        "sensing.imu_bandwidth_hz",
        "Hz",
        "IMU's internal first-order low-pass (anti-aliasing) cut-off (0: none)",
        0.0,
        1e4,
    ),
    real(
        "sensing.imu_accel_noise_mps2",
        "m/s^2",
        "std of the accelerometers' noise, each sample, each axis",
        0.0,
        10.0,
    ),
    real(
        "sensing.imu_accel_bias_std_mps2",
        "m/s^2",
        "std of each accelerometer axis' bias, drawn once per run from the seed",
        0.0,
        10.0,
    ),
    real(
        "sensing.imu_accel_bias_x_mps2",
        "m/s^2",
        "configured accelerometer bias, x (added to the drawn one)",
        -10.0,
        10.0,
    ),
    real(
        "sensing.imu_accel_bias_y_mps2",
        "m/s^2",
        "configured accelerometer bias, y (added to the drawn one)",
        -10.0,
        10.0,
    ),
    real("sensing.imu_gyro_noise_rps", "rad/s", "std of the yaw-rate noise, each sample", 0.0, 1.0),
    real(
        "sensing.imu_gyro_bias_std_rps",
        "rad/s",
        "std of the yaw-rate bias, drawn once per run from the seed",
        0.0,
        1.0,
    ),
    real(
        "sensing.imu_gyro_bias_rps",
        "rad/s",
        "configured yaw-rate bias (added to the drawn one)",
        -1.0,
        1.0,
    ),
    real(
        "sensing.steering_resolution_deg",
        "deg",
        "steering-wheel angle sensor's resolution, at the steering wheel (0: not quantised)",
        0.0,
        10.0,
    ),
    real(
        "sensing.steering_noise_deg",
        "deg",
        "std of the steering-wheel angle sensor's noise, at the steering wheel",
        0.0,
        10.0,
    ),
)
