"""A composed graph (``graph`` executable) whose slip controller hangs at one step.

``python test/stalling_graph.py STEP --ros-args ...``: the slip controller's stage
sleeps for a minute when it is asked for step STEP, as a controller stuck in a loop
or a blocking call would; everything else is the product as shipped.  Used by
test_composed.py: the plant must replace the controller by its fallback after
``plant.fallback_timeout_s`` and finish the run.
"""

import sys
import time

from abgs_ros.ros.nodes import graph_node, slip_controller_node
from abgs_ros.sim.schedule import Stepper

STALL_STEP = int(sys.argv.pop(1))
shipped = slip_controller_node.slip_stepper


def stalling_stepper(controller):
    stepper = shipped(controller)
    calls = [0]

    def step(values):
        calls[0] += 1
        if calls[0] == STALL_STEP + 1:
            time.sleep(60.0)
        return stepper.step(values)

    return Stepper(stepper.stage, step, stepper.after_publish)


slip_controller_node.slip_stepper = stalling_stepper
sys.exit(graph_node.main())
