"""Realistic sensing (tone wheels, a noisy and biased IMU, no ground-speed sensor, the
speed estimator), judged against the physical limit and the truth the controllers
never see.

The slip controller (mode abs) must brake within 3 % of the oracle on the straight
roads with these sensors, whatever the noise's seed, and its speed estimate must stay
within 1 % (RMS) of the true speed while it brakes.  Mode integrated's steering
correction is not yet robust to these sensors (docs/model.md section 11.4), and is
not asserted here.
"""

import numpy as np
import pytest

from abgs_ros.model.params import load_config
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics

STRAIGHTS = ("straight_dry", "straight_wet", "straight_dry_mu08", "straight_wet_mu04")


def realistic(seed: int):
    return load_config(overrides={"sensing.model": "realistic", "sensing.seed": seed})


def run(config, scenario, mode="abs"):
    result = run_inprocess(config, scenario, mode)
    metrics = compute_metrics(config, scenario, mode, "inprocess", result.series, 1.0)
    return result.series, metrics


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("scenario", STRAIGHTS)
def test_abs_brakes_near_the_limit_with_real_sensors(scenario, seed):
    _, m = run(realistic(seed), scenario)
    assert m["stopped"], m
    assert m["braking_efficiency"] >= 0.97, m["braking_efficiency"]
    assert m["speed_estimate_rms_error_pct"] <= 1.0
    assert m["speed_estimate_rms_error_pct"] > 0.0  # it is an estimate, not the truth


def test_the_controller_reads_the_sensors_not_the_truth():
    """What it was given differs from the truth (quantised, noisy, delayed), and the
    slip it computed is from what it was given, not from the truth."""
    series, _ = run(realistic(1), "straight_dry")
    a = series.arrays()
    braking = a["time_s"] > 0.6
    true = series.wheels("omega_rps")[braking]
    measured = series.wheels("omega_meas_rps")[braking]
    assert not np.array_equal(true, measured)
    assert np.max(np.abs(measured - true)) < 0.1 * np.max(true)  # but close to it
    assert not np.array_equal(a["imu_ax_mps2"], a["ax_mps2"])
    assert not np.array_equal(a["vx_est_mps"], a["vx_mps"])


def test_same_seed_same_run_other_seed_other_run():
    one, _ = run(realistic(3), "straight_wet")
    again, _ = run(realistic(3), "straight_wet")
    other, _ = run(realistic(4), "straight_wet")
    assert np.array_equal(one.columns(), again.columns())
    assert one.columns().shape != other.columns().shape or not np.array_equal(
        one.columns(), other.columns()
    )


def test_ideal_sensing_gives_the_controllers_the_truth():
    series, m = run(load_config(overrides={"sensing.model": "ideal"}), "straight_dry")
    a = series.arrays()
    assert np.array_equal(series.wheels("omega_meas_rps"), series.wheels("omega_rps"))
    assert np.array_equal(a["vx_est_mps"], a["vx_mps"])
    assert m["speed_estimate_rms_error_mps"] == 0.0
