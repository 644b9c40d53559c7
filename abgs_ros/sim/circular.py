"""Steady-state circular test (ISO 4138, constant radius, discrete speeds): the understeer
gradient K_us of the plant model, measured as a test driver measures it (docs/model.md
section 5.4).

*The test* (:func:`circular_test`).  The car drives a circle of radius R (100 m, ISO 4138's
usual radius) at a series of speeds; at each the speed is held and the road-wheel angle
delta is found that keeps it on the circle; the lateral acceleration a_y = V r is raised
in steps of a_lin / 8 until the car cannot hold the circle any more.  Per speed:

* *speed governor* (:meth:`VehicleModel.hold_speed`): the model has no drive torque, so
  after every control period v_x, v_y and the wheel spins are scaled back to the speed V
  (sideslip and slips kept) and the lagged a_x is zeroed, standing for the drive force a
  test driver would apply, which leaves no net longitudinal ground force;
* *closed-loop steering on the radius*: delta' = k_i (V / R - r), an integral controller
  whose gain k_i = omega_c (L + K V^2) / V puts the loop's crossover at omega_c whatever the
  car's steady yaw gain V / (L + K V^2) (K the gradient measured so far);
* the point is steady once the mean yaw rate over the last second is within 0.2 % of V / R
  and delta drifts by under 1e-4 rad in it; a speed at which that does not happen within
  :data:`MAX_HOLD_S`, or that takes more than :data:`MAX_ANGLE_RAD`, is past the limit,
  which is then bracketed by bisection.

K_us is the slope of the least-squares line of delta against a_y over the linear range
a_y <= a_lin = min(4 m/s^2, mu_max g / 2), in rad per m/s^2 (s^2/m, the unit of
delta = (L + K_us V^2) / R) and in deg/g.

*The fast form* (:func:`steady_understeer_gradient`), for the driver and the steering
controller (sim/scenario.py): the same slope from steady states of the same equations,
solved directly instead of driven to: at each a_y of the linear range, Newton's method on
(v_y, delta, delta_c) with v_x^2 + v_y^2 = V^2, r = V / R, free-rolling wheels, a_y's lag
at its steady value, a_x's at 0 (the governor's), the transient slips at their steady
value (relaxation has no steady effect) and dv_y/dt = dr/dt = d delta_c/dt = 0.  A few
milliseconds, deterministic, cached per parameter set; test/test_understeer.py checks it
against :func:`circular_test`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import kernel
from ..model.params import Config
from ..model.tyre import Surface
from ..model.vehicle import AX_F, AY_F, DELTA_C, OMEGA, VX, VY, R, Road, VehicleModel

ISO_RADIUS_M = 100.0  #: ISO 4138's usual circle
LINEAR_RANGE_MPS2 = 4.0  #: a_lin on a dry road (ISO 4138's linear range of a passenger car)
LINEAR_POINTS = 8  #: steady states in the linear range: a_y = k a_lin / 8, k = 1..8
CROSSOVER_RPS = 1.5  #: omega_c of the steering loop (the yaw modes are above 5 rad/s)
SETTLE_S, AVERAGE_S, MAX_HOLD_S = 3.0, 1.0, 12.0  #: per speed: settle, average, give up
MAX_ANGLE_RAD = 0.5  #: a road-wheel angle beyond this is past the limit
BISECTIONS = 3  #: the limit is bracketed to a_lin / 64


@dataclass(frozen=True)
class TurnPoint:
    """One steady turn: speed V, a_y = V r, the road-wheel angle delta (the steering wheel's
    over i_s), the compliance steer delta_c (the wheels stand at delta + delta_c), yaw rate
    r and body sideslip beta = atan2(v_y, v_x)."""

    speed_mps: float
    lateral_accel_mps2: float
    road_wheel_angle_rad: float
    compliance_steer_rad: float
    yaw_rate_rps: float
    sideslip_rad: float


@dataclass(frozen=True)
class CircularTest:
    """The table of :func:`circular_test` and its understeer gradient."""

    surface: str
    radius_m: float
    wheelbase_m: float
    steering_ratio: float
    points: tuple[TurnPoint, ...]
    understeer_gradient_s2pm: float
    linear_range_mps2: float

    @property
    def understeer_gradient_deg_per_g(self) -> float:
        return deg_per_g(self.understeer_gradient_s2pm)

    @property
    def limit_lateral_accel_mps2(self) -> float:
        return max(p.lateral_accel_mps2 for p in self.points)

    def table(self) -> list[dict[str, float]]:
        """Rows: speed, a_y, road-wheel and steering-wheel angle (deg), yaw rate, sideslip."""
        return [
            {
                "speed_mps": p.speed_mps,
                "lateral_accel_mps2": p.lateral_accel_mps2,
                "road_wheel_angle_deg": math.degrees(p.road_wheel_angle_rad),
                "steering_wheel_angle_deg": math.degrees(p.road_wheel_angle_rad)
                * self.steering_ratio,
                "yaw_rate_rps": p.yaw_rate_rps,
                "sideslip_deg": math.degrees(p.sideslip_rad),
            }
            for p in self.points
        ]


def deg_per_g(gradient_s2pm: float, gravity_mps2: float = 9.81) -> float:
    """K_us in rad per m/s^2 to degrees per g."""
    return math.degrees(gradient_s2pm) * gravity_mps2


def linear_range(config: Config, surface_name: str) -> float:
    """a_lin: 4 m/s^2, or half the surface's peak friction at rest if that is less."""
    v = config.vehicle
    mu = Surface.from_params(config.surfaces[surface_name]).peak(0.0)[1]
    return min(LINEAR_RANGE_MPS2, 0.5 * mu * v.gravity_mps2)


def gradient(points) -> float:
    """Slope of the least-squares line of delta against a_y through ``points``."""
    a = np.array([p.lateral_accel_mps2 for p in points])
    d = np.array([p.road_wheel_angle_rad for p in points])
    return float(np.polyfit(a, d, 1)[0])


def turn_model(config: Config, surface_name: str) -> VehicleModel:
    """The plant model on a road of one surface, with the quasi-static suspension."""
    surface = Surface.from_params(config.surfaces[surface_name])
    return VehicleModel(config, Road(surface, surface, None, 0.0, 0.0, 0.0), "quasi_static")


# ------------------------------------------------------------------ the fast form
def steady_state(model: VehicleModel, speed_mps, radius_m, vy, delta, delta_c) -> list[float]:
    """The state of a held-speed turn with lateral velocity ``vy``, wheels free rolling."""
    r = speed_mps / radius_m
    vx = math.sqrt(speed_mps * speed_mps - vy * vy)
    y = model.initial_state(vx, vy, r)
    y[AX_F], y[AY_F], y[DELTA_C] = 0.0, r * vx, delta_c
    for i, (xi, yi) in enumerate(model.positions):
        angle = delta + delta_c if i < 2 else 0.0
        u, w = vx - r * yi, vy + r * xi
        y[OMEGA + i] = (u * math.cos(angle) + w * math.sin(angle)) / model.rw
    return model.steady_slip_state(y, delta)


def solve_turn(model: VehicleModel, speed_mps, radius_m, guess) -> tuple[TurnPoint, tuple]:
    """The steady turn at ``speed_mps`` on ``radius_m`` by Newton's method on
    (v_y, delta, delta_c) from ``guess``; delta_c stays 0 for a rigid car."""
    compliant = model.parameters[kernel.P_COMPLIANCE] != 0.0
    x = np.array(guess[: 3 if compliant else 2], dtype=float)

    def residual(x):
        delta_c = x[2] if compliant else 0.0
        y = steady_state(model, speed_mps, radius_m, x[0], x[1], delta_c)
        dy = model.derivative(y, [0.0] * 4, x[1])
        out = [dy[VY], dy[R]]
        return np.array(out + [dy[DELTA_C]] if compliant else out)

    for _ in range(30):
        f = residual(x)
        jac = np.empty((x.size, x.size))
        for j in range(x.size):
            step = np.zeros(x.size)
            step[j] = 1e-7
            jac[:, j] = (residual(x + step) - residual(x - step)) / 2e-7
        dx = np.linalg.solve(jac, -f)
        x = x + dx
        if np.max(np.abs(dx)) < 1e-13:
            break
    else:
        raise RuntimeError(f"no steady turn at {speed_mps:.2f} m/s on {radius_m:g} m")
    vx = math.sqrt(speed_mps * speed_mps - x[0] * x[0])
    r = speed_mps / radius_m
    delta_c = float(x[2]) if compliant else 0.0
    point = TurnPoint(speed_mps, speed_mps * r, float(x[1]), delta_c, r, math.atan2(x[0], vx))
    return point, (float(x[0]), float(x[1]), delta_c)


def steady_turns(config: Config, surface_name: str, radius_m: float) -> list[TurnPoint]:
    """The steady turns at a_y = k a_lin / 8, k = 1..8, solved directly."""
    model = turn_model(config, surface_name)
    a_lin = linear_range(config, surface_name)
    v = config.vehicle
    guess: tuple = (0.0, v.wheelbase_m / radius_m, 0.0)
    points = []
    for k in range(1, LINEAR_POINTS + 1):
        speed = math.sqrt(k * a_lin / LINEAR_POINTS * radius_m)
        point, guess = solve_turn(model, speed, radius_m, guess)
        points.append(point)
    return points


_GRADIENTS: dict = {}


def steady_understeer_gradient(config: Config, surface_name: str, radius_m: float) -> float:
    """K_us (s^2/m) of this car on ``surface_name`` in turns of ``radius_m``: the slope of
    delta against a_y over the linear range, from directly solved steady states; cached
    per (vehicle, tyre, suspension, surface, radius)."""
    key = (config.vehicle, config.tyre, config.suspension, config.surfaces[surface_name], radius_m)
    if key not in _GRADIENTS:
        _GRADIENTS[key] = gradient(steady_turns(config, surface_name, radius_m))
    return _GRADIENTS[key]


# ------------------------------------------------------------------ the test
def hold_circle(
    model: VehicleModel,
    y: list[float],
    delta: float,
    speed_mps: float,
    radius_m: float,
    k_us: float,
    period: float,
) -> tuple[TurnPoint | None, list[float], float]:
    """Drive the circle at ``speed_mps`` from state ``y`` and angle ``delta`` until steady,
    the plant advanced by control periods ``period`` (the speed governor after each).

    Returns the steady point (None past the limit), the last state and angle."""
    target = speed_mps / radius_m
    wheelbase = model.parameters[kernel.P_L]
    gain = CROSSOVER_RPS * (wheelbase + max(k_us, 0.0) * speed_mps**2) / speed_mps
    window = int(round(AVERAGE_S / period))
    y = model.hold_speed(y, speed_mps)
    history: list[tuple[float, float, float, float]] = []
    for step in range(int(round(MAX_HOLD_S / period))):
        y = model.hold_speed(model.advance(y, [0.0] * 4, delta, period), speed_mps)
        delta += period * gain * (target - y[R])
        if abs(delta) > MAX_ANGLE_RAD:
            return None, y, delta
        history.append((y[R], delta, y[DELTA_C], math.atan2(y[VY], y[VX])))
        checked = (step + 1) % max(window // 10, 1) == 0  # ten times a second
        if checked and step + 1 >= int(round((SETTLE_S + AVERAGE_S) / period)):
            last = np.array(history[-window:])
            r_mean = float(last[:, 0].mean())
            drift = abs(last[-1, 1] - last[0, 1])
            if abs(r_mean - target) < 2e-3 * target and drift < 1e-4:
                point = TurnPoint(
                    speed_mps,
                    speed_mps * r_mean,
                    float(last[:, 1].mean()),
                    float(last[:, 2].mean()),
                    r_mean,
                    float(last[:, 3].mean()),
                )
                return point, y, delta
    return None, y, delta


def circular_test(
    config: Config, surface_name: str = "asphalt_dry", radius_m: float = ISO_RADIUS_M
) -> CircularTest:
    """ISO 4138 constant radius, discrete speeds, up to the limit (see the module's doc)."""
    model = turn_model(config, surface_name)
    period = config.sim.control_period_s
    v = config.vehicle
    a_lin = linear_range(config, surface_name)
    step = a_lin / LINEAR_POINTS
    points: list[TurnPoint] = []
    state: tuple[list[float], float] | None = None
    k_us = 0.0

    def attempt(a_y):
        speed = math.sqrt(a_y * radius_m)
        if state is None:
            y0 = model.initial_state(speed, 0.0, speed / radius_m)
            delta0 = v.wheelbase_m / radius_m
        else:
            y0, previous = state
            delta0 = previous + k_us * (a_y - points[-1].lateral_accel_mps2)
        return hold_circle(model, list(y0), delta0, speed, radius_m, k_us, period)

    a_y, failed = step, None
    while failed is None:
        point, y, delta = attempt(a_y)
        if point is None:
            failed = a_y
            break
        points.append(point)
        state = (y, delta)
        linear = [p for p in points if p.lateral_accel_mps2 <= a_lin * (1 + 1e-6)]
        if len(linear) >= 2:
            k_us = gradient(linear)
        a_y += step
    low = points[-1].lateral_accel_mps2 if points else 0.0
    for _ in range(BISECTIONS if points else 0):
        middle = 0.5 * (low + failed)
        point, y, delta = attempt(middle)
        if point is None:
            failed = middle
        else:
            points.append(point)
            state, low = (y, delta), middle
    linear = [p for p in points if p.lateral_accel_mps2 <= a_lin * (1 + 1e-6)]
    return CircularTest(
        surface_name,
        radius_m,
        v.wheelbase_m,
        v.steering_ratio,
        tuple(points),
        gradient(linear),
        a_lin,
    )
