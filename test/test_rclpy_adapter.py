"""The rclpy internals behind ros/transport/rclpy_adapter.py: a real wait set and take
between two nodes of one context, and the rclpy version they were checked against."""

import importlib.metadata
import time

import pytest


def test_rclpy_is_a_tested_version():
    from abgs_ros.ros.transport.rclpy_adapter import TESTED_RCLPY_VERSIONS

    version = importlib.metadata.version("ros-rclpy")
    major_minor = ".".join(version.split(".")[:2])
    assert major_minor in TESTED_RCLPY_VERSIONS, (
        f"rclpy moved to {version}: re-check the internals in "
        "abgs_ros/ros/transport/rclpy_adapter.py, then add it to TESTED_RCLPY_VERSIONS"
    )


@pytest.mark.usefixtures("ros_domain")
def test_wait_set_and_take_deliver_raw_bytes_in_order():
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from abgs_ros.ros.transport import cdr, rclpy_adapter

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("adapter_probe", context=context)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(Float64, "probe", qos)
        sub = node.create_subscription(Float64, "probe", lambda _m: None, qos, raw=True)
        waits = rclpy_adapter.WaitSet([sub], context)
        assert rclpy_adapter.take(sub.handle, Float64, True) is None
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        for k in range(5):
            pub.publish(cdr.encode_float64(float(k)))
        got = []
        while len(got) < 5 and time.monotonic() < deadline:
            waits.wait([sub.handle], 0.5)
            while (data := rclpy_adapter.take(sub.handle, Float64, True)) is not None:
                got.append(cdr.decode_float64(data))
        assert got == [0.0, 1.0, 2.0, 3.0, 4.0]
        started = time.monotonic()
        waits.wait([sub.handle], 0.2)  # nothing pending: returns after the timeout
        assert 0.15 < time.monotonic() - started < 2.0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_parameter_overrides_lists_what_no_node_declared():
    """What node_params.check_no_unknown reads: a ``-p`` the node never declares."""
    import rclpy

    from abgs_ros.ros.transport import rclpy_adapter

    context = rclpy.Context()
    rclpy.init(args=["probe", "--ros-args", "-p", "vehicle.mas_kg:=1.0"], context=context)
    try:
        node = rclpy.create_node("overrides_probe", context=context)
        assert "vehicle.mas_kg" in rclpy_adapter.parameter_overrides(node)
        assert not node.has_parameter("vehicle.mas_kg")
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_one_context_delivers_every_contract_topic_during_publish(ros_domain):
    """What the composed layout stands on, and what ``abgs bench``'s transport floor
    measures: in one context every reader of each per-step topic holds its message as
    soon as ``publish()`` returns (measure_floor fails if one does not)."""
    from abgs_ros.ros.tools.bench_floor import measure_floor
    from abgs_ros.ros.transport import contract
    from abgs_ros.sim import schedule

    floor = measure_floor(steps=200, warmup=20)
    assert floor["publishes_per_step"] == len(contract.STEP_TOPICS)
    readers = sum(len(stage.inputs) for stage in schedule.STAGES)
    assert floor["takes_per_step"] == readers + len(contract.STEP_TOPICS)
    assert 0 < floor["step_us"] <= floor["p90_us"]
