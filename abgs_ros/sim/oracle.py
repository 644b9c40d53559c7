"""Physical limits of a straight stop (docs/model.md section 8): the ideal stop and the oracle.

Ideal: every wheel at lambda*(v) from brake onset, so the deceleration is
g mu_max(v) whatever the load transfer::

    d_ideal = integral_0^V0 v / (g mu_max(v)) dv,   t_ideal = integral_0^V0 dv / (g mu_max(v))

Oracle: the same limit, but the deceleration can be no larger than the driver's
request and the actuator's fastest torque rise allow::

    decel(t) = min(g mu_max(v, x), sum_i T_i(t) / (r_w m))

where T_i(t) is the actuator (docs/model.md section 6: first-order lag tau_b, rate limit
dT_max, saturation) driven by the request itself.  ABS only ever releases (a command
never exceeds the request), and the actuator's response is monotone in its command,
so no controller gets more torque than this at any instant.  One could write
the bound as min(request_i(t), rate-limited torque_i(t)); that leaves out the lag, which
costs 0.4-1.1 % of the distance here (straight_dry: 40.73 m without it, 41.16 m with it)
and which no controller can beat: the oracle is meant to be what a perfect controller
on this car could do.

On split or changing surfaces mu_max is the static-load-weighted mean of each
wheel's own surface limit.  The oracle's stopping distance is the denominator of
``braking_efficiency``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.actuator import actuator_step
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


def oracle_stop(
    config: Config,
    scenario: Scenario,
    start_x_m: float | None = None,
    torque_bound: bool = True,
    time_step_s: float = 5e-4,
) -> StopLimit:
    """Integrate the oracle's deceleration from brake onset to rest (RK2 in v, the actuator
    solved exactly over each step).  At the default step the distance is within 1e-6 of
    the step's limit on a uniform road and 1e-5 where the surface changes under a wheel."""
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
    a = config.actuator
    tau, rate, t_max = a.time_constant_s, a.rate_limit_nmps, a.max_torque_nm
    t0 = scenario.brake_onset_s
    x = v0 * t0 if start_x_m is None else start_x_m  # straight at V0 until onset

    def decel(x_now: float, v: float, torque: float) -> float:
        mu = 0.0
        for i in range(4):
            surface = road.surface_at(i, x_now + positions[i])
            speeds, table = tables[surface.name]
            mu += weights[i] * float(np.interp(v, speeds, table))
        limit = g * mu
        if torque_bound:
            limit = min(limit, 4.0 * max(torque, 0.0) / (radius * mass))
        return limit

    t, v, distance = t0, v0, 0.0
    torque = torque_mid = torque_end = (
        0.0  # the actuator at brake onset (the request is 0 until then)
    )
    h = time_step_s
    while v > 0.0:
        if torque_bound:
            command = driver.brake_request(t + 0.5 * h)  # held over the step, as a control period
            torque_mid, _ = actuator_step(torque, command, tau, rate, t_max, 0.5 * h)
            torque_end, _ = actuator_step(torque, command, tau, rate, t_max, h)
        a1 = decel(x, v, torque)
        v_mid = v - 0.5 * h * a1
        a2 = decel(x + 0.5 * h * v, max(v_mid, 0.0), torque_mid)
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
        torque = torque_end
    return StopLimit(distance, t - t0)
