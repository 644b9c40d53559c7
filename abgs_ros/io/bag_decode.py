"""The CDR payloads of a graph run's per-step topics, decoded with ``struct`` into arrays.

A :class:`TopicTrack` takes one topic's messages as they are read and appends the few
float64 it keeps of each to a compact ``array('d')``; no message object is made.  The
payloads are decoded little or big endian and checked field by field against the
layouts of their types; the byte prefix before the numbers (encapsulation, frame id,
array layout) is the same in every message of a topic, so after the first message a
prefix comparison and one ``unpack_from`` do.  A stamped message must carry its step's
time; the first message that does not decode stops the topic, with one sentence why.
"""

from __future__ import annotations

import struct
from array import array

NS = 1_000_000_000


def bag_name(name: str) -> str:
    """A per-step topic's name as a bag holds it, with the leading "/"."""
    return name if name.startswith("/") else "/" + name


class BadMessage(ValueError):
    """A message that does not decode as its type."""


_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE encapsulation


def _endian(data: bytes) -> str:
    e = _ENDIAN.get(bytes(data[:2]))
    if e is None:
        raise BadMessage(f"encapsulation {bytes(data[:2]).hex()} is not plain CDR")
    return e


def _align(pos: int, n: int) -> int:
    return pos + (-(pos - 4) % n)  # CDR aligns relative to the end of the 4-byte header


class TopicTrack:
    """One topic being read: its kept values, appended to an ``array('d')``."""

    def __init__(
        self,
        name: str,
        type_name: str,
        size: int,
        keep: tuple[int, ...],
        cols: list[int],
        period_ns: int,
    ):
        self.name, self.type_name, self.size = name, type_name, size
        self.keep, self.cols = keep, cols
        self.values: array | None = array("d")
        self.count = 0
        self.stopped: str | None = None  # why the rest of this topic is not read
        self.period_ns = period_ns
        kind = type_name.rsplit("/", 1)[-1]
        self.stamped = kind.endswith("Stamped") or kind in ("Clock", "Imu")
        self._layout = {
            "Clock": self._layout_clock,
            "Float64MultiArray": self._layout_array,
            "Float64": self._layout_float,
        }.get(kind, self._layout_stamped)
        # the layout of the last message decoded: header bytes, the fixed bytes from
        # ``start`` to ``offset`` (frame id, array layout), total length, unpackers
        self._head = b""
        self._fixed = b""
        self._start = self._offset = 0
        self._length = -1
        self._stamp = self._unpack = None
        self._all = len(keep) == size

    def add(self, data: bytes) -> None:
        """Decode one more message (step ``count``); after one that does not decode, none."""
        if self.stopped:
            return
        try:
            if not (
                len(data) == self._length
                and data.startswith(self._head)
                and data.startswith(self._fixed, self._start)
            ):
                self._layout(data)  # the first message, or one laid out otherwise
            if self.stamped:
                sec, nanosec = self._stamp(data, 4)
                if sec * NS + nanosec != self.count * self.period_ns:
                    raise BadMessage(
                        f"stamped {sec * NS + nanosec} ns, where step {self.count} "
                        f"is at {self.count * self.period_ns} ns (messages missing "
                        f"before it, or a control period other than the "
                        f"configuration's)"
                    )
            if self.keep:
                v = self._unpack(data, self._offset)
                self.values.extend(v if self._all else [v[i] for i in self.keep])
        except (BadMessage, struct.error) as exc:
            self.stopped = (
                f"message {self.count} on {bag_name(self.name)}: {exc}; that topic is "
                f"read up to step {self.count}"
            )
            return
        self.count += 1

    def _set(self, data: bytes, endian: str, start: int, offset: int, n: int) -> None:
        if n != self.size:
            raise BadMessage(f"{n} values, not {self.size}")
        if len(data) != offset + 8 * n:
            raise BadMessage(f"{len(data)} bytes where the layout has {offset + 8 * n}")
        self._head, self._fixed = bytes(data[:4]), bytes(data[start:offset])
        self._start, self._offset, self._length = start, offset, len(data)
        self._stamp = struct.Struct(endian + "iI").unpack_from
        self._unpack = struct.Struct(f"{endian}{n}d").unpack_from

    def _layout_clock(self, data: bytes) -> None:
        self._set(data, _endian(data), 12, 12, 0)

    def _layout_float(self, data: bytes) -> None:
        self._set(data, _endian(data), 4, 4, 1)  # a float64 right after the header

    def _layout_stamped(self, data: bytes) -> None:
        e = _endian(data)
        (length,) = struct.unpack_from(e + "I", data, 12)  # after the stamp: the frame id
        if 16 + length > len(data):
            raise BadMessage("the frame id runs past the end")
        offset = _align(16 + length, 8)
        self._set(data, e, 12, offset, (len(data) - offset) // 8)

    def _layout_array(self, data: bytes) -> None:
        e = _endian(data)
        u32 = struct.Struct(e + "I").unpack_from
        (n_dim,) = u32(data, 4)
        pos = 8
        if n_dim > 16:
            raise BadMessage(f"{n_dim} layout dimensions")
        for _ in range(n_dim):
            (length,) = u32(data, _align(pos, 4))
            pos = _align(_align(pos, 4) + 4 + length, 4) + 8  # label, size, stride
        pos = _align(pos, 4) + 4  # data_offset
        (n,) = u32(data, pos)
        self._set(data, e, 4, _align(pos + 4, 8), n)


def decode_string(data: bytes) -> str:
    """The text of a CDR-serialized ``std_msgs/String`` (BadMessage, struct.error)."""
    e = _endian(data)
    (length,) = struct.unpack_from(e + "I", data, 4)
    return bytes(data[8 : 8 + length]).rstrip(b"\x00").decode()
