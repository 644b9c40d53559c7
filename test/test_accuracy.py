"""Numerical accuracy: step halving, and the plant against scipy's stiff Radau solver."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from abgs_ros.model.params import load_config
from abgs_ros.model.vehicle import OMEGA, VX, VY, X, Y
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics
from abgs_ros.sim.plant import PlantSession


def stopping_distance(overrides, scenario="straight_dry", mode="abs"):
    # ideal sensing: these compare integrators; through tone-wheel edges and noise a closed
    # loop turns a 1e-9 difference of state into another edge's timing, then another run
    config = load_config(overrides={"sensing.model": "ideal", **overrides})
    result = run_inprocess(config, scenario, mode)
    return compute_metrics(config, scenario, mode, "inprocess", result.series, 1.0)[
        "stopping_distance_m"
    ]


def test_halving_the_physics_step():
    base = stopping_distance({})
    half = stopping_distance({"sim.max_substep_s": 0.0005, "sim.stiffness_step_factor": 0.5})
    assert abs(half - base) / base < 1e-3


def test_rk4_and_heun_agree():
    heun = stopping_distance({})
    rk4 = stopping_distance({"sim.integrator": "rk4"})
    assert abs(rk4 - heun) / heun < 1e-3


@pytest.mark.parametrize("mode", ["abs"])
def test_plant_against_radau(mode):
    """Replay the controller's zero-order-held commands through the same ODE solved by Radau."""
    config = load_config()
    result = run_inprocess(config, "straight_dry", mode)
    a = result.series.arrays()
    commands = result.series.wheels("torque_cmd_nm")
    corrections = a["steer_correction_rad"]
    plant = PlantSession(config, "straight_dry")
    model, h = plant.model, plant.period_s
    t_max = config.actuator.max_torque_nm
    y = np.array(plant.state)
    n = len(commands) - 1
    xy = [y[[X, Y]].copy()]
    for k in range(n):
        command = [min(max(c, 0.0), t_max) for c in commands[k]]
        delta = plant.driver.steering_angle_rad + corrections[k]
        sol = solve_ivp(
            lambda t, s: model.derivative(list(s), command, delta),
            (0.0, h),
            y,
            method="Radau",
            rtol=1e-10,
            atol=1e-10,
        )
        y = sol.y[:, -1].copy()
        y[OMEGA : OMEGA + 4] = np.maximum(y[OMEGA : OMEGA + 4], 0.0)  # the lock constraint
        xy.append(y[[X, Y]].copy())
        if math.hypot(y[VX], y[VY]) < config.sim.stop_speed_mps:
            break
    onset = int(np.searchsorted(a["time_s"], config.scenario("straight_dry").brake_onset_s - 1e-12))
    path = np.array(xy)[onset:]
    radau = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    ours = compute_metrics(config, "straight_dry", mode, "inprocess", result.series, 1.0)[
        "stopping_distance_m"
    ]
    assert abs(radau - ours) / ours < 1e-3
