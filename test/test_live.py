"""``abgs run --live`` and ``abgs replay --live`` (issue 14): a plain WebSocket client
with the Foxglove subprotocol subscribes to every channel the run's server advertises
and receives exactly one message per step on every per-step topic, each decoding with
mcap_ros2 from the advertised schema to the values of the run's own series or bag.

Not racy: ``--live-wait`` holds step 0 until the client subscribed to every channel,
and the server closes only once the client left (io/live.py); the client leaves once
it holds the run's known number of messages (the in-process reference run's steps).
"""

from __future__ import annotations

import json
import math
import signal
import socket
import sys
from pathlib import Path

import pytest
from conftest import REPO_ROOT, python_cmd

from abgs_ros.io import runbag
from abgs_ros.io.live import LiveServer
from abgs_ros.io.live_client import Viewer
from abgs_ros.sim.timeseries import COLUMNS, TimeSeries

SCENARIO = "straight_dry"
STEP_TOPICS = [topic for topic, _ in runbag.STEP_TOPICS]
#: metrics that measure the machine, not the run
TIMING = (
    "wall_time_s",
    "real_time_factor",
    "median_step_us",
    "recorder_held_s",
    "recorder_max_lag_steps",
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def abgs(*args) -> list:
    return python_cmd("-m", "abgs_ros.cli", *args)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The in-process run without --live: its series and metrics are the truth."""
    import subprocess

    out = tmp_path_factory.mktemp("reference") / "run"
    subprocess.run(abgs("run", "--scenario", SCENARIO, "--out", out), check=True, cwd=REPO_ROOT)
    series = TimeSeries.read_csv(out / "timeseries.csv")
    return out, series, json.loads((out / "metrics.json").read_text())


def expected(steps: int) -> dict[str, int]:
    return {**{t: steps for t in STEP_TOPICS}, "/diagnostics/run_status": 2}


def watched(spawn, cmd, expect: dict, env=None) -> tuple[Viewer, object]:
    """Start ``cmd`` (which serves with --live-wait on the port last in ``cmd``'s
    --live), watch it to the end; returns (viewer, process)."""
    port = int(str(cmd[cmd.index("--live") + 1]).rsplit(":", 1)[1])
    proc = spawn(cmd, env=env)
    viewer = Viewer(port, expect)
    viewer.start()
    assert proc.wait(timeout=600) == 0, proc.err()
    viewer.join(timeout=60)
    assert viewer.error is None, viewer.error
    assert not viewer.is_alive()
    return viewer, proc


def decoded(viewer: Viewer, topic: str) -> list:
    """Every message of ``topic`` decoded by mcap_ros2 from the advertised schema."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    name, encoding, text = viewer.schemas()[topic]
    assert encoding == "ros2msg"
    schema = Schema(id=1, name=name, encoding=encoding, data=text.encode())
    decoder = DecoderFactory().decoder_for("cdr", schema)
    return [decoder(data) for _, data in viewer.messages[topic]]


def check_stream(viewer: Viewer, series: TimeSeries, period_ns: int) -> None:
    """One message per step per per-step topic, at the step's simulated time, equal to
    the series; every channel decodes; the markers and /diagnostics are there."""
    steps = len(series)
    for topic in STEP_TOPICS:
        got = viewer.messages[topic]
        assert len(got) == steps, topic
        assert [t for t, _ in got] == [k * period_ns for k in range(steps)], topic
    col = {name: series.columns()[j] for j, name in enumerate(COLUMNS)}
    slip = [m.data for m in decoded(viewer, "/wheel_slip")]
    assert [s[0] for s in slip] == list(col["slip_fl"])
    assert [s[3] for s in slip] == list(col["slip_rr"])
    targets = [m.data[1] for m in decoded(viewer, "/diagnostics/slip_target")]
    assert targets == list(col["slip_target_fr"])
    poses = decoded(viewer, "/vehicle/pose")
    assert [p.pose.position.x for p in poses] == list(col["x_m"])
    torque = [m.data[2] for m in decoded(viewer, "/brake_torque")]
    assert torque == list(col["torque_cmd_nm_rl"])
    speed = [m.twist.linear.x for m in decoded(viewer, "/vehicle/twist")]
    assert speed == list(col["vx_mps"])
    for topic in viewer.messages:
        decoded(viewer, topic)  # every payload of every channel decodes
    markers = decoded(viewer, "/markers")
    assert len(markers) >= math.floor((steps - 1) * period_ns / 50e6)
    kinds = {m.ns for m in markers[-1].markers}
    assert kinds == {"body", "wheels", "driven_path", "intended_path"}
    assert all(m.header.frame_id == "odom" for m in markers[-1].markers)
    last = decoded(viewer, "/diagnostics")[-1]
    run = next(s for s in last.status if s.name == "abgs/run")
    assert dict((v.key, v.value) for v in run.values)["state"] == "finished"


def test_inprocess_run_streams_every_step(spawn, tmp_path, reference):
    out, series, metrics = reference
    port = free_port()
    cmd = abgs(
        "run", "--scenario", SCENARIO, "--out", tmp_path / "live",
        "--live", f"127.0.0.1:{port}", "--pace", "0", "--live-wait", "120",
    )  # fmt: skip
    viewer, proc = watched(spawn, cmd, expected(len(series)))
    check_stream(viewer, series, 1_000_000)
    assert f"ws://127.0.0.1:{port} (loopback only)" in proc.err()
    live = json.loads((tmp_path / "live" / "metrics.json").read_text())
    assert {k: v for k, v in live.items() if k not in TIMING} == {
        k: v for k, v in metrics.items() if k not in TIMING
    }  # --live changes no number of the run


def test_composed_graph_run_streams_every_step(spawn, tmp_path, reference, ros_domain):
    """The composed layout; split and processes write through the same RunTee in the
    recorder's own process (ros/nodes/recorder_node.py), without the helper."""
    from abgs_ros.io.bag_series import series_from_bag
    from abgs_ros.model.params import load_config

    _, series, metrics = reference
    port, out = free_port(), tmp_path / "graph"
    cmd = abgs(
        "run", "--engine", "graph", "--scenario", SCENARIO, "--out", out,
        "--live", f"127.0.0.1:{port}", "--pace", "0", "--live-wait", "120",
    )  # fmt: skip
    viewer, _ = watched(spawn, cmd, expected(len(series)), env=ros_domain)
    check_stream(viewer, series_from_bag(out, load_config()), 1_000_000)
    graph = json.loads((out / "metrics.json").read_text())
    for key in ("stopping_distance_m", "path_deviation_m", "steps"):
        assert graph[key] == metrics[key]
    check_bag_diagnostics(out)


def check_bag_diagnostics(out: Path) -> None:
    """/diagnostics in the bag decodes as DiagnosticArray with rosbags and mcap_ros2, and
    says the run finished; /markers is in the bag too."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    mcap_file = next(out.glob("*.mcap"))
    arrays = [m.ros_msg for m in read_ros2_messages(str(mcap_file), topics=["/diagnostics"])]
    assert arrays and type(arrays[-1]).__name__ == "DiagnosticArray"
    run = next(s for s in arrays[-1].status if s.name == "abgs/run")
    assert dict((v.key, v.value) for v in run.values)["state"] == "finished"
    assert {s.name for s in arrays[-1].status} >= {"abgs/plant", "abgs/slip_controller"}
    store = get_typestore(Stores.LATEST)
    with Reader(out) as reader:
        connections = [c for c in reader.connections if c.topic == "/diagnostics"]
        states = []
        for connection, _, raw in reader.messages(connections=connections):
            msg = store.deserialize_cdr(raw, connection.msgtype)
            states += [v.value for s in msg.status for v in s.values if v.key == "state"]
        assert states[-1] == "finished"
        assert any(c.topic == "/markers" for c in reader.connections)


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_the_markers_are_on_the_ros_graph(spawn, tmp_path, ros_domain, layout):
    """While a graph runs, an outside process echoes ``<namespace>/markers`` (the abgs
    topic tool; ``ros2 topic echo`` subscribes the same way): MarkerArrays in the odom
    frame, each the very array the bag holds at its stamp."""
    import yaml
    from mcap_ros2.reader import read_ros2_messages

    out, namespace = tmp_path / "run", "/view_ns"
    echo = spawn(
        python_cmd(
            "-m", "abgs_ros.ros.tools.topic_tool", "echo", f"{namespace}/markers",
            "--count", "3", "--timeout", "90", "--full-length",
        ),
        env=ros_domain,
    )  # fmt: skip
    # coasting, seconds of wall time for the echo to find the topic: 20 s composed, 10 s
    # in four processes (they step at about real time)
    duration_s = 10.0 if layout == "processes" else 20.0
    run = spawn(
        abgs(
            "run", "--engine", "graph", "--layout", layout, "--scenario", SCENARIO,
            "--namespace", namespace, "--out", out,
            "--set", f"scenarios.{SCENARIO}.brake_request_nm=0",
            "--set", f"scenarios.{SCENARIO}.duration_s={duration_s}",
        ),
        env=ros_domain,
    )  # fmt: skip
    assert echo.wait(timeout=120) == 0, echo.err()
    assert run.wait(timeout=120) == 0, run.err()
    echoed = [yaml.safe_load(d) for d in echo.out().split("---") if d.strip()]
    assert len(echoed) == 3
    mcap_file = next(out.glob("*.mcap"))
    in_bag = {
        m.log_time_ns: m.ros_msg for m in read_ros2_messages(str(mcap_file), topics=["/markers"])
    }
    for array in echoed:
        stamp = array["markers"][0]["header"]["stamp"]
        recorded = in_bag[stamp["sec"] * 1_000_000_000 + stamp["nanosec"]]
        assert [m["ns"] for m in array["markers"]] == [m.ns for m in recorded.markers]
        assert {m["header"]["frame_id"] for m in array["markers"]} == {"odom"}
        for got, want in zip(array["markers"], recorded.markers):
            position = got["pose"]["position"]
            assert (position["x"], position["y"]) == (want.pose.position.x, want.pose.position.y)
            assert got["color"]["g"] == pytest.approx(want.color.g)
            assert len(got["points"]) == len(want.points)


def test_replay_streams_the_bag(spawn, tmp_path, reference, ros_domain):
    """A bag (io/runbag.py's, as a graph run's) replayed with --live: every message of
    the bag, once, decoding to the series."""
    from abgs_ros.io.bag import BagReader

    _, series, _ = reference
    bag = tmp_path / "bag"
    runbag.write_run_bag(series, bag, 0.001, SCENARIO, "integrated")
    counts = BagReader(bag).message_counts()
    port = free_port()
    cmd = abgs("replay", bag, "--rate", "0", "--live", f"127.0.0.1:{port}", "--live-wait", "120")
    viewer, _ = watched(spawn, cmd, counts, env=ros_domain)
    assert {t: len(m) for t, m in viewer.messages.items()} == counts
    slip = [m.data[2] for m in decoded(viewer, "/wheel_slip")]
    assert slip == list(series.columns()[COLUMNS.index("slip_rl")])


def test_a_busy_port_is_one_line_and_status_1(tmp_path):
    import subprocess

    port = free_port()
    server = LiveServer("127.0.0.1", port)
    server.serve()
    try:
        cmd = abgs("run", "--scenario", SCENARIO, "--out", tmp_path / "r", "--live", f"{port}")
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)
    finally:
        server.close(0.0)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use" in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "r" / "metrics.json").exists()


def serving(port: int) -> bool:
    """The live server is up (accepts a connection): the run waits for a viewer."""
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


WAIT_STOPS = [
    ("inprocess", signal.SIGINT, 130),
    ("inprocess", signal.SIGTERM, 143),
    ("inprocess", signal.SIGHUP, 129),
    ("graph", signal.SIGINT, 130),
]


@pytest.mark.parametrize(
    "engine, sig, status", WAIT_STOPS, ids=[f"{e}-{s.name}" for e, s, _ in WAIT_STOPS]
)
def test_a_stop_signal_ends_the_wait_for_a_viewer(spawn, ros_domain, tmp_path, engine, sig, status):
    """``--live-wait 120`` and nobody connects: a stop signal ends the run within
    seconds, with its status and one line, and no bag (it used to wait out the 120 s
    in-process and end on "no viewer subscribed", status 1; the graph's recorder was
    killed waiting for its bag writer's helper, leaving a 0-byte .mcap that abgs run
    said "holds the bag up to the interruption")."""
    from test_signals import stop_and_check, wait_for

    out, port = tmp_path / "run", free_port()
    proc = spawn(
        abgs(
            "run", "--engine", engine, "--scenario", SCENARIO, "--mode", "abs", "--out", out,
            "--live", f"127.0.0.1:{port}", "--live-wait", "120",
        ),
        env=ros_domain,
    )  # fmt: skip
    wait_for(lambda: serving(port) or proc.poll() is not None, 90, "the live server")
    assert proc.poll() is None, proc.err()
    lines = stop_and_check(proc, [sig], status, settle_s=8.0)
    assert lines[-1].startswith(f"abgs: interrupted by {sig.name}"), lines
    assert not any("error" in line for line in lines), lines
    if engine == "graph":
        assert lines[-1].endswith("no bag written"), lines
    assert not (out / "metrics.json").exists() and not (out / "timeseries.csv").exists()
    assert not any(out.glob("*.mcap")) and not (out / "metadata.yaml").exists()


def test_a_watched_run_stops_without_waiting_for_its_viewer(spawn, tmp_path):
    """A stop signal while a viewer watches (and would stay): the run ends within
    seconds, not once the viewer left or ``--live-wait`` ran out (it used to wait the
    120 s for the viewer to leave before it said "interrupted")."""
    from test_signals import stop_and_check, wait_for

    out, port = tmp_path / "run", free_port()
    proc = spawn(
        abgs(
            "run", "--scenario", SCENARIO, "--mode", "abs", "--out", out,
            "--live", f"127.0.0.1:{port}", "--live-wait", "120",
        )
    )  # fmt: skip
    viewer = Viewer(port, {"/wheel_slip": 10**9})  # never has them all: never leaves
    viewer.start()
    wait_for(lambda: viewer.messages.get("/wheel_slip"), 90, "the viewer's first messages")
    assert proc.poll() is None, proc.err()
    lines = stop_and_check(proc, [signal.SIGINT], 130, settle_s=8.0)
    assert lines[-1] == "abgs: interrupted by SIGINT", lines
    assert not (out / "metrics.json").exists() and not (out / "timeseries.csv").exists()


def test_the_live_helper_ends_quietly_when_its_parent_has_gone(tmp_path):
    """The in-process live view's helper (io/bag_sink.py), its parent gone before the
    answer to "open" (a stop signal while the helper starts): no traceback (it used to
    print two BrokenPipeErrors, answering on the closed pipe, then again in the handler
    of that failure), and it ends at once."""
    import os
    import pickle
    import subprocess
    from multiprocessing.connection import Connection

    from abgs_ros.io.run_tee import ViewOptions

    to_child_r, to_child_w = os.pipe()
    from_child_r, from_child_w = os.pipe()
    helper = subprocess.Popen(
        python_cmd("-m", "abgs_ros.io.bag_sink", str(to_child_r), str(from_child_w)),
        pass_fds=(to_child_r, from_child_w),
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    os.close(to_child_r)
    os.close(from_child_w)
    os.close(from_child_r)  # the parent has gone: nobody reads the answers
    view = ViewOptions(("127.0.0.1", free_port()), 0.0, None, background=True)
    requests = Connection(to_child_w, readable=False)
    requests.send_bytes(pickle.dumps(("open", None, False, view)))
    try:
        _, err = helper.communicate(timeout=60)
    finally:
        requests.close()
        if helper.poll() is None:
            helper.kill()
    assert "Traceback" not in err and "Error" not in err, err


def test_addresses_default_to_loopback():
    from abgs_ros.io.live import DEFAULT_ADDRESS, parse_address

    assert DEFAULT_ADDRESS == "127.0.0.1:8765"
    assert parse_address("9000") == ("127.0.0.1", 9000)
    assert parse_address(":9001") == ("127.0.0.1", 9001)
    assert parse_address("0.0.0.0:9002") == ("0.0.0.0", 9002)
    assert parse_address("[::1]:9003") == ("::1", 9003)
    with pytest.raises(Exception, match="port"):
        parse_address("localhost:99999")


def test_diagnostics_carry_a_fallback():
    from rclpy.serialization import deserialize_message

    from abgs_ros.io.diagnostics import WARN, RunDiagnostics
    from abgs_ros.ros.transport.contract import DIAGNOSTICS, message_class

    d = RunDiagnostics("run1", SCENARIO, "integrated")
    d.event(
        {
            "kind": "fallback",
            "controller": "slip_controller",
            "fallback": "driver request",
            "reason": "no brake_torque within 2 s",
            "time_s": 1.5,
        }
    )
    d.state, d.steps = "finished", 10
    msg = deserialize_message(d.encode(10_000_000), message_class(DIAGNOSTICS.type_name))
    status = {s.name: s for s in msg.status}
    assert status["abgs/run"].level == bytes([WARN])
    values = {v.key: v.value for v in status["abgs/run"].values}
    assert values["fallbacks"] == "1" and "slip_controller" in values["fallback_0"]
    assert status["abgs/slip_controller"].level == bytes([WARN])
    assert "driver request" in status["abgs/slip_controller"].message


def test_layout_names_only_topics_the_run_publishes():
    """docs/foxglove-layout.json is valid JSON, and every topic it names is one a run's
    bag and live view carry."""
    from abgs_ros.ros.transport import contract

    layout = json.loads((REPO_ROOT / "docs" / "foxglove-layout.json").read_text())
    published = {"/" + t.name.lstrip("/") for t in contract.ALL_TOPICS + contract.VIEW_TOPICS}
    named = set(_topics(layout))
    assert named, "the layout names no topic"
    assert named <= published, sorted(named - published)
    wanted = {"/wheel_slip", "/brake_torque", "/markers", "/diagnostics", "/estimate/velocity"}
    assert wanted <= named


def _topics(node):
    """Topic names in a layout: message paths ``/topic.field...`` and topic settings."""
    if isinstance(node, dict):
        for key, value in node.items():
            if isinstance(value, str) and key in ("value", "topic", "topicToRender", "path"):
                if value.startswith("/"):
                    yield value.split(".", 1)[0].split("{", 1)[0]
            elif isinstance(key, str) and key.startswith("/") and isinstance(value, dict):
                yield key  # 3D panel's "topics": {"/markers": {...}}
                yield from _topics(value)
            else:
                yield from _topics(value)
    elif isinstance(node, list):
        for item in node:
            yield from _topics(item)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
