"""The 3D view on the ROS graph: node ``viewer`` in the run's namespace publishes
``markers`` (visualization_msgs/MarkerArray) for RViz, Foxglove or ``ros2 topic echo``.

The arrays are made where the bag is written (io/run_tee.py, io/markers.py): in the
recorder's process, or in the bag writer's helper process when the recorder shares
the lockstep's thread (the composed layout).  So the node has an rclpy context of its
own, and works the same in either process.  It is a side door, never in the lockstep:

* it starts on a thread of its own (a DDS participant takes a few tenths of a second
  to come up), and the run never waits for it: arrays made before it is up are in
  the bag and the live view only;
* it publishes only while something subscribes: an array with two full paths is
  about 200 kB, twenty times a simulated second;
* a node that cannot start says so in one line on stderr; the run goes on (the bag
  has the markers still).
"""

from __future__ import annotations

import sys
import threading

NODE_NAME = "viewer"
TOPIC_NAME = "markers"
#: arrays a slow subscriber may be behind before the oldest is dropped
QOS_DEPTH = 5
#: wall time close() waits for a node still starting [s]
START_TIMEOUT_S = 10.0


class MarkerPublisher:
    """``publish(bytes)`` of MarkerArray CDR on ``<namespace>/markers``; ``close()``."""

    def __init__(self, namespace: str):
        self.namespace = namespace
        self.error: str | None = None
        self._context = None
        self._node = None
        self._publisher = None
        self._up = threading.Event()
        self._thread = threading.Thread(target=self._start, name="abgs-viewer", daemon=True)
        self._thread.start()
        _made.append(self)

    def _start(self) -> None:
        try:
            import rclpy
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rclpy.signals import SignalHandlerOptions
            from visualization_msgs.msg import MarkerArray

            from ..transport.env import ensure_localhost_discovery, ensure_transport_defaults

            ensure_localhost_discovery()
            ensure_transport_defaults()
            context = rclpy.Context()
            # signals are the recorder's (or ignored, in the bag writer's helper)
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
            self._context = context
            self._node = rclpy.create_node(
                NODE_NAME,
                namespace=self.namespace,
                context=context,
                start_parameter_services=False,
                # the host's remaps (``-r __node:=name``) are the host node's: renamed
                # too, this node was the host's twin
                use_global_arguments=False,
            )
            qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
            self._publisher = self._node.create_publisher(MarkerArray, TOPIC_NAME, qos)
        except Exception as exc:  # noqa: BLE001 - a side door: said, and the run goes on
            self.error = f"{type(exc).__name__}: {exc}"
            print(
                f"abgs: warning: the markers are not on the ROS graph ({self.error}); "
                "the bag and the live view have them",
                file=sys.stderr,
                flush=True,
            )
        finally:
            self._up.set()

    def publish(self, data: bytes) -> None:
        """Publish one array if the node is up and something subscribes."""
        publisher = self._publisher
        if publisher is None or not self._up.is_set():
            return
        if publisher.get_subscription_count() > 0:
            publisher.publish(data)

    def close(self) -> None:
        """Stop publishing.  The node itself is destroyed by :func:`close_all` at the
        process's end, where the teardown runs under a deadline (a DDS teardown can
        deadlock: abgs_ros/exit_deadline.py), after the run's outputs are complete."""
        self._publisher = None

    def destroy(self) -> None:
        """Destroy the node and its context (after a start still under way)."""
        self._up.wait(START_TIMEOUT_S)
        if not self._up.is_set():
            return  # a start that hangs: the daemon thread dies with the process
        node, context = self._node, self._context
        self._publisher = self._node = self._context = None
        try:
            if node is not None:
                node.destroy_node()
        finally:
            if context is not None and context.ok():
                context.try_shutdown()


_made: list[MarkerPublisher] = []


def close_all() -> None:
    """Destroy every MarkerPublisher this process made (its teardown, under a deadline)."""
    while _made:
        _made.pop().destroy()
