"""How short a split-mu stop can be while the car keeps its line: a quasi-static optimum
of the plant's own tyre and load equations (scipy SLSQP), the reference for
``split_mu`` / ``integrated``.

The oracle (docs/model.md section 8.3) puts each side at its own friction limit and ignores
that the yaw moment of the unequal braking forces must be held.  Holding it takes a
lateral force couple between the dry front and rear tyres (front steered towards the
ice, the body at a sideslip angle), and on the friction circle that lateral force costs
braking force.  At each speed v the best steady state is found over the four wheel
slips, the front steer angle, the body sideslip beta and the load transfer:

    maximise the deceleration along the path, -(a_x cos beta + a_y sin beta)
    subject to  yaw moment = 0,  a_x sin beta = a_y cos beta (the path stays straight),
                the load transfer computed from the a_x, a_y it produces,
                brake torque <= T_b, |delta| <= steering.max_correction_rad

with every force from ``VehicleModel.derivative``.  d = integral v / a(v) dv with full
braking from the first instant (no request ramp, no transient to build the sideslip):
a lower bound on any controller's stop that keeps the heading.
"""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from abgs_ros.model.params import load_config
from abgs_ros.model.vehicle import AX_F, AY_F, OMEGA, STATE_SIZE, VX, VY, R, Road, VehicleModel, X
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics

SPEEDS_MPS = (25.0, 20.0, 15.0, 10.0, 5.0, 1.0)
MAX_SIDESLIP_RAD = math.radians(10.0)


def _state(model, speed, z):
    """Steady state at ``speed``: z = (s_x FL, FR, RL, RR, steer, sideslip, a_x, a_y);
    yaw rate 0."""
    sx, delta, beta = z[:4], z[4], z[5]
    y = [0.0] * STATE_SIZE
    y[X] = 100.0  # on the split surface
    y[VX], y[VY] = speed * math.cos(beta), speed * math.sin(beta)
    y[AX_F], y[AY_F] = z[6], z[7]
    for i in range(4):
        d = delta if i < 2 else 0.0
        vwx = y[VX] * math.cos(d) + y[VY] * math.sin(d)
        vwy = y[VY] * math.cos(d) - y[VX] * math.sin(d)
        y[OMEGA + i] = (vwx - sx[i] * max(math.hypot(vwx, vwy), model.v_eps)) / model.rw
    # steady: the tyres' transient slips at these slips (relaxation has no steady effect),
    # the wheels standing at delta (no compliance steer state)
    return model.steady_slip_state(y, delta)


def best_deceleration(model, config, speed, z0):
    """The yaw-balanced optimum at one speed: (deceleration along the path, z)."""
    t_max, izz = config.actuator.max_torque_nm, config.vehicle.yaw_inertia_kgm2

    def evaluate(z):
        forces = []
        dy = model.derivative(_state(model, speed, z), [0.0] * 4, z[4], forces)
        return dy, forces

    def decel(z):
        _, forces = evaluate(z)
        ax, ay = forces[4]
        return -(ax * math.cos(z[5]) + ay * math.sin(z[5]))

    def equalities(z):
        dy, forces = evaluate(z)
        ax, ay = forces[4]
        return [dy[R] * izz / 1e3, z[6] - ax, z[7] - ay, -ax * math.sin(z[5]) + ay * math.cos(z[5])]

    def inequalities(z):
        _, forces = evaluate(z)
        return [(t_max + fxw * model.rw) / 1e3 for fxw, _ in forces[:4]]

    steer = config.steering.max_correction_rad
    bounds = [(0.0, 1.0)] * 4 + [
        (-steer, steer),
        (-MAX_SIDESLIP_RAD, MAX_SIDESLIP_RAD),
        (-15.0, 5.0),
        (-5.0, 5.0),
    ]
    result = minimize(
        lambda z: -decel(z),
        z0,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "eq", "fun": equalities}, {"type": "ineq", "fun": inequalities}],
        options={"maxiter": 500, "ftol": 1e-12},
    )
    assert result.success, result.message
    assert max(abs(e) for e in equalities(result.x)) < 1e-6 and min(inequalities(result.x)) > -1e-6
    return decel(result.x), result.x


def yaw_balanced_stop(config):
    """The lower bound: {"distance_m", "decel_mps2": {speed: deceleration}}."""
    model = VehicleModel(config, Road.for_scenario(config, config.scenario("split_mu")))
    # start near the optimum (front towards the ice, nose towards the dry side), then continue
    z = np.array([0.14, 0.10, 0.11, 0.10, -0.13, -0.08, -3.5, 0.3])
    decels = []
    for v in SPEEDS_MPS:
        a, z = best_deceleration(model, config, v, z)
        decels.append(a)
    speeds = np.array((0.0,) + SPEEDS_MPS[::-1])
    a = np.array([decels[-1]] + decels[::-1])  # a(0) held from the slowest point
    grid = np.linspace(0.0, SPEEDS_MPS[0], 2001)
    distance = float(np.trapezoid(grid / np.interp(grid, speeds, a), grid))
    return {"distance_m": distance, "decel_mps2": dict(zip(SPEEDS_MPS, decels))}


@pytest.fixture(scope="module")
def limit():
    return yaw_balanced_stop(load_config())


def test_holding_the_yaw_moment_costs_braking(limit):
    """The limit lies well above the each-side-at-its-limit oracle: issue 5's "within 10 %
    of the oracle" is beyond this car (the bound alone is about 12 % over it)."""
    config = load_config()
    from abgs_ros.sim.oracle import oracle_stop

    oracle = oracle_stop(config, config.scenario("split_mu")).distance_m
    assert limit["distance_m"] > 1.10 * oracle
    # and the deceleration grows as the car slows (the Burckhardt peak rises at low speed)
    d = limit["decel_mps2"]
    assert d[1.0] > d[25.0]


def test_integrated_is_near_the_yaw_balanced_limit(limit):
    """Ours cannot beat a lower bound, and stays within 10 % of it while keeping the line."""
    config = load_config()
    result = run_inprocess(config, "split_mu", "integrated")
    m = compute_metrics(
        config, "split_mu", "integrated", "inprocess", result.series, result.wall_time_s
    )
    assert m["heading_change_deg"] <= 2.0 and m["path_deviation_m"] <= 0.3
    assert limit["distance_m"] < m["stopping_distance_m"] < 1.10 * limit["distance_m"]


if __name__ == "__main__":  # python test/test_split_mu_limit.py: the figures
    found = yaw_balanced_stop(load_config())
    print(
        f"yaw-balanced split-mu stop >= {found['distance_m']:.2f} m; deceleration "
        + ", ".join(f"{a:.3f} m/s^2 at {v:g} m/s" for v, a in found["decel_mps2"].items())
    )
