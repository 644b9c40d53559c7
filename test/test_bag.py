"""Bag I/O: rosbag2-style directory, ros2 MCAP profile, truncated-file reading."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import pytest
import yaml
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from rclpy.serialization import serialize_message as serialize  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension  # noqa: E402

from abgs_ros.io.bag import (  # noqa: E402
    METADATA_VERSION,
    BagError,
    BagReader,
    BagWriter,
    qos_profiles_yaml,
)
from abgs_ros.io.msgdefs import message_definition  # noqa: E402

SEPARATOR = "=" * 80  # rosbag2's line between the definitions of a ros2msg schema
STEPS = 150
DT_NS = 1_000_000  # 1 ms control period
QOS = qos_profiles_yaml()  # reliable, keep_all, volatile
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/wheel_speeds": "std_msgs/msg/Float64MultiArray",
    "/driver/steering_angle": "std_msgs/msg/Float64",
    "/vehicle/twist": "geometry_msgs/msg/TwistStamped",
    "/vehicle/pose": "geometry_msgs/msg/PoseStamped",
    "/vehicle/accel": "geometry_msgs/msg/AccelStamped",
}


def _stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _messages_of_step(k: int) -> list[tuple[str, object]]:
    t = k * DT_NS
    wheels = Float64MultiArray()
    wheels.layout.dim = [MultiArrayDimension(label="wheel", size=4, stride=4)]
    wheels.data = [30.0 - 0.01 * k + 0.25 * i for i in range(4)]
    twist = TwistStamped()
    twist.header.stamp, twist.header.frame_id = _stamp(t), "base_link"
    twist.twist.linear.x, twist.twist.linear.y, twist.twist.angular.z = (
        30.0 - 0.008 * k,
        1e-3 * k,
        -2e-4 * k,
    )
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = _stamp(t), "odom"
    pose.pose.position.x, pose.pose.position.y = 0.03 * k, 1e-5 * k * k
    pose.pose.orientation.z, pose.pose.orientation.w = 0.001 * k, 1.0
    accel = AccelStamped()
    accel.header.stamp, accel.header.frame_id = _stamp(t), "base_link"
    accel.accel.linear.x, accel.accel.angular.z = -8.0 - 1e-3 * k, 0.01 * k
    return [
        ("/clock", Clock(clock=_stamp(t))),
        ("/wheel_speeds", wheels),
        ("/driver/steering_angle", Float64(data=0.002 * k)),
        ("/vehicle/twist", twist),
        ("/vehicle/pose", pose),
        ("/vehicle/accel", accel),
    ]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A bag of STEPS lockstep steps; returns (directory, [(topic, msg, bytes, t_ns), ...])."""
    directory = tmp_path_factory.mktemp("runs") / "straight_dry-integrated-test"
    written = []
    with BagWriter(directory, chunk_size=8 * 1024) as writer:  # small chunks: several of them
        for topic, type_name in TOPICS.items():
            writer.add_topic(topic, type_name, QOS)
        for k in range(STEPS):
            for topic, msg in _messages_of_step(k):
                data = serialize(msg)
                writer.write(topic, data, k * DT_NS)
                written.append((topic, msg, data, k * DT_NS))
        assert writer.message_counts() == {topic: STEPS for topic in TOPICS}
        writer.close({"scenario": "straight_dry", "steps": STEPS})
        writer.close()  # idempotent
    return directory, written


def _assert_same_fields(original, decoded, path="msg"):
    """Compare an rclpy message field by field with an mcap_ros2 decoded one."""
    if hasattr(type(original), "get_fields_and_field_types"):
        for name in type(original).get_fields_and_field_types():
            _assert_same_fields(getattr(original, name), getattr(decoded, name), f"{path}.{name}")
    elif isinstance(original, (str, bytes, int, float, bool)):
        assert decoded == original, path
    else:  # sequences: list / array.array / numpy
        original, decoded = list(original), list(decoded)
        assert len(decoded) == len(original), path
        for i, (a, b) in enumerate(zip(original, decoded)):
            _assert_same_fields(a, b, f"{path}[{i}]")


def test_directory_layout(bag):
    directory, _ = bag
    assert sorted(p.name for p in directory.iterdir()) == [
        "metadata.yaml",
        f"{directory.name}_0.mcap",
    ]


def test_mcap_ros2_decodes_every_message_as_written(bag):
    directory, written = bag
    decoded = list(
        read_ros2_messages(str(directory / f"{directory.name}_0.mcap"), log_time_order=False)
    )
    assert len(decoded) == len(written) == STEPS * len(TOPICS)
    for (topic, original, _, t_ns), item in zip(written, decoded):
        assert item.channel.topic == topic
        assert item.schema.name == TOPICS[topic]
        assert item.log_time_ns == item.publish_time_ns == t_ns
        _assert_same_fields(original, item.ros_msg, topic)
    wheels = next(item.ros_msg for item in decoded if item.channel.topic == "/wheel_speeds")
    assert [(d.label, d.size) for d in wheels.layout.dim] == [("wheel", 4)]


def test_header_schemas_and_channels_follow_the_ros2_profile(bag):
    directory, _ = bag
    with open(directory / f"{directory.name}_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        assert "abgs_ros" in reader.get_header().library
        summary = reader.get_summary()
        rosbag2_records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(TOPICS.values())  # one schema per type
    for schema in schemas.values():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == message_definition(schema.name).text
    multi = schemas["std_msgs/msg/Float64MultiArray"].data.decode()
    assert multi.startswith("# This was originally provided as an example message.")
    assert f"\n{SEPARATOR}\nMSG: std_msgs/MultiArrayLayout\n" in multi
    assert f"\n{SEPARATOR}\nMSG: std_msgs/MultiArrayDimension\n" in multi
    assert multi.count("MSG: ") == 2
    twist = schemas["geometry_msgs/msg/TwistStamped"].data.decode()
    assert [line for line in twist.splitlines() if line.startswith("MSG: ")] == [
        "MSG: geometry_msgs/Twist",
        "MSG: geometry_msgs/Vector3",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert "MSG: builtin_interfaces/Time\n" in schemas["rosgraph_msgs/msg/Clock"].data.decode()
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert channel.metadata["offered_qos_profiles"] == QOS
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    assert summary.statistics.message_count == STEPS * len(TOPICS)
    # rosbag2 >= Jazzy keeps a copy of the bag metadata in the MCAP file itself
    assert len(rosbag2_records) == 1
    inner = yaml.safe_load(rosbag2_records[0].metadata["serialized_metadata"])
    assert inner["version"] == METADATA_VERSION and inner["message_count"] == STEPS * len(TOPICS)


def test_metadata_yaml_lists_every_topic_with_type_and_count(bag):
    directory, _ = bag
    info = yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    mcap_name = f"{directory.name}_0.mcap"
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == STEPS * len(TOPICS)
    assert info["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert info["duration"] == {"nanoseconds": (STEPS - 1) * DT_NS}
    assert info["relative_file_paths"] == [mcap_name]
    assert info["files"] == [
        {
            "path": mcap_name,
            "starting_time": {"nanoseconds_since_epoch": 0},
            "duration": {"nanoseconds": (STEPS - 1) * DT_NS},
            "message_count": STEPS * len(TOPICS),
        }
    ]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["custom_data"] == {"scenario": "straight_dry", "steps": str(STEPS)}
    assert info["ros_distro"]
    listed = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(listed) == set(TOPICS)
    for topic, entry in listed.items():
        meta = entry["topic_metadata"]
        assert meta["type"] == TOPICS[topic]
        assert meta["serialization_format"] == "cdr"
        assert entry["message_count"] == STEPS
        # version 9: a YAML sequence, not a string; enums by name
        assert meta["offered_qos_profiles"] == yaml.safe_load(QOS)
        assert meta["offered_qos_profiles"][0]["history"] == "keep_all"
        assert meta["type_description_hash"] == message_definition(TOPICS[topic]).type_hash
    assert sum(t["message_count"] for t in listed.values()) == info["message_count"]


def test_bag_reader_returns_identical_bytes_in_order(bag):
    directory, written = bag
    for path in (directory, directory / f"{directory.name}_0.mcap"):
        reader = BagReader(path)
        got = list(reader.messages())
        assert [(m.topic, m.data, m.log_time_ns) for m in got] == [
            (t, d, ns) for t, _, d, ns in written
        ]
        assert all(
            m.type_name == TOPICS[m.topic] and m.publish_time_ns == m.log_time_ns for m in got
        )
        assert [m.sequence for m in got if m.topic == "/clock"] == list(range(1, STEPS + 1))
        assert reader.problems == []
        assert reader.topics() == {
            topic: (type_name, QOS, STEPS) for topic, type_name in TOPICS.items()
        }
        assert reader.message_counts() == {topic: STEPS for topic in TOPICS}
    only = [m.topic for m in BagReader(directory).messages(topics=["/clock", "/vehicle/pose"])]
    assert only == [t for t, *_ in written if t in ("/clock", "/vehicle/pose")]


def test_truncated_bag_reads_what_is_there_and_reports_it(bag, tmp_path):
    directory, written = bag
    source = directory / f"{directory.name}_0.mcap"
    killed = tmp_path / "killed"  # as SIGKILL leaves it: no metadata.yaml, file cut mid-chunk
    killed.mkdir()
    data = source.read_bytes()
    (killed / source.name).write_bytes(data[: int(len(data) * 0.6)])

    reader = BagReader(killed)
    assert reader.problems and "without a footer" in reader.problems[0]
    got = list(reader.messages())
    assert 0 < len(got) < len(written)
    assert [(m.topic, m.data) for m in got] == [(t, d) for t, _, d, _ in written[: len(got)]]
    assert sum(reader.message_counts().values()) == len(got)
    assert f"after {len(got)} messages" in reader.problems[0]
    assert len(reader.problems) == 1  # reading again does not repeat the report


def test_bag_cut_at_a_record_boundary_or_in_the_summary(bag, tmp_path):
    directory, written = bag
    data = (directory / f"{directory.name}_0.mcap").read_bytes()
    header_only = tmp_path / "header_only.mcap"
    header_only.write_bytes(data[:8])
    reader = BagReader(header_only)
    assert list(reader.messages()) == [] and "after 0 messages" in reader.problems[0]
    no_footer = tmp_path / "no_footer.mcap"
    no_footer.write_bytes(data[:-40])  # summary present but footer and magic gone
    reader = BagReader(no_footer)
    assert len(list(reader.messages())) == len(written)
    assert reader.problems and "summary" in reader.problems[0]


def test_missing_or_foreign_path_raises_bag_error(tmp_path):
    with pytest.raises(BagError):
        BagReader(tmp_path / "does-not-exist")
    with pytest.raises(BagError):
        BagReader(tmp_path)  # an empty directory
    (tmp_path / "notes.mcap").write_text("not an mcap file")
    with pytest.raises(BagError):
        BagReader(tmp_path / "notes.mcap")
    assert issubclass(BagError, ValueError)


def test_writer_closed_early_or_by_an_exception_leaves_a_valid_bag(tmp_path):
    empty = BagWriter(tmp_path / "empty")
    empty.close()
    assert list(BagReader(tmp_path / "empty").messages()) == []
    assert BagReader(tmp_path / "empty").problems == []

    with pytest.raises(RuntimeError), BagWriter(tmp_path / "crash", bag_name="rec") as writer:
        writer.add_topic("/clock", "rosgraph_msgs/Clock", qos_profiles_yaml(10))
        writer.write("/clock", serialize(Clock(clock=Time(sec=1))), 1_000_000_000)
        raise RuntimeError("node stopped")
    reader = BagReader(tmp_path / "crash")
    assert reader.problems == [] and (tmp_path / "crash" / "rec_0.mcap").exists()
    assert reader.topics()["/clock"] == ("rosgraph_msgs/msg/Clock", qos_profiles_yaml(10), 1)
    with pytest.raises(BagError):
        writer.write("/clock", b"", 0)  # closed
    with pytest.raises(BagError):
        BagWriter(tmp_path / "crash", bag_name="rec")  # would overwrite


def test_close_from_a_signal_handler_inside_write_waits_for_the_message(tmp_path):
    writer = BagWriter(tmp_path / "sigterm")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    stock_add = writer._mcap.add_message

    def add_message_interrupted(**kwargs):  # as if SIGTERM's handler ran in the middle
        writer.close({"stopped_by": "SIGTERM"})
        assert not writer.closed  # deferred until the message is whole
        stock_add(**kwargs)

    writer.write("/clock", serialize(Clock(clock=Time(sec=1))), 1_000_000_000)
    writer._mcap.add_message = add_message_interrupted
    writer.write("/clock", serialize(Clock(clock=Time(sec=2))), 2_000_000_000)
    assert writer.closed
    reader = BagReader(tmp_path / "sigterm")
    assert reader.problems == [] and [m.log_time_ns for m in reader.messages()] == [
        10**9,
        2 * 10**9,
    ]
    info = yaml.safe_load((tmp_path / "sigterm" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["custom_data"] == {"stopped_by": "SIGTERM"}


_RECORDER = textwrap.dedent("""
    import os, signal, struct, sys
    from abgs_ros.io.bag import BagWriter
    def stop(signum, frame):
        raise SystemExit(0)
    signal.signal(signal.SIGTERM, stop)
    with BagWriter(sys.argv[1], chunk_size=4096) as writer:
        writer.add_topic("/driver/steering_angle", "std_msgs/msg/Float64")
        for k in range(400):
            # a serialized std_msgs/Float64: CDR little-endian encapsulation header, float64
            data = bytes([0, 1, 0, 0]) + struct.pack("<d", k)  # CDR header, float64
            writer.write("/driver/steering_angle", data, k * 1000)
            if k == 299:
                writer.flush()
        os.kill(os.getpid(), getattr(signal, sys.argv[2]))
""")


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_recorder_process_stopped_by_a_signal(tmp_path, how):
    root = Path(__file__).resolve().parents[1]
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    )
    run = subprocess.run(
        [sys.executable, "-c", _RECORDER, str(tmp_path / "bag"), how], env=env, timeout=60
    )
    reader = BagReader(tmp_path / "bag")
    got = list(reader.messages())
    count = len(got)
    assert [struct.unpack("<d", m.data[4:])[0] for m in got] == list(range(count))
    if how == "SIGTERM":  # the handler raises SystemExit, the with block closes the bag
        assert run.returncode == 0 and reader.problems == [] and count == 400
        assert (tmp_path / "bag" / "metadata.yaml").exists()
    else:  # nothing runs: what was flushed survives, the chunk in progress is lost
        assert run.returncode == -signal.SIGKILL
        assert 300 <= count < 400 and reader.problems
        assert not (tmp_path / "bag" / "metadata.yaml").exists()


def test_writer_rejects_misuse(tmp_path):
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/a", "std_msgs/msg/Float64")
        assert writer.add_topic("/a", "std_msgs/Float64") == writer.add_topic(
            "/a", "std_msgs/msg/Float64"
        )
        with pytest.raises(BagError):
            writer.add_topic("/a", "std_msgs/msg/Float64MultiArray")
        with pytest.raises(BagError):
            writer.write("/unknown", b"\x00\x01\x00\x00", 0)
        with pytest.raises(ValueError):
            writer.add_topic("/b", "std_msgs/msg/Float64", "not: [a list")
        with pytest.raises(LookupError):
            writer.add_topic("/c", "no_such_msgs/msg/Thing")


def test_qos_profile_yaml():
    (keep_last,) = yaml.safe_load(qos_profiles_yaml(25, reliability="best_effort"))
    assert keep_last["history"] == "keep_last" and keep_last["depth"] == 25
    assert keep_last["reliability"] == "best_effort" and keep_last["durability"] == "volatile"
    assert keep_last["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert list(keep_last) == [
        "history",
        "depth",
        "reliability",
        "durability",
        "deadline",
        "lifespan",
        "liveliness",
        "liveliness_lease_duration",
        "avoid_ros_namespace_conventions",
    ]
    assert yaml.safe_load(QOS)[0]["history"] == "keep_all"
    with pytest.raises(ValueError):
        qos_profiles_yaml(0)


def test_raw_messages_and_what_the_file_claims(bag, tmp_path):
    directory, written = bag
    reader = BagReader(directory)
    assert reader.read_counts is None  # nothing read yet
    raw = list(reader.raw_messages(["/clock", "/vehicle/pose"]))
    assert raw == [(t, d, ns) for t, _, d, ns in written if t in ("/clock", "/vehicle/pose")]
    assert reader.read_counts == {topic: STEPS for topic in TOPICS}  # every topic, wanted or not
    assert reader.summary_counts() == {topic: STEPS for topic in TOPICS}
    info, problem = reader.metadata()
    assert problem is None and info["message_count"] == STEPS * len(TOPICS)
    assert reader.custom_data() == {"scenario": "straight_dry", "steps": str(STEPS)}
    # a cut file: no summary to claim anything, and fewer messages readable than written
    cut = tmp_path / "cut.mcap"
    data = (directory / f"{directory.name}_0.mcap").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    reader = BagReader(cut)
    assert reader.summary_counts() is None and reader.metadata() == (None, None)
    n = sum(1 for _ in reader.raw_messages())
    assert 0 < n < len(written) and sum(reader.read_counts.values()) == n
    assert len(reader.problems) == 1 and f"after {n} messages" in reader.problems[0]
