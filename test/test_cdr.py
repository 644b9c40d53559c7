"""The lockstep's CDR encoders against rosidl's own serialization, both ways."""

import math

import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from abgs_ros.ros.transport import cdr

VALUES = [1.5, -2.25e-300, math.pi, 1e300]


@pytest.mark.parametrize("label", ["wheel", "value", "", "abcdefg"])
def test_array_round_trips_through_rclpy(label):
    msg = deserialize_message(cdr.encode_array(VALUES, label), Float64MultiArray)
    assert list(msg.data) == VALUES
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [(label, 4, 4)]
    assert msg.layout.data_offset == 0


@pytest.mark.parametrize("dims", [[], [("wheel", 4, 4)], [("a", 2, 4), ("bb", 2, 2)]])
def test_array_decodes_rclpy_bytes(dims):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=lbl, size=s, stride=st) for lbl, s, st in dims]
    msg.data = VALUES
    assert cdr.decode_array(serialize_message(msg)) == VALUES


def test_float64_both_ways():
    assert deserialize_message(cdr.encode_float64(-0.125), Float64).data == -0.125
    assert cdr.decode_float64(serialize_message(Float64(data=7.75))) == 7.75


@pytest.mark.parametrize("cls, frame", [(TwistStamped, "base_link"), (AccelStamped, "b")])
def test_twist_and_accel(cls, frame):
    stamp = 3 * cdr.NS + 141
    msg = deserialize_message(cdr.encode_twist(stamp, frame, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)), cls)
    body = msg.twist if cls is TwistStamped else msg.accel
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 141, frame)
    assert (
        body.linear.x,
        body.linear.y,
        body.linear.z,
        body.angular.x,
        body.angular.y,
        body.angular.z,
    ) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert cdr.decode_stamped(serialize_message(msg), 6) == (stamp, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])


def test_pose_and_clock():
    msg = deserialize_message(
        cdr.encode_pose(12, "odom", (1.0, 2.0, 0.0), (0.0, 0.0, 0.5, 0.75)), PoseStamped
    )
    p, q = msg.pose.position, msg.pose.orientation
    assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w, msg.header.frame_id) == (
        1.0,
        2.0,
        0.0,
        0.0,
        0.0,
        0.5,
        0.75,
        "odom",
    )
    clock = deserialize_message(cdr.encode_clock(5 * cdr.NS + 7), Clock).clock
    assert (clock.sec, clock.nanosec) == (5, 7)


def test_imu_both_ways():
    """Our Imu bytes are rclpy's: what rclpy reads from them, and what we read from its."""
    from sensor_msgs.msg import Imu

    from abgs_ros.ros.transport import messages

    stamp = 2 * cdr.NS + 5
    msg = deserialize_message(messages.encode_imu(stamp, (1.5, -2.25), 0.125), Imu)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (
        2,
        5,
        "base_link",
    )
    a, w = msg.linear_acceleration, msg.angular_velocity
    assert (a.x, a.y, a.z, w.x, w.y, w.z) == (1.5, -2.25, 0.0, 0.0, 0.0, 0.125)
    assert msg.orientation_covariance[0] == -1.0  # REP 145: no orientation estimate
    other = Imu()
    other.linear_acceleration.x, other.linear_acceleration.y = -0.5, 3.0
    other.angular_velocity.z = 0.75
    assert messages.imu_tuple(serialize_message(other)) == (-0.5, 3.0, 0.75)


@pytest.mark.parametrize("velocity", [(24.5, -0.25), None])
def test_ground_velocity_both_ways(velocity):
    """A fitted ground-speed sensor's velocity, or none (covariance[0] = -1)."""
    from geometry_msgs.msg import TwistWithCovarianceStamped

    from abgs_ros.ros.transport import messages

    data = messages.encode_ground_velocity(7, velocity)
    msg = deserialize_message(data, TwistWithCovarianceStamped)
    assert msg.header.stamp.nanosec == 7
    if velocity is None:
        assert msg.twist.covariance[0] == -1.0
    else:
        assert (msg.twist.twist.linear.x, msg.twist.twist.linear.y) == velocity
        assert list(msg.twist.covariance) == [0.0] * 36
    assert messages.ground_velocity(serialize_message(msg)) == velocity
