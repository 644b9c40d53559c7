"""The composed layout's transport floor: what the topic contract alone costs a step.

One process, one rclpy context, four nodes named as the graph's, the contract's
per-step topics (ros/transport/contract.py) with their QoS and message sizes: each
step publishes every per-step topic once as serialized bytes, each reader the
schedule names (sim/schedule.py) takes its message at once, and the recorder takes
everything every :data:`~abgs_ros.ros.nodes.graph_node.STEPS_PER_BATCH` steps, as the
composed graph does.  No physics, no control, no bag: the median wall time of such a
step is a lower bound on the composed step's transport, whatever the Python around
it.  Added to the in-process engine's step (the physics and control), it bounds the
composed layout's real-time factor from above (``abgs bench`` reports both, from the
same run as the layouts themselves).
"""

from __future__ import annotations

import statistics
import time

from ..transport import contract as c
from ..transport.rclpy_adapter import raw_publisher, take

#: Float64MultiArray lengths of the per-step array topics (4 per wheel otherwise)
ARRAY_LENGTHS = {c.ESTIMATE.name: 3, c.PLANT_DIAGNOSTICS.name: c.PLANT_DIAGNOSTICS_SIZE}


def _payload(topic: c.Topic) -> bytes:
    """A serialized message of ``topic``'s type and the size the graph publishes."""
    from rclpy.serialization import serialize_message

    msg = c.message_class(topic.type_name)()
    if topic.type_name == c.ARRAY:
        msg.data = [0.5] * ARRAY_LENGTHS.get(topic.name, 4)
    if hasattr(msg, "header"):
        msg.header.frame_id = "odom"
    return serialize_message(msg)


def measure_floor(steps: int = 3000, warmup: int = 300, domain_id: int | None = None) -> dict:
    """Median and p90 wall time per step [us] of the contract's transport alone."""
    from ...sim import schedule as sched
    from ..nodes.graph_node import STEPS_PER_BATCH
    from .bench_pingpong import _close, _init_context, _node

    context = _init_context(domain_id)
    nodes = {
        name: _node(name, context)
        for name in ("plant", "slip_controller", "steering_controller", "recorder")
    }
    try:
        qos = c.lockstep_qos()
        publish, recorder = [], []
        readers: dict[str, list] = {}  # topic -> its consumers' (handle, class)
        for topic in c.STEP_TOPICS:
            cls = c.message_class(topic.type_name)
            pub = nodes[topic.publisher].create_publisher(cls, topic.name, qos)
            publish.append((raw_publisher(pub), _payload(topic), topic.name))
            sub = nodes["recorder"].create_subscription(cls, topic.name, _noop, qos, raw=True)
            recorder.append((sub.handle, cls))
        # each consumer's readers, in the order its stage takes them
        for stage in sched.STAGES:
            for i in stage.inputs:
                topic = c.BY_NAME[i.topic]
                cls = c.message_class(topic.type_name)
                sub = nodes[stage.node].create_subscription(cls, topic.name, _noop, qos, raw=True)
                readers.setdefault(topic.name, []).append((sub.handle, cls))
        _wait_matched(nodes)
        times = []
        for k in range(warmup + steps):
            start = time.perf_counter()
            for send, data, name in publish:
                send(data)
                for handle, cls in readers.get(name, ()):
                    if take(handle, cls, True) is None:
                        raise RuntimeError(f"transport floor: {name} not delivered in publish()")
            if k % STEPS_PER_BATCH == STEPS_PER_BATCH - 1:
                for handle, cls in recorder:
                    while take(handle, cls, True) is not None:
                        pass
            if k >= warmup:
                times.append(time.perf_counter() - start)
        times.sort()
        return {
            "step_us": 1e6 * statistics.median(times),
            "p90_us": 1e6 * times[int(0.9 * (len(times) - 1))],
            "publishes_per_step": len(publish),
            "takes_per_step": sum(map(len, readers.values())) + len(recorder),
            "steps": steps,
        }
    finally:
        for node in nodes.values():
            node.destroy_node()
        _close(None, None, context)


def _noop(_msg) -> None:
    pass


def _wait_matched(nodes, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    subs = [s for node in nodes.values() for s in node.subscriptions]
    while any(s.get_publisher_count() < 1 for s in subs):
        if time.monotonic() > deadline:
            raise RuntimeError("transport floor: the nodes' readers never matched")
        time.sleep(0.01)
