"""Conversions between the plant/controller values and ROS messages (float64 both ways,
so nothing is rounded on the wire)."""
from __future__ import annotations

import math
from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from ..sim.plant import Sensors
from .contract import PLANT_DIAGNOSTICS_SIZE

NS = 1_000_000_000


def stamp(step: int, period_ns: int) -> Time:
    t = step * period_ns
    return Time(sec=t // NS, nanosec=t % NS)


def array(values: Sequence[float], label: str = "wheel") -> Float64MultiArray:
    msg = Float64MultiArray()
    n = len(values)
    msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
    msg.data = [float(v) for v in values]
    return msg


def scalar(value: float) -> Float64:
    return Float64(data=float(value))


def sensor_messages(s: Sensors, period_ns: int) -> dict:
    """The plant's messages of one step, keyed by topic name."""
    t = stamp(s.step, period_ns)
    twist = TwistStamped()
    twist.header.stamp, twist.header.frame_id = t, "base_link"
    twist.twist.linear.x, twist.twist.linear.y, twist.twist.angular.z = s.twist
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = t, "odom"
    pose.pose.position.x, pose.pose.position.y = s.pose[0], s.pose[1]
    pose.pose.orientation.z, pose.pose.orientation.w = math.sin(s.pose[2] / 2), math.cos(s.pose[2] / 2)
    accel = AccelStamped()
    accel.header.stamp, accel.header.frame_id = t, "base_link"
    accel.accel.linear.x, accel.accel.linear.y, accel.accel.angular.z = s.accel
    diagnostics = [s.pose[2], *s.normal_loads, *s.applied_torque, *s.true_slip, *s.suspension]
    assert len(diagnostics) == PLANT_DIAGNOSTICS_SIZE
    return {
        "/clock": Clock(clock=t),
        "wheel_speeds": array(s.wheel_speeds),
        "vehicle/twist": twist,
        "vehicle/pose": pose,
        "vehicle/accel": accel,
        "driver/brake_request": array(s.brake_request),
        "driver/steering_angle": scalar(s.steering_angle),
        "diagnostics/plant": array(diagnostics, "value"),
    }


def twist_tuple(msg: TwistStamped) -> tuple[float, float, float]:
    return (msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z)


def wheel_values(msg: Float64MultiArray, expected: int = 4) -> list[float]:
    values = list(msg.data)
    if len(values) != expected:
        raise ValueError(f"expected {expected} values, got {len(values)}")
    return values
