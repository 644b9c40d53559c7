"""Tyre model against MODEL.md sections 2-3: closed forms, limits, continuity."""
import math

import numpy as np
import pytest

from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface, combined_forces, combined_slip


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


def test_pure_longitudinal_reduces_to_eq26(config):
    dry = surface(config, "asphalt_dry")
    for lam in (0.01, 0.1, 0.205, 0.5, 1.0):
        v = 20.0
        omega = v * (1 - lam) / 0.28
        s_x, s_y, v_w = combined_slip(v, 0.0, omega, 0.28, 0.1)
        fx, fy = combined_forces(dry, s_x, s_y, v_w, 4000.0, 0.95)
        assert s_x == pytest.approx(lam)
        assert fx == pytest.approx(-dry.mu(lam, v) * 4000.0, rel=1e-12)
        assert fy == 0.0


def test_free_rolling_lateral_slope(config):
    dry = surface(config, "asphalt_dry")
    fz, k_y, v = 4000.0, 0.95, 25.0
    alpha = 1e-5
    vwx, vwy = v * math.cos(alpha), v * math.sin(alpha)
    s_x, s_y, v_w = combined_slip(vwx, vwy, vwx / 0.28, 0.28, 0.1)
    _, fy = combined_forces(dry, s_x, s_y, v_w, fz, k_y)
    expected = k_y * dry.scale * (dry.c1 * dry.c2 - dry.c3) * fz  # per rad, ~C1*C2*F_z
    assert -fy / alpha == pytest.approx(expected, rel=1e-3)


def test_force_never_exceeds_peak_friction(config):
    rng = np.random.default_rng(1)
    for name in config.surfaces:
        sf = surface(config, name)
        mu_peak = sf.peak(0.0)[1]
        for _ in range(2000):
            vwx = rng.uniform(-1, 40)
            vwy = rng.uniform(-10, 10)
            omega = rng.uniform(0, 150)
            fz = rng.uniform(0, 8000)
            s_x, s_y, v_w = combined_slip(vwx, vwy, omega, 0.28, 0.1)
            fx, fy = combined_forces(sf, s_x, s_y, v_w, fz, 0.95)
            assert math.hypot(fx, fy) <= mu_peak * fz * (1 + 1e-12) + 1e-9


def test_continuous_and_zero_at_rest(config):
    dry = surface(config, "asphalt_dry")
    previous = None
    for v in np.geomspace(1e-9, 1.0, 400)[::-1]:
        s_x, s_y, v_w = combined_slip(v, 0.3 * v, 0.0, 0.28, 0.1)  # locked wheel, sliding
        fx, fy = combined_forces(dry, s_x, s_y, v_w, 4000.0, 0.95)
        assert math.isfinite(fx) and math.isfinite(fy)
        if previous is not None:
            assert abs(fx - previous) < 150.0  # no jump between neighbouring speeds
        previous = fx
    s_x, s_y, v_w = combined_slip(0.0, 0.0, 0.0, 0.28, 0.1)
    assert combined_forces(dry, s_x, s_y, v_w, 4000.0, 0.95) == (0.0, 0.0) or \
        max(map(abs, combined_forces(dry, s_x, s_y, v_w, 4000.0, 0.95))) == 0.0


def test_locked_wheel_force_opposes_sliding(config):
    dry = surface(config, "asphalt_dry")
    s_x, s_y, v_w = combined_slip(10.0, 4.0, 0.0, 0.28, 0.1)
    fx, fy = combined_forces(dry, s_x, s_y, v_w, 4000.0, 1.0)
    assert math.hypot(s_x, s_y) == pytest.approx(1.0)
    assert math.atan2(fy, fx) == pytest.approx(math.atan2(-4.0, -10.0))
