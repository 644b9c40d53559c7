"""Run metrics (docs/design.md section 6, docs/model.md section 8), computed from a time series.

Heading change: yaw at the stop minus the yaw the intended path has there
(``max_heading_error_deg`` is the largest such difference on the way).

Path deviation: the intended path starts at the pose and course angle of brake onset
and follows the driver's intended curvature kappa_d = delta_driver / (L + K_us v^2)
along the distance actually travelled; the metric is the largest distance of the car
from that path up to the stop.  Lane deviation is measured against the initial
line or circle instead.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..model.params import Config
from .oracle import ideal_stop_for, oracle_stop
from .scenario import Driver
from .timeseries import TimeSeries


def _distance_to_polyline(points: np.ndarray, line: np.ndarray, window: int = 200) -> np.ndarray:
    """For each point i, the distance to the polyline ``line`` near vertex i (+- window)."""
    return _polyline_distances(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(line, dtype=np.float64),
        window,
    )


#: segments per bounding box of :func:`_polyline_distances`
_BOX_SEGMENTS = 16


@njit(cache=True)
def _segments_nearest(px, py, line, lo, hi, best, best_sq):
    """(distance, squared distance) of the nearest of segments ``lo`` .. ``hi - 1`` of
    ``line`` to (px, py), or of the ``best`` so far.  The squared distance picks the
    candidates, hypot (as numpy's) gives the value: only a segment within a rounding
    error of the nearest can hold it."""
    for k in range(lo, hi):
        ax, ay = line[k, 0], line[k, 1]
        abx, aby = line[k + 1, 0] - ax, line[k + 1, 1] - ay
        denom = max(abx * abx + aby * aby, 1e-300)
        u = min(max(((px - ax) * abx + (py - ay) * aby) / denom, 0.0), 1.0)
        dx, dy = px - (ax + abx * u), py - (ay + aby * u)
        sq = dx * dx + dy * dy
        if sq <= best_sq * (1.0 + 1e-9):
            best = min(best, np.hypot(dx, dy))
            best_sq = min(best_sq, sq)
    return best, best_sq


@njit(cache=True)
def _polyline_distances(points, line, window):
    """:func:`_distance_to_polyline`, compiled: per point the nearest of the segments
    ``line[lo:hi]`` to ``line[lo+1:hi+1]`` (each point projected, clipped to it).  The
    segments go in boxes of _BOX_SEGMENTS: the box of the point's own vertex first,
    then every box that could hold a nearer segment (a box farther than the nearest
    so far, by more than rounding, holds none); the result is that of trying all."""
    n = len(line)
    size = _BOX_SEGMENTS
    boxes = np.empty((max((n - 1 + size - 1) // size, 1), 4))  # x min, x max, y min, y max
    for b in range(len(boxes)):
        first, last = b * size, min(b * size + size, n - 1)  # its vertices, both ends
        boxes[b, 0] = boxes[b, 1] = line[min(first, n - 1), 0]
        boxes[b, 2] = boxes[b, 3] = line[min(first, n - 1), 1]
        for k in range(first, last + 1):
            boxes[b, 0] = min(boxes[b, 0], line[k, 0])
            boxes[b, 1] = max(boxes[b, 1], line[k, 0])
            boxes[b, 2] = min(boxes[b, 2], line[k, 1])
            boxes[b, 3] = max(boxes[b, 3], line[k, 1])
    out = np.empty(len(points))
    for i in range(len(points)):
        px, py = points[i, 0], points[i, 1]
        lo, hi = max(0, i - window), min(n - 1, i + window)
        if hi <= lo:
            j = min(i, n - 1)
            out[i] = np.hypot(px - line[j, 0], py - line[j, 1])
            continue
        own = min(max(i, lo), hi - 1) // size
        best, best_sq = _segments_nearest(
            px, py, line, max(lo, own * size), min(hi, own * size + size), np.inf, np.inf
        )
        for b in range(lo // size, (hi - 1) // size + 1):
            if b == own:
                continue
            dx = max(boxes[b, 0] - px, 0.0, px - boxes[b, 1])
            dy = max(boxes[b, 2] - py, 0.0, py - boxes[b, 3])
            if dx * dx + dy * dy > best_sq * (1.0 + 1e-6):
                continue
            best, best_sq = _segments_nearest(
                px, py, line, max(lo, b * size), min(hi, b * size + size), best, best_sq
            )
        out[i] = best
    return out


def _settling(
    time: np.ndarray, signal: np.ndarray, start: float, final: float, band: float
) -> float:
    """Time after ``start`` from which |signal - final| stays within ``band``."""
    outside = np.nonzero((time >= start) & (np.abs(signal - final) > band))[0]
    if len(outside) == 0:
        return 0.0
    return float(time[min(outside[-1] + 1, len(time) - 1)] - start)


def intended_path(
    a: dict, onset: int, wheelbase_m: float, k_us: float
) -> tuple[np.ndarray, np.ndarray]:
    """The driver's intended path from brake onset: (points (n, 2), heading (n,)).

    Starts at the onset pose with the course angle yaw + sideslip there and follows
    kappa_d = delta_driver / (L + K_us v^2) along the distance actually travelled
    (trapezoidal in curvature, midpoint heading per segment)."""
    xy = np.stack([a["x_m"], a["y_m"]], axis=1)[onset:]
    speed = np.hypot(a["vx_mps"], a["vy_mps"])[onset:]
    ds = np.hypot(*np.diff(xy, axis=0).T)
    course0 = a["yaw_rad"][onset] + math.atan2(a["vy_mps"][onset], a["vx_mps"][onset])
    kappa = a["steer_driver_rad"][onset:] / (wheelbase_m + k_us * speed**2)
    heading = course0 + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    mid = 0.5 * (heading[1:] + heading[:-1])
    steps = np.stack([np.cos(mid) * ds, np.sin(mid) * ds], axis=1)
    return xy[0] + np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)]), heading


def compute_metrics(
    config: Config,
    scenario_name: str,
    mode: str,
    engine: str,
    series: TimeSeries,
    wall_time_s: float,
) -> dict:
    """The metrics of one run, as metrics.json holds them (keys in this order): the stop,
    the path and yaw against the driver's intent, the ideal and oracle limits, slip and
    torque, the suspension's response to a road step, and the run's size and speed."""
    sc = config.scenario(scenario_name)
    a = series.arrays()
    t = a["time_s"]
    steps = len(t)
    sim_time = float(t[-1]) if steps else 0.0
    metrics: dict = {
        "scenario": scenario_name,
        "mode": mode,
        "engine": engine,
        "sensing": config.sensing.model,
    }
    driver = Driver.for_scenario(config, sc)
    k_us = driver.understeer_gradient
    wheelbase = config.vehicle.wheelbase_m

    # the series may end before the brakes come on (sim.max_duration_s): nothing to measure
    onset = int(np.searchsorted(t, sc.brake_onset_s - 1e-12)) if sc.brakes else steps
    if onset < steps:
        speed = np.hypot(a["vx_mps"], a["vy_mps"])
        xy = np.stack([a["x_m"], a["y_m"]], axis=1)
        stop = _stop_metrics(config, a, speed, xy, onset)
        metrics.update(stop)
        metrics.update(_path_metrics(sc, a, xy, onset, wheelbase, k_us))
        metrics.update(_yaw_metrics(a, speed, onset, wheelbase, k_us))
        metrics.update(_limit_metrics(config, sc, a, onset, stop))
        metrics.update(_slip_metrics(config, sc, series, a, onset))
        metrics.update(_estimate_metrics(a, speed, onset))
    else:
        metrics.update(
            stopped=False,
            stopping_distance_m=None,
            stopping_time_s=None,
            mean_decel_mps2=None,
            braking_efficiency=None,
        )

    if sc.bump_height_m != 0.0:
        metrics["suspension"] = _suspension_metrics(config, sc, a)
    metrics.update(
        steps=steps,
        sim_time_s=sim_time,
        wall_time_s=wall_time_s,
        real_time_factor=(sim_time / wall_time_s) if wall_time_s > 0 else None,
        parameters_sha256=config.sha256(),
        understeer_gradient_s2pm=k_us,
        driver_steering_angle_rad=driver.steering_angle_rad,
    )
    return metrics


# the steps of compute_metrics after brake onset, each giving its keys in metrics.json order
def _stop_metrics(config: Config, a: dict, speed: np.ndarray, xy: np.ndarray, onset: int) -> dict:
    """Whether the car stopped, and the distance and time from brake onset to the stop."""
    t = a["time_s"]
    stopped = speed[-1] < config.sim.stop_speed_mps
    seg = np.hypot(*np.diff(xy[onset:], axis=0).T)
    travelled = np.concatenate([[0.0], np.cumsum(seg)])
    distance = float(travelled[-1])
    stop_time = float(t[-1] - t[onset])
    v_onset = float(speed[onset])
    return dict(
        stopped=bool(stopped),
        stopping_distance_m=distance if stopped else None,
        stopping_time_s=stop_time if stopped else None,
        mean_decel_mps2=(v_onset / stop_time) if stopped and stop_time > 0 else None,
    )


def _path_metrics(sc, a: dict, xy: np.ndarray, onset: int, wheelbase: float, k_us: float) -> dict:
    """Path deviation and heading against the intended path; lane deviation against the
    initial line (straight scenarios) or circle (turns)."""
    path, heading = intended_path(a, onset, wheelbase, k_us)
    course0 = heading[0]
    deviation = _distance_to_polyline(xy[onset:], path)
    out = {"path_deviation_m": float(deviation.max()) if len(deviation) else 0.0}
    yaw0 = a["yaw_rad"][onset]
    intended_yaw = yaw0 + (heading - heading[0])
    heading_error = np.degrees(np.abs(a["yaw_rad"][onset:] - intended_yaw))
    out["heading_change_deg"] = float(heading_error[-1])  # at the stop
    out["max_heading_error_deg"] = float(heading_error.max())  # on the way
    if sc.straight:
        line_dir = np.array([math.cos(course0), math.sin(course0)])
        rel = xy[onset:] - xy[onset]
        lane = np.abs(rel[:, 0] * line_dir[1] - rel[:, 1] * line_dir[0])
    else:
        centre = np.array([0.0, sc.turn_radius_m])  # left turn from the origin, heading +x
        lane = np.abs(np.hypot(*(xy[onset:] - centre).T) - sc.turn_radius_m)
    out["lane_deviation_m"] = float(lane.max())
    return out


def _yaw_metrics(a: dict, speed: np.ndarray, onset: int, wheelbase: float, k_us: float) -> dict:
    """The largest yaw-rate error (against v delta_driver / (L + K_us v^2)) and the largest
    sideslip, while the car moves faster than 1 m/s."""
    moving = speed[onset:] > 1.0
    v = speed[onset:]
    r_ref = v * a["steer_driver_rad"][onset:] / (wheelbase + k_us * v**2)
    yaw_err = np.abs(a["yaw_rate_rps"][onset:] - r_ref)[moving]
    beta = np.abs(np.arctan2(a["vy_mps"][onset:], a["vx_mps"][onset:]))[moving]
    return {
        "max_yaw_rate_error_dps": float(np.degrees(yaw_err.max())) if yaw_err.size else 0.0,
        "max_sideslip_deg": float(np.degrees(beta.max())) if beta.size else 0.0,
    }


def _limit_metrics(config: Config, sc, a: dict, onset: int, stop: dict) -> dict:
    """The ideal and the oracle stop of the scenario, and the braking efficiency (oracle
    distance over the distance the run took; None if it did not stop)."""
    ideal = ideal_stop_for(config, sc)
    oracle = oracle_stop(config, sc, start_x_m=float(a["x_m"][onset]))
    efficiency = None
    if stop["stopped"]:
        efficiency = oracle.distance_m / stop["stopping_distance_m"]
    return dict(
        ideal_stopping_distance_m=ideal.distance_m,
        ideal_stopping_time_s=ideal.time_s,
        oracle_stopping_distance_m=oracle.distance_m,
        oracle_stopping_time_s=oracle.time_s,
        braking_efficiency=efficiency,
    )


def _slip_metrics(config: Config, sc, series: TimeSeries, a: dict, onset: int) -> dict:
    """Slip error against the controller's target while the car is above v_on and the
    driver brakes fully, the largest slip per wheel, the fastest torque command change."""
    slip = series.wheels("slip_true")[onset:]
    target = series.wheels("slip_target")[onset:]
    controlled = a["vx_mps"][onset:] > config.slip.activation_speed_mps
    braking = a["request_nm_fl"][onset:] >= 0.999 * sc.brake_request_nm
    window = controlled & braking
    out: dict = {}
    if window.any():
        err = slip[window] - target[window]
        out["slip_rms_error"] = [float(v) for v in np.sqrt(np.mean(err**2, axis=0))]
    else:
        out["slip_rms_error"] = [None] * 4
    out["max_slip"] = [float(v) for v in slip.max(axis=0)]
    cmd = series.wheels("torque_cmd_nm")
    rate = 0.0
    if len(a["time_s"]) > 1:
        rate = float(np.max(np.abs(np.diff(cmd, axis=0))) / config.sim.control_period_s)
    out["max_torque_rate_nmps"] = rate
    return out


#: the speed estimate is judged above this speed (below it the tone wheels' edges are
#: too sparse for any estimator, and ABS hands back to plain braking)
ESTIMATE_MIN_SPEED_MPS = 5.0


def _estimate_metrics(a: dict, speed: np.ndarray, onset: int) -> dict:
    """The speed estimator's error against the true v_x while the driver brakes and the car
    is faster than ESTIMATE_MIN_SPEED_MPS: RMS and largest (m/s), and the RMS of the error
    relative to the speed (%).  None when the window is empty (0 with ideal sensing)."""
    window = (a["request_nm_fl"][onset:] > 0.0) & (speed[onset:] > ESTIMATE_MIN_SPEED_MPS)
    error = (a["vx_est_mps"][onset:] - a["vx_mps"][onset:])[window]
    if not error.size:
        return dict(
            speed_estimate_rms_error_mps=None,
            speed_estimate_max_error_mps=None,
            speed_estimate_rms_error_pct=None,
        )
    relative = error / speed[onset:][window]  # the speed, not v_x: a car may slide sideways
    return dict(
        speed_estimate_rms_error_mps=float(np.sqrt(np.mean(error**2))),
        speed_estimate_max_error_mps=float(np.max(np.abs(error))),
        speed_estimate_rms_error_pct=float(100.0 * np.sqrt(np.mean(relative**2))),
    )


def _suspension_metrics(config: Config, sc, a) -> dict:
    """2 % settling time and overshoot of the sprung and unsprung responses to the step."""
    t = a["time_s"]
    v = config.vehicle
    hit = (sc.bump_position_m - v.cg_to_front_axle_m) / sc.initial_speed_mps
    step = sc.bump_height_m
    out = {"bump_time_s": hit}
    for name, col, final in (
        ("sprung_displacement", "susp_z_m", step),
        ("unsprung_front_displacement", "susp_zuf_m", step),
    ):
        sig = a[col]
        peak = float(sig[t >= hit].max()) if (t >= hit).any() else 0.0
        out[name] = {
            "settling_time_s": _settling(t, sig, hit, final, 0.02 * abs(step)),
            "overshoot": (peak - final) / final,
            "peak_m": peak,
        }
    for name, col in (
        ("sprung_velocity", "susp_zd_mps"),
        ("unsprung_front_velocity", "susp_zufd_mps"),
    ):
        sig = a[col]
        peak = float(np.abs(sig[t >= hit]).max()) if (t >= hit).any() else 0.0
        out[name] = {"settling_time_s": _settling(t, sig, hit, 0.0, 0.02 * peak), "peak_mps": peak}
    return out
