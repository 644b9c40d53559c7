"""The plant side of the lockstep: scenario driver + vehicle model, one control step at a time.

Both engines drive exactly this object: the in-process engine calls it directly, the
plant node calls it between messages.  Per step k (docs/design.md section 3):
``sensors()`` gives what is published at t_k, ``advance(commands)`` integrates to t_(k+1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..model.params import Config
from ..model.sensors import Measurement, SensorSuite
from ..model.vehicle import OMEGA, PSI, STATE_SIZE, TORQUE, VX, VY, R, Road, VehicleModel, X, Y, Z
from .scenario import Driver


@dataclass
class Sensors:
    """Everything the plant publishes for one step (SI units, wheels FL, FR, RL, RR)."""

    step: int
    time_s: float
    wheel_speeds: list[float]  # rad/s
    twist: tuple[float, float, float]  # v_x, v_y (m/s), yaw rate (rad/s), base_link
    pose: tuple[float, float, float]  # X, Y (m), yaw (rad), odom
    accel: tuple[float, float, float]  # a_x, a_y (m/s^2), yaw acceleration (rad/s^2)
    brake_request: list[float]  # N m
    steering_angle: float  # driver's road-wheel angle, rad
    normal_loads: list[float] = field(default_factory=list)  # N
    applied_torque: list[float] = field(default_factory=list)  # N m (actuator output)
    true_slip: list[float] = field(default_factory=list)
    suspension: list[float] = field(
        default_factory=list
    )  # z, z', theta, theta', z_uf, z_uf', z_ur, z_ur'
    #: what the car's sensors read at t_k (model/sensors.py): all the controllers see
    measured: Measurement | None = None


class PlantSession:
    """A scenario being simulated, advanced one control period at a time."""

    def __init__(self, config: Config, scenario_name: str):
        self.config = config
        self.scenario = config.scenario(scenario_name)
        self.road = Road.for_scenario(config, self.scenario)
        self.model = VehicleModel(config, self.road, self.scenario.suspension or None)
        self.driver = Driver.for_scenario(config, self.scenario)
        self.period_s = config.sim.control_period_s
        sc = self.scenario
        yaw_rate = 0.0 if sc.straight else sc.initial_speed_mps / sc.turn_radius_m
        self.state = self.model.initial_state(sc.initial_speed_mps, 0.0, yaw_rate)
        if not sc.straight:
            self.state = self._settle_turn(self.state)
        self.step_index = 0
        self.sensor_suite = SensorSuite(config)
        # the sensors' reading of the current step: measured once a step, however often
        # sensors() is asked (the sensor models have state and noise)
        self._measured: tuple[int, Measurement] | None = None
        self.last_correction_rad = 0.0
        #: (step, road-wheel angle, loads, slips) of the state advance() made
        self._diagnosed: tuple | None = None
        self._previous = (self.state[VX], self.state[VY], self.state[R])
        self.stopped = False
        self.time_limit_s = min(sc.duration_s, config.sim.max_duration_s)

    def _settle_turn(self, y: list[float]) -> list[float]:
        """Start a turn in its steady state: hold the driver's angle with the brakes off
        for 3 s (ten times the slowest lateral time constant here), then put the car back
        at the origin heading +x, keeping its velocities, wheel spin and load transfer.

        ``sim.turn_settling``: ``hold_speed`` holds the speed at V_0 after every period
        (:meth:`VehicleModel.hold_speed`, the circular test's governor, docs/model.md
        section 8.1), so the run starts at V_0; ``coast`` lets the car coast (the
        steered tyres' drag costs it about 0.4 m/s)."""
        delta = self.driver.steering_angle_rad
        hold = self.config.sim.turn_settling == "hold_speed"
        speed = self.scenario.initial_speed_mps
        for _ in range(int(round(3.0 / self.period_s))):
            y = self.model.advance(y, [0.0] * 4, delta, self.period_s)
            if hold:
                y = self.model.hold_speed(y, speed)
        y[X] = y[Y] = y[PSI] = 0.0
        return y

    @property
    def time_s(self) -> float:
        # computed from the step count so no rounding accumulates over thousands of steps
        return self.step_index * self.period_s

    def sensors(self, diagnostics: bool = True) -> Sensors:
        """What the plant publishes at t_k; without ``diagnostics`` only what the controllers
        read (the node publishes those first and fills the rest in with ``add_diagnostics``)."""
        y = self.state
        t = self.time_s
        h = self.period_s
        vx0, vy0, r0 = self._previous
        # accelerations as means over the last period (the derivative needs inputs not yet known)
        accel = (
            (0.0, 0.0, 0.0)
            if self.step_index == 0
            else (
                (y[VX] - vx0) / h - y[R] * y[VY],
                (y[VY] - vy0) / h + y[R] * y[VX],
                (y[R] - r0) / h,
            )
        )
        request = self.driver.brake_request(t)
        delta = self.driver.steering_angle_rad
        omega = [y[OMEGA + i] for i in range(4)]
        if self._measured is None or self._measured[0] != self.step_index:
            measured = self.sensor_suite.measure(
                t,
                omega,
                (accel[0], accel[1]),
                y[R],
                (y[VX], y[VY]),
                delta,
            )
            self._measured = (self.step_index, measured)
        sensors = Sensors(
            step=self.step_index,
            time_s=t,
            wheel_speeds=omega,
            twist=(y[VX], y[VY], y[R]),
            pose=(y[X], y[Y], y[PSI]),
            accel=accel,
            brake_request=[request] * 4,
            steering_angle=delta,
            measured=self._measured[1],
        )
        return self.add_diagnostics(sensors) if diagnostics else sensors

    def add_diagnostics(self, sensors: Sensors) -> Sensors:
        y = self.state
        steer = sensors.steering_angle + self.last_correction_rad
        known = self._diagnosed
        if known is not None and known[0] == self.step_index and known[1] == steer:
            sensors.normal_loads, sensors.true_slip = list(known[2]), known[3]
        else:
            sensors.normal_loads = list(self.model.normal_loads(y))
            sensors.true_slip = self.model.true_slip(y, steer)
        sensors.applied_torque = [y[TORQUE + i] for i in range(4)]
        sensors.suspension = list(y[Z:STATE_SIZE])
        return sensors

    def fallback_brake(self) -> list[float]:
        """What a dead slip controller is replaced by: the driver's own request."""
        return [self.driver.brake_request(self.time_s)] * 4

    def advance(self, brake_torque_nm, steering_correction_rad: float) -> None:
        y = self.state
        self._previous = (y[VX], y[VY], y[R])
        self.last_correction_rad = float(steering_correction_rad)
        delta = self.driver.steering_angle_rad + self.last_correction_rad
        # the new state's loads and slips come with it (add_diagnostics reads them)
        self.state, loads, slip = self.model.advance_diagnosed(
            y, [float(c) for c in brake_torque_nm], delta, self.period_s
        )
        self.step_index += 1
        self._diagnosed = (self.step_index, delta, loads, slip)
        sc = self.scenario
        speed = math.hypot(self.state[VX], self.state[VY])
        if sc.brakes and self.time_s > sc.brake_onset_s and speed < self.config.sim.stop_speed_mps:
            self.stopped = True

    @property
    def finished(self) -> bool:
        return self.stopped or self.time_s >= self.time_limit_s - 1e-12
