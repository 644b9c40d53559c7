"""How well the speed estimator (abgs_ros/control/speed_estimator.py) tracks the true
longitudinal speed, per scenario: RMS and largest error while ABS may be active (from
the brake onset on) and v_x > 5 m/s, in m/s and in % of the speed, and the body
sideslip's error.

  open loop (default): each scenario runs in the in-process engine with ideal sensing
  (the controllers see the truth); its true values then go through the realistic
  SensorSuite and the SpeedEstimator, step by step.
  --closed: the engine runs with the configured sensing, so the controllers act on
  the estimate, and the estimate the run recorded (vx_est_mps) is scored.

  .venv/bin/python scripts/estimator_check.py [--closed] [--seeds 1,2,3]
      [--scenarios a,b] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from abgs_ros.control.speed_estimator import SpeedEstimator
from abgs_ros.model.params import load_config, parse_override
from abgs_ros.model.sensors import SensorSuite
from abgs_ros.sim.engine import run_inprocess

#: the issue's scenarios, each in the mode where its car stays on course
CASES = {
    "straight_dry": "abs",
    "straight_wet": "abs",
    "straight_dry_mu08": "abs",
    "straight_wet_mu04": "abs",
    "mu_jump": "abs",
    "split_mu": "integrated",
    "brake_in_turn_dry": "integrated",
}
WHEELS = ("fl", "fr", "rl", "rr")
MIN_SPEED_MPS = 5.0


def open_loop(config, columns) -> tuple[np.ndarray, np.ndarray]:
    """(v_x, v_y) estimated from the run's true values through the sensors."""
    suite, estimator = SensorSuite(config), SpeedEstimator(config)
    time_s = columns["time_s"].tolist()
    omega = np.stack([columns[f"omega_rps_{w}"] for w in WHEELS], axis=1).tolist()
    request = np.stack([columns[f"request_nm_{w}"] for w in WHEELS], axis=1).tolist()
    names = ("ax_mps2", "ay_mps2", "yaw_rate_rps", "vx_mps", "vy_mps", "steer_driver_rad")
    ax, ay, r, vx, vy, steer = (columns[n].tolist() for n in names)
    estimate = np.zeros((len(time_s), 2))
    for k, t in enumerate(time_s):
        m = suite.measure(t, omega[k], (ax[k], ay[k]), r[k], (vx[k], vy[k]), steer[k])
        v = estimator.step(
            m.wheel_speeds, m.accel, m.yaw_rate, m.steering_angle, m.ground_velocity, request[k]
        )
        estimate[k] = v[0], v[1]
    return estimate[:, 0], estimate[:, 1]


def score(config, name: str, columns, vx_hat, vy_hat) -> dict:
    """Errors from the brake onset on, where v_x > 5 m/s."""
    vx, vy = columns["vx_mps"], columns["vy_mps"]
    onset = config.scenario(name).brake_onset_s
    mask = (columns["time_s"] >= onset) & (vx > MIN_SPEED_MPS)
    error = (vx_hat - vx)[mask]
    relative = error / vx[mask]
    beta = np.degrees(np.arctan2(vy_hat, vx_hat) - np.arctan2(vy, vx))[mask]
    return {
        "rms_mps": math.sqrt(float(np.mean(error**2))),
        "max_mps": float(np.max(np.abs(error))),
        "rms_pct": 100.0 * math.sqrt(float(np.mean(relative**2))),
        "max_pct": 100.0 * float(np.max(np.abs(relative))),
        "beta_rms_deg": math.sqrt(float(np.mean(beta**2))),
        "beta_max_deg": float(np.max(np.abs(beta))),
    }


def check(name: str, mode: str, overrides: dict, closed: bool) -> dict:
    if closed:
        config = load_config(overrides=overrides)
        columns = run_inprocess(config, name, mode).series.arrays()
        return score(config, name, columns, columns["vx_est_mps"], columns["vy_est_mps"])
    ideal = load_config(overrides={**overrides, "sensing.model": "ideal"})
    columns = run_inprocess(ideal, name, mode).series.arrays()
    config = load_config(overrides={**overrides, "sensing.model": "realistic"})
    return score(config, name, columns, *open_loop(config, columns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--closed", action="store_true", help="score the closed-loop runs")
    parser.add_argument("--seeds", default="1", help="sensing.seed values, comma-separated")
    parser.add_argument("--scenarios", default=",".join(CASES))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    overrides = dict(parse_override(item) for item in args.set)
    print(
        f"{'scenario':18} {'mode':10} {'seed':>4}  {'rms m/s':>8} {'max m/s':>8} "
        f"{'rms %':>6} {'max %':>6}  {'beta rms':>8} {'max deg':>7}"
    )
    for name in args.scenarios.split(","):
        mode = CASES.get(name, "abs")
        for seed in (int(s) for s in args.seeds.split(",")):
            x = check(name, mode, {**overrides, "sensing.seed": seed}, args.closed)
            print(
                f"{name:18} {mode:10} {seed:4d}  {x['rms_mps']:8.4f} {x['max_mps']:8.4f} "
                f"{x['rms_pct']:6.3f} {x['max_pct']:6.3f}  "
                f"{x['beta_rms_deg']:8.3f} {x['beta_max_deg']:7.3f}"
            )


if __name__ == "__main__":
    main()
