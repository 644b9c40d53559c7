"""BagReader: the messages of a bag directory or of one .mcap file, and what damaged them.

It reads a bag written by :class:`~abgs_ros.io.bag_writer.BagWriter`, or any
ros2-profile MCAP file, in file order, and copes with a file cut short (a recorder
killed with SIGKILL: no summary, no footer, a partial last chunk) or damaged (a chunk
that fails its CRC or does not decompress) by returning what is readable up to the
damage and listing what was wrong in ``reader.problems``.  The records are parsed by
:mod:`.mcap_records`, which streams: memory holds one chunk, whatever the bag's size.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from mcap.reader import make_reader

from .bag_format import BagError
from .mcap_records import MAGIC, Scan, read_records, read_summary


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
        self.problems: list[str] = []
        self.files = self._resolve(self.path, self.problems)
        self.read_counts: dict[str, int] | None = None  # set by a whole raw_messages() pass
        self._scans: dict[Path, Scan] = {}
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
                out[channel.topic] = TopicInfo(
                    prev.type_name if prev else type_name,
                    prev.offered_qos_profiles if prev else qos,
                    count,
                )
        return out

    def message_encodings(self) -> dict[str, str]:
        """topic -> its channel's message encoding ("cdr" in a ROS 2 bag)."""
        return {
            channel.topic: channel.message_encoding
            for scan in self._scans.values()
            for channel in scan.channels.values()
        }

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
            info = _information(meta)
            if not isinstance(info, dict):
                raise TypeError("rosbag2_bagfile_information is not a mapping")
            listed = [str(p) for p in info.get("relative_file_paths") or []]
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as exc:
            # one line: a YAML error's text spans several (the marked source line)
            first = " ".join(str(exc).split())
            return None, f"{meta}: unreadable ({type(exc).__name__}: {first})"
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
            scan = Scan()
            for record in read_records(file, scan):
                if type(record) is tuple:
                    channel_id, sequence, log_time, publish_time, data = record
                    channel = scan.channels.get(channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    schema = scan.schemas.get(channel.schema_id)
                    yield BagMessage(
                        channel.topic,
                        schema.name if schema else "",
                        data,
                        log_time,
                        publish_time,
                        sequence,
                    )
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
            scan = Scan()
            names: dict[int, str | None] = {}  # channel id -> topic, None when not wanted
            for record in read_records(file, scan):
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
    def _resolve(path: Path, problems: list[str]) -> list[Path]:
        """The files to read; a file metadata.yaml lists but the directory lacks is a
        problem (a split bag read in part, or another run's file read in its place)."""
        if not path.exists():
            raise BagError(f"no such bag: {path}")
        if path.is_file():
            files = [path]
        else:
            files = []
            meta = path / "metadata.yaml"
            if meta.is_file():
                try:
                    listed = [path / p for p in _information(meta).get("relative_file_paths", [])]
                except Exception:  # unusable metadata.yaml: metadata() says why
                    listed = []
                files = [f for f in listed if f.is_file()]
                problems.extend(
                    f"metadata.yaml lists {f.name}, which is not in {path}"
                    for f in listed
                    if not f.is_file()
                )
                if listed and not files:
                    raise BagError(
                        f"no file of the bag in {path}: metadata.yaml lists "
                        + ", ".join(f.name for f in listed)
                    )
            files = files or sorted(path.glob("*.mcap"))
            if not files:
                raise BagError(f"no .mcap file in {path}")
        for file in files:
            with open(file, "rb") as f:
                if f.read(len(MAGIC)) != MAGIC:
                    raise BagError(f"not an MCAP file: {file}")
        return files

    def _inspect(self, file: Path) -> Scan:
        """Counts from the summary of a complete file, else from a scan of the stream."""
        scan = read_summary(file)
        if scan is None:
            scan = Scan()
            for _ in read_records(file, scan):
                pass
        if scan.problem:
            self.problems.append(scan.problem)
        return scan


def _information(meta: Path) -> Any:
    """The ``rosbag2_bagfile_information`` of a metadata.yaml (KeyError, YAMLError, ...)."""
    return yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
