"""The understeering car (docs/model.md sections 3.2, 3.4, 5.1, 5.4, 8.1): K_us from the
circular test against closed forms, against an independent quasi-static axle model,
against the fast form the driver uses, and the steady turn against an independent
single-track implementation (commonroad-vehicle-models)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from abgs_ros.model.bicycle import understeer_gradient
from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface
from abgs_ros.model.vehicle import VX, VY, R
from abgs_ros.sim import circular
from abgs_ros.sim.plant import PlantSession
from abgs_ros.sim.scenario import car_understeer_gradient

DRY = "asphalt_dry"


@pytest.fixture(scope="module")
def config():
    return load_config()


@pytest.fixture(scope="module")
def test_result(config):
    return circular.circular_test(config, DRY, circular.ISO_RADIUS_M)


def tangent_gradient(config, radius_m=100.0):
    """d delta / d a_y at a_y -> 0, from two steady turns of the plant at tiny a_y."""
    model = circular.turn_model(config, DRY)
    guess = (0.0, config.vehicle.wheelbase_m / radius_m, 0.0)
    (low, guess), (high, _) = (
        circular.solve_turn(model, math.sqrt(a * radius_m), radius_m, guess) for a in (0.05, 0.1)
    )
    return (high.road_wheel_angle_rad - low.road_wheel_angle_rad) / (
        high.lateral_accel_mps2 - low.lateral_accel_mps2
    )


# ------------------------------------------------------------------ the default car
def test_the_default_car_understeers_on_dry_asphalt(test_result):
    k = test_result.understeer_gradient_deg_per_g
    assert 1.5 <= k <= 4.0, k  # issue 12: a front-heavy SUV, 1.5-4 deg/g
    assert 2.0 <= k <= 2.6, k  # and where config/vehicle.yaml aims it
    rows = test_result.table()
    assert rows[0]["lateral_accel_mps2"] < 0.6 and len(rows) >= 10
    # the angle grows with a_y, faster towards the limit (the front saturates first)
    angles = [r["road_wheel_angle_deg"] for r in rows]
    assert all(b > a for a, b in zip(angles, angles[1:]))
    slopes = np.diff(angles) / np.diff([r["lateral_accel_mps2"] for r in rows])
    assert slopes[-1] > 2.0 * slopes[0]
    # at a_y -> 0 the angle is L / R (Ackermann; a quadratic fit, the curve is convex);
    # the limit is below the tyres' friction at that speed
    linear = [p for p in test_result.points if p.lateral_accel_mps2 <= 4.0 + 1e-9]
    a = np.array([p.lateral_accel_mps2 for p in linear])
    d = np.array([p.road_wheel_angle_rad for p in linear])
    assert np.polyfit(a, d, 2)[2] == pytest.approx(3.35 / 100.0, rel=0.02)
    assert 5.0 < test_result.limit_lateral_accel_mps2 < 0.765 * 9.81
    assert rows[0]["steering_wheel_angle_deg"] == pytest.approx(
        16.0 * rows[0]["road_wheel_angle_deg"]
    )


def test_the_fast_gradient_is_the_circular_test(config, test_result):
    """The driver's K_us (steady states solved directly) against the driven circle."""
    fast = circular.steady_understeer_gradient(config, DRY, circular.ISO_RADIUS_M)
    assert fast == pytest.approx(test_result.understeer_gradient_s2pm, rel=0.01)
    scenario = config.scenario("straight_dry")  # a straight: ISO 4138's 100 m circle
    assert car_understeer_gradient(config, scenario) == fast
    # fast and deterministic: not cached here (another radius), timed after the warm-up
    import time

    start = time.perf_counter()
    first = circular.gradient(circular.steady_turns(config, DRY, 97.0))
    elapsed = time.perf_counter() - start
    assert elapsed < 0.05, elapsed
    assert circular.gradient(circular.steady_turns(config, DRY, 97.0)) == first


def test_the_tangent_gradient_has_its_closed_form(config):
    """At a_y -> 0: K_0 = (1 / (g c)) (1 / f_K(F_zf) - 1 / f_K(F_zr)) + c_f m l_r / L, with
    c = k_y k (C1 C2 - C3) and the static wheel loads: load sensitivity of the front-heavy
    car plus the compliance steer (the roll share acts only with load transfer)."""
    v, t, s = config.vehicle, config.tyre, config.suspension
    c = t.lateral_force_factor * Surface.from_params(config.surfaces[DRY]).slope_at_zero()
    fzf = v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m / 2
    fzr = v.mass_kg * v.gravity_mps2 * v.cg_to_front_axle_m / v.wheelbase_m / 2

    def inverse_f_k(fz):  # 1 / f_K from Pacejka's form
        p, fz0 = t.stiffness_peak_load_ratio, t.nominal_load_n
        return (math.sin(2 * math.atan(1 / p)) / fz0) / (
            math.sin(2 * math.atan(fz / (p * fz0))) / fz
        )

    tyres = (inverse_f_k(fzf) - inverse_f_k(fzr)) / (v.gravity_mps2 * c)
    compliance = s.front_compliance_steer_radpn * v.mass_kg * v.cg_to_rear_axle_m / v.wheelbase_m
    assert tyres > 0 and compliance > 0
    assert tangent_gradient(config) == pytest.approx(tyres + compliance, rel=0.01)


def test_compliance_adds_its_closed_form_to_the_linear_tyre():
    """Linear tyres (no load dependence): K_us = m (l_r C_ar - l_f C_af) / (2 L C_af C_ar)
    + c_f m l_r / L, exactly: the front loses c_f F_yf = c_f m a_y l_r / L of its angle."""
    base = {"tyre.lateral_model": "linear", "tyre.cornering_stiffness_rear_npr": 80000.0}
    for c_f in (0.0, 5e-6):
        config = load_config(
            overrides=dict(base, **{"suspension.front_compliance_steer_radpn": c_f})
        )
        v, t = config.vehicle, config.tyre
        lf, lr, m = v.cg_to_front_axle_m, v.cg_to_rear_axle_m, v.mass_kg
        expected = (
            understeer_gradient(
                m, lf, lr, t.cornering_stiffness_front_npr, t.cornering_stiffness_rear_npr
            )
            + c_f * m * lr / v.wheelbase_m
        )
        assert tangent_gradient(config) == pytest.approx(expected, rel=0.01)
        assert car_understeer_gradient(config, config.scenario("straight_dry")) == pytest.approx(
            expected, rel=0.01
        )


def test_without_the_new_sources_the_car_is_neutral():
    """Stiffness proportional to the load, no compliance: K_us = 0 whatever the roll share."""
    overrides = {
        "tyre.load_sensitivity": False,
        "suspension.front_compliance_steer_radpn": 0.0,
        "suspension.front_roll_share": 0.65,
    }
    config = load_config(overrides=overrides)
    k = circular.steady_understeer_gradient(config, DRY, 100.0)
    assert abs(circular.deg_per_g(k)) < 0.05
    assert car_understeer_gradient(config, config.scenario("straight_dry")) == pytest.approx(
        0.0, abs=1e-12
    )


# ------------------------------------------------------------------ independent axle model
def axle_model_angles(config, radius_m, accels):
    """delta(a_y) of a quasi-static axle model written here from docs/model.md alone:
    each axle must give its share of m a_y (F_yf = m a_y l_r / L), each tyre at its
    transferred load (static +- chi m a_y h / t_w); the slip angle that gives it is found by
    root-finding on the tyre's pure lateral force k_y f_D mu(sin(alpha) f_K / f_D, V) F_z,
    and delta = L / R + alpha_f - alpha_r + c_f F_yf."""
    v, t, s = config.vehicle, config.tyre, config.suspension
    sf = Surface.from_params(config.surfaces[DRY])
    m, g, lf, lr, wb = (
        v.mass_kg,
        v.gravity_mps2,
        v.cg_to_front_axle_m,
        v.cg_to_rear_axle_m,
        v.wheelbase_m,
    )
    p2, fz0 = t.stiffness_peak_load_ratio**2, t.nominal_load_n

    def tyre(alpha, fz, speed):
        f_k = (p2 + 1) / (p2 + (fz / fz0) ** 2)
        f_d = 1 + t.friction_load_slope * (fz - fz0) / fz0
        slip = math.sin(alpha) * f_k / f_d
        return t.lateral_force_factor * f_d * sf.mu(min(slip, 1.0), speed) * fz

    def slip_angle(force, loads, speed):
        return brentq(lambda a: sum(tyre(a, fz, speed) for fz in loads) - force, 0.0, 0.3)

    angles = []
    for a_y in accels:
        speed = math.sqrt(a_y * radius_m)
        transfer = m * a_y * v.cg_height_m / v.track_width_m
        front = m * g * lr / wb / 2 + np.array([-1, 1]) * s.front_roll_share * transfer
        rear = m * g * lf / wb / 2 + np.array([-1, 1]) * (1 - s.front_roll_share) * transfer
        fyf, fyr = m * a_y * lr / wb, m * a_y * lf / wb
        alpha_f, alpha_r = slip_angle(fyf, front, speed), slip_angle(fyr, rear, speed)
        angles.append(wb / radius_m + alpha_f - alpha_r + s.front_compliance_steer_radpn * fyf)
    return np.array(angles)


@pytest.mark.parametrize("roll_share", [0.5, 0.65])
def test_circular_test_against_an_independent_axle_model(roll_share):
    config = load_config(overrides={"suspension.front_roll_share": roll_share})
    measured = circular.circular_test(config, DRY, 100.0)
    linear = [p for p in measured.points if p.lateral_accel_mps2 <= 4.0 + 1e-9]
    accels = [p.lateral_accel_mps2 for p in linear]
    ours = np.array([p.road_wheel_angle_rad for p in linear])
    reference = axle_model_angles(config, 100.0, accels)
    np.testing.assert_allclose(ours, reference, rtol=0.01)
    k_ref = np.polyfit(accels, reference, 1)[0]
    assert measured.understeer_gradient_s2pm == pytest.approx(k_ref, rel=0.02)


def test_more_front_roll_share_more_understeer():
    """Degressive tyres lose more axle stiffness where more load is transferred."""
    k = {
        share: circular.steady_understeer_gradient(
            load_config(overrides={"suspension.front_roll_share": share}), DRY, 100.0
        )
        for share in (0.5, 0.65)
    }
    assert k[0.65] > k[0.5] > 0.0
    # at 4 m/s^2 the understeer angle's difference is the axle model's, within 10 %
    configs = {share: load_config(overrides={"suspension.front_roll_share": share}) for share in k}
    model_difference = (
        axle_model_angles(configs[0.65], 100.0, [4.0])[0]
        - axle_model_angles(configs[0.5], 100.0, [4.0])[0]
    )
    ours = [
        circular.steady_turns(configs[share], DRY, 100.0)[-1].road_wheel_angle_rad
        for share in (0.65, 0.5)
    ]
    assert ours[0] - ours[1] == pytest.approx(model_difference, rel=0.1)


# ------------------------------------------------------------------ the driver's turn
def test_brake_in_turn_starts_at_v0_on_its_circle(config):
    scenario = config.scenario("brake_in_turn_dry")
    plant = PlantSession(config, "brake_in_turn_dry")
    y = plant.state
    speed = math.hypot(y[VX], y[VY])
    assert speed == pytest.approx(scenario.initial_speed_mps, abs=1e-9)
    # the driver's delta = (L + K_us V^2) / R with this car's K_us makes the circle
    assert speed / y[R] == pytest.approx(scenario.turn_radius_m, rel=0.01)
    coast = PlantSession(load_config(overrides={"sim.turn_settling": "coast"}), "brake_in_turn_dry")
    lost = scenario.initial_speed_mps - math.hypot(coast.state[VX], coast.state[VY])
    assert 0.2 < lost < 0.6  # what hold_speed saves


# ------------------------------------------------------------------ single-track reference
@pytest.mark.parametrize("speed", [15.0, 20.0])
def test_steady_turn_against_commonroad_single_track(config, speed):
    """The plant's steady turn (R = 100 m, dry, driven by the circular test's loop) against
    commonroad-vehicle-models' single-track model (Althoff and Wuersching), fed our mass,
    yaw inertia and geometry and the axle cornering stiffnesses of our model at that
    operating point (secant: each axle's lateral force over its slip angle, the front's
    taken against the commanded angle so that it includes the compliance steer), held at
    our speed and steered with our angle."""
    vm = pytest.importorskip("vehiclemodels.vehicle_dynamics_st")
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

    radius = 100.0
    model = circular.turn_model(config, DRY)
    y0 = model.initial_state(speed, 0.0, speed / radius)
    point, y, delta = circular.hold_circle(model, y0, 0.04, speed, radius, 0.004, 1e-3)
    assert point is not None
    forces = []
    model.derivative(y, [0.0] * 4, delta, forces)
    beta, r = point.sideslip_rad, point.yaw_rate_rps
    v = config.vehicle
    lf, lr, m = v.cg_to_front_axle_m, v.cg_to_rear_axle_m, v.mass_kg
    # commonroad's slip angles (its linear form), our axle forces (wheel frames)
    alpha_f = beta + lf * r / speed - point.road_wheel_angle_rad
    alpha_r = beta - lr * r / speed
    c_f = (forces[0][1] + forces[1][1]) / -alpha_f
    c_r = (forces[2][1] + forces[3][1]) / -alpha_r
    assert 0.0 < c_f < c_r  # the compliant front is the softer axle

    # commonroad's ST has one cornering stiffness per unit load, mu C_S, for both axles,
    # and the axle loads m (g l_r - u_2 h) / L and m (g l_f + u_2 h) / L: its stiffness per
    # load is set so that both axles together are ours, and our front/rear split is put
    # into its load-transfer input u_2 h (its speed derivative, u_2, held at 0 here)
    g = 9.81  # commonroad's own constant
    per_load = (c_f + c_r) / (m * g)
    shift = g * lr - c_f * (lf + lr) / (per_load * m)
    p = parameters_vehicle2()
    p.m, p.a, p.b, p.I_z, p.h_s = m, lf, lr, v.yaw_inertia_kgm2, 1.0
    p.tire.p_dy1, p.tire.p_ky1 = 1.0, -per_load
    p.longitudinal.a_max, p.longitudinal.v_switch, p.longitudinal.v_max = 1e9, 1e3, 1e3
    p.longitudinal.v_min = -1e3

    def rhs(_t, x):
        f = vm.vehicle_dynamics_st(list(x), [0.0, shift], p)
        f[3] = 0.0  # held speed (the input u_2 only carries the load split)
        return f

    x0 = [0.0, 0.0, delta, speed, 0.0, 0.0, 0.0]
    sol = solve_ivp(rhs, (0.0, 20.0), x0, rtol=1e-10, atol=1e-12)
    r_cr, beta_cr = sol.y[5, -1], sol.y[6, -1]
    settled = rhs(0.0, sol.y[:, -1])
    assert abs(settled[5]) < 1e-9 and abs(settled[6]) < 1e-9  # its steady state
    assert r_cr == pytest.approx(r, rel=0.05)
    assert beta_cr == pytest.approx(beta, rel=0.05)
    assert r_cr == pytest.approx(speed / radius, rel=0.05)
