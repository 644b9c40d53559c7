"""slip_controller: the four wheel-slip PIDs (and the mode's pass-through) as a node.

The slip stage of the lockstep schedule (sim/schedule.py): per step it reads what the
sensors measure (wheel_speeds, imu, sensors/ground_velocity, driver/steering_angle)
and driver/brake_request, estimates the velocity, and publishes brake_torque,
wheel_slip, diagnostics/slip_target and estimate/velocity.  It never reads the
ground truth.
"""

from __future__ import annotations

import sys

from ...sim.engine import make_controllers
from ...sim.scenario import Driver
from ...sim.schedule import SLIP, slip_stepper
from ..transport.handshake import DISCOVERY_SETTLE_S, check_alone, join_run
from .controller_node import ControllerLoop
from .node_main import run_node
from .node_params import declare_config

#: wall time to wait for the plant's offer of a run [s]
STARTUP_TIMEOUT_S = 60.0


def build(node, settle_s: float = DISCOVERY_SETTLE_S) -> ControllerLoop:
    """The node's loop, joined to the plant's run (``settle_s``: see Plant)."""
    declared = declare_config(node)
    check_alone(node, SLIP.outputs, settle_s)
    run = join_run(node, declared.values, declared.defaults, STARTUP_TIMEOUT_S, settle_s)
    k_us = Driver.for_scenario(run.config, run.config.scenario(run.scenario)).understeer_gradient
    controller = make_controllers(run.config, run.scenario, run.mode, k_us).slip
    return ControllerLoop(node, run, slip_stepper(controller))


def main(argv: list[str] | None = None) -> int:
    return run_node("slip_controller", lambda node: build(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
