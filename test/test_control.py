"""The controllers against independent references: the actuator and tyre models of the
plant, the oracle's limit, a controller that is given the true state, and the criteria
of the issue "Controllers to the physical limit"."""

import math

import numpy as np
import pytest

from abgs_ros.control.estimator import ActuatorModel, Curve, CurveFits
from abgs_ros.control.slip import SlipController
from abgs_ros.model.params import load_config
from abgs_ros.model.tyre import Surface
from abgs_ros.model.vehicle import TORQUE, Road, VehicleModel
from abgs_ros.sim import schedule as sched
from abgs_ros.sim.engine import make_controllers, run_inprocess
from abgs_ros.sim.metrics import compute_metrics
from abgs_ros.sim.plant import PlantSession
from abgs_ros.sim.timeseries import TimeSeries


@pytest.fixture(scope="module")
def config():
    return load_config()


_RUNS = {}


def metrics(scenario, mode, **overrides):
    key = (scenario, mode, tuple(sorted(overrides.items())))
    if key not in _RUNS:
        cfg = load_config(overrides=overrides)
        result = run_inprocess(cfg, scenario, mode)
        m = compute_metrics(cfg, scenario, mode, "inprocess", result.series, result.wall_time_s)
        _RUNS[key] = (m, result.series, cfg)
    return _RUNS[key]


# ------------------------------------------------------------------ building blocks
def test_actuator_model_follows_the_plant(config):
    """The controller's model of the brake actuator against the plant's own actuator."""
    sc = config.scenario("straight_dry")
    plant = VehicleModel(config, Road.for_scenario(config, sc))
    a = config.actuator
    model = ActuatorModel(
        a.time_constant_s, a.rate_limit_nmps, a.max_torque_nm, config.sim.control_period_s
    )
    y = plant.initial_state(25.0)
    rng = np.random.default_rng(3)
    commands = np.concatenate([np.full(50, 1500.0), rng.uniform(0.0, 1500.0, 300), np.zeros(50)])
    worst = 0.0
    for c in commands:
        model.step(float(c))
        y = plant.advance(y, [float(c)] * 4, 0.0, config.sim.control_period_s)
        worst = max(worst, abs(model.torque - y[TORQUE]))
    assert worst < 0.5  # N m, of up to 1500 (Heun against the exact solution)


@pytest.mark.parametrize(
    "name", ["asphalt_dry", "asphalt_wet", "asphalt_wet_mu04", "snow", "cobblestone_dry"]
)
@pytest.mark.parametrize("lateral", [0.0, 0.04])
def test_curve_fit_recovers_the_surface(config, name, lateral):
    """Noise-free combined-slip samples of a Burckhardt surface in, its peak out."""
    surface = Surface.from_params(config.surfaces[name])
    fits = CurveFits(config, wheels=1)
    speed = 20.0
    for s in np.linspace(0.005, 0.4, 400):
        resultant = math.hypot(s, lateral)
        coefficient = surface.mu(resultant, speed) * s / resultant
        fits.add([s], [lateral], [speed], [coefficient], [True])
    curve = fits.solve()[0]
    true_slip, true_mu = surface.peak(speed)
    slip, mu = curve.peak(speed, 0.1)
    assert mu == pytest.approx(true_mu, rel=0.01)
    assert slip == pytest.approx(true_slip, rel=0.05)


def test_curve_fit_restarts_on_a_new_surface(config):
    dry, snow = (Surface.from_params(config.surfaces[n]) for n in ("asphalt_dry", "snow"))
    fits = CurveFits(config, wheels=1)
    for surface in (dry, snow):
        for k, s in enumerate(np.linspace(0.01, 0.3, 200)):
            fits.add([s], [0.0], [15.0], [surface.mu(s, 15.0)], [True])
            if k % 5 == 0:
                fits.solve()
    assert fits.resets[0] >= 1
    assert fits.solve()[0].peak(15.0, 0.1)[1] == pytest.approx(snow.peak(15.0)[1], rel=0.02)


def test_newton_peak_matches_the_tyre_model(config):
    for name in ("asphalt_dry", "ice", "asphalt_dry_mu08"):
        sf = Surface.from_params(config.surfaces[name])
        curve = Curve(sf.scale * sf.c1, sf.c2, sf.scale * sf.c3, sf.c4)
        for v in (0.5, 10.0, 25.0):
            assert curve.peak(v, 0.1) == pytest.approx(sf.peak(v), rel=1e-6)


def test_controller_is_not_told_the_surface(config):
    assert config.slip.target_mode == "estimated_peak"
    ctl = make_controllers(config, "straight_wet", "abs", 0.0)
    assert ctl.slip.surface is None and ctl.slip.known_curve is None


def test_deterministic(config):
    """Same inputs, same outputs, bit for bit."""

    def run():
        plant = PlantSession(config, "brake_in_turn_wet")
        ctl = make_controllers(
            config, "brake_in_turn_wet", "integrated", plant.driver.understeer_gradient
        )
        stages = sched.controller_steppers(ctl)
        values = sched.StepValues()
        out = []
        for _ in range(900):
            values.begin(sched.sensor_values(plant.sensors()))
            for stage in sched.CONTROLLER_STAGES:
                values.run(stages[stage.node])
            now = values.current
            torque, delta = now[sched.BRAKE_TORQUE], now[sched.STEERING_CORRECTION]
            out.append((*now[sched.WHEEL_SLIP], *torque, delta, *ctl.slip.targets))
            plant.advance(torque, delta)
        return out

    assert run() == run()


def test_gain_schedule_keeps_the_ultimate_ratio(config):
    """At the peak (wheel pole 0) the scheduled gains scale with v: K_cr ~ v, P_cr constant."""
    ctl = SlipController(config, "abs")
    p = config.slip
    kp, ki, kd = ctl.scheduled_gains(12.5, 0.0)
    assert (kp / p.kp_nm, ki / p.ki_nmps, kd / p.kd_nms) == pytest.approx((0.5, 0.5, 0.5), rel=2e-3)
    # on the rising branch (a > 0) the loop tolerates more gain
    assert ctl.scheduled_gains(25.0, 30.0)[0] > p.kp_nm


# ------------------------------------------------------------- straight stops
STRAIGHT = ["straight_dry", "straight_wet", "straight_dry_mu08", "straight_wet_mu04"]


def true_state_stop(scenario):
    """A controller that is given what ours must estimate: the true surface, loads, slip and
    applied torque.  Each wheel: the driver's request until its slip nears lambda*(v), then
    the holding torque mu_max F_z r_w + I_w |a_x| / r_w plus a stiff P term on the slip."""
    cfg = load_config()
    plant = PlantSession(cfg, scenario)
    surface = Surface.from_params(cfg.surfaces[cfg.scenario(scenario).surface_left])
    v, series = cfg.vehicle, TimeSeries()
    while True:
        s = plant.sensors()
        lam, mu = surface.peak(max(s.twist[0], 0.0))
        cmds = []
        for i in range(4):
            spin_down = v.wheel_inertia_kgm2 * max(-s.accel[0], 0.0) / v.wheel_radius_m
            hold = mu * s.normal_loads[i] * v.wheel_radius_m + spin_down
            c = hold + 30000.0 * (lam - s.true_slip[i]) if s.twist[0] > 0.05 else s.brake_request[i]
            cmds.append(min(max(c, 0.0), s.brake_request[i]))
        series.append(s, s.true_slip, cmds, 0.0, [lam] * 4, s.twist)
        if plant.finished:
            break
        plant.advance(cmds, 0.0)
    return compute_metrics(cfg, scenario, "abs", "inprocess", series, 1.0)


def test_no_controller_beats_the_oracle():
    """A controller given the true state cannot beat the oracle; ours, told nothing, is
    within 0.1 % of it."""
    best = true_state_stop("straight_dry")["braking_efficiency"]
    ours = metrics("straight_dry", "abs")[0]["braking_efficiency"]
    assert best <= 1.0
    assert ours >= best - 0.001


@pytest.mark.parametrize("scenario", STRAIGHT)
def test_efficiency_without_the_surface(scenario):
    m, _, _ = metrics(scenario, "abs")
    assert m["braking_efficiency"] >= 0.98


def test_efficiency_on_a_surface_change():
    m, _, _ = metrics("mu_jump", "abs")
    assert m["braking_efficiency"] >= 0.95


@pytest.mark.parametrize("scenario", STRAIGHT)
def test_efficiency_with_the_surface_given(scenario):
    # 0.99 less the tyre's relaxation: its force builds up over sigma_x / v behind each
    # torque rise (docs/model.md section 3.3), the oracle's at once; about 0.1 % at onset
    m, _, _ = metrics(scenario, "abs", **{"slip.target_mode": "surface_peak"})
    assert m["braking_efficiency"] >= 0.985


@pytest.mark.parametrize("scenario", STRAIGHT)
def test_no_chatter(scenario):
    """Commands within the actuator's rate limit and never above the request; slip within
    +-0.05 of the target once ABS has worked for 0.3 s."""
    m, series, cfg = metrics(scenario, "abs")
    assert m["max_torque_rate_nmps"] <= cfg.actuator.rate_limit_nmps * (1.0 + 1e-9)
    a = series.arrays()
    cmd, req = series.wheels("torque_cmd_nm"), series.wheels("request_nm")
    slip, target = series.wheels("slip_true"), series.wheels("slip_target")
    assert np.all(cmd <= req + 1e-9)
    t = a["time_s"]
    for i in range(4):
        first = np.nonzero(cmd[:, i] < req[:, i] - 1e-6)[0][0]
        window = (t >= t[first] + 0.3) & (a["vx_mps"] > cfg.slip.activation_speed_mps)
        assert np.max(np.abs(slip[window, i] - target[window, i])) <= 0.05
    assert max(m["slip_rms_error"]) < 0.01


# ---------------------------------------------------------------- AB-GS
def friction_circle_stop(config, scenario_name):
    """The shortest stop on the driver's path (curvature delta / (L + K_us v^2)): the
    friction circle leaves sqrt((g mu_max(v))^2 - a_y^2) of deceleration, a_y = v^2 kappa."""
    sc = config.scenario(scenario_name)
    plant = PlantSession(config, scenario_name)
    surface = Surface.from_params(config.surfaces[sc.surface_left])
    v = np.linspace(1e-3, sc.initial_speed_mps, 4000)
    mu_g = np.array([surface.peak(x)[1] for x in v]) * config.vehicle.gravity_mps2
    curvature = plant.driver.steering_angle_rad / (
        config.vehicle.wheelbase_m + plant.driver.understeer_gradient * v**2
    )
    decel = np.sqrt(mu_g**2 - (v**2 * curvature) ** 2)
    return float(np.trapezoid(v / decel, v))


@pytest.mark.parametrize("scenario", ["brake_in_turn_dry", "brake_in_turn_wet"])
def test_brake_in_turn(scenario):
    """Integrated holds the driver's path, which ABS alone leaves: the understeering car
    (docs/model.md section 5.4) runs wide under braking.  Holding it costs the front the
    friction its lateral force takes: the stop is bounded by the friction circle on that
    path and comes within 15 % of it (measured 9 % dry, 12 % wet)."""
    integrated, _, cfg = metrics(scenario, "integrated")
    abs_only, _, _ = metrics(scenario, "abs")
    assert integrated["path_deviation_m"] <= 0.5
    assert integrated["path_deviation_m"] < 0.5 * abs_only["path_deviation_m"]
    ideal = friction_circle_stop(cfg, scenario)
    assert ideal < integrated["stopping_distance_m"] <= 1.15 * ideal


def test_split_mu_keeps_the_line():
    """Heading and path held; the stop is longer than the oracle's (each side at its own
    limit) by more than 10 %: the rear must keep lateral force for the yaw moment."""
    m, _, _ = metrics("split_mu", "integrated")
    assert m["heading_change_deg"] <= 2.0
    assert m["path_deviation_m"] <= 0.3
    assert (
        m["oracle_stopping_distance_m"]
        < m["stopping_distance_m"]
        < 1.3 * m["oracle_stopping_distance_m"]
    )
