"""CDR (XCDR1, little endian) for the lockstep's few fixed message shapes.

The lockstep publishes and takes serialized bytes: building rclpy message objects and
converting them costs more per step than the physics does.  These encoders produce
exactly the layout rosidl's typesupport does (test/test_cdr.py decodes them with
rclpy and mcap-ros2-support, and decodes rclpy's bytes with them); padding is zero.

Layouts (offsets from the end of the 4-byte encapsulation header)::

    Float64MultiArray  u32 n_dim, {string label, u32 size, u32 stride} * n_dim,
                       u32 data_offset, u32 n, [pad to 8], f64 * n
    Float64            f64                     (the body starts 8-aligned)
    Time               i32 sec, u32 nanosec
    Header             Time stamp, string frame_id
    Twist/Accel        Header, [pad to 8], f64 * 6
    Pose               Header, [pad to 8], f64 * 7 (position xyz, orientation xyzw)
    TwistWithCovariance  Header, [pad to 8], f64 * 42 (twist, 6 x 6 covariance)
    Imu                Header, [pad to 8], f64 * 37 (orientation xyzw, its 3 x 3
                       covariance, angular velocity, covariance, linear acceleration,
                       covariance)
    Clock              Time clock
"""

from __future__ import annotations

import struct

HEADER = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
NS = 1_000_000_000


def _pad(buffer: bytearray, alignment: int) -> None:
    body = len(buffer) - 4
    buffer.extend(b"\x00" * (-body % alignment))


def _string(buffer: bytearray, text: str) -> None:
    data = text.encode() + b"\x00"
    _pad(buffer, 4)
    buffer.extend(_U32.pack(len(data)))
    buffer.extend(data)


def _array_prefix(n: int, label: str) -> bytes:
    out = bytearray(HEADER)
    out.extend(_U32.pack(1))
    _string(out, label)
    _pad(out, 4)
    out.extend(struct.pack("<III", n, n, 0))  # size, stride, data_offset
    out.extend(_U32.pack(n))
    _pad(out, 8)
    return bytes(out)


# the lockstep encodes a few shapes thousands of times a second: their fixed bytes and
# packers are made once
_ARRAY_PREFIXES: dict[tuple[int, str], bytes] = {}
_DOUBLES: dict[int, struct.Struct] = {}


def _doubles(n: int) -> struct.Struct:
    packer = _DOUBLES.get(n)
    if packer is None:
        packer = _DOUBLES[n] = struct.Struct(f"<{n}d")
    return packer


def encode_array(values, label: str = "wheel") -> bytes:
    n = len(values)
    prefix = _ARRAY_PREFIXES.get((n, label))
    if prefix is None:
        prefix = _ARRAY_PREFIXES[(n, label)] = _array_prefix(n, label)
    return prefix + _doubles(n).pack(*values)


#: message length -> (the bytes before the float64s, their count) of the last array
#: decoded at that length: the same bytes mean the same layout
_ARRAY_LAYOUTS: dict[int, tuple[bytes, int]] = {}


def decode_array(data: bytes) -> list[float]:
    """The data of a Float64MultiArray (any layout)."""
    known = _ARRAY_LAYOUTS.get(len(data))
    if known is not None and data.startswith(known[0]):
        return list(_doubles(known[1]).unpack_from(data, len(known[0])))
    pos = 4
    (n_dim,) = _U32.unpack_from(data, pos)
    pos += 4
    for _ in range(n_dim):
        pos += -(pos - 4) % 4
        (length,) = _U32.unpack_from(data, pos)
        pos += 4 + length
        pos += -(pos - 4) % 4
        pos += 8  # size, stride
    pos += -(pos - 4) % 4
    pos += 4  # data_offset
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    pos += -(pos - 4) % 8
    values = list(_doubles(n).unpack_from(data, pos))
    if pos + 8 * n == len(data):
        _ARRAY_LAYOUTS[len(data)] = (bytes(data[:pos]), n)
    return values


def encode_float64(value: float) -> bytes:
    return HEADER + struct.pack("<d", value)


def decode_float64(data: bytes) -> float:
    return struct.unpack_from("<d", data, 4)[0]


def _time(stamp_ns: int) -> bytes:
    return _TIME.pack(stamp_ns // NS, stamp_ns % NS)


_FRAMES: dict[str, bytes] = {}


def _frame(frame_id: str) -> bytes:
    """The bytes after a header's stamp: frame id and the padding to the next float64."""
    block = _FRAMES.get(frame_id)
    if block is None:
        out = bytearray(HEADER + bytes(8))
        _string(out, frame_id)
        _pad(out, 8)
        block = _FRAMES[frame_id] = bytes(out[12:])
    return block


def _stamped(stamp_ns: int, frame_id: str, values) -> bytes:
    return HEADER + _time(stamp_ns) + _frame(frame_id) + _doubles(len(values)).pack(*values)


def encode_twist(stamp_ns: int, frame_id: str, linear, angular) -> bytes:
    """geometry_msgs/TwistStamped (AccelStamped has the same layout)."""
    return _stamped(stamp_ns, frame_id, (*linear, *angular))


def encode_pose(stamp_ns: int, frame_id: str, position, orientation) -> bytes:
    return _stamped(stamp_ns, frame_id, (*position, *orientation))


#: sensor_msgs/Imu without an orientation estimate (REP 145: covariance[0] = -1) and
#: covariances unknown (zeros)
_IMU_ORIENTATION = (0.0, 0.0, 0.0, 1.0, -1.0) + (0.0,) * 8
_NINE_ZEROS = (0.0,) * 9
IMU_VALUES = 37


def encode_imu(stamp_ns: int, frame_id: str, angular_velocity, linear_acceleration) -> bytes:
    """sensor_msgs/Imu with angular velocity and linear acceleration (x, y, z) only."""
    return _stamped(
        stamp_ns,
        frame_id,
        (
            *_IMU_ORIENTATION,
            *angular_velocity,
            *_NINE_ZEROS,
            *linear_acceleration,
            *_NINE_ZEROS,
        ),
    )


TWIST_COVARIANCE_VALUES = 42
#: a TwistWithCovariance whose covariance[0] is -1 holds no measurement (the sensor is
#: not fitted), as sensor_msgs/Imu marks a missing orientation
_NO_TWIST = (0.0,) * 6 + (-1.0,) + (0.0,) * 35
_EXACT_COVARIANCE = (0.0,) * 36


def encode_twist_covariance(stamp_ns: int, frame_id: str, linear) -> bytes:
    """geometry_msgs/TwistWithCovarianceStamped of a velocity (``linear`` None: no
    measurement, covariance[0] = -1)."""
    if linear is None:
        return _stamped(stamp_ns, frame_id, _NO_TWIST)
    return _stamped(stamp_ns, frame_id, (*linear, 0.0, 0.0, 0.0, *_EXACT_COVARIANCE))


def decode_stamped(data: bytes, count: int) -> tuple[int, list[float]]:
    """(stamp in ns, the ``count`` float64 after the header) of a Twist/Accel/PoseStamped."""
    sec, nanosec = _TIME.unpack_from(data, 4)
    (length,) = _U32.unpack_from(data, 12)
    pos = 16 + length
    pos += -(pos - 4) % 8
    return sec * NS + nanosec, list(_doubles(count).unpack_from(data, pos))


def encode_clock(stamp_ns: int) -> bytes:
    return HEADER + _time(stamp_ns)


def decode_clock(data: bytes) -> int:
    """The time of a rosgraph_msgs/Clock in CDR [ns] (either byte order)."""
    order = "<" if data[1] == 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * NS + nanosec
