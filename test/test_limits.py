"""Physical limits and the controllers against them (docs/model.md section 8)."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics
from abgs_ros.sim.oracle import ideal_stop


@pytest.fixture(scope="module")
def config():
    return load_config()


_RUNS = {}


def metrics(config, scenario, mode):
    key = (scenario, mode)
    if key not in _RUNS:
        result = run_inprocess(config, scenario, mode)
        _RUNS[key] = compute_metrics(
            config, scenario, mode, "inprocess", result.series, result.wall_time_s
        )
    return _RUNS[key]


@pytest.mark.parametrize("name, expected", [("asphalt_dry", 39.7), ("asphalt_wet", 42.5)])
def test_ideal_stop_matches_model_md(config, name, expected):
    limit = ideal_stop(Surface.from_params(config.surfaces[name]), 25.0, 9.81)
    assert limit.distance_m == pytest.approx(expected, rel=0.005)


def test_ideal_stop_against_scipy_quadrature(config):
    sf = Surface.from_params(config.surfaces["asphalt_dry"])

    def mu_max(v):
        return -minimize_scalar(
            lambda s: -sf.mu(s, v), bounds=(0, 1), method="bounded", options={"xatol": 1e-10}
        ).fun

    distance, _ = quad(lambda v: v / (9.81 * mu_max(v)), 0.0, 25.0, epsabs=1e-10)
    time_s, _ = quad(lambda v: 1.0 / (9.81 * mu_max(v)), 0.0, 25.0, epsabs=1e-10)
    limit = ideal_stop(sf, 25.0, 9.81)
    assert limit.distance_m == pytest.approx(distance, rel=1e-5)
    assert limit.time_s == pytest.approx(time_s, rel=1e-5)


def test_locked_wheel_reference():
    # locked wheels, Table 1 dry curve, full torque: 115 m, 8.05 s (docs/model.md section 8.2)
    c1, c2, c3, c4 = 1.029, 17.16, 0.523, 0.035
    mu = lambda v: (c1 * (1 - np.exp(-c2)) - c3) * np.exp(-c4 * v)  # noqa: E731
    distance, _ = quad(lambda v: v / (9.81 * mu(v)), 0, 25)
    assert distance == pytest.approx(115.1, abs=0.2)


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_wet_mu04"])
def test_oracle_against_scipy(config, scenario):
    """The oracle's stop as one ODE solved by scipy (LSODA, tight tolerances): speed v, the
    actuator's torque T driven by the request r(t), and

        v' = -min(g mu_max(v), 4 T / (r_w m)),   T' = clip((min(r, T_b) - T) / tau_b, +-dT_max)

    with mu_max(v) by bounded minimisation of the surface curve, independent of the
    oracle's peak table and of the actuator's closed form."""
    from scipy.integrate import solve_ivp

    from abgs_ros.sim.oracle import oracle_stop
    from abgs_ros.sim.scenario import Driver

    sc = config.scenario(scenario)
    sf = Surface.from_params(config.surfaces[sc.surface_left])
    a, v = config.actuator, config.vehicle
    driver = Driver.for_scenario(config, sc)

    def mu_max(speed):
        return -minimize_scalar(
            lambda s: -sf.mu(s, speed), bounds=(0, 1), method="bounded", options={"xatol": 1e-10}
        ).fun

    def rhs(t, y):
        speed, torque, _ = y
        request = min(driver.brake_request(t), a.max_torque_nm)
        rate = min(
            max((request - torque) / a.time_constant_s, -a.rate_limit_nmps), a.rate_limit_nmps
        )
        decel = min(
            v.gravity_mps2 * mu_max(max(speed, 0.0)), 4.0 * torque / (v.wheel_radius_m * v.mass_kg)
        )
        return [-decel, rate, speed]

    stop = lambda t, y: y[0]  # noqa: E731
    stop.terminal, stop.direction = True, -1
    t0 = sc.brake_onset_s
    sol = solve_ivp(
        rhs,
        (t0, t0 + 30.0),
        [sc.initial_speed_mps, 0.0, 0.0],
        method="LSODA",
        events=stop,
        rtol=1e-9,
        atol=1e-9,
        max_step=1e-3,
    )
    reference_distance, reference_time = sol.y_events[0][0][2], sol.t_events[0][0] - t0
    limit = oracle_stop(config, sc)
    assert limit.distance_m == pytest.approx(reference_distance, rel=1e-5)
    assert limit.time_s == pytest.approx(reference_time, rel=1e-5)
    assert limit.distance_m > ideal_stop(sf, sc.initial_speed_mps, v.gravity_mps2).distance_m


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_wet", "split_mu"])
def test_oracle_between_ideal_and_every_mode(config, scenario):
    for mode in ("none", "abs", "steer", "integrated"):
        m = metrics(config, scenario, mode)
        assert (
            m["ideal_stopping_distance_m"]
            <= m["oracle_stopping_distance_m"]
            <= m["stopping_distance_m"]
        ), mode


def test_no_controller_locks_the_wheels(config):
    m = metrics(config, "straight_dry", "none")
    assert m["max_slip"] == [1.0, 1.0, 1.0, 1.0]
    # rolls through the friction peak before locking, so a little under the 115 m
    # of a car locked from the first instant (README explains)
    assert 100.0 < m["stopping_distance_m"] < 116.0


@pytest.mark.parametrize("scenario", ["straight_dry", "straight_wet"])
def test_abs_efficiency_with_default_gains(config, scenario):
    m = metrics(config, scenario, "abs")
    assert m["braking_efficiency"] >= 0.95


def test_integrated_beats_abs_on_split_mu(config):
    abs_only = metrics(config, "split_mu", "abs")
    integrated = metrics(config, "split_mu", "integrated")
    assert integrated["max_heading_error_deg"] < 0.5 * abs_only["max_heading_error_deg"]
    assert integrated["heading_change_deg"] < 0.5 * abs_only["heading_change_deg"]
    assert integrated["path_deviation_m"] < 0.5 * abs_only["path_deviation_m"]
