"""BagWriter: a rosbag2-style bag directory of one MCAP file plus metadata.yaml.

The writer takes already-serialized CDR bytes (e.g. from an rclpy raw subscription) and
does not import rclpy; the layout it writes is described in :mod:`.bag`.  A writer
closed at any point, dropped without closing, or still open at interpreter exit leaves
a valid bag.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import threading
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer

from .bag_format import (
    LIBRARY,
    MESSAGE_ENCODING,
    METADATA_VERSION,
    PROFILE,
    SCHEMA_ENCODING,
    BagError,
    dump_yaml,
    parse_qos,
)
from .msgdefs import message_definition, normalize_type_name

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}

_open_writers: weakref.WeakSet[BagWriter] = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:  # a safety net: a writer never closed still ends valid
    for writer in list(_open_writers):
        with contextlib.suppress(Exception):
            writer.close()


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
        self._file: BinaryIO = open(self.mcap_path, "wb")  # noqa: SIM115 - closed by close()
        try:
            self._mcap = Writer(
                self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression]
            )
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

    def _add_topic(
        self, topic: str, type_name: str, offered_qos_profiles: str, definition: str | None
    ) -> int:
        self._check_open()
        type_name = normalize_type_name(type_name)
        if topic in self._topics:
            known = self._topics[topic]
            if known.type_name != type_name:
                raise BagError(f"topic {topic} already registered as {known.type_name}")
            return known.channel_id
        parse_qos(offered_qos_profiles)  # validate early: close() must not fail on it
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

    def write(
        self, topic: str, serialized: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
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
                first = self._start_ns is None
                self._start_ns = log_time_ns if first else min(self._start_ns, log_time_ns)
                self._end_ns = log_time_ns if first else max(self._end_ns, log_time_ns)
            finally:
                self._busy = False
                if self._close_request is not None:
                    self.close(*self._close_request)

    def write_many(self, topic: str, messages: list, first_log_time_ns: int, step_ns: int) -> None:
        """Append messages of one topic at log times ``first + i * step`` (a recorder's
        batch of one topic's steps)."""
        for i, data in enumerate(messages):
            self.write(topic, data, first_log_time_ns + i * step_ns)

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
        if self._start_ns is None:
            duration = 0
        else:
            duration = self._end_ns - self._start_ns  # type: ignore[operator]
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
                        "offered_qos_profiles": parse_qos(t.qos),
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
        serialized = dump_yaml(info)
        try:
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized})
            self._mcap.finish()
            self._file.flush()
            with contextlib.suppress(OSError):  # e.g. a pipe or a file system without fsync
                os.fsync(self._file.fileno())
        finally:
            self._file.close()
        tmp = self.metadata_path.with_name(self.metadata_path.name + ".tmp")
        try:
            tmp.write_text(dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
            os.replace(tmp, self.metadata_path)
        except OSError as exc:  # a full disk: no half metadata.yaml, and the path named
            tmp.unlink(missing_ok=True)
            if exc.filename is None:
                exc.filename = str(self.metadata_path)
            raise

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # a writer dropped without close() still leaves a valid bag
        if getattr(self, "_closed", True) is False:
            with contextlib.suppress(Exception):
                self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag writer for {self.mcap_path} is closed")
