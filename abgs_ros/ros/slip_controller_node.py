"""slip_controller: the four wheel-slip PIDs (and the mode's pass-through) as a node.

Inputs per step: wheel_speeds, vehicle/twist, driver/brake_request.
Outputs per step: wheel_slip, brake_torque, diagnostics/slip_target.
"""
from __future__ import annotations

import sys

from ..sim.engine import make_controllers
from ..sim.scenario import Driver
from . import contract as c
from .controller_node import ControllerLoop
from .messages import array, twist_tuple, wheel_values
from .node_main import run_node
from .handshake import check_alone, join_run
from .node_params import declare_config

#: wall time to wait for the plant's offer of a run [s]
STARTUP_TIMEOUT_S = 60.0


def build(node) -> ControllerLoop:
    declared = declare_config(node)
    check_alone(node, (c.BRAKE_TORQUE.name, c.WHEEL_SLIP.name, c.SLIP_TARGET.name))
    run = join_run(node, declared.values, declared.defaults, STARTUP_TIMEOUT_S)
    config, scenario = run.config, run.scenario
    k_us = Driver.for_scenario(config, config.scenario(scenario)).understeer_gradient
    controller = make_controllers(config, scenario, run.mode, k_us).slip

    def compute(got: dict) -> dict:
        slip, torque = controller.step(wheel_values(got[c.WHEEL_SPEEDS.name]), twist_tuple(got[c.TWIST_TOPIC.name]),
                                       wheel_values(got[c.BRAKE_REQUEST.name]))
        return {c.BRAKE_TORQUE.name: array(torque), c.WHEEL_SLIP.name: array(slip),
                c.SLIP_TARGET.name: array(controller.targets)}

    # brake_torque first: it is what the plant waits for
    return ControllerLoop(node, run, c.SLIP_CONTROLLER_INPUTS, (c.BRAKE_TORQUE, c.WHEEL_SLIP, c.SLIP_TARGET), compute,
                          after_publish=controller.learn)


def main(argv: list[str] | None = None) -> int:
    return run_node("slip_controller", lambda node: build(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
