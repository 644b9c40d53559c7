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
from functools import lru_cache

import numpy as np

from ..jit import njit
from ..model.actuator import actuator_step
from ..model.params import Config, Scenario
from ..model.tyre import Surface, curve_peak
from ..model.vehicle import Road

_GRID_STEP_MPS = 0.01
#: distinct limits kept per process (a sweep or comparison runs the same car and road in
#: several modes; a Monte Carlo rarely repeats one, so the cache stays small)
_CACHE_SIZE = 64


@dataclass(frozen=True)
class StopLimit:
    distance_m: float
    time_s: float


@njit(cache=True)
def _peak_mu(c1, c2, c3, c4, scale, speeds):
    """mu_max of one curve at each of ``speeds`` (:meth:`Surface.peak`, compiled)."""
    out = np.empty(len(speeds))
    for i in range(len(speeds)):
        out[i] = scale * curve_peak(c1, c2, c3, c4, speeds[i], 0.1)[1]
    return out


@lru_cache(maxsize=16)  # the oracle and the ideal stop of a run share theirs
def peak_table(surface: Surface, top_speed_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """mu_max on a 0.01 m/s speed grid up to ``top_speed_mps`` (for interpolation);
    read-only arrays, shared between callers."""
    speeds = np.arange(0.0, top_speed_mps + 2 * _GRID_STEP_MPS, _GRID_STEP_MPS)
    s = surface
    mu = _peak_mu(s.c1, s.c2, s.c3, s.c4, s.scale, speeds)
    speeds.flags.writeable = mu.flags.writeable = False
    return speeds, mu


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


def _physics(config: Config, scenario: Scenario) -> tuple:
    """What a stop limit depends on, as one hashable key: the car, the actuator, the
    scenario and the surfaces it names (frozen dataclasses)."""
    names = {scenario.surface_left, scenario.surface_right, scenario.surface_after} - {""}
    surfaces = tuple(config.surfaces[n] for n in sorted(names))
    return (config.vehicle, config.actuator, scenario, surfaces)


def ideal_stop_for(config: Config, scenario: Scenario) -> StopLimit:
    """The ideal stop of a scenario: uniform surfaces in closed form, others by the oracle
    integration without the request and actuator bounds."""
    if scenario.surface_left == scenario.surface_right and not scenario.surface_after:
        return _ideal_uniform(*_physics(config, scenario))
    return oracle_stop(config, scenario, torque_bound=False)


@lru_cache(maxsize=_CACHE_SIZE)
def _ideal_uniform(vehicle, _actuator, scenario: Scenario, surfaces: tuple) -> StopLimit:
    surface = Surface.from_params(surfaces[0])
    return ideal_stop(surface, scenario.initial_speed_mps, vehicle.gravity_mps2)


def oracle_stop(
    config: Config,
    scenario: Scenario,
    start_x_m: float | None = None,
    torque_bound: bool = True,
    time_step_s: float = 5e-4,
) -> StopLimit:
    """Integrate the oracle's deceleration from brake onset to rest (RK2 in v, the actuator
    solved exactly over each step).  At the default step the distance is within 1e-6 of
    the step's limit on a uniform road and 1e-5 where the surface changes under a wheel.
    Computed once per distinct car, road, scenario and start (a small cache)."""
    return _oracle_cached(config, _physics(config, scenario), start_x_m, torque_bound, time_step_s)


def _oracle_cached(config, physics, start_x_m, torque_bound, time_step_s) -> StopLimit:
    key = (physics, start_x_m, torque_bound, time_step_s)
    found = _ORACLE_CACHE.get(key)
    if found is None:
        found = _oracle(config, physics[2], start_x_m, torque_bound, time_step_s)
        if len(_ORACLE_CACHE) >= _CACHE_SIZE:
            _ORACLE_CACHE.pop(next(iter(_ORACLE_CACHE)))  # the oldest
        _ORACLE_CACHE[key] = found
    return found


_ORACLE_CACHE: dict[tuple, StopLimit] = {}


def _oracle(config, scenario, start_x_m, torque_bound, time_step_s) -> StopLimit:
    """The oracle's inputs as arrays, integrated by :func:`_integrate_oracle`."""
    v0 = scenario.initial_speed_mps
    road = Road.for_scenario(config, scenario)
    # one table per distinct surface; rows: the table of each wheel before the change
    surfaces = list(dict.fromkeys([road.left, road.right] + ([road.after] if road.after else [])))
    speeds = peak_table(road.left, v0)[0]
    tables = np.stack([peak_table(s, v0)[1] for s in surfaces])
    rows = [surfaces.index(road.left if i % 2 == 0 else road.right) for i in range(4)]
    after = surfaces.index(road.after) if road.after else -1
    vehicle, a, sc = config.vehicle, config.actuator, scenario
    x0 = v0 * sc.brake_onset_s if start_x_m is None else start_x_m  # straight at V0 till onset
    distance, time_s = _integrate_oracle(
        np.array([v0, vehicle.gravity_mps2, sc.brake_onset_s, x0, time_step_s]),
        np.array(_static_weights(config)),
        np.array([xi for xi, _ in vehicle.wheel_positions()]),
        speeds,
        tables,
        np.array([*rows, after], dtype=np.int64),
        np.array([road.change_x_m if road.after else np.inf]),
        np.array([vehicle.mass_kg, vehicle.wheel_radius_m]),
        np.array([a.time_constant_s, a.rate_limit_nmps, a.max_torque_nm]),
        np.array([sc.brake_request_nm, sc.brake_onset_s, sc.brake_ramp_s]),
        torque_bound,
    )
    return StopLimit(distance, time_s)


@njit(cache=True)
def _request(driver, t):
    """Driver.brake_request (sim/scenario.py), compiled: (full request, onset, ramp)."""
    full, onset, ramp = driver[0], driver[1], driver[2]
    if not full > 0.0 or t < onset:
        return 0.0
    if ramp <= 0.0 or t >= onset + ramp:
        return full
    return full * (t - onset) / ramp


@njit(cache=True)
def interp_grid(x, xp, fp):
    """``np.interp(x, xp, fp)`` for a scalar ``x`` on the evenly spaced grid of
    :func:`peak_table` (the same number: numpy's formula and edge cases), finding the
    interval from the spacing instead of a search and allocating nothing."""
    n = len(xp)
    if np.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    j = min(max(int(x / (xp[1] - xp[0])), 0), n - 2)
    while j > 0 and xp[j] > x:
        j -= 1
    while j < n - 2 and xp[j + 1] <= x:
        j += 1
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    out = slope * (x - xp[j]) + fp[j]
    if np.isnan(out):
        out = slope * (x - xp[j + 1]) + fp[j + 1]
        if np.isnan(out) and fp[j] == fp[j + 1]:
            out = fp[j]
    return out


@njit(cache=True)
def _decel(x_now, v, torque, weights, positions, speeds, tables, rows, change_x, car, bound):
    """The oracle's deceleration: g mu_max (static-load-weighted over the wheels' own
    surfaces: ``rows`` the table of each wheel, then the one after the change), at most
    the torque's when ``bound``.  Each table is interpolated once."""
    mu = 0.0
    known0 = known1 = known2 = np.nan
    for i in range(4):
        row = rows[4] if x_now + positions[i] >= change_x[0] else rows[i]
        if row == 0:
            if np.isnan(known0):
                known0 = interp_grid(v, speeds, tables[0])
            value = known0
        elif row == 1:
            if np.isnan(known1):
                known1 = interp_grid(v, speeds, tables[1])
            value = known1
        else:
            if np.isnan(known2):
                known2 = interp_grid(v, speeds, tables[2])
            value = known2
        mu += weights[i] * value
    limit = car[2] * mu
    if bound:
        limit = min(limit, 4.0 * max(torque, 0.0) / (car[1] * car[0]))
    return limit


@njit(cache=True)
def _integrate_oracle(
    run, weights, positions, speeds, tables, rows, change_x, car, act, driver, bound
):
    """(distance, time) from brake onset to rest; ``run`` = (V0, g, onset, x0, step)."""
    v0, g, t0, x, h = run[0], run[1], run[2], run[3], run[4]
    tau, rate, t_max = act[0], act[1], act[2]
    body = np.array([car[0], car[1], g])  # mass, wheel radius, gravity
    t, v, distance = t0, v0, 0.0
    torque = torque_mid = torque_end = 0.0  # the actuator at brake onset (no request yet)
    while v > 0.0:
        if bound:
            command = _request(driver, t + 0.5 * h)  # held over the step, as a control period
            torque_mid = actuator_step(torque, command, tau, rate, t_max, 0.5 * h)[0]
            torque_end = actuator_step(torque, command, tau, rate, t_max, h)[0]
        a1 = _decel(x, v, torque, weights, positions, speeds, tables, rows, change_x, body, bound)
        v_mid = v - 0.5 * h * a1
        a2 = _decel(
            x + 0.5 * h * v,
            max(v_mid, 0.0),
            torque_mid,
            weights,
            positions,
            speeds,
            tables,
            rows,
            change_x,
            body,
            bound,
        )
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
    return distance, t - t0
