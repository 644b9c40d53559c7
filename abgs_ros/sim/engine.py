"""The in-process engine: plant and controllers stepped in lockstep in one process.

It runs the schedule of sim/schedule.py (the same stages, in the same order, with the
same lags as the node graph): per control step k the plant's sensors at t_k go to
both controllers (the steering controller reading the slip controller's outputs of
step k - 1), and both commands back to the plant, which integrates to t_(k+1).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from ..control.slip import SlipController
from ..control.steering import SteeringController
from ..model.params import Config
from ..model.tyre import Surface
from ..shutdown import check as check_stop
from . import schedule as sched
from .plant import PlantSession, Sensors
from .timeseries import TimeSeries


@dataclass
class Controllers:
    slip: SlipController
    steering: SteeringController


def make_controllers(
    config: Config, scenario_name: str, mode: str, understeer_gradient: float
) -> Controllers:
    """The two controllers of a run; the slip controller is told the surface only when
    ``slip.target_mode`` is ``surface_peak`` (the left surface at the start)."""
    scenario = config.scenario(scenario_name)
    surface = None
    if config.slip.target_mode == "surface_peak":
        surface = Surface.from_params(config.surfaces[scenario.surface_left])
    return Controllers(
        SlipController(config, mode, surface), SteeringController(config, mode, understeer_gradient)
    )


@dataclass
class RunResult:
    series: TimeSeries
    wall_time_s: float
    fallbacks: list


def run_inprocess(
    config: Config,
    scenario_name: str,
    mode: str,
    progress: Callable[[float, float], None] | None = None,
    watch=None,
) -> RunResult:
    """Simulate one scenario in one mode; returns the recorded time series.

    ``watch.step(series)`` is called after each step's row is recorded (the live view,
    io/live_run.py: it sends rows on and paces the run; it reads, never writes)."""
    plant = PlantSession(config, scenario_name)
    ctl = make_controllers(config, scenario_name, mode, plant.driver.understeer_gradient)
    steppers = sched.controller_steppers(ctl)
    stages = [steppers[stage.node] for stage in sched.CONTROLLER_STAGES]
    values = sched.StepValues()
    acting = tuple(i.topic for i in sched.ACT.inputs)
    series = TimeSeries()
    start = time.perf_counter()
    next_report = 0.0
    while True:
        check_stop()
        sensors: Sensors = plant.sensors()
        values.begin(sched.sensor_values(sensors))
        for stepper in stages:
            values.run(stepper)
        now = values.current
        series.append(
            sensors,
            now[sched.WHEEL_SLIP],
            now[sched.BRAKE_TORQUE],
            now[sched.STEERING_CORRECTION],
            now[sched.SLIP_TARGET],
            now[sched.ESTIMATE],
        )
        if watch is not None:
            watch.step(series)
        if plant.finished:
            break
        plant.advance(*(now[topic] for topic in acting))
        if progress is not None and plant.time_s >= next_report:
            progress(plant.time_s, plant.time_limit_s)
            next_report += 0.25
    return RunResult(series, time.perf_counter() - start, [])
