"""The in-process engine: plant and controllers stepped in lockstep in one process.

Per control step k, exactly as the node graph does it (DESIGN.md section 3): the plant's
sensors at t_k go to both controllers, and both commands back to the plant, which
integrates to t_(k+1).  The steering controller reads the slip controller's outputs of
the step before (k - 1; zeros at step 0): one control period of delay on its
feed-forward, which lets the two controllers compute in parallel in the node graph
(two message hops per step instead of three).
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


#: what the steering controller reads for the slip controller's outputs before step 0
NO_WHEEL_VALUES = [0.0, 0.0, 0.0, 0.0]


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
    previous_slip, previous_torque = NO_WHEEL_VALUES, NO_WHEEL_VALUES
    while True:
        sensors: Sensors = plant.sensors()
        slip, torque = ctl.slip.step(sensors.wheel_speeds, sensors.twist, sensors.brake_request)
        correction = ctl.steering.step(sensors.twist, sensors.steering_angle, previous_slip, previous_torque)
        previous_slip, previous_torque = slip, torque
        series.append(sensors, slip, torque, correction, ctl.slip.targets)
        if plant.finished:
            break
        plant.advance(torque, correction)
        if progress is not None and plant.time_s >= next_report:
            progress(plant.time_s, plant.time_limit_s)
            next_report += 0.25
    return RunResult(series, time.perf_counter() - start, [])
