"""The reference-speed estimator (abgs_ros/control/speed_estimator.py): a ground-speed
sensor's reading passes through; from the realistic sensors it tracks known speed
profiles (every wheel slipping under braking, a biased and noisy accelerometer), holds
the fastest wheel as a floor, comes to rest, calibrates its biases; and open loop on
the engine's scenarios (scripts/estimator_check.py) it stays within 1 % RMS."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from abgs_ros.control.speed_estimator import SpeedEstimator
from abgs_ros.model.params import load_config
from abgs_ros.model.sensors import SensorSuite

REPO = Path(__file__).resolve().parents[1]
H = 0.001
RW = 0.28  # vehicle.wheel_radius_m
ONSET = 0.5  # the scenarios' brake onset: free rolling before


def configured(**overrides):
    config = load_config(overrides={"sensing.model": "realistic", **overrides})
    assert config.sim.control_period_s == H and config.vehicle.wheel_radius_m == RW
    return config


def drive(config, speed, slip, accel_error=lambda t: 0.0, duration=None, wheels=None):
    """Run the sensors and the estimator on a straight stop: ``speed(t)`` the true v_x,
    every wheel at slip ``slip(t)`` (or ``wheels(t, v)`` its spins), braking from ONSET.
    The accelerometer is told a_x + accel_error(t).  Returns t, v, v_hat, estimator."""
    suite, estimator = SensorSuite(config), SpeedEstimator(config)
    steps = int(round((duration or 20.0) / H))
    times, true, estimate = [], [], []
    previous = speed(0.0)
    for k in range(steps):
        t = k * H
        v = speed(t)
        if duration is None and v < 3.0:
            break
        a_x = 0.0 if k == 0 else (v - previous) / H  # the plant's mean over the period
        previous = v
        omega = wheels(t, v) if wheels else [v * (1.0 - slip(t)) / RW] * 4
        m = suite.measure(t, omega, (a_x + accel_error(t), 0.0), 0.0, (v, 0.0), 0.0)
        request = [1000.0 if t >= ONSET else 0.0] * 4
        v_hat = estimator.step(m.wheel_speeds, m.accel, m.yaw_rate, m.steering_angle, None, request)
        times.append(t)
        true.append(v)
        estimate.append(v_hat[0])
    return np.array(times), np.array(true), np.array(estimate), estimator


def braking_errors(t, v, v_hat):
    mask = (t >= ONSET) & (v > 5.0)
    relative = (v_hat[mask] - v[mask]) / v[mask]
    return math.sqrt(float(np.mean(relative**2))), float(np.max(np.abs(relative)))


def stop(decel, v0=25.0):
    return lambda t: v0 if t < ONSET else v0 - decel * (t - ONSET)


def ramp(to, over=0.03):
    return lambda t: 0.0 if t < ONSET else to * min(1.0, (t - ONSET) / over)


def test_a_ground_speed_sensor_passes_through():
    estimator = SpeedEstimator(configured())
    ground, yaw_rate = (17.25, -0.375), 0.0625
    for _ in range(3):
        out = estimator.step([60.0] * 4, (-5.0, 0.1), yaw_rate, 0.02, ground, [800.0] * 4)
        assert out[0] is ground[0] and out[1] is ground[1] and out[2] is yaw_rate


def test_tracks_a_stop_with_every_wheel_slipping_and_a_biased_accelerometer():
    """Constant deceleration, all four wheels at 10 % slip, the accelerometer 0.1 m/s^2
    off and noisy: the 0.5 s of free rolling calibrate it; the wheels, 10 % slow,
    must not drag the estimate down."""
    config = configured(
        **{"sensing.imu_accel_bias_std_mps2": 0.0, "sensing.imu_accel_bias_x_mps2": 0.1}
    )
    t, v, v_hat, estimator = drive(config, stop(6.0), ramp(0.10))
    rms, worst = braking_errors(t, v, v_hat)
    assert rms < 0.005 and worst < 0.015, (rms, worst)
    assert estimator.accel_bias == pytest.approx(0.1, abs=0.02)


def test_ice_a_long_stop_on_low_friction():
    """1 m/s^2 for 20 s with 5 % slip: the calibrated integral carries the estimate, its
    error no more than the residual bias integrated since the onset."""
    bias = -0.08
    config = configured(
        **{"sensing.imu_accel_bias_std_mps2": 0.0, "sensing.imu_accel_bias_x_mps2": bias}
    )
    t, v, v_hat, estimator = drive(config, stop(1.0), ramp(0.05))
    residual = abs(estimator.accel_bias - bias)
    assert residual < 0.015
    braking = t >= ONSET
    bound = residual * (t[braking] - ONSET) + 0.03
    assert np.all(np.abs(v_hat[braking] - v[braking]) <= bound)
    rms, worst = braking_errors(t, v, v_hat)
    assert rms < 0.015 and worst < 0.04, (rms, worst)


def test_never_far_below_the_fastest_wheel():
    """The accelerometer goes 1.5 m/s^2 wrong at the brake onset (no calibration can
    know): the estimate falls behind, until the fastest wheel, at 5 % slip, holds it
    within the pull-up's margin."""
    config = configured()
    margin = config.speed_estimator.wheel_rise_margin
    error = lambda t: -1.5 if t >= ONSET else 0.0  # noqa: E731
    t, v, v_hat, _ = drive(config, stop(6.0), ramp(0.05), accel_error=error)
    braking = (t > ONSET + 0.5) & (v > 10.0)
    ratio = v_hat[braking] / v[braking]
    assert ratio.min() < 0.97  # it did fall behind
    # but no further than the wheels allow (less the lag the wrong a_x takes off them)
    assert ratio.min() > 0.95 / (1.0 + margin) - 0.03
    # without the floor it falls without end
    free = configured(**{"speed_estimator.wheel_rise_gain_per_s": 0.0})
    t, v, v_hat, _ = drive(free, stop(6.0), ramp(0.05), accel_error=error)
    braking = (t > ONSET + 0.5) & (v > 10.0)
    assert (v_hat[braking] / v[braking]).min() < 0.8


def test_comes_to_rest_but_not_while_sliding_on_locked_wheels():
    config = configured()
    # the car stops at 6 m/s^2 and stands: every wheel reads 0, a_x = 0
    stand = lambda t: max(0.0, 25.0 - 6.0 * max(0.0, t - ONSET))  # noqa: E731
    t, v, v_hat, _ = drive(config, stand, ramp(0.1), duration=5.5)
    assert v_hat[-1] < 0.05
    # four locked wheels, sliding at 5 m/s^2: the wheels read 0 but the car is moving
    locked = lambda t, v: [0.0] * 4 if t >= ONSET else [v / RW] * 4  # noqa: E731
    t, v, v_hat, _ = drive(config, stop(5.0), None, duration=2.5, wheels=locked)
    assert v_hat[-1] == pytest.approx(v[-1], rel=0.02)


def test_free_rolling_calibrates_the_gyro_and_the_lateral_accelerometer():
    """Straight ahead, brakes off: the rear wheels give r = 0, the single-track model
    v_y = 0; the biases come out, and v_y stays small through 2 s of braking."""
    config = configured(
        **{
            "sensing.imu_gyro_bias_std_rps": 0.0,
            "sensing.imu_gyro_bias_rps": 0.01,
            "sensing.imu_accel_bias_std_mps2": 0.0,
            "sensing.imu_accel_bias_y_mps2": 0.1,
        }
    )
    suite, estimator = SensorSuite(config), SpeedEstimator(config)
    lateral = []
    for k in range(2500):
        t = k * H
        v, a = (25.0, 0.0) if t < ONSET else (25.0 - 6.0 * (t - ONSET), -6.0)
        m = suite.measure(t, [v / RW] * 4, (a, 0.0), 0.0, (v, 0.0), 0.0)
        request = [1000.0 if t >= ONSET else 0.0] * 4
        out = estimator.step(m.wheel_speeds, m.accel, m.yaw_rate, m.steering_angle, None, request)
        lateral.append(out[1])
        if k == int(ONSET / H) - 1:
            assert estimator.gyro_bias == pytest.approx(0.01, abs=0.002)
            assert out[2] == pytest.approx(0.0, abs=0.004)
    assert max(abs(x) for x in lateral) < 0.1


def estimator_check():
    """scripts/estimator_check.py as a module (scripts/ is not a package)."""
    path = REPO / "scripts" / "estimator_check.py"
    spec = importlib.util.spec_from_file_location("estimator_check", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("scenario", ["straight_dry", "mu_jump"])
def test_open_loop_on_the_scenarios_within_one_percent(scenario):
    check = estimator_check()
    result = check.check(scenario, check.CASES[scenario], {"sensing.seed": 1}, closed=False)
    assert result["rms_pct"] <= 1.0, result
    assert result["max_pct"] <= 4.0, result
