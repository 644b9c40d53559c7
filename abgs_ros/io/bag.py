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

This module is the public face; the code lives in one module per concept:

===================  ==============================================================
:mod:`.bag_format`   rosbag2 names, :class:`BagError`, QoS strings, metadata YAML
:mod:`.bag_writer`   :class:`BagWriter`
:mod:`.bag_reader`   :class:`BagReader`, :class:`BagMessage`, :class:`TopicInfo`
:mod:`.mcap_records` MCAP records parsed with ``struct``, CRCs, damage sentences
===================  ==============================================================
"""

from __future__ import annotations

from .bag_format import METADATA_VERSION, BagError, qos_profiles_yaml
from .bag_reader import BagMessage, BagReader, TopicInfo
from .bag_writer import BagWriter

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagWriter",
    "TopicInfo",
    "METADATA_VERSION",
    "qos_profiles_yaml",
]
