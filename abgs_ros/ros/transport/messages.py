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
    """The plant's messages of one step that the controllers wait for, in publishing
    order: what the sensors read (``s.measured``), and the driver's request."""
    t = s.step * period_ns
    m = s.measured
    assert m is not None
    return {
        sched.WHEEL_SPEEDS: cdr.encode_array(m.wheel_speeds),
        sched.IMU: encode_imu(t, m.accel, m.yaw_rate),
        sched.GROUND_VELOCITY: encode_ground_velocity(t, m.ground_velocity),
        sched.BRAKE_REQUEST: cdr.encode_array(s.brake_request),
        sched.STEERING_ANGLE: cdr.encode_float64(m.steering_angle),
    }


def encode_imu(stamp_ns: int, accel, yaw_rate: float) -> bytes:
    """The IMU's reading; a planar car: a_z and the roll and pitch rates are not modelled
    (0, where an IMU at rest would read +g on z)."""
    return cdr.encode_imu(stamp_ns, "base_link", (0.0, 0.0, yaw_rate), (accel[0], accel[1], 0.0))


def encode_ground_velocity(stamp_ns: int, velocity) -> bytes:
    return cdr.encode_twist_covariance(
        stamp_ns, "base_link", None if velocity is None else (velocity[0], velocity[1], 0.0)
    )


def recorder_messages(s: Sensors, period_ns: int) -> dict[str, bytes]:
    """The rest of the step (``s`` with its diagnostics filled in)."""
    t = s.step * period_ns
    yaw = s.pose[2]
    diagnostics = [
        yaw,
        *s.normal_loads,
        *s.applied_torque,
        *s.true_slip,
        *s.suspension,
        *s.wheel_speeds,
        s.steering_angle,
    ]
    assert len(diagnostics) == PLANT_DIAGNOSTICS_SIZE
    return {
        "/clock": cdr.encode_clock(t),
        "vehicle/twist": cdr.encode_twist(
            t, "base_link", (s.twist[0], s.twist[1], 0.0), (0.0, 0.0, s.twist[2])
        ),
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


def imu_tuple(data: bytes) -> tuple[float, float, float]:
    """(a_x, a_y, yaw rate) of a serialized sensor_msgs/Imu."""
    _, v = cdr.decode_stamped(data, cdr.IMU_VALUES)
    return (v[25], v[26], v[15])


def ground_velocity(data: bytes) -> tuple[float, float] | None:
    """(v_x, v_y) of a ground-speed sensor's TwistWithCovarianceStamped, or None when it
    holds no measurement (covariance[0] = -1)."""
    _, v = cdr.decode_stamped(data, cdr.TWIST_COVARIANCE_VALUES)
    return None if v[6] == -1.0 else (v[0], v[1])


def estimate_values(data: bytes) -> list[float]:
    return wheel_values(data, 3)


def estimate_array(value) -> bytes:
    return cdr.encode_array(value, "value")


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
    sched.IMU: (imu_tuple, None),
    sched.GROUND_VELOCITY: (ground_velocity, None),
    sched.ESTIMATE: (estimate_values, estimate_array),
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
