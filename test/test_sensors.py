"""The sensor models (abgs_ros/model/sensors.py) against their closed forms: tone-wheel
edge timing, the IMU's noise, bias, low-pass and sample-and-hold, the steering sensor's
quantisation, the seeded randomness, and ideal sensing passing the truth through."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from abgs_ros.model import sensors as sm
from abgs_ros.model.params import load_config
from abgs_ros.model.sensors import SensorSuite

H = 0.001  # sim.control_period_s of config/vehicle.yaml
QUIET = {  # realistic sensing with every random part off
    "sensing.model": "realistic",
    "sensing.tone_wheel_jitter_s": 0.0,
    "sensing.imu_accel_noise_mps2": 0.0,
    "sensing.imu_accel_bias_std_mps2": 0.0,
    "sensing.imu_gyro_noise_rps": 0.0,
    "sensing.imu_gyro_bias_std_rps": 0.0,
    "sensing.steering_noise_deg": 0.0,
}


def suite(**overrides) -> SensorSuite:
    keys = {f"sensing.{k}" if "." not in k else k: v for k, v in overrides.items()}
    config = load_config(overrides={**QUIET, **keys})
    assert config.sim.control_period_s == H
    return SensorSuite(config)


def run(s: SensorSuite, omegas, accel=(0.0, 0.0), yaw_rate=0.0, steer=0.0, start=0):
    """Readings of consecutive steps; ``omegas`` is one spin (all wheels) per step."""
    out = []
    for k, w in enumerate(omegas, start=start):
        out.append(s.measure(k * H, [w] * 4, accel, yaw_rate, (w * 0.28, 0.0), steer))
    return out


def tooth(s: SensorSuite) -> float:
    return s.config_vector[sm.C_TOOTH]


def edge_steps(phase: float, omegas, theta: float) -> list[int]:
    """Steps whose period holds a tooth edge: the trapezoid angle crosses a multiple of
    theta (the closed form of the tone wheel, wheel angle in teeth from ``phase``)."""
    steps, phi = [], phase
    for k in range(1, len(omegas)):
        after = phi + H * (omegas[k - 1] + omegas[k]) / 2.0 / theta
        if math.floor(after) > math.floor(phi):
            steps.append(k)
        phi = after
    return steps


# ---------------------------------------------------------------------- ideal
def test_ideal_sensing_returns_the_input_floats():
    s = SensorSuite(load_config(overrides={"sensing.model": "ideal"}))
    omega = [80.1, 80.2, 80.3, 80.4]
    accel, yaw_rate, velocity, steer = (-3.25, 0.5), 0.125, (22.5, -0.25), 0.0625
    for k in range(3):
        m = s.measure(k * H, omega, accel, yaw_rate, velocity, steer)
        assert all(a is b for a, b in zip(m.wheel_speeds, omega))
        assert m.accel[0] is accel[0] and m.accel[1] is accel[1]
        assert m.yaw_rate is yaw_rate and m.steering_angle is steer
        assert m.ground_velocity is not None
        assert m.ground_velocity[0] is velocity[0] and m.ground_velocity[1] is velocity[1]


def test_realistic_has_a_ground_speed_sensor_only_when_fitted():
    assert run(suite(), [50.0])[0].ground_velocity is None
    s = suite(ground_speed_sensor=True, ground_speed_noise_mps=0.02)
    vx = np.array([m.ground_velocity[0] for m in run(s, [50.0] * 4000)])
    assert abs(vx.mean() - 14.0) < 4 * 0.02 / math.sqrt(vx.size)
    assert vx.std() == pytest.approx(0.02, rel=0.05)


# ----------------------------------------------------------------- tone wheels
def test_constant_spin_reads_tooth_angle_over_edge_period():
    """Without jitter every reading is theta_t / T_edge = omega, from the first step on."""
    for omega in (3.0, 40.0, 250.0):  # less, about one and several edges per period
        readings = np.array([m.wheel_speeds for m in run(suite(), [omega] * 500)])
        np.testing.assert_allclose(readings, omega, rtol=1e-9)


def test_readings_update_at_the_edge_rate():
    """With jitter every edge gives a new value, and no step without an edge does."""
    s = suite(tone_wheel_jitter_s=1e-6)
    omega = 40.0  # 0.31 edges per period
    omegas = [omega] * 2000
    phase = s.state[sm.S_PHI]
    readings = [m.wheel_speeds[0] for m in run(s, omegas)]
    changed = [k for k in range(1, len(readings)) if readings[k] != readings[k - 1]]
    expected = edge_steps(phase, omegas, tooth(s))
    assert changed == expected
    assert len(changed) == pytest.approx(omega * 2.0 / tooth(s), abs=1.5)


def test_jitter_spreads_the_reading_as_the_edge_period_does():
    """One edge per update: omega_hat = theta / (T + e_k - e_(k-1)), relative std
    sqrt(2) sigma / T."""
    sigma, omega = 2e-6, 40.0
    s = suite(tone_wheel_jitter_s=sigma)
    readings = np.array([m.wheel_speeds[0] for m in run(s, [omega] * 20000)])
    values = readings[1:][np.diff(readings) != 0.0]
    period = tooth(s) / omega
    assert values.size > 5000
    assert (values / omega - 1.0).std() == pytest.approx(math.sqrt(2) * sigma / period, rel=0.1)
    assert abs(values.mean() / omega - 1.0) < 5 * math.sqrt(2) * sigma / period / values.size**0.5


def test_a_speed_step_shows_after_the_next_edges_only():
    s = suite()
    theta, before, after, k0 = tooth(s), 40.0, 20.0, 300
    omegas = [before] * k0 + [after] * 400
    phase = s.state[sm.S_PHI]
    readings = [m.wheel_speeds[0] for m in run(s, omegas)]
    edges = [k for k in edge_steps(phase, omegas, theta) if k >= k0]
    first, second = edges[0], edges[1]
    assert all(r == pytest.approx(before, rel=1e-12) for r in readings[:first])
    assert readings[first] != pytest.approx(before, rel=1e-6)  # the mixed edge period
    np.testing.assert_allclose(readings[second:], after, rtol=1e-9)
    # quantised and delayed: the new speed needs up to two edge periods at that speed
    assert (second - k0) * H <= 2 * theta / after + 2 * H


def test_a_locked_wheel_reads_zero_after_the_timeout():
    timeout, omega, k0 = 0.05, 30.0, 200
    s = suite(tone_wheel_timeout_s=timeout)
    readings = np.array([m.wheel_speeds[0] for m in run(s, [omega] * k0 + [0.0] * 200)])
    t = np.arange(readings.size) * H
    lock = k0 * H
    assert np.all(readings[t > lock + timeout + H] == 0.0)
    # the last edge came at most one edge period (and the locking period) before the lock
    held = (t >= lock) & (t < lock + timeout - tooth(s) / omega - H)
    assert held.any() and np.all(readings[held] > 0.0)
    # and a wheel turning again reads 0 until two edges come within the timeout
    s = suite(tone_wheel_timeout_s=timeout)
    slow = tooth(s) / (2 * timeout)  # one edge per two timeouts: below the floor
    assert all(m.wheel_speeds[0] == 0.0 for m in run(s, [slow] * 1000))


# ------------------------------------------------------------------------ IMU
def test_imu_noise_and_configured_bias():
    s = suite(
        imu_bandwidth_hz=0.0,
        imu_accel_noise_mps2=0.05,
        imu_gyro_noise_rps=0.002,
        imu_accel_bias_x_mps2=0.2,
        imu_accel_bias_y_mps2=-0.1,
        imu_gyro_bias_rps=0.01,
    )
    out = run(s, [50.0] * 40000, accel=(1.0, -0.5), yaw_rate=0.1)
    rate_steps = 5  # 200 Hz at 1 kHz
    samples = np.array([[m.accel[0], m.accel[1], m.yaw_rate] for m in out[::rate_steps]])
    n = samples.shape[0]
    mean, std = samples.mean(axis=0), samples.std(axis=0)
    for j, sigma in enumerate((0.05, 0.05, 0.002)):
        assert abs(mean[j] - (1.2, -0.6, 0.11)[j]) < 4 * sigma / math.sqrt(n)
        assert std[j] == pytest.approx(sigma, rel=0.05)


def test_imu_bias_drawn_from_the_seed_has_the_configured_spread():
    config = load_config(
        overrides={
            **QUIET,
            "sensing.imu_accel_bias_std_mps2": 0.1,
            "sensing.imu_gyro_bias_std_rps": 0.005,
        }
    )
    suites = [
        SensorSuite(replace(config, sensing=replace(config.sensing, seed=seed)), block=1)
        for seed in range(300)
    ]
    biases = np.array([(*s.accel_bias, s.gyro_bias) for s in suites])
    for j, sigma in enumerate((0.1, 0.1, 0.005)):
        assert abs(biases[:, j].mean()) < 4 * sigma / math.sqrt(300)
        assert biases[:, j].std() == pytest.approx(sigma, rel=0.15)
    # and the drawn bias is the one applied
    s = suite(seed=7, imu_accel_bias_std_mps2=0.1, imu_bandwidth_hz=0.0)
    m = run(s, [50.0] * 3, accel=(0.5, 0.0))[-1]
    assert m.accel[0] == pytest.approx(0.5 + s.accel_bias[0], abs=1e-12)


@pytest.mark.parametrize("rate_hz", [200.0, 300.0, 1000.0])
def test_imu_samples_at_its_rate_and_holds_between(rate_hz):
    s = suite(imu_rate_hz=rate_hz, imu_bandwidth_hz=0.0, imu_accel_noise_mps2=0.05)
    values = [m.accel[0] for m in run(s, [50.0] * 600)]
    changed = [k for k in range(1, len(values)) if values[k] != values[k - 1]]
    sample = [math.floor(k * H * rate_hz + 1e-9) for k in range(600)]
    expected = [k for k in range(1, 600) if sample[k] != sample[k - 1]]
    assert changed == expected
    assert len(changed) == pytest.approx(0.6 * rate_hz, abs=1)


def test_imu_low_pass_is_first_order_at_its_cut_off():
    bandwidth, k0 = 50.0, 100
    s = suite(imu_bandwidth_hz=bandwidth, imu_rate_hz=1000.0)
    out = [
        s.measure(k * H, [50.0] * 4, (0.0 if k < k0 else 1.0, 0.0), 0.0, (14.0, 0.0), 0.0)
        for k in range(200)
    ]
    alpha = 1.0 - math.exp(-2 * math.pi * bandwidth * H)
    for k in range(k0, 200):
        assert out[k].accel[0] == pytest.approx(1.0 - (1.0 - alpha) ** (k - k0 + 1), abs=1e-12)
    # 63 % after one time constant 1 / (2 pi f_c) = 3.2 ms
    assert out[k0 + 2].accel[0] < 1 - math.exp(-1) < out[k0 + 3].accel[0]


# ------------------------------------------------------------------- steering
def test_steering_angle_is_quantised_at_the_steering_wheel():
    s = suite(steering_resolution_deg=0.1)
    ratio = s.config_vector[sm.C_RATIO]
    step = math.radians(0.1) / ratio
    angles = np.linspace(-0.05, 0.05, 2001)
    got = np.array(
        [
            s.measure(k * H, [50.0] * 4, (0, 0), 0, (14, 0), a).steering_angle
            for k, a in enumerate(angles)
        ]
    )
    wheel_deg = np.degrees(got * ratio)
    np.testing.assert_allclose(wheel_deg / 0.1, np.round(wheel_deg / 0.1), atol=1e-9)
    assert np.max(np.abs(got - angles)) <= step / 2 + 1e-12
    levels = np.unique(np.round(got / step))
    assert np.all(np.diff(levels) == 1)  # every level in the sweep, one step apart
    assert levels.size == pytest.approx(0.1 / step, abs=2)


# ---------------------------------------------------------------- randomness
REALISTIC = {"sensing.model": "realistic"}  # the configured noise, jitter and biases


def readings(seed: int, block: int = 4096, steps: int = 3000) -> list:
    config = load_config(overrides={**REALISTIC, "sensing.seed": seed})
    s = SensorSuite(config, block=block)
    out = []
    for k in range(steps):
        omega = 90.0 - 0.03 * k  # decelerating: edges at changing times
        m = s.measure(
            k * H, [omega, omega * 0.99, omega * 0.95, omega], (-6.0, 0.2), 0.05, (25, 0), 0.01
        )
        out.append((*m.wheel_speeds, *m.accel, m.yaw_rate, m.steering_angle))
    return out


def test_same_seed_same_run_other_seed_other_run():
    first = readings(3)
    assert readings(3) == first  # bit for bit
    assert readings(4) != first
    assert readings(3, block=7) == first  # whatever the noise blocks' size
    assert readings(3, block=1) == first
