"""Tyre model against docs/model.md sections 2-3: closed forms, limits, continuity.

The combined-slip tests drive the plant's own force computation
(``VehicleModel.derivative`` with ``out_forces``), the code that runs in a simulation,
with the transient slips set to their steady state (the tyre as a function of its slip;
the relaxation itself is test/test_relaxation.py's).  Where the default tyre's load
sensitivity changes the closed form (section 3.2), the test says so."""

import math

import numpy as np
import pytest

from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface
from abgs_ros.model.vehicle import AX_F, AY_F, OMEGA, STATE_SIZE, VX, VY, Road, VehicleModel


@pytest.fixture(scope="module")
def config():
    return load_config()


def surface(config, name):
    return Surface.from_params(config.surfaces[name])


def test_dry_peak_matches_model_md(config):
    dry = surface(config, "asphalt_dry")
    s0, mu0 = dry.peak(0.0)
    assert s0 == pytest.approx(0.205, abs=0.001) and mu0 == pytest.approx(0.891, abs=0.001)
    s25, mu25 = dry.peak(25.0)
    assert s25 == pytest.approx(0.153, abs=0.001) and mu25 == pytest.approx(0.765, abs=0.001)
    # the golden-section peak is a maximum: neighbours are lower
    for ds in (-1e-3, 1e-3):
        assert dry.mu(s25 + ds, 25.0) < mu25


def test_closed_form_peak_at_rest_equals_search(config):
    for name in config.surfaces:
        sf = surface(config, name)
        s_closed, mu_closed = sf.peak(0.0)
        grid = np.linspace(0, 1, 200001)
        mu = sf.scale * (sf.c1 * (1 - np.exp(-sf.c2 * grid)) - sf.c3 * grid)
        assert mu_closed == pytest.approx(mu.max(), rel=1e-6)


def test_scale_to_peak(config):
    assert surface(config, "asphalt_dry_mu08").peak(0.0)[1] == pytest.approx(0.8, rel=1e-12)
    assert surface(config, "asphalt_wet_mu04").peak(0.0)[1] == pytest.approx(0.4, rel=1e-12)


def tyre_forces(config, surface, vx, vy, omegas, ax=0.0, ay=0.0):
    """Wheel-frame (F_x, F_y) and F_z of each wheel from the plant, straight ahead (r = 0,
    no steer), so every wheel centre moves at (vx, vy) in its own frame."""
    model = VehicleModel(config, Road(surface, surface, None, 0.0, 0.0, 0.0))
    y = [0.0] * STATE_SIZE
    y[VX], y[VY], y[AX_F], y[AY_F] = vx, vy, ax, ay
    for i, omega in enumerate(omegas):
        y[OMEGA + i] = omega
    out = []
    y = model.steady_slip_state(y, 0.0)
    model.derivative(y, [0.0] * 4, 0.0, out)
    return out[:4], model.normal_loads(y)


def stiffness_factor(config, fz):
    """f_K = K_y(F_z) / (K_y(F_z0) F_z / F_z0) from Pacejka's sine-arctangent form itself
    (the plant evaluates its rational equivalent); 1 without load sensitivity."""
    t = config.tyre
    if not t.load_sensitivity:
        return 1.0
    fz0, p = t.nominal_load_n, t.stiffness_peak_load_ratio
    return (math.sin(2 * math.atan(fz / (p * fz0))) / fz) / (math.sin(2 * math.atan(1 / p)) / fz0)


def friction_factor(config, fz):
    """f_D = 1 + p_dy2 (F_z - F_z0) / F_z0, the lateral peak's load factor (1 without)."""
    t = config.tyre
    return (
        1.0 + t.friction_load_slope * (fz - t.nominal_load_n) / t.nominal_load_n
        if (t.load_sensitivity)
        else 1.0
    )


def test_pure_longitudinal_reduces_to_eq26(config):
    dry = surface(config, "asphalt_dry")
    v, r_w = 20.0, config.vehicle.wheel_radius_m
    for lam in (0.01, 0.1, 0.205, 0.5, 1.0):
        forces, loads = tyre_forces(config, dry, v, 0.0, [v * (1 - lam) / r_w] * 4)
        for (fx, fy), fz in zip(forces, loads):
            assert fx == pytest.approx(-dry.mu(lam, v) * fz, rel=1e-12)
            assert fy == 0.0


def test_free_rolling_lateral_slope(config):
    dry = surface(config, "asphalt_dry")
    v, alpha, r_w = 25.0, 1e-5, config.vehicle.wheel_radius_m
    k_y = config.tyre.lateral_force_factor
    vx, vy = v * math.cos(alpha), v * math.sin(alpha)
    forces, loads = tyre_forces(config, dry, vx, vy, [vx / r_w] * 4)
    assert config.tyre.load_sensitivity  # the default tyre: degressive in load
    for (_, fy), fz in zip(forces, loads):
        # per rad, ~C1*C2*F_z, times the load-sensitivity factor of section 3.2
        expected = k_y * dry.scale * (dry.c1 * dry.c2 - dry.c3) * fz * stiffness_factor(config, fz)
        assert -fy / alpha == pytest.approx(expected, rel=1e-3)
    front, rear = forces[0][1] / loads[0], forces[2][1] / loads[2]
    assert front > rear  # less stiffness per unit load on the heavier front tyre (|F_y| < 0)


def test_force_never_exceeds_peak_friction(config):
    rng = np.random.default_rng(1)
    for name in config.surfaces:
        sf = surface(config, name)
        mu_peak = sf.peak(0.0)[1]
        for _ in range(500):
            forces, loads = tyre_forces(
                config,
                sf,
                rng.uniform(-1, 40),
                rng.uniform(-10, 10),
                rng.uniform(0, 150, size=4),
                rng.uniform(-9, 9),
                rng.uniform(-9, 9),
            )
            for (fx, fy), fz in zip(forces, loads):
                # the lateral peak is k_y f_D mu_max F_z: above mu_max F_z on a light tyre
                bound = max(1.0, config.tyre.lateral_force_factor * friction_factor(config, fz))
                assert math.hypot(fx, fy) <= bound * mu_peak * fz * (1 + 1e-12) + 1e-9


def test_continuous_and_zero_at_rest(config):
    dry = surface(config, "asphalt_dry")
    previous = None
    for v in np.geomspace(1e-9, 1.0, 400)[::-1]:
        forces, _ = tyre_forces(config, dry, v, 0.3 * v, [0.0] * 4)  # locked wheels, sliding
        fx = forces[0][0]
        assert all(math.isfinite(f) for pair in forces for f in pair)
        if previous is not None:
            assert abs(fx - previous) < 150.0  # no jump between neighbouring speeds
        previous = fx
    forces, _ = tyre_forces(config, dry, 0.0, 0.0, [0.0] * 4)
    assert max(abs(f) for pair in forces for f in pair) == 0.0


def test_locked_wheel_force_opposes_sliding():
    """Isotropic (k_y = 1, no load sensitivity): the force opposes the sliding velocity."""
    config = load_config(
        overrides={"tyre.lateral_force_factor": 1.0, "tyre.load_sensitivity": False}
    )
    dry = surface(config, "asphalt_dry")
    forces, loads = tyre_forces(config, dry, 10.0, 4.0, [0.0] * 4)
    for (fx, fy), fz in zip(forces, loads):
        assert math.atan2(fy, fx) == pytest.approx(math.atan2(-4.0, -10.0))
        assert math.hypot(fx, fy) == pytest.approx(dry.mu(1.0, math.hypot(10.0, 4.0)) * fz)


def test_locked_load_sensitive_wheel_keeps_the_stiffness_ratio():
    """With load sensitivity the scaled lateral slip s_y f_K / f_D makes a sliding wheel's
    force ratio F_y / F_x = k_y f_K s_y / s_x (as the Magic Formula's G_yk F_y0 keeps
    K_y's share), and its size mu(s') F_z hypot(s_x, k_y f_D s_y') / s'."""
    config = load_config(overrides={"tyre.lateral_force_factor": 1.0})
    dry = surface(config, "asphalt_dry")
    forces, loads = tyre_forces(config, dry, 10.0, 4.0, [0.0] * 4, ax=-6.0)
    v_w = math.hypot(10.0, 4.0)
    s_x, s_y = 10.0 / v_w, 4.0 / v_w
    for (fx, fy), fz in zip(forces, loads):
        f_k, f_d = stiffness_factor(config, fz), friction_factor(config, fz)
        assert fy / fx == pytest.approx(f_k * s_y / s_x, rel=1e-9)
        scaled = s_y * f_k / f_d
        resultant = math.hypot(s_x, scaled)
        size = dry.mu(min(resultant, 1.0), v_w) * fz * math.hypot(s_x, f_d * scaled) / resultant
        assert math.hypot(fx, fy) == pytest.approx(size, rel=1e-9)
    assert loads[0] != pytest.approx(loads[2], rel=0.1)  # front and rear loads differ
