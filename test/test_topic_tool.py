"""``abgs topic list|echo`` against a publisher process, and the message text.

The publisher is a tiny script run with this interpreter; ``topic_tool`` runs
as ``python -m abgs_ros.ros.tools.topic_tool`` (what ``abgs topic`` forwards to).
Every process is started through the ``spawn`` fixture, which kills its
process group at teardown, also when an assertion fails.
"""

import signal
import time

import pytest
from conftest import python_cmd

rclpy = pytest.importorskip("rclpy")

from abgs_ros.ros.tools import msgfmt  # noqa: E402
from abgs_ros.ros.transport import env as ros_env  # noqa: E402

WHEELS = "/abgs_test/wheel_speeds"
FAST = "/abgs_test/best_effort"

# Publishes the same wheel array (reliable) and a Float64 (best effort) at 20 Hz.
PUBLISHER = f"""
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
rclpy.init()
node = rclpy.create_node('abgs_test_publisher')
wheels = node.create_publisher(Float64MultiArray, {WHEELS!r},
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
fast = node.create_publisher(Float64, {FAST!r},
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
msg = Float64MultiArray()
msg.layout.dim = [MultiArrayDimension(label='wheel', size=4, stride=4)]
msg.data = [10.5, 10.25, -0.0, 3e-05]
def tick():
    wheels.publish(msg)
    fast.publish(Float64(data=2.5))
node.create_timer(0.05, tick)
print('publishing', flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""

WHEELS_TEXT = """\
layout:
  dim:
  - label: wheel
    size: 4
    stride: 4
  data_offset: 0
data:
- 10.5
- 10.25
- -0.0
- 3.0e-05
---
"""

RUN_TIMEOUT_S = 40


def topic_cmd(*args):
    return python_cmd("-m", "abgs_ros.ros.tools.topic_tool", *args)


def finish(proc, timeout=RUN_TIMEOUT_S):
    """Wait for a process; on timeout the spawn fixture kills it."""
    try:
        proc.wait(timeout)
    except Exception:
        pytest.fail(f"{proc.args} did not finish in {timeout} s; stderr:\n{proc.err()}")
    return proc.returncode, proc.out(), proc.err()


@pytest.fixture
def publisher(spawn, ros_domain):
    proc = spawn(python_cmd("-c", PUBLISHER), env=ros_domain)
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while "publishing" not in proc.out():
        assert proc.poll() is None, f"publisher died: {proc.err()}"
        assert time.monotonic() < deadline, "publisher did not start"
        time.sleep(0.05)
    return proc


# ---------------------------------------------------------------- processes
def test_echo_once_prints_ros2_echo_text(spawn, ros_domain, publisher):
    rc, out, err = finish(
        spawn(topic_cmd("echo", WHEELS, "--once", "--timeout", "20"), env=ros_domain)
    )
    assert rc == 0, err
    assert out == WHEELS_TEXT


def test_echo_relative_name_and_count(spawn, ros_domain, publisher):
    rc, out, err = finish(
        spawn(
            topic_cmd("echo", WHEELS.lstrip("/"), "--count", "3", "--timeout", "20"), env=ros_domain
        )
    )
    assert rc == 0, err
    assert out == WHEELS_TEXT * 3


def test_echo_matches_a_best_effort_publisher(spawn, ros_domain, publisher):
    # a RELIABLE reader would not match this writer: the QoS is chosen from it
    rc, out, err = finish(
        spawn(topic_cmd("echo", FAST, "--count", "2", "--timeout", "20"), env=ros_domain)
    )
    assert rc == 0, err
    assert out == "data: 2.5\n---\n" * 2


def test_list_shows_topics_and_types(spawn, ros_domain, publisher):
    def listing(*args: str) -> list[str]:
        """Asked again until discovery has found the publisher (a new participant on a
        loaded two-core machine may take a few seconds to hear it)."""
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while True:
            rc, out, err = finish(
                spawn(topic_cmd("list", *args, "--spin-time", "1.5"), env=ros_domain)
            )
            assert rc == 0, err
            lines = out.splitlines()
            if any(line.split(" ")[0] == WHEELS for line in lines):
                return lines
            if time.monotonic() > deadline:
                raise AssertionError(f"{WHEELS} not listed: {lines}")

    lines = listing("-t")
    assert f"{WHEELS} [std_msgs/msg/Float64MultiArray]" in lines
    assert f"{FAST} [std_msgs/msg/Float64]" in lines
    lines = listing()
    assert WHEELS in lines
    assert all(not line.endswith("]") for line in lines)  # no types without -t


def test_echo_unknown_topic_exits_2_with_one_line(spawn, ros_domain):
    rc, out, err = finish(
        spawn(topic_cmd("echo", "/abgs_test/nothing", "--timeout", "1"), env=ros_domain)
    )
    assert rc == 2
    assert out == ""
    # ours is one line; Fast DDS may log its own shared-memory transport errors (a port
    # segment a killed process of an earlier test left behind) before it falls back to UDP
    ours = [line for line in err.strip().splitlines() if "RTPS_TRANSPORT_SHM" not in line]
    assert len(ours) == 1, err
    assert "/abgs_test/nothing" in ours[0]


@pytest.mark.parametrize("name", ["", "bad name!!"])
def test_echo_of_a_name_ros_refuses_is_bad_input(spawn, ros_domain, name):
    rc, out, err = finish(spawn(topic_cmd("echo", name, "--timeout", "1"), env=ros_domain))
    assert rc == 2 and out == ""
    ours = [line for line in err.strip().splitlines() if "RTPS_TRANSPORT_SHM" not in line]
    assert len(ours) == 1 and "invalid topic name" in ours[0], err
    assert ".c:" not in ours[0], err  # no rcl source location


def test_echo_ctrl_c_exits_0(spawn, ros_domain, publisher):
    proc = spawn(topic_cmd("echo", WHEELS), env=ros_domain)
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while "---" not in proc.out():
        assert proc.poll() is None, proc.err()
        assert time.monotonic() < deadline, "no message echoed"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    rc, out, err = finish(proc, 20)
    assert rc == 0, err
    assert "Traceback" not in err
    assert out.startswith(WHEELS_TEXT)


# ------------------------------------------------------------ no processes
def test_format_matches_ros2_topic_echo():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="wheel", size=4, stride=4)]
    msg.data = [10.5, 10.25, -0.0, 3e-05]
    assert msgfmt.format_message(msg) == WHEELS_TEXT


def test_format_nested_stamped_message_and_strings():
    from geometry_msgs.msg import TwistStamped

    msg = TwistStamped()
    msg.header.stamp.sec = 3
    msg.header.stamp.nanosec = 500
    msg.header.frame_id = "base_link"
    msg.twist.linear.x = 27.5
    msg.twist.angular.z = float("nan")
    assert msgfmt.message_to_yaml(msg) == (
        "header:\n"
        "  stamp:\n"
        "    sec: 3\n"
        "    nanosec: 500\n"
        "  frame_id: base_link\n"
        "twist:\n"
        "  linear:\n"
        "    x: 27.5\n"
        "    y: 0.0\n"
        "    z: 0.0\n"
        "  angular:\n"
        "    x: 0.0\n"
        "    y: 0.0\n"
        "    z: .nan\n"
    )
    from std_msgs.msg import String

    assert msgfmt.message_to_yaml(String(data="")) == "data: ''\n"
    assert msgfmt.message_to_yaml(String(data="a: b")) == "data: 'a: b'\n"


def test_format_truncates_like_echo():
    from std_msgs.msg import Float64MultiArray, String

    long = msgfmt.message_to_yaml(Float64MultiArray(data=[1.0] * 200))
    assert long.count("- 1.0") == 128 and long.endswith("- '...'\n")
    full = msgfmt.message_to_yaml(Float64MultiArray(data=[1.0] * 200), truncate_length=None)
    assert full.count("- 1.0") == 200
    assert msgfmt.message_to_yaml(String(data="x" * 130)) == "data: " + "x" * 128 + "...\n"


def test_fixed_arrays_and_message_to_dict():
    from geometry_msgs.msg import PoseWithCovariance
    from rosgraph_msgs.msg import Clock

    text = msgfmt.message_to_yaml(PoseWithCovariance())
    assert text.endswith("covariance:\n" + "- 0.0\n" * 36)
    clock = Clock()
    clock.clock.sec = 7
    assert msgfmt.message_to_dict(clock) == {"clock": {"sec": 7, "nanosec": 0}}
    d = msgfmt.message_to_dict(PoseWithCovariance())
    assert d["pose"]["orientation"]["w"] == 1.0
    assert type(d["covariance"][0]) is float and len(d["covariance"]) == 36
    assert msgfmt.format_messages([clock, clock]).count("---\n") == 2


def test_get_message_class():
    from std_msgs.msg import Float64

    assert msgfmt.get_message_class("std_msgs/msg/Float64") is Float64
    assert msgfmt.get_message_class("std_msgs/Float64") is Float64
    with pytest.raises(ValueError):
        msgfmt.get_message_class("Float64")
    with pytest.raises(ImportError):
        msgfmt.get_message_class("std_msgs/msg/NoSuchType")
    with pytest.raises(ImportError):
        msgfmt.get_message_class("no_such_pkg/msg/X")


def test_choose_qos_follows_publishers():
    from types import SimpleNamespace as NS

    from rclpy.qos import DurabilityPolicy as D
    from rclpy.qos import ReliabilityPolicy as R

    from abgs_ros.ros.tools.topic_tool import choose_qos

    def pub(rel, dur=D.VOLATILE):
        return NS(qos_profile=NS(reliability=rel, durability=dur))

    assert choose_qos([pub(R.RELIABLE)]).reliability == R.RELIABLE
    assert choose_qos([pub(R.RELIABLE), pub(R.BEST_EFFORT)]).reliability == R.BEST_EFFORT
    assert choose_qos([pub(R.RELIABLE, D.TRANSIENT_LOCAL)]).durability == D.TRANSIENT_LOCAL
    assert (
        choose_qos([pub(R.RELIABLE, D.TRANSIENT_LOCAL), pub(R.RELIABLE)]).durability == D.VOLATILE
    )
    assert choose_qos([pub(R.BEST_EFFORT)], "reliable").reliability == R.RELIABLE


def test_localhost_discovery_respects_the_users_choice():
    environ = {}
    assert ros_env.ensure_localhost_discovery(environ) is True
    assert environ == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    for name, value in (
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        ("ROS_LOCALHOST_ONLY", "0"),
        ("ROS_STATIC_PEERS", "192.0.2.1"),
    ):
        environ = {name: value}
        assert ros_env.ensure_localhost_discovery(environ) is False
        assert environ == {name: value}


def test_node_environment(monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    env = ros_env.node_environment(17)
    assert env["ROS_DOMAIN_ID"] == "17"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["PYTHONUNBUFFERED"] == "1"
    import os

    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ  # a copy
    with pytest.raises(ValueError):
        ros_env.node_environment(233)


def test_transport_defaults_respect_the_users_profile(tmp_path, monkeypatch):
    """The nodes' Fast DDS profile is set where the user named none, and is a valid
    XML profile whose default writer sends a heartbeat every 20 ms."""
    import xml.etree.ElementTree as ET

    monkeypatch.chdir(tmp_path)  # no DEFAULT_FASTDDS_PROFILES.xml here
    environ = {}
    ros_env.ensure_transport_defaults(environ)
    assert environ["FASTDDS_DEFAULT_PROFILES_FILE"] == str(ros_env.FASTDDS_PROFILE)
    assert environ["RMW_FASTRTPS_PUBLICATION_MODE"] == "SYNCHRONOUS"
    ns = {"d": "http://www.eprosima.com"}
    writer = ET.parse(ros_env.FASTDDS_PROFILE).getroot().find("d:profiles/d:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("d:times/d:heartbeat_period", ns)
    seconds = int(period.find("d:sec", ns).text) + int(period.find("d:nanosec", ns).text) * 1e-9
    assert seconds == pytest.approx(0.02)
    for name in ros_env.PROFILE_VARIABLES:
        environ = {name: "/theirs.xml"}
        ros_env.ensure_transport_defaults(environ)
        assert environ[name] == "/theirs.xml" and len(environ) == 2
    (tmp_path / "DEFAULT_FASTDDS_PROFILES.xml").write_text("<dds/>")
    environ = {}
    ros_env.ensure_transport_defaults(environ)
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in environ
