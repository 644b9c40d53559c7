"""Scenario drivers: what the simulated driver asks for, and where the run starts.

The driver ramps the brake request linearly from 0 to ``brake_request_nm`` over
``brake_ramp_s`` from ``brake_onset_s``, on every wheel, and holds the road-wheel
angle that makes the steady turn of ``turn_radius_m`` at V_0 (delta = (L + K_us V_0^2) / R,
with this car's K_us on this road) or 0 on the straight.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.bicycle import free_rolling_cornering_stiffness, understeer_gradient
from ..model.params import Config, Scenario
from ..model.tyre import Surface


@dataclass(frozen=True)
class Driver:
    scenario: Scenario
    steering_angle_rad: float
    understeer_gradient: float

    @classmethod
    def for_scenario(cls, config: Config, scenario: Scenario) -> Driver:
        k_us = car_understeer_gradient(config, scenario)
        v0 = scenario.initial_speed_mps
        delta = 0.0
        if not scenario.straight:
            delta = (config.vehicle.wheelbase_m + k_us * v0 * v0) / scenario.turn_radius_m
        return cls(scenario, delta, k_us)

    def brake_request(self, time_s: float) -> float:
        """Requested torque per wheel (N m) at ``time_s``."""
        sc = self.scenario
        if not sc.brakes or time_s < sc.brake_onset_s:
            return 0.0
        if sc.brake_ramp_s <= 0.0 or time_s >= sc.brake_onset_s + sc.brake_ramp_s:
            return sc.brake_request_nm
        return sc.brake_request_nm * (time_s - sc.brake_onset_s) / sc.brake_ramp_s


def car_understeer_gradient(config: Config, scenario: Scenario) -> float:
    """K_us of this car on this scenario's (left) surface, from its free-rolling tyres."""
    surface = Surface.from_params(config.surfaces[scenario.surface_left])
    c_af, c_ar = free_rolling_cornering_stiffness(config, surface)
    v = config.vehicle
    return understeer_gradient(v.mass_kg, v.cg_to_front_axle_m, v.cg_to_rear_axle_m, c_af, c_ar)
