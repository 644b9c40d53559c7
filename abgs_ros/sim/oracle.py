"""Physical limits of a straight stop (MODEL.md section 8): the ideal stop and the oracle.

Ideal: every wheel at lambda*(v) from brake onset, so the deceleration is
g mu_max(v) whatever the load transfer::

    d_ideal = integral_0^V0 v / (g mu_max(v)) dv,   t_ideal = integral_0^V0 dv / (g mu_max(v))

Oracle: the same limit, but the deceleration can be no larger than the driver's
request and the actuator's fastest torque rise (the rate limit from brake onset)::

    decel(t) = min(g mu_max(v, x), sum_i min(request_i(t), dT_max (t - t_0)) / (r_w m))

On split or changing surfaces mu_max is the static-load-weighted mean of each
wheel's own surface limit.  The oracle's stopping distance is the denominator of
``braking_efficiency``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.params import Config, Scenario
from ..model.tyre import Surface
from ..model.vehicle import Road
from .scenario import Driver

_GRID_STEP_MPS = 0.01


@dataclass(frozen=True)
class StopLimit:
    distance_m: float
    time_s: float


def peak_table(surface: Surface, top_speed_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """mu_max on a 0.01 m/s speed grid up to ``top_speed_mps`` (for interpolation)."""
    speeds = np.arange(0.0, top_speed_mps + 2 * _GRID_STEP_MPS, _GRID_STEP_MPS)
    return speeds, np.array([surface.peak(float(v))[1] for v in speeds])


def ideal_stop(surface: Surface, initial_speed_mps: float, gravity_mps2: float) -> StopLimit:
    """Distance and time with g mu_max(v) from the first instant (trapezoid on a fine grid)."""
    speeds, mu = peak_table(surface, initial_speed_mps)
    keep = speeds <= initial_speed_mps
    v, m = speeds[keep], mu[keep]
    if v[-1] < initial_speed_mps:
        v = np.append(v, initial_speed_mps)
        m = np.append(m, surface.peak(initial_speed_mps)[1])
    decel = gravity_mps2 * m
    return StopLimit(float(np.trapezoid(v / decel, v)), float(np.trapezoid(1.0 / decel, v)))


def _static_weights(config: Config) -> list[float]:
    v = config.vehicle
    front = v.cg_to_rear_axle_m / v.wheelbase_m / 2.0
    rear = v.cg_to_front_axle_m / v.wheelbase_m / 2.0
    return [front, front, rear, rear]


def ideal_stop_for(config: Config, scenario: Scenario) -> StopLimit:
    """The ideal stop of a scenario: uniform surfaces in closed form, others by the oracle
    integration without the request and actuator bounds."""
    if scenario.surface_left == scenario.surface_right and not scenario.surface_after:
        surface = Surface.from_params(config.surfaces[scenario.surface_left])
        return ideal_stop(surface, scenario.initial_speed_mps, config.vehicle.gravity_mps2)
    return oracle_stop(config, scenario, torque_bound=False)


def oracle_stop(config: Config, scenario: Scenario, start_x_m: float | None = None,
                torque_bound: bool = True, time_step_s: float = 1e-4) -> StopLimit:
    """Integrate the oracle's deceleration from brake onset to rest (semi-analytic RK2)."""
    v0 = scenario.initial_speed_mps
    g = config.vehicle.gravity_mps2
    road = Road.for_scenario(config, scenario)
    weights = _static_weights(config)
    driver = Driver.for_scenario(config, scenario)
    tables = {}
    for s in {road.left, road.right} | ({road.after} if road.after else set()):
        tables[s.name] = peak_table(s, v0)
    positions = [xi for xi, _ in config.vehicle.wheel_positions()]
    mass, radius = config.vehicle.mass_kg, config.vehicle.wheel_radius_m
    rate = config.actuator.rate_limit_nmps
    t_max = config.actuator.max_torque_nm
    t0 = scenario.brake_onset_s
    x = v0 * t0 if start_x_m is None else start_x_m  # straight at V0 until onset

    def decel(t: float, x_now: float, v: float) -> float:
        mu = 0.0
        for i in range(4):
            surface = road.surface_at(i, x_now + positions[i])
            speeds, table = tables[surface.name]
            mu += weights[i] * float(np.interp(v, speeds, table))
        limit = g * mu
        if torque_bound:
            torque = min(driver.brake_request(t), rate * (t - t0), t_max)
            limit = min(limit, 4.0 * max(torque, 0.0) / (radius * mass))
        return limit

    t, v, distance = t0, v0, 0.0
    h = time_step_s
    while v > 0.0:
        a1 = decel(t, x, v)
        v_mid = v - 0.5 * h * a1
        a2 = decel(t + 0.5 * h, x + 0.5 * h * v, max(v_mid, 0.0))
        if a2 > 0 and v - h * a2 <= 0.0:  # stops inside this step
            dt = v / a2
            distance += 0.5 * v * dt
            t += dt
            break
        step = h * (v - 0.5 * h * a2) if v_mid > 0 else 0.0
        distance += step
        x += step
        v -= h * a2
        t += h
    return StopLimit(distance, t - t0)
