"""abgs tune: the ultimate gain and period of the wheel-slip loop, by simulation on the
roller bench (Ziegler-Nichols, relay), against python-control's stability margins of
the linearised, sampled loop; Table 3; the parameter file; the command line."""

import math
import warnings

import pytest

control = pytest.importorskip("control")

from abgs_ros.cli import main as abgs_main  # noqa: E402
from abgs_ros.control import tuning  # noqa: E402
from abgs_ros.model.params import load_config  # noqa: E402


@pytest.fixture(scope="module")
def config():
    return load_config()


def reference_ultimate(config, point):
    """K_cr, P_cr from python-control: G(s) = b / ((s + a)(tau s + 1)), ZOH at h, gain margin."""
    v = config.vehicle
    b = v.wheel_radius_m / (v.wheel_inertia_kgm2 * point.speed_mps)
    a = b * v.wheel_radius_m * point.normal_load_n * point.slope
    tau, h = config.actuator.time_constant_s, config.sim.control_period_s
    plant = control.tf([b], [tau, 1.0 + a * tau, a])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, _pm, wcg, _wcp = control.margin(control.c2d(plant, h, "zoh"))
    return gm, 2.0 * math.pi / wcg


POINTS = [
    ("asphalt_dry", 25.0, 0.0),
    ("asphalt_dry", 25.0, 0.08),
    ("asphalt_wet", 15.0, 0.05),
    ("ice", 5.0, 0.0),
    ("snow", 20.0, 0.03),
]


@pytest.mark.parametrize("surface, speed, slip", POINTS)
def test_linearised_loop_matches_python_control(config, surface, speed, slip):
    point = tuning.bench_point(config, surface, speed, slip)
    k_cr, p_cr = tuning.analytic_ultimate(config, point)
    k_ref, p_ref = reference_ultimate(config, point)
    assert k_cr == pytest.approx(k_ref, rel=1e-6)
    assert p_cr == pytest.approx(p_ref, rel=1e-6)


def test_loop_gain_scales_with_speed(config):
    # at the friction peak the wheel pole is 0 and the loop gain is r_w / (I_w v): K_cr ~ v
    slow = tuning.analytic_ultimate(config, tuning.bench_point(config, "asphalt_dry", 10.0, 0.0))
    fast = tuning.analytic_ultimate(config, tuning.bench_point(config, "asphalt_dry", 25.0, 0.0))
    assert slow[0] / fast[0] == pytest.approx(10.0 / 25.0, rel=1e-3)
    assert slow[1] == pytest.approx(fast[1], rel=1e-3)


def test_ziegler_nichols_and_relay_find_the_ultimate_point(config):
    point = tuning.bench_point(config)
    k_ref, p_ref = reference_ultimate(config, point)
    zn = tuning.ziegler_nichols(config, point)
    relay = tuning.relay(config, point)
    for result in (zn, relay):
        assert result.k_cr == pytest.approx(k_ref, rel=0.05), result.method
        assert result.p_cr == pytest.approx(p_ref, rel=0.05), result.method
    assert zn.k_cr == pytest.approx(relay.k_cr, rel=0.15)
    assert zn.p_cr == pytest.approx(relay.p_cr, rel=0.15)
    # the gain was raised through the stable range first
    assert min(k for k, _ in zn.trials) < 0.5 * zn.k_cr


def test_zn_experiment_with_rk4_is_the_sampled_loop(config):
    # with the plant's fourth-order integrator the bench loop is the ZOH loop to 0.1 %:
    # what is left with Heun (about 2 %) is the integrator's phase error, not the method
    rk4 = load_config(overrides={"sim.integrator": "rk4"})
    point = tuning.bench_point(rk4)
    k_ref, p_ref = reference_ultimate(rk4, point)
    zn = tuning.ziegler_nichols(rk4, point)
    assert zn.k_cr == pytest.approx(k_ref, rel=1e-3)
    assert zn.p_cr == pytest.approx(p_ref, rel=1e-3)


def test_table3():
    g = tuning.table3(200000.0, 0.02)
    assert g["kp_nm"] == pytest.approx(120000.0)
    assert g["ti_s"] == pytest.approx(0.01) and g["td_s"] == pytest.approx(0.0025)
    assert g["ki_nmps"] == pytest.approx(1.2e7) and g["kd_nms"] == pytest.approx(300.0)
    t = tuning.table3(200000.0, 0.02, "tyreus-luyben")
    assert t["kp_nm"] == pytest.approx(62500.0) and t["ti_s"] == pytest.approx(0.044)


def test_defaults_are_the_robust_rule_of_the_bench_point(config):
    # config/controllers.yaml: Tyreus-Luyben from the linearised loop at the bench point
    k_cr, p_cr = tuning.analytic_ultimate(config, tuning.bench_point(config))
    g = tuning.table3(k_cr, p_cr, "tyreus-luyben")
    assert config.slip.kp_nm == pytest.approx(g["kp_nm"], rel=0.01)
    assert config.slip.ki_nmps == pytest.approx(g["ki_nmps"], rel=0.01)
    assert config.slip.kd_nms == pytest.approx(g["kd_nms"], rel=0.01)


def test_tune_writes_a_file_the_controller_loads(tmp_path, capsys):
    out = tmp_path / "gains.yaml"
    assert abgs_main(["tune", "--method", "relay", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "K_cr" in text and "P_cr" in text and "linearised loop" in text
    tuned = load_config([out])
    k_cr = float(text.split("relay: K_cr = ")[1].split()[0])
    assert tuned.slip.kp_nm == pytest.approx(0.6 * k_cr, rel=1e-5)
    assert tuned.slip.gain_reference_speed_mps == tuned.slip.tune_speed_mps


@pytest.mark.parametrize(
    "argv, key",
    [
        (["--surface", "tarmac"], "surface"),
        (["--method", "bode"], "method"),
        (["--speed", "-3"], "speed"),
        (["--wheel", "7"], "wheel"),
    ],
)
def test_tune_bad_input(tmp_path, capsys, argv, key):
    assert tuning.main(argv + ["--out", str(tmp_path / "x.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("abgs: error:") and key in err[0]
    assert not (tmp_path / "x.yaml").exists()
