"""Scenario drivers: what the simulated driver asks for, and where the run starts.

The driver ramps the brake request linearly from 0 to ``brake_request_nm`` over
``brake_ramp_s`` from ``brake_onset_s``, on every wheel, and holds the road-wheel
angle that makes the steady turn of ``turn_radius_m`` at V_0 (delta = (L + K_us V_0^2) / R,
with this car's K_us on this road, :func:`car_understeer_gradient`) or 0 on the straight.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.bicycle import free_rolling_cornering_stiffness, understeer_gradient
from ..model.params import Config, Scenario
from ..model.tyre import Surface
from . import circular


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
    """K_us (s^2/m) of this car on this scenario's (left) surface (docs/model.md section 5.4).

    A rigid car (no compliance steer) whose tyres' cornering stiffness is constant (the
    linear tyre) or proportional to the load (combined slip without load sensitivity)
    has the bicycle model's closed form from its free-rolling tyres: load transfer moves
    no stiffness between or within the axles then.  Otherwise it is the slope of the
    car's own steady turns over the linear range (:func:`.circular.steady_understeer_gradient`),
    on the scenario's radius (ISO 4138's 100 m on a straight): what the circular test
    measures, in a few milliseconds."""
    t, sus = config.tyre, config.suspension
    rigid = sus.front_compliance_steer_radpn == 0.0
    if rigid and (t.lateral_model == "linear" or not t.load_sensitivity):
        surface = Surface.from_params(config.surfaces[scenario.surface_left])
        c_af, c_ar = free_rolling_cornering_stiffness(config, surface)
        v = config.vehicle
        return understeer_gradient(v.mass_kg, v.cg_to_front_axle_m, v.cg_to_rear_axle_m, c_af, c_ar)
    radius = circular.ISO_RADIUS_M if scenario.straight else scenario.turn_radius_m
    return circular.steady_understeer_gradient(config, scenario.surface_left, radius)
