"""steering_controller: the yaw-rate / course steering correction as a node.

Inputs per step k: vehicle/twist, driver/steering_angle (from the plant) of step k;
wheel_slip and brake_torque (from the slip controller) of step k - 1, so that both
controllers compute in parallel (if the slip controller goes silent, its last values
stand in).
Output per step: steering_correction.
"""
from __future__ import annotations

import sys

from ..sim.engine import NO_WHEEL_VALUES, make_controllers
from ..sim.scenario import Driver
from . import contract as c
from .controller_node import ControllerLoop
from .messages import scalar, scalar_value, twist_tuple, wheel_values
from .node_main import run_node
from .handshake import check_alone, join_run
from .node_params import declare_config

ZERO4 = NO_WHEEL_VALUES

#: wall time to wait for the plant's offer of a run [s]
STARTUP_TIMEOUT_S = 60.0


def build(node) -> ControllerLoop:
    declared = declare_config(node, {"steering_controller.input_timeout_s": (
        0.5, "wall time to wait for the slip controller's inputs before carrying on without them [s]")})
    check_alone(node, (c.STEERING_CORRECTION.name,))
    membership = join_run(node, declared.values, declared.defaults, STARTUP_TIMEOUT_S)
    config, scenario = membership.config, membership.scenario
    k_us = Driver.for_scenario(config, config.scenario(scenario)).understeer_gradient
    controller = make_controllers(config, scenario, membership.mode, k_us).steering

    def compute(got: dict) -> dict:
        slip = wheel_values(got[c.WHEEL_SLIP.name]) if c.WHEEL_SLIP.name in got else ZERO4
        torque = wheel_values(got[c.BRAKE_TORQUE.name]) if c.BRAKE_TORQUE.name in got else ZERO4
        correction = controller.step(twist_tuple(got[c.TWIST_TOPIC.name]), scalar_value(got[c.STEERING_ANGLE.name]),
                                     slip, torque)
        return {c.STEERING_CORRECTION.name: scalar(correction)}

    return ControllerLoop(node, membership, c.STEERING_CONTROLLER_INPUTS, (c.STEERING_CORRECTION,), compute,
                          delayed=(c.WHEEL_SLIP.name, c.BRAKE_TORQUE.name),
                          input_timeout_s=float(declared.run["steering_controller.input_timeout_s"]))


def main(argv: list[str] | None = None) -> int:
    return run_node("steering_controller", lambda node: build(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
