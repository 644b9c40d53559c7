"""The in-process engine: plant and controllers stepped in lockstep in one process.

Per control step k, exactly as the node graph does it (DESIGN.md section 3): the plant's
sensors at t_k go to the slip controller, its slip estimate and torque to the
steering controller, and both commands back to the plant, which integrates to t_(k+1).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from ..control.slip import SlipController
from ..control.steering import SteeringController
from ..model.params import Config
from ..model.tyre import Surface
from .plant import PlantSession, Sensors
from .timeseries import TimeSeries


@dataclass
class Controllers:
    slip: SlipController
    steering: SteeringController


def make_controllers(config: Config, scenario_name: str, mode: str, understeer_gradient: float) -> Controllers:
    """The two controllers of a run; the slip controller is told the surface only when
    ``slip.target_mode`` is ``surface_peak`` (the left surface at the start)."""
    scenario = config.scenario(scenario_name)
    surface = None
    if config.slip.target_mode == "surface_peak":
        surface = Surface.from_params(config.surfaces[scenario.surface_left])
    return Controllers(SlipController(config, mode, surface),
                       SteeringController(config, mode, understeer_gradient))


@dataclass
class RunResult:
    series: TimeSeries
    wall_time_s: float
    fallbacks: list


def run_inprocess(config: Config, scenario_name: str, mode: str,
                  progress: Callable[[float, float], None] | None = None) -> RunResult:
    """Simulate one scenario in one mode; returns the recorded time series."""
    plant = PlantSession(config, scenario_name)
    ctl = make_controllers(config, scenario_name, mode, plant.driver.understeer_gradient)
    series = TimeSeries()
    start = time.perf_counter()
    next_report = 0.0
    while True:
        sensors: Sensors = plant.sensors()
        slip, torque = ctl.slip.step(sensors.wheel_speeds, sensors.twist, sensors.brake_request)
        correction = ctl.steering.step(sensors.twist, sensors.steering_angle, slip, torque)
        series.append(sensors, slip, torque, correction, ctl.slip.targets)
        if plant.finished:
            break
        plant.advance(torque, correction)
        if progress is not None and plant.time_s >= next_report:
            progress(plant.time_s, plant.time_limit_s)
            next_report += 0.25
    return RunResult(series, time.perf_counter() - start, [])
