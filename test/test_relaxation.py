"""Transient tyre slip (docs/model.md section 3.3): the relaxation against its closed-form
first-order response, its low-speed fade, its switch, its energy, and the integrator's
stability and cost with it."""

import math

import numpy as np
import pytest

from abgs_ros.model import kernel
from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface
from abgs_ros.model.vehicle import (
    AX_F,
    AY_F,
    OMEGA,
    SLIP_X,
    SLIP_Y,
    STATE_SIZE,
    VX,
    VY,
    R,
    Road,
    VehicleModel,
    Z,
)

DRY = "asphalt_dry"
PERIOD = 1e-3
#: the drum's: short periods and heavy wheels, so that what is put back after each
#: period hardly moves within it (the wheel spin would follow the tyre torque)
DRUM_PERIOD, DRUM_WHEEL_INERTIA = 2e-5, 100.0


def drum(config, surface=DRY):
    sf = Surface.from_params(config.surfaces[surface])
    return sf, VehicleModel(config, Road(sf, sf, None, 0.0, 0.0, 0.0))


def held(model, y, hold):
    """One drum period: the body and wheel motion ``hold`` put back after it."""
    y = model.advance(y, [0.0] * 4, 0.0, DRUM_PERIOD)
    for index, value in hold.items():
        y[index] = value
    return y


@pytest.mark.parametrize("speed", [25.0, 10.0, 2.5])
def test_longitudinal_slip_step_is_first_order(speed):
    """A step of slip lambda at constant wheel-centre and wheel speed, from free rolling:
    s_x' = lambda (1 - exp(-v t / sigma_x)), and the force is Eq. 26 at what it sees,
    s_x' + w (lambda - s_x') with w = max(0, 1 - v / v_low) (the low-speed fade)."""
    config = load_config(overrides={"vehicle.wheel_inertia_kgm2": DRUM_WHEEL_INERTIA})
    sf, model = drum(config)
    sigma, v_low = config.tyre.relaxation_length_x_m, config.tyre.relaxation_fade_speed_mps
    lam, r_w = 0.05, config.vehicle.wheel_radius_m
    y = model.initial_state(speed)
    hold = {VX: speed, VY: 0.0, R: 0.0, AX_F: 0.0, AY_F: 0.0}
    hold.update({OMEGA + i: speed * (1 - lam) / r_w for i in range(4)})
    y = [hold.get(i, value) for i, value in enumerate(y)]
    assert y[SLIP_X] == 0.0  # free rolling before the step
    fz = model.normal_loads(y)[0]
    w = max(0.0, 1.0 - speed / v_low)
    worst_state = worst_force = 0.0
    for k in range(1, int(round(5 * sigma / speed / DRUM_PERIOD)) + 1):
        y = held(model, y, hold)
        expected = lam * (1.0 - math.exp(-speed * k * DRUM_PERIOD / sigma))
        worst_state = max(worst_state, abs(y[SLIP_X] - expected) / lam)
        forces = []
        model.derivative(y, [0.0] * 4, 0.0, forces)
        seen = expected + w * (lam - expected)
        worst_force = max(worst_force, abs(forces[0][0] + sf.mu(seen, speed) * fz) / fz)
    assert worst_state < 1e-3 and worst_force < 1e-3
    assert y[SLIP_X] == pytest.approx(lam, rel=0.01)  # five time constants


def test_lateral_slip_step_is_first_order():
    """A rolling wheel put at slip angle alpha: s_y' = sin(alpha) (1 - exp(-v_w t / sigma_y))
    and F_y = -k_y f_D mu(s_y' f_K / f_D) F_z (section 3.2, from Pacejka's forms here); a
    rigid front (no compliance steer), so that every wheel keeps its slip angle."""
    rigid = {"suspension.front_compliance_steer_radpn": 0.0}
    config = load_config(
        overrides=dict(rigid, **{"vehicle.wheel_inertia_kgm2": DRUM_WHEEL_INERTIA})
    )
    sf, model = drum(config)
    t = config.tyre
    sigma, speed, alpha = t.relaxation_length_y_m, 20.0, 0.02
    vx, vy = speed * math.cos(alpha), speed * math.sin(alpha)
    y = model.initial_state(vx)
    hold = {VX: vx, VY: vy, R: 0.0, AX_F: 0.0, AY_F: 0.0}
    hold.update({OMEGA + i: vx / config.vehicle.wheel_radius_m for i in range(4)})
    y = [hold.get(i, value) for i, value in enumerate(y)]
    fz0, p = t.nominal_load_n, t.stiffness_peak_load_ratio
    worst = 0.0
    for k in range(1, int(round(5 * sigma / speed / DRUM_PERIOD)) + 1):
        y = held(model, y, hold)
        s_y = math.sin(alpha) * (1.0 - math.exp(-speed * k * DRUM_PERIOD / sigma))
        assert y[SLIP_Y : SLIP_Y + 4] == pytest.approx([s_y] * 4, rel=1e-3, abs=1e-8)
        forces = []
        model.derivative(y, [0.0] * 4, 0.0, forces)
        for i, fz in enumerate(model.normal_loads(y)):
            f_k = (math.sin(2 * math.atan(fz / (p * fz0))) / fz) / (
                math.sin(2 * math.atan(1 / p)) / fz0
            )
            f_d = 1.0 + t.friction_load_slope * (fz - fz0) / fz0
            expected = -t.lateral_force_factor * f_d * sf.mu(s_y * f_k / f_d, speed) * fz
            worst = max(worst, abs(forces[i][1] - expected) / abs(expected))
    assert worst < 1e-3


def test_lengths_zero_is_the_instantaneous_tyre():
    """sigma = 0: the transient slips are never read nor moved."""
    config = load_config(
        overrides={"tyre.relaxation_length_x_m": 0.0, "tyre.relaxation_length_y_m": 0.0}
    )
    _, model = drum(config)
    y = model.initial_state(20.0, 0.3, 0.05)
    y[OMEGA] *= 0.9
    reference, dy_ref = [], model.derivative(y, [300.0] * 4, 0.02, None)
    model.derivative(y, [300.0] * 4, 0.02, reference)
    rng = np.random.default_rng(4)
    for _ in range(5):
        garbage = list(y)
        garbage[SLIP_X : SLIP_X + 4] = rng.uniform(-1, 1, 4).tolist()
        garbage[SLIP_Y : SLIP_Y + 4] = rng.uniform(-1, 1, 4).tolist()
        out = []
        dy = model.derivative(garbage, [300.0] * 4, 0.02, out)
        assert out == reference and dy == dy_ref
        assert dy[SLIP_X : SLIP_Y + 4] == [0.0] * 8


def test_energy_with_the_carcass_never_grows():
    """Longitudinal relaxation alone, no load transfer (h = 0), Eq. 26 without its speed
    term (C4 = 0): the kinetic energy plus the carcass's sigma_x int_0^s' mu F_z ds never
    grows (d/dt = -sum d F(s') s' <= 0), while the kinetic energy alone does at times."""
    overrides = {
        "tyre.relaxation_length_y_m": 0.0,
        "vehicle.cg_height_m": 0.0,
        f"surfaces.{DRY}.c4": 0.0,
    }
    config = load_config(overrides=overrides)
    sf, model = drum(config)
    v, sigma = config.vehicle, config.tyre.relaxation_length_x_m

    def carcass(s, fz):
        x = abs(s)  # int_0^x of [C1 (1 - e^(-C2 s)) - C3 s] ds
        shape = sf.c1 * x - sf.c1 * (1 - math.exp(-sf.c2 * x)) / sf.c2 - sf.c3 * x * x / 2
        return sigma * sf.scale * shape * fz

    def energies(y):
        kinetic = 0.5 * v.mass_kg * (y[VX] ** 2 + y[VY] ** 2) + 0.5 * v.wheel_inertia_kgm2 * sum(
            w * w for w in y[OMEGA : OMEGA + 4]
        )
        stored = sum(carcass(y[SLIP_X + i], fz) for i, fz in enumerate(model.normal_loads(y)))
        return kinetic, kinetic + stored

    y = model.initial_state(25.0)
    for i, factor in enumerate((0.9, 1.08, 0.95, 1.03)):
        y[OMEGA + i] *= factor
    kinetic, total = zip(
        *(energies(y := model.advance(y, [0.0] * 4, 0.0, PERIOD)) for _ in range(1500))
    )
    assert all(b <= a + 1e-11 * total[0] for a, b in zip(total, total[1:]))  # round-off
    assert any(b > a * (1 + 1e-9) for a, b in zip(kinetic, kinetic[1:]))  # the carcass gives back
    assert total[-1] < total[0]


@pytest.mark.parametrize("speed, slip", [(25.0, 0.15), (8.0, 0.15), (3.0, 0.2), (0.5, 0.3)])
def test_the_substep_bound_covers_the_fastest_mode(speed, slip):
    """The substep's eigenvalue bound (kernel.substeps) is above every eigenvalue of the
    plant's Jacobian (numerical, quasi-static states) while braking, with relaxation on
    (the wheel-tyre mode, the lags, and below v_low the faded-in instantaneous tyre)."""
    config = load_config()
    _, model = drum(config)
    y = model.initial_state(speed, 0.2, 0.05)
    for i in range(4):
        y[OMEGA + i] *= 1.0 - slip
    y = model.steady_slip_state(y, 0.01)
    command = [600.0] * 4
    base = np.array(model.derivative(y, command, 0.01))
    jac = np.empty((Z, Z))
    for j in range(Z):
        step = 1e-7 * max(1.0, abs(y[j]))
        yp = list(y)
        yp[j] += step
        jac[:, j] = (np.array(model.derivative(yp, command, 0.01)) - base)[:Z] / step
    fastest = np.abs(np.linalg.eigvals(jac)).max()
    h = PERIOD / model.substeps(y, PERIOD)
    assert fastest * h <= config.sim.stiffness_step_factor * (1 + 1e-6), (fastest, 1 / h)
    road = model.road_array
    bound = kernel._relaxed_eigenvalue(np.array(y), model.parameters, road)
    assert fastest <= bound * (1 + 1e-6)


def test_relaxation_costs_no_substeps():
    """A stop from 25 m/s at a constant brake torque below the lock (controller-free) takes
    no more physics substeps with relaxation than without: the lagged slip takes the wheel
    spin's 1 / v stiffness away above v_low, and below it only its faded-in share counts."""
    counts = []
    for overrides in ({}, {"tyre.relaxation_length_x_m": 0.0, "tyre.relaxation_length_y_m": 0.0}):
        _, model = drum(load_config(overrides=overrides))
        y, total, steps = model.initial_state(25.0), 0, 0
        while y[VX] > 0.2 and steps < 20000:
            total += model.substeps(y, PERIOD)
            y = model.advance(y, [900.0, 900.0, 500.0, 500.0], 0.0, PERIOD)
            steps += 1
        assert y[VX] <= 0.2 and min(y[OMEGA : OMEGA + 4]) > 0.0  # stopped, rolling
        counts.append(total)
    relaxed, instant = counts
    assert relaxed <= instant


def test_state_layout_keeps_the_suspension_last():
    """The quasi-static car integrates y[:Z]: the transient slips must come before Z."""
    assert SLIP_X + 4 <= Z and SLIP_Y + 4 <= Z and kernel.DELTA_C < Z
    assert STATE_SIZE - Z == 8  # z, z', theta, theta', z_uf, z_uf', z_ur, z_ur'
