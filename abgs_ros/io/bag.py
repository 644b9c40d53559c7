"""rosbag2-style bag directories holding one MCAP file: a writer and a reader.

A bag written by :class:`BagWriter` is a directory::

    <directory>/
      <name>_0.mcap     MCAP, profile "ros2"; one schema per type, encoding "ros2msg"
                        (full concatenated .msg definition, see msgdefs.py); one channel
                        per topic, message encoding "cdr", channel metadata
                        {"offered_qos_profiles": <QoS YAML>, "topic_type_hash": <RIHS01 or "">};
                        chunked, zstd-compressed chunks with CRCs, message indexes and a
                        summary; on close, a Metadata record "rosbag2" whose
                        "serialized_metadata" is the YAML below (as rosbag2 >= Jazzy writes it).
      metadata.yaml     rosbag2_bagfile_information, version 9 (Jazzy, Kilted), written on close.

The writer takes already-serialized CDR bytes (e.g. from an rclpy raw subscription);
this module does not import rclpy. :class:`BagReader` reads such a bag, or any
ros2-profile MCAP file, in file order, and copes with a file cut short (a recorder
killed with SIGKILL: no summary, no footer, a partial last chunk) or damaged (a chunk
that fails its CRC or does not decompress) by returning what is readable up to the
damage and listing what was wrong in ``reader.problems``.  It parses records itself
(``struct`` over each decompressed chunk: a chunk is checked whole before any of its
messages is yielded) and streams: memory holds one chunk, whatever the bag's size.
:meth:`BagReader.raw_messages` yields bare ``(topic, bytes, log time)`` tuples for
readers of millions of messages; :meth:`BagReader.summary_counts`,
:meth:`BagReader.metadata` and :meth:`BagReader.custom_data` give what the file's
summary and metadata.yaml claim, to check what was read against.
"""

from __future__ import annotations

import atexit
import os
import struct
import threading
import weakref
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

import yaml
import zstandard
from mcap import __version__ as _MCAP_VERSION
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, DataEnd, Footer, Schema
from mcap.writer import CompressionType, Writer

from .msgdefs import message_definition, normalize_type_name

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagWriter",
    "TopicInfo",
    "METADATA_VERSION",
    "qos_profiles_yaml",
]

#: ``rosbag2_bagfile_information.version`` written (rosbag2 in Jazzy and Kilted writes 9:
#: ``offered_qos_profiles`` is a YAML sequence in metadata.yaml, enum values as names).
METADATA_VERSION = 9
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
LIBRARY = f"abgs_ros bag.py (mcap-python {_MCAP_VERSION})"

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary_start, summary_offset_start, crc
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE, as recorded offers show
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagError(ValueError):
    """A path that is not a bag, or a writer used wrongly."""


# --------------------------------------------------------------------------- QoS


def qos_profiles_yaml(
    depth: int | None = None,
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
) -> str:
    """The ``offered_qos_profiles`` string for one publisher, as rosbag2 (version 9) writes it.

    ``depth=None`` gives history ``keep_all`` (depth 0); an int gives ``keep_last`` with
    that depth. Deadline, lifespan and liveliness lease are infinite (what a recorded
    default offer shows), liveliness ``automatic``. The result is a YAML sequence of one
    mapping, without trailing newline, like ``YAML::Dump`` in
    ``rosbag2_storage::serialize_rclcpp_qos_vector``.
    """
    if reliability not in ("reliable", "best_effort", "system_default"):
        raise ValueError(f"reliability must be reliable, best_effort or system_default: {reliability!r}")
    if durability not in ("volatile", "transient_local", "system_default"):
        raise ValueError(f"durability must be volatile, transient_local or system_default: {durability!r}")
    if depth is not None and (not isinstance(depth, int) or depth < 1):
        raise ValueError(f"keep_last depth must be a positive int: {depth!r}")
    profile = {
        "history": "keep_all" if depth is None else "keep_last",
        "depth": 0 if depth is None else depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(_INFINITE),
        "lifespan": dict(_INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False, default_flow_style=False).rstrip("\n")


def _parse_qos(offered_qos_profiles: str) -> list[dict[str, Any]]:
    """The QoS string as the list metadata.yaml (version 9) wants; ValueError if not a list."""
    if not offered_qos_profiles.strip():
        return []
    try:
        value = yaml.safe_load(offered_qos_profiles)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not YAML: {exc}") from None
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise ValueError("offered_qos_profiles must be a YAML sequence of mappings")
    return value


# --------------------------------------------------------------------------- writer

_open_writers: "weakref.WeakSet[BagWriter]" = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:  # a safety net: a writer never closed still ends valid
    for writer in list(_open_writers):
        try:
            writer.close()
        except Exception:
            pass


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: str
    type_hash: str
    channel_id: int
    count: int = 0


class BagWriter:
    """Writes a rosbag2-style bag directory (one MCAP file plus metadata.yaml).

    :param directory: the bag directory; created if missing. An existing bag in it
        (``<name>_0.mcap`` or ``metadata.yaml``) is an error unless ``overwrite``.
    :param bag_name: file name stem; the MCAP is ``<bag_name>_0.mcap``. Default: the
        directory's basename.
    :param compression: chunk compression, ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    :param chunk_size: uncompressed bytes per chunk. A process killed with SIGKILL loses
        the chunk in progress; :meth:`flush` ends one early.
    :param ros_distro: for metadata; default ``$ROS_DISTRO``, else ``"kilted"``.

    Use as a context manager, or call :meth:`close` (idempotent) in a ``finally``: a
    writer closed at any point, even before its first message, leaves a valid bag.
    Writers still open at interpreter exit are closed by an ``atexit`` hook.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        bag_name: str | None = None,
        *,
        compression: str = "zstd",
        chunk_size: int = 1024 * 1024,
        ros_distro: str | None = None,
        overwrite: bool = False,
    ) -> None:
        self.directory = Path(directory)
        name = bag_name or self.directory.resolve().name
        if not name or "/" in name or name in (".", ".."):
            raise BagError(f"bad bag name {name!r}")
        if compression not in _COMPRESSION:
            raise BagError(f"compression must be one of {sorted(_COMPRESSION)}: {compression!r}")
        self.mcap_path = self.directory / f"{name}_0.mcap"
        self.metadata_path = self.directory / "metadata.yaml"
        if not overwrite and (self.mcap_path.exists() or self.metadata_path.exists()):
            raise BagError(f"a bag already exists in {self.directory}")
        self.directory.mkdir(parents=True, exist_ok=True)
        if overwrite and self.metadata_path.exists():
            self.metadata_path.unlink()
        self.ros_distro = ros_distro or os.environ.get("ROS_DISTRO") or "kilted"
        self.compression = compression
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._closed = False
        self._lock = threading.RLock()  # one call at a time across threads
        self._busy = False  # inside write(): a close() from a signal handler waits for it
        self._close_request: tuple[dict[str, Any] | None] | None = None
        self._file: BinaryIO = open(self.mcap_path, "wb")
        try:
            self._mcap = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
            self._mcap.start(profile=PROFILE, library=LIBRARY)
        except BaseException:
            self._file.close()
            raise
        _open_writers.add(self)

    # -- topics and messages

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos_profiles: str = "",
        *,
        definition: str | None = None,
    ) -> int:
        """Register ``topic`` with type ``pkg/msg/Name``; returns its MCAP channel id.

        The type's schema (full ros2msg definition, see :mod:`.msgdefs`) is written once
        per type; pass ``definition`` to supply the text for a type whose .msg files are
        not installed. ``offered_qos_profiles`` is a YAML string as made by
        :func:`qos_profiles_yaml` (or ``""``). Registering a topic again with the same
        type returns the same id; with another type it is an error.
        """
        with self._lock:
            return self._add_topic(topic, type_name, offered_qos_profiles, definition)

    def _add_topic(self, topic: str, type_name: str, offered_qos_profiles: str, definition: str | None) -> int:
        self._check_open()
        type_name = normalize_type_name(type_name)
        if topic in self._topics:
            known = self._topics[topic]
            if known.type_name != type_name:
                raise BagError(f"topic {topic} already registered as {known.type_name}")
            return known.channel_id
        _parse_qos(offered_qos_profiles)  # validate early: close() must not fail on it
        if definition is None:
            msgdef = message_definition(type_name)
            text, type_hash = msgdef.text, msgdef.type_hash
        else:
            text, type_hash = definition, ""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=text.encode("utf-8")
            )
        channel_id = self._mcap.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": offered_qos_profiles, "topic_type_hash": type_hash},
        )
        self._topics[topic] = _Topic(topic, type_name, offered_qos_profiles, type_hash, channel_id)
        return channel_id

    def write(self, topic: str, serialized: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialized message; ``publish_time_ns`` defaults to the log time.

        Sequence numbers count the messages of each topic from 1. Messages should come
        in log-time order: readers see file order.
        """
        with self._lock:
            self._busy = True
            try:
                self._check_open()
                entry = self._topics.get(topic)
                if entry is None:
                    raise BagError(f"topic {topic} was not added")
                if log_time_ns < 0 or (publish_time_ns is not None and publish_time_ns < 0):
                    raise BagError(f"negative time on {topic}: {log_time_ns}")
                self._mcap.add_message(
                    channel_id=entry.channel_id,
                    log_time=int(log_time_ns),
                    data=bytes(serialized),
                    publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                    sequence=entry.count + 1,
                )
                entry.count += 1
                self._count += 1
                self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
                self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
            finally:
                self._busy = False
                if self._close_request is not None:
                    self.close(*self._close_request)

    def flush(self) -> None:
        """End the chunk in progress and push everything written so far to the OS."""
        with self._lock:
            self._check_open()
            self._mcap.flush()

    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic (every added topic, zeros included)."""
        with self._lock:
            return {name: t.count for name, t in self._topics.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    # -- closing

    def metadata(self, custom_metadata: dict[str, Any] | None = None) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for what has been written so far."""
        start = self._start_ns or 0
        duration = 0 if self._start_ns is None else self._end_ns - self._start_ns  # type: ignore[operator]
        file_name = self.mcap_path.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self._count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type_name,
                        "serialization_format": MESSAGE_ENCODING,
                        "offered_qos_profiles": _parse_qos(t.qos),
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [
                {
                    "path": file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self._count,
                }
            ],
            "custom_data": {str(k): str(v) for k, v in (custom_metadata or {}).items()},
            "ros_distro": self.ros_distro,
        }

    def close(self, custom_metadata: dict[str, Any] | None = None) -> None:
        """Finish the MCAP (summary, footer) and write metadata.yaml. Idempotent.

        ``custom_metadata`` becomes ``custom_data`` (values turned into strings).
        Safe from a signal handler: if the signal interrupted :meth:`write`, the
        close happens as soon as that message is complete.
        """
        with self._lock:
            if self._closed:
                return
            if self._busy:  # called from a signal handler that interrupted write()
                self._close_request = (custom_metadata,)
                return
            self._close_locked(custom_metadata)

    def _close_locked(self, custom_metadata: dict[str, Any] | None) -> None:
        self._closed = True
        _open_writers.discard(self)
        info = self.metadata(custom_metadata)
        serialized = _dump_yaml(info)
        try:
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized})
            self._mcap.finish()
            self._file.flush()
            try:
                os.fsync(self._file.fileno())
            except OSError:
                pass
        finally:
            self._file.close()
        tmp = self.metadata_path.with_name(self.metadata_path.name + ".tmp")
        tmp.write_text(_dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
        os.replace(tmp, self.metadata_path)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # a writer dropped without close() still leaves a valid bag
        if getattr(self, "_closed", True) is False:
            try:
                self.close()
            except Exception:
                pass

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag writer for {self.mcap_path} is closed")


def _dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=2**31 - 1, allow_unicode=True)


# --------------------------------------------------------------------------- reader


@dataclass(frozen=True, slots=True)
class BagMessage:
    """One recorded message: CDR bytes plus where and when it was logged."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


class TopicInfo(NamedTuple):
    type_name: str
    offered_qos_profiles: str
    message_count: int


class _Scan:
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


class BagReader:
    """Reads a bag directory (its MCAP files, in ``metadata.yaml`` order) or one .mcap file.

    ``messages()`` yields :class:`BagMessage` in file order (log-time order for bags
    made by :class:`BagWriter`). A file that ends early (no footer, a partial last
    chunk or record) is read up to the last complete chunk, and the damage is
    described in ``problems`` rather than raised. A path that does not exist or holds
    no MCAP raises :class:`BagError`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.files = self._resolve(self.path)
        self.problems: list[str] = []
        self.read_counts: dict[str, int] | None = None  # set by a whole raw_messages() pass
        self._scans: dict[Path, _Scan] = {}
        for file in self.files:
            self._scans[file] = self._inspect(file)

    # -- public API

    def topics(self) -> dict[str, TopicInfo]:
        """topic -> (type_name, offered_qos_profiles string, message count).

        Counts come from the summary of a complete file, else from what a scan could read.
        """
        out: dict[str, TopicInfo] = {}
        for scan in self._scans.values():
            for cid, channel in scan.channels.items():
                schema = scan.schemas.get(channel.schema_id)
                type_name = schema.name if schema else ""
                qos = channel.metadata.get("offered_qos_profiles", "")
                prev = out.get(channel.topic)
                count = scan.counts.get(cid, 0) + (prev.message_count if prev else 0)
                out[channel.topic] = TopicInfo(prev.type_name if prev else type_name,
                                               prev.offered_qos_profiles if prev else qos, count)
        return out

    def message_counts(self) -> dict[str, int]:
        """topic -> number of readable messages."""
        return {topic: info.message_count for topic, info in self.topics().items()}

    def summary_counts(self) -> dict[str, int] | None:
        """topic -> message count as the files' summary sections state it (what the writer
        wrote), or None when a file has no readable summary (then only a scan can count)."""
        if not all(scan.from_summary for scan in self._scans.values()):
            return None
        return self.message_counts()

    def metadata(self) -> tuple[dict[str, Any] | None, str | None]:
        """(``rosbag2_bagfile_information`` of the metadata.yaml describing these files, or
        None; a sentence on why it is unusable, or None).  For a path to one .mcap file,
        the metadata.yaml beside it counts only when it lists that file."""
        meta = (self.path if self.path.is_dir() else self.path.parent) / "metadata.yaml"
        if not meta.is_file():
            return None, None
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            if not isinstance(info, dict):
                raise TypeError("rosbag2_bagfile_information is not a mapping")
            listed = [str(p) for p in info.get("relative_file_paths") or []]
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as exc:
            return None, f"{meta}: unreadable ({type(exc).__name__}: {exc})"
        if self.path.is_file() and self.path.name not in listed:
            return None, None
        return info, None

    def custom_data(self) -> dict[str, str]:
        """metadata.yaml's ``custom_data``, else that of the MCAP's "rosbag2" metadata
        record (a complete file keeps a copy); {} when neither is readable."""
        info, _ = self.metadata()
        if info is not None and isinstance(info.get("custom_data"), dict):
            return {str(k): str(v) for k, v in info["custom_data"].items()}
        for file in self.files:
            try:
                with open(file, "rb") as f:
                    for record in make_reader(f).iter_metadata():
                        if record.name == "rosbag2":
                            inner = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
                            custom = inner.get("custom_data") if isinstance(inner, dict) else None
                            if isinstance(custom, dict):
                                return {str(k): str(v) for k, v in custom.items()}
            except Exception:  # a file without summary or index: no cheap way to the record
                continue
        return {}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Yield the messages (of ``topics``, if given) in file order."""
        wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
        for file in self.files:
            scan = _Scan()
            for record in self._records(file, scan):
                if type(record) is tuple:
                    channel_id, sequence, log_time, publish_time, data = record
                    channel = scan.channels.get(channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    schema = scan.schemas.get(channel.schema_id)
                    yield BagMessage(channel.topic, schema.name if schema else "", data,
                                     log_time, publish_time, sequence)
            if scan.problem and scan.problem not in self.problems:
                self.problems.append(scan.problem)

    def raw_messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, bytes, int]]:
        """``(topic, CDR bytes, log time ns)`` in file order: :meth:`messages` without an
        object per message, for readers that go through millions of them.  Once it is
        exhausted, ``read_counts`` holds how many messages of each topic (wanted or not)
        were readable, which for a damaged file can be fewer than :meth:`topics` says."""
        wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
        read: dict[str, int] = {}
        for file in self.files:
            scan = _Scan()
            names: dict[int, str | None] = {}  # channel id -> topic, None when not wanted
            for record in self._records(file, scan):
                if type(record) is tuple:
                    topic = names.get(record[0], "")
                    if topic == "":
                        channel = scan.channels.get(record[0])
                        if channel is None:
                            continue
                        topic = channel.topic if wanted is None or channel.topic in wanted else None
                        names[record[0]] = topic
                    if topic is not None:
                        yield topic, record[4], record[2]
            for channel_id, n in scan.counts.items():
                channel = scan.channels.get(channel_id)
                if channel is not None:
                    read[channel.topic] = read.get(channel.topic, 0) + n
            if scan.problem and scan.problem not in self.problems:
                self.problems.append(scan.problem)
        self.read_counts = read

    # -- internals

    @staticmethod
    def _resolve(path: Path) -> list[Path]:
        if not path.exists():
            raise BagError(f"no such bag: {path}")
        if path.is_file():
            files = [path]
        else:
            files = []
            meta = path / "metadata.yaml"
            if meta.is_file():
                try:
                    info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
                    files = [path / p for p in info.get("relative_file_paths", [])]
                    files = [f for f in files if f.is_file()]
                except Exception:
                    files = []
            files = files or sorted(path.glob("*.mcap"))
            if not files:
                raise BagError(f"no .mcap file in {path}")
        for file in files:
            with open(file, "rb") as f:
                if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
                    raise BagError(f"not an MCAP file: {file}")
        return files

    def _inspect(self, file: Path) -> _Scan:
        """Counts from the summary of a complete file, else from a scan of the stream."""
        scan = _summary(file)
        if scan is None:
            scan = _Scan()
            for _ in self._records(file, scan):
                pass
        if scan.problem:
            self.problems.append(scan.problem)
        return scan

    @staticmethod
    def _records(file: Path, scan: _Scan) -> Iterator[Any]:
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
            good = len(_MCAP_MAGIC)  # end of the last record read whole (a chunk is one record)
            try:
                if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
                    raise _Unreadable("no MCAP magic at the start")
                crc = zlib.crc32(_MCAP_MAGIC)  # of the data section, as DataEnd states it
                while True:
                    head = f.read(9)
                    if len(head) < 9:
                        raise EOFError("file ends between records")
                    opcode, length = _RECORD_HEAD.unpack(head)
                    if length > size - good - 9:
                        raise EOFError(f"a record of {length} bytes runs past the end of the file")
                    body = f.read(length)
                    if opcode == _OP_CHUNK:
                        items = _chunk_records(body)
                    elif opcode == _OP_MESSAGE:
                        items = [_message(body, 0, length)]
                    elif opcode in _PARSERS:
                        items = [_PARSERS[opcode](ReadDataStream(BytesIO(body)))]
                    else:  # indexes, statistics, metadata, attachments: not needed to read
                        items = []
                    if opcode == _OP_DATA_END:
                        expected = items[0].data_section_crc
                        if expected and expected != crc:
                            raise _Unreadable(f"data section CRC mismatch: {expected} stated, "
                                              f"{crc} read")
                    else:
                        crc = zlib.crc32(body, zlib.crc32(head, crc))
                    good = f.tell()
                    for item in items:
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
                        if f.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
                            raise _Unreadable("no closing magic")
                        return
            except Exception as exc:  # EOFError, struct.error, zstd/lz4 errors, CRC mismatch
                scan.problem = _damage(f, file.name, size, good, scan, exc)


class _Unreadable(ValueError):
    """A record that is whole but wrong (CRC, sizes, magic)."""


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F
_PARSERS = {_OP_SCHEMA: Schema.read, _OP_CHANNEL: Channel.read, _OP_DATA_END: DataEnd.read,
            _OP_FOOTER: Footer.read}


def _message(buf: bytes, start: int, length: int) -> tuple[int, int, int, int, bytes]:
    if length < _MESSAGE_HEAD.size:
        raise _Unreadable(f"a message record of {length} bytes")
    return (*_MESSAGE_HEAD.unpack_from(buf, start), buf[start + _MESSAGE_HEAD.size:start + length])


def _chunk_records(body: bytes) -> list[Any]:
    """The records of one chunk record, all or none: decompressed and CRC-checked first."""
    _, _, size, crc, name_len = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = body[pos:pos + name_len].decode()
    pos += name_len
    (records_len,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    packed = body[pos:pos + records_len]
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
            items.append(_PARSERS[opcode](ReadDataStream(BytesIO(data[pos:pos + length]))))
        pos += length
    return items


def _damage(f: BinaryIO, name: str, size: int, good: int, scan: _Scan, exc: Exception) -> str:
    """One sentence on why reading stopped after the whole record ending at byte ``good``."""
    after = f"after {scan.messages} messages"
    if scan.footer:
        return f"{name}: the closing magic after the footer is missing or damaged"
    if scan.data_end:
        return f"{name}: file ends without a footer in the summary section; all {scan.messages} messages are readable"
    if good >= size:
        return f"{name}: file ends without a footer {after}"
    f.seek(good)
    head = f.read(9)
    what = _RECORD_NAMES.get(head[0], f"record (opcode 0x{head[0]:02x})")
    if len(head) < 9 or good + 9 + struct.unpack("<Q", head[1:9])[0] > size:
        return f"{name}: file ends without a footer {after}; the last {what} was incomplete"
    detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return f"{name}: unreadable {what} at byte {good} of {size} {after} ({detail}); reading stopped there"


_RECORD_NAMES = {0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message",
                 0x06: "chunk", 0x07: "message index", 0x08: "chunk index", 0x09: "attachment",
                 0x0A: "attachment index", 0x0B: "statistics", 0x0C: "metadata",
                 0x0D: "metadata index", 0x0E: "summary offset", 0x0F: "data end"}


def _summary(file: Path) -> _Scan | None:
    """Read schemas, channels and counts from the summary section; None if there is none."""
    with open(file, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(_MCAP_MAGIC) + _FOOTER_LEN:
            return None
        f.seek(size - len(_MCAP_MAGIC) - _FOOTER_LEN)
        tail = f.read()
        if tail[-len(_MCAP_MAGIC):] != _MCAP_MAGIC or tail[0] != 0x02:
            return None
        summary_start, _, summary_crc = struct.unpack("<QQI", tail[9:29])
        if summary_start == 0:
            return None
        if summary_crc:
            f.seek(summary_start)
            body = f.read(size - len(_MCAP_MAGIC) - summary_start - 4)
            if zlib.crc32(body) != summary_crc:
                return None
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception:
            return None
    if summary is None or summary.statistics is None:
        return None
    scan = _Scan()
    scan.schemas = dict(summary.schemas)
    scan.channels = dict(summary.channels)
    scan.counts = dict(summary.statistics.channel_message_counts)
    scan.messages = summary.statistics.message_count
    scan.footer = True
    scan.from_summary = True
    return scan
