"""The plant's and controllers' values as serialized messages, and back (float64 both
ways, so nothing is rounded on the wire).  See cdr.py for why bytes, not objects."""

from __future__ import annotations

import math

from ...sim import schedule as sched
from ...sim.plant import Sensors
from . import cdr
from .contract import PLANT_DIAGNOSTICS_SIZE

NS = cdr.NS


def controller_messages(s: Sensors, period_ns: int) -> dict[str, bytes]:
    """The plant's messages of one step that the controllers wait for, in publishing order."""
    t = s.step * period_ns
    return {
        "wheel_speeds": cdr.encode_array(s.wheel_speeds),
        "vehicle/twist": cdr.encode_twist(
            t, "base_link", (s.twist[0], s.twist[1], 0.0), (0.0, 0.0, s.twist[2])
        ),
        "driver/brake_request": cdr.encode_array(s.brake_request),
        "driver/steering_angle": cdr.encode_float64(s.steering_angle),
    }


def recorder_messages(s: Sensors, period_ns: int) -> dict[str, bytes]:
    """The rest of the step (``s`` with its diagnostics filled in)."""
    t = s.step * period_ns
    yaw = s.pose[2]
    diagnostics = [yaw, *s.normal_loads, *s.applied_torque, *s.true_slip, *s.suspension]
    assert len(diagnostics) == PLANT_DIAGNOSTICS_SIZE
    return {
        "/clock": cdr.encode_clock(t),
        "vehicle/pose": cdr.encode_pose(
            t, "odom", (s.pose[0], s.pose[1], 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        ),
        "vehicle/accel": cdr.encode_twist(
            t, "base_link", (s.accel[0], s.accel[1], 0.0), (0.0, 0.0, s.accel[2])
        ),
        "diagnostics/plant": cdr.encode_array(diagnostics, "value"),
    }


def twist_tuple(data: bytes) -> tuple[float, float, float]:
    """(v_x, v_y, yaw rate) of a serialized TwistStamped."""
    _, v = cdr.decode_stamped(data, 6)
    return (v[0], v[1], v[5])


def wheel_values(data: bytes, expected: int = 4) -> list[float]:
    values = cdr.decode_array(data)
    if len(values) != expected:
        raise ValueError(f"expected {expected} values, got {len(values)}")
    return values


array = cdr.encode_array
scalar = cdr.encode_float64
scalar_value = cdr.decode_float64

#: the schedule's values on the wire: topic -> (bytes -> value, value -> bytes)
CODECS = {
    sched.WHEEL_SPEEDS: (wheel_values, array),
    sched.BRAKE_REQUEST: (wheel_values, array),
    sched.TWIST: (twist_tuple, None),
    sched.STEERING_ANGLE: (scalar_value, scalar),
    sched.BRAKE_TORQUE: (wheel_values, array),
    sched.WHEEL_SLIP: (wheel_values, array),
    sched.SLIP_TARGET: (wheel_values, array),
    sched.STEERING_CORRECTION: (scalar_value, scalar),
}


def decode(topic: str, data: bytes):
    return CODECS[topic][0](data)


def encode(topic: str, value) -> bytes:
    return CODECS[topic][1](value)
