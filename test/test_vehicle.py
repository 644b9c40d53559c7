"""Vehicle model against closed-form references: bicycle model, loads, lock, energy."""

import numpy as np
import pytest

from abgs_ros.model.bicycle import lateral_matrices, steady_yaw_rate, understeer_gradient
from abgs_ros.model.params import load_config
from abgs_ros.model.vehicle import AX_F, OMEGA, TH, VX, VY, ZD, R, Road, VehicleModel, Z
from abgs_ros.sim.plant import PlantSession


def model(overrides=None, scenario="straight_dry"):
    config = load_config(overrides=overrides)
    return config, VehicleModel(config, Road.for_scenario(config, config.scenario(scenario)))


LINEAR = {"tyre.lateral_model": "linear"}


def test_linearised_lateral_dynamics_match_eq14_eq16():
    config, m = model(LINEAR)
    v = config.vehicle
    speed = 20.0
    y0 = m.initial_state(speed)
    eps = 1e-6

    def lateral(y, delta):
        # wheels roll freely at every perturbed state: the bicycle model has no wheel spin
        y = list(y)
        for i, (_, yi) in enumerate(m.positions):
            y[OMEGA + i] = (y[VX] - y[R] * yi) / m.rw
        d = m.derivative(y, [0.0] * 4, delta)
        return np.array([d[VY], d[R]])

    jac = np.zeros((2, 2))
    for col, idx in enumerate((VY, R)):
        yp, ym = list(y0), list(y0)
        yp[idx] += eps
        ym[idx] -= eps
        jac[:, col] = (lateral(yp, 0.0) - lateral(ym, 0.0)) / (2 * eps)
    b = (lateral(y0, eps) - lateral(y0, -eps)) / (2 * eps)
    t = config.tyre
    a_ref, b_ref = lateral_matrices(
        v.mass_kg,
        v.yaw_inertia_kgm2,
        v.cg_to_front_axle_m,
        v.cg_to_rear_axle_m,
        t.cornering_stiffness_front_npr,
        t.cornering_stiffness_rear_npr,
        speed,
    )
    assert jac == pytest.approx(np.array(a_ref), rel=1e-4)
    assert b == pytest.approx(np.array(b_ref).ravel(), rel=1e-4)


def test_steady_state_yaw_gain():
    # unequal stiffness so K_us != 0 is exercised; a rigid car, as the formula's (the
    # compliance steer's share is test/test_understeer.py's)
    overrides = dict(
        LINEAR,
        **{
            "tyre.cornering_stiffness_rear_npr": 40000.0,
            "suspension.front_compliance_steer_radpn": 0.0,
        },
    )
    config, m = model(overrides)
    v = config.vehicle
    speed, delta = 20.0, 0.01
    y = m.initial_state(speed)
    for _ in range(4000):  # 4 s: many lateral time constants
        y = m.advance(y, [0.0] * 4, delta, 0.001)
    k_us = understeer_gradient(
        v.mass_kg, v.cg_to_front_axle_m, v.cg_to_rear_axle_m, 65000.0, 40000.0
    )
    assert k_us < 0  # this configuration oversteers: the formula's sign matters
    expected = steady_yaw_rate(y[VX], delta, v.wheelbase_m, k_us)
    assert y[R] == pytest.approx(expected, rel=5e-3)


def test_static_loads_sum_and_braking_transfer():
    config, m = model()
    v = config.vehicle
    y = m.initial_state(20.0)
    loads = m.normal_loads(y)
    assert sum(loads) == pytest.approx(v.mass_kg * v.gravity_mps2)
    assert loads[0] + loads[1] == pytest.approx(
        v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m
    )
    y[AX_F] = -7.0
    braking = m.normal_loads(y)
    shift = v.mass_kg * 7.0 * v.cg_height_m / v.wheelbase_m
    assert sum(braking) == pytest.approx(sum(loads))
    assert (braking[0] + braking[1]) - (loads[0] + loads[1]) == pytest.approx(shift)


def test_wheel_never_spins_backwards():
    config, m = model()
    y = m.initial_state(25.0)
    for _k in range(3000):
        y = m.advance(y, [1500.0] * 4, 0.0, 0.001)
        assert min(y[OMEGA : OMEGA + 4]) >= 0.0
    assert max(y[OMEGA : OMEGA + 4]) == 0.0  # locked by the brake


def kinetic_energy(config, y):
    v = config.vehicle
    return (
        0.5 * v.mass_kg * (y[VX] ** 2 + y[VY] ** 2)
        + 0.5 * v.yaw_inertia_kgm2 * y[R] ** 2
        + 0.5 * v.wheel_inertia_kgm2 * sum(w * w for w in y[OMEGA : OMEGA + 4])
    )


def test_energy_conserved_when_rolling_freely():
    config, m = model()
    y = m.initial_state(25.0)
    e0 = kinetic_energy(config, y)
    for _ in range(5000):
        y = m.advance(y, [0.0] * 4, 0.0, 0.001)
    assert kinetic_energy(config, y) == pytest.approx(e0, rel=1e-9)


def test_tyre_slip_only_dissipates():
    # the instantaneous tyre: with relaxation the carcass stores energy too (its lagged
    # force can give some back), which the kinetic energy alone does not count
    config, m = model({"tyre.relaxation_length_x_m": 0.0, "tyre.relaxation_length_y_m": 0.0})
    y = m.initial_state(25.0, lateral_mps=0.5, yaw_rate_rps=0.1)
    y[OMEGA] *= 0.9
    energy = [kinetic_energy(config, y)]
    for _ in range(2000):
        y = m.advance(y, [0.0] * 4, 0.02, 0.001)
        energy.append(kinetic_energy(config, y))
    assert all(b <= a * (1 + 1e-12) for a, b in zip(energy, energy[1:]))
    assert energy[-1] < energy[0]


def test_half_car_settles_on_the_step():
    config = load_config()
    plant = PlantSession(config, "bump")
    while not plant.finished:
        plant.advance([0.0] * 4, 0.0)
    z, zd, theta = plant.state[Z], plant.state[ZD], plant.state[TH]
    sc = config.scenario("bump")
    assert z == pytest.approx(sc.bump_height_m, abs=1e-3) and abs(theta) < 1e-3 and abs(zd) < 1e-2
