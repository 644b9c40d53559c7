"""MCAP records parsed with ``struct``, chunk and data-section CRCs checked, damage described.

:func:`read_records` streams one MCAP file record by record (a chunk is decompressed and
checked whole before any of its messages is yielded), filling a :class:`Scan` with the
schemas, channels and message counts seen; at the first damage it stops and puts one
sentence on what is wrong into ``Scan.problem`` instead of raising.  :func:`read_summary`
reads the same from the summary section of a complete file, without a pass over the
data.  :class:`~abgs_ros.io.bag_reader.BagReader` is built on these two.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, DataEnd, Footer, Schema

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary_start, summary_offset_start, crc

_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F
_PARSERS = {
    _OP_SCHEMA: Schema.read,
    _OP_CHANNEL: Channel.read,
    _OP_DATA_END: DataEnd.read,
    _OP_FOOTER: Footer.read,
}
_RECORD_NAMES = {
    0x01: "header",
    0x02: "footer",
    0x03: "schema",
    0x04: "channel",
    0x05: "message",
    0x06: "chunk",
    0x07: "message index",
    0x08: "chunk index",
    0x09: "attachment",
    0x0A: "attachment index",
    0x0B: "statistics",
    0x0C: "metadata",
    0x0D: "metadata index",
    0x0E: "summary offset",
    0x0F: "data end",
}


class _Unreadable(ValueError):
    """A record that is whole but wrong (CRC, sizes, magic).

    Its class name shows in the problem sentences (``(_Unreadable: chunk CRC mismatch
    ...)``), which reports print: keep it."""


class Scan:
    """What one pass over an MCAP stream found."""

    def __init__(self) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.messages = 0
        self.data_end = False
        self.footer = False
        self.from_summary = False  # counts are what the file's summary section states
        self.problem: str | None = None


def read_records(file: Path, scan: Scan) -> Iterator[Any]:
    """Stream the records of ``file``, filling ``scan``; stop at the first damage.

    Yields Schema and Channel records, DataEnd and Footer, and each message as a tuple
    ``(channel_id, sequence, log_time, publish_time, data)``.  Records are parsed here
    with ``struct`` rather than by mcap's StreamReader, which reads every field through
    a Python stream object and parses every message index: that made a 200 s run
    (2.4 million messages) a quarter of a minute of parsing before any decoding.  What
    is checked is the same: chunk CRCs, the data section CRC, record lengths, magic.
    """
    with open(file, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        good = len(MAGIC)  # end of the last record read whole (a chunk is one record)
        try:
            if f.read(len(MAGIC)) != MAGIC:
                raise _Unreadable("no MCAP magic at the start")
            crc = zlib.crc32(MAGIC)  # of the data section, as DataEnd states it
            while True:
                head = f.read(9)
                if len(head) < 9:
                    raise EOFError("file ends between records")
                opcode, length = _RECORD_HEAD.unpack(head)
                if length > size - good - 9:
                    raise EOFError(f"a record of {length} bytes runs past the end of the file")
                body = f.read(length)
                items = _parse(opcode, body, length)
                if opcode == _OP_DATA_END:
                    expected = items[0].data_section_crc
                    if expected and expected != crc:
                        raise _Unreadable(
                            f"data section CRC mismatch: {expected} stated, {crc} read"
                        )
                else:
                    crc = zlib.crc32(body, zlib.crc32(head, crc))
                good = f.tell()
                for item in items:  # inline, not a method: this runs once per message
                    if type(item) is tuple:
                        scan.messages += 1
                        scan.counts[item[0]] = scan.counts.get(item[0], 0) + 1
                    elif isinstance(item, Schema):
                        scan.schemas[item.id] = item
                    elif isinstance(item, Channel):
                        scan.channels[item.id] = item
                    elif isinstance(item, DataEnd):
                        scan.data_end = True
                    elif isinstance(item, Footer):
                        scan.footer = True
                    yield item
                if opcode == _OP_FOOTER:
                    if f.read(len(MAGIC)) != MAGIC:
                        raise _Unreadable("no closing magic")
                    return
        except Exception as exc:  # EOFError, struct.error, zstd/lz4 errors, CRC mismatch
            scan.problem = _damage(f, file.name, size, good, scan, exc)


def _parse(opcode: int, body: bytes, length: int) -> list[Any]:
    """The records of one top-level record that reading needs (none for the others)."""
    if opcode == _OP_CHUNK:
        return _chunk_records(body)
    if opcode == _OP_MESSAGE:
        return [_message(body, 0, length)]
    if opcode in _PARSERS:
        return [_PARSERS[opcode](ReadDataStream(BytesIO(body)))]
    return []  # indexes, statistics, metadata, attachments: not needed to read


def _message(buf: bytes, start: int, length: int) -> tuple[int, int, int, int, bytes]:
    if length < _MESSAGE_HEAD.size:
        raise _Unreadable(f"a message record of {length} bytes")
    return (
        *_MESSAGE_HEAD.unpack_from(buf, start),
        buf[start + _MESSAGE_HEAD.size : start + length],
    )


def _chunk_records(body: bytes) -> list[Any]:
    """The records of one chunk record, all or none: decompressed and CRC-checked first."""
    data = _chunk_data(body)
    items: list[Any] = []
    pos, end = 0, len(data)
    head = _RECORD_HEAD.unpack_from
    while pos < end:
        opcode, length = head(data, pos)
        pos += 9
        if pos + length > end:
            raise _Unreadable("a record runs past the end of its chunk")
        if opcode == _OP_MESSAGE:
            items.append(_message(data, pos, length))
        elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
            items.append(_PARSERS[opcode](ReadDataStream(BytesIO(data[pos : pos + length]))))
        pos += length
    return items


def _chunk_data(body: bytes) -> bytes:
    """The records of a chunk record decompressed, their size and CRC checked."""
    _, _, size, crc, name_len = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = body[pos : pos + name_len].decode()
    pos += name_len
    (records_len,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    packed = body[pos : pos + records_len]
    if len(packed) != records_len:
        raise _Unreadable(f"chunk records of {records_len} bytes in a record of {len(body)}")
    if compression == "zstd":
        data = zstandard.decompress(packed, size)
    elif compression == "lz4":
        import lz4.frame  # only for lz4 chunks (mcap's writer needs it for those too)

        data = lz4.frame.decompress(packed)
    elif compression == "":
        data = packed
    else:
        raise _Unreadable(f"unknown chunk compression {compression!r}")
    if len(data) != size:
        raise _Unreadable(f"chunk decompresses to {len(data)} bytes, not the {size} stated")
    if crc and zlib.crc32(data) != crc:
        raise _Unreadable(f"chunk CRC mismatch: {crc} stated, {zlib.crc32(data)} computed")
    return data


def _damage(f: BinaryIO, name: str, size: int, good: int, scan: Scan, exc: Exception) -> str:
    """One sentence on why reading stopped after the whole record ending at byte ``good``."""
    after = f"after {scan.messages} messages"
    if scan.footer:
        return f"{name}: the closing magic after the footer is missing or damaged"
    if scan.data_end:
        return (
            f"{name}: file ends without a footer in the summary section; "
            f"all {scan.messages} messages are readable"
        )
    if good >= size:
        return f"{name}: file ends without a footer {after}"
    f.seek(good)
    head = f.read(9)
    what = _RECORD_NAMES.get(head[0], f"record (opcode 0x{head[0]:02x})")
    if len(head) < 9 or good + 9 + struct.unpack("<Q", head[1:9])[0] > size:
        return f"{name}: file ends without a footer {after}; the last {what} was incomplete"
    detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return (
        f"{name}: unreadable {what} at byte {good} of {size} {after} ({detail}); "
        f"reading stopped there"
    )


def read_summary(file: Path) -> Scan | None:
    """Read schemas, channels and counts from the summary section; None if there is none."""
    with open(file, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(MAGIC) + _FOOTER_LEN:
            return None
        f.seek(size - len(MAGIC) - _FOOTER_LEN)
        tail = f.read()
        if tail[-len(MAGIC) :] != MAGIC or tail[0] != 0x02:
            return None
        summary_start, _, summary_crc = struct.unpack("<QQI", tail[9:29])
        if summary_start == 0:
            return None
        if summary_crc:
            f.seek(summary_start)
            body = f.read(size - len(MAGIC) - summary_start - 4)
            if zlib.crc32(body) != summary_crc:
                return None
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception:
            return None
    if summary is None or summary.statistics is None:
        return None
    scan = Scan()
    scan.schemas = dict(summary.schemas)
    scan.channels = dict(summary.channels)
    scan.counts = dict(summary.statistics.channel_message_counts)
    scan.messages = summary.statistics.message_count
    scan.footer = True
    scan.from_summary = True
    return scan
