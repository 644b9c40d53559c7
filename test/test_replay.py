"""Replay: every recorded message back on the wire, in order, byte-identical, with /clock."""

import os
import re
import subprocess
import sys
import threading
import time

import pytest
from conftest import next_domain_id

from abgs_ros.io.bag import BagReader
from abgs_ros.model.params import load_config
from abgs_ros.ros.tools.launcher import run_graph

DOMAIN, LISTENER_DOMAIN = next_domain_id(), next_domain_id()


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "straight_dry"
    run_graph(load_config(), "straight_dry", "abs", out, domain_id=DOMAIN)
    return out


def replay_process(args, domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen(
        [sys.executable, "-m", "abgs_ros.ros.tools.replay_node", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


class Listener:
    """Raw subscriptions on every topic of the bag, in this process."""

    def __init__(self, topics, domain):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from abgs_ros.ros.tools.replay_node import qos_from_profile
        from abgs_ros.ros.transport.contract import message_class
        from abgs_ros.ros.transport.env import ensure_localhost_discovery

        ensure_localhost_discovery()  # the same discovery range as the replay process
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("replay_listener", context=self.context)
        self.received = []
        self.lock = threading.Lock()
        from rclpy.qos import HistoryPolicy

        for name, info in topics.items():
            qos = qos_from_profile(info.offered_qos_profiles)
            qos.history = HistoryPolicy.KEEP_ALL  # a subscriber that wants every message
            self.node.create_subscription(
                message_class(info.type_name),
                name,
                lambda data, n=name: self._got(n, data),
                qos,
                raw=True,
            )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _got(self, topic, data):
        with self.lock:
            self.received.append((topic, bytes(data)))

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        import rclpy

        self.running = False
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_replay(args, timeout=120):
    proc = replay_process(args, LISTENER_DOMAIN)
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
    return proc.returncode, err


def test_rate_zero_delivers_everything_in_order(bag):
    reader = BagReader(bag)
    expected = [(m.topic, m.data) for m in reader.messages()]
    listener = Listener(reader.topics(), LISTENER_DOMAIN)
    try:
        time.sleep(0.5)
        code, err = run_replay([str(bag), "--rate", "0", "--wait-for-subscribers", "1"])
        assert code == 0, err
        deadline = time.monotonic() + 30
        while len(listener.received) < len(expected) and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        listener.close()
    got = listener.received
    counts = {}
    for t, _ in got:
        counts[t] = counts.get(t, 0) + 1
    assert counts == {t: n for t, n in reader.message_counts().items() if n}
    for topic in reader.topics():
        assert [d for t, d in got if t == topic] == [d for t, d in expected if t == topic], topic
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    clock = [deserialize_message(d, Clock).clock for t, d in got if t == "/clock"]
    ns = [c.sec * 10**9 + c.nanosec for c in clock]
    assert len(ns) == reader.message_counts()["/clock"] and all(b > a for a, b in zip(ns, ns[1:]))


def test_rate_one_is_real_time(bag):
    code, err = run_replay([str(bag), "--rate", "1"])
    assert code == 0, err
    seconds = float(re.search(r"messages on \d+ topics in ([0-9.]+) s", err).group(1))
    sim = BagReader(bag).message_counts()["/clock"] * 0.001
    assert abs(seconds - sim) / sim < 0.10


def test_truncated_bag_replays_what_is_readable(bag, tmp_path):
    cut = tmp_path / "cut"
    cut.mkdir()
    source = next(bag.glob("*.mcap"))
    data = source.read_bytes()
    (cut / source.name).write_bytes(data[: int(len(data) * 0.6)])
    readable = sum(1 for _ in BagReader(cut).messages())
    assert 0 < readable < sum(BagReader(bag).message_counts().values())
    code, err = run_replay([str(cut), "--rate", "0"])
    # what is readable goes out, and the exit status says the bag was not whole (it was
    # 0, as if the run had been replayed)
    assert code == 1, err
    assert f"replay: {readable} messages" in err and "incomplete" in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("replay: error: the bag") and "damaged" in last, err


def test_missing_bag_is_bad_input(tmp_path):
    code, err = run_replay([str(tmp_path / "nothing"), "--rate", "0"])
    assert code == 2 and "error" in err and "Traceback" not in err


def _json_mcap(path) -> None:
    """An MCAP file of another tool: a JSON channel with a JSON Schema."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("Point", "jsonschema", b'{"type": "object"}')
        channel = writer.register_channel("/point", "json", schema)
        writer.add_message(channel, log_time=1, data=b'{"x": 1}', publish_time=1)
        writer.finish()


def test_a_bag_of_another_tool_is_one_line_of_bad_input(tmp_path):
    """A JSON channel was a traceback (exit 1); publishing it as CDR would be garbage."""
    _json_mcap(tmp_path / "json.mcap")
    code, err = run_replay([str(tmp_path / "json.mcap"), "--rate", "0"])
    assert code == 2 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("replay: error: /point is not a ROS 2 topic")


@pytest.mark.parametrize(
    "value, says", [("0", "rate: wrong type"), ("-5.0", "rate: -5 is out of range")]
)
def test_the_ros_entry_point_checks_the_rate(bag, value, says):
    """``-p rate:=0`` (an integer) was a traceback; ``-p rate:=-5.0`` replayed as fast as
    possible, exit 0."""
    code, err = run_replay(["--ros-args", "-p", f"bag:={bag}", "-p", f"rate:={value}"], 60)
    assert code == 2 and "Traceback" not in err, err
    assert says in err.strip().splitlines()[-1], err


def test_a_bag_of_a_run_that_did_not_finish_is_no_success(bag, tmp_path):
    """A whole file of an interrupted (or failed) run: everything is published, and the
    replay says the run did not finish, exit 1 (it said nothing, exit 0)."""
    import shutil

    import yaml

    stopped = tmp_path / "stopped"
    shutil.copytree(bag, stopped)
    meta = yaml.safe_load((stopped / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["custom_data"]["abgs_status"] = "interrupted"
    (stopped / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    total = sum(BagReader(stopped).message_counts().values())
    code, err = run_replay([str(stopped), "--rate", "0"])
    assert code == 1, err
    assert f"replay: {total} messages" in err
    assert "did not finish (abgs_status: interrupted)" in err.strip().splitlines()[-1], err
