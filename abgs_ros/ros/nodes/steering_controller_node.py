"""steering_controller: the yaw-rate / course steering correction as a node.

The steering stage of the lockstep schedule (sim/schedule.py): per step k it reads
imu, sensors/ground_velocity and driver/steering_angle of step k and the slip
controller's estimate/velocity, wheel_slip and brake_torque of step k - 1 (so both
controllers compute in parallel; if the slip controller goes silent, its last values
stand in), and publishes steering_correction.  It never reads the ground truth.
"""

from __future__ import annotations

import sys

from ...sim.engine import make_controllers
from ...sim.scenario import Driver
from ...sim.schedule import STEERING, steering_stepper
from ..transport.handshake import DISCOVERY_SETTLE_S, check_alone, join_run
from .controller_node import ControllerLoop
from .node_main import run_node
from .node_params import declare_config

#: wall time to wait for the plant's offer of a run [s]
STARTUP_TIMEOUT_S = 60.0
EXTRA_PARAMETERS = {
    "steering_controller.input_timeout_s": (
        0.5,
        "wall time to wait for the slip controller's inputs before carrying on without them [s]",
    )
}


def build(node, settle_s: float = DISCOVERY_SETTLE_S) -> ControllerLoop:
    """The node's loop, joined to the plant's run (``settle_s``: see Plant)."""
    declared = declare_config(node, EXTRA_PARAMETERS)
    check_alone(node, STEERING.outputs, settle_s)
    run = join_run(node, declared.values, declared.defaults, STARTUP_TIMEOUT_S, settle_s)
    k_us = Driver.for_scenario(run.config, run.config.scenario(run.scenario)).understeer_gradient
    controller = make_controllers(run.config, run.scenario, run.mode, k_us).steering
    return ControllerLoop(
        node,
        run,
        steering_stepper(controller),
        input_timeout_s=float(declared.run["steering_controller.input_timeout_s"]),
    )


def main(argv: list[str] | None = None) -> int:
    return run_node("steering_controller", lambda node: build(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
