"""The node graph against the in-process engine, and its failure behaviour, in every
layout (composed: one process; split: the lockstep / the recorder; processes: one
each).

Each test starts the graph on a ROS domain of its own; the launcher kills every
process it started, also when a test fails.
"""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import next_domain_id

from abgs_ros.io.bag import BagReader
from abgs_ros.io.bag_series import series_from_bag
from abgs_ros.model.params import load_config
from abgs_ros.ros.tools.launcher import run_graph
from abgs_ros.ros.transport.contract import STEP_TOPICS
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics

NOT_PHYSICS = {
    "engine",
    "wall_time_s",
    "real_time_factor",
    "messages",
    "fallbacks",
    "events",
    "missing_messages",
    "logs",
    "median_step_us",
    "recorder_held_s",
    "recorder_max_lag_steps",
    "run_id",
    "namespace",
    "layout",
}
STEP_NAMES = ["/" + t.name.lstrip("/") for t in STEP_TOPICS]


@pytest.fixture(scope="module")
def config():
    return load_config()


def inprocess(config, scenario, mode):
    result = run_inprocess(config, scenario, mode)
    return result, compute_metrics(
        config, scenario, mode, "inprocess", result.series, result.wall_time_s
    )


def physics(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in NOT_PHYSICS}


LAYOUTS = ("composed", "split", "processes")


@pytest.fixture(scope="module")
def layout_runs(config, tmp_path_factory):
    """straight_dry / integrated once in each layout: {layout: (bag directory, metrics)}."""
    runs = {}
    for layout in LAYOUTS:
        out = tmp_path_factory.mktemp(f"graph_{layout}") / "straight_dry"
        runs[layout] = (
            out,
            run_graph(
                config, "straight_dry", "integrated", out, domain_id=next_domain_id(), layout=layout
            ),
        )
    return runs


@pytest.fixture(scope="module")
def straight_dry_run(layout_runs):
    return layout_runs["composed"]


@pytest.mark.parametrize("layout", LAYOUTS)
def test_graph_equals_inprocess_bit_for_bit(config, layout_runs, layout):
    out, graph = layout_runs[layout]
    result, reference = inprocess(config, "straight_dry", "integrated")
    assert physics(graph) == physics(reference)
    bag_rows = np.asarray(series_from_bag(out, config).rows)
    assert np.array_equal(bag_rows, np.asarray(result.series.rows))


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_realistic_sensing_graph_equals_inprocess_bit_for_bit(tmp_path, layout):
    """Tone wheels, a noisy IMU and the speed estimator, seed 2: the noise is the plant's,
    drawn in one order whatever carries the messages, so both engines agree exactly."""
    config = load_config(overrides={"sensing.model": "realistic", "sensing.seed": 2})
    out = tmp_path / "bag"
    graph = run_graph(config, "straight_wet", "abs", out, domain_id=next_domain_id(), layout=layout)
    result, reference = inprocess(config, "straight_wet", "abs")
    assert graph["sensing"] == "realistic" and graph["speed_estimate_rms_error_mps"] > 0.0
    assert physics(graph) == physics(reference)
    bag_rows = np.asarray(series_from_bag(out, config).rows)
    assert np.array_equal(bag_rows, np.asarray(result.series.rows))


@pytest.mark.parametrize("layout", LAYOUTS)
def test_nothing_lost(config, layout_runs, layout):
    out, graph = layout_runs[layout]
    steps = graph["steps"]
    for name in STEP_NAMES:
        assert graph["messages"][name] == steps, name
    summary = BagReader(out).message_counts()
    assert {n: summary[n] for n in STEP_NAMES} == {n: steps for n in STEP_NAMES}
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert meta["custom_data"]["abgs_status"] == "complete"
    listed = {
        t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
        for t in meta["topics_with_message_count"]
    }
    for topic in STEP_TOPICS:
        name = "/" + topic.name.lstrip("/")
        assert listed[name] == (topic.type_name, steps)
    assert meta["message_count"] == sum(summary.values())


def test_every_message_decodes_with_mcap_ros2(straight_dry_run):
    from mcap_ros2.reader import read_ros2_messages

    out, graph = straight_dry_run
    mcap_file = next(out.glob("*.mcap"))
    counts = {}
    clock_ns = []
    for m in read_ros2_messages(str(mcap_file)):
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
        assert m.log_time_ns >= 0
        if m.channel.topic == "/clock":
            clock_ns.append(m.ros_msg.clock.sec * 10**9 + m.ros_msg.clock.nanosec)
            assert m.log_time_ns == clock_ns[-1]  # log time is simulated time
    assert counts["/clock"] == graph["steps"]
    assert clock_ns == sorted(clock_ns) and len(set(clock_ns)) == len(clock_ns)


def test_every_layout_records_the_same_messages(layout_runs):
    """Same payloads, same log times, topic by topic: the layout is not in the bag."""

    def messages(path):
        per_topic = {}
        for m in BagReader(path).messages():
            per_topic.setdefault(m.topic, []).append((m.log_time_ns, m.data))
        return {k: v for k, v in per_topic.items() if k in STEP_NAMES}

    composed = messages(layout_runs["composed"][0])
    assert set(composed) == set(STEP_NAMES)
    for layout in LAYOUTS[1:]:
        assert messages(layout_runs[layout][0]) == composed, layout


def test_two_runs_give_identical_payloads(config, straight_dry_run, tmp_path):
    out, _ = straight_dry_run
    again = tmp_path / "again"
    run_graph(config, "straight_dry", "integrated", again, domain_id=next_domain_id())

    def payloads(path):
        per_topic = {}
        for m in BagReader(path).messages():
            per_topic.setdefault(m.topic, []).append(m.data)
        return {k: v for k, v in per_topic.items() if k in STEP_NAMES}

    assert payloads(out) == payloads(again)


@pytest.mark.parametrize(
    "layout, late",
    [
        ("processes", ("slip_controller", "steering_controller")),
        ("split", ("lockstep",)),
        ("split", ("recorder",)),
    ],
)
def test_any_start_order(config, tmp_path, layout, late):
    result, reference = inprocess(config, "split_mu", "integrated")
    graph = run_graph(
        config,
        "split_mu",
        "integrated",
        tmp_path / "late",
        domain_id=next_domain_id(),
        start_delays_s=dict.fromkeys(late, 2.0),
        layout=layout,
    )
    assert physics(graph) == physics(reference)


def test_killed_slip_controller_falls_back(config, tmp_path):
    """SIGKILL the slip controller mid-braking: the plant falls back to the driver's torque."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    dom = next_domain_id()
    killed = threading.Event()

    def kill_when_braking(procs):
        def watch():
            from abgs_ros.ros.transport.env import ensure_localhost_discovery

            ensure_localhost_discovery()  # the graph's discovery range
            context = rclpy.Context()
            rclpy.init(context=context, domain_id=dom)
            node = rclpy.create_node("kill_watch", context=context)
            executor = rclpy.executors.SingleThreadedExecutor(context=context)
            executor.add_node(node)

            def on_clock(msg):
                if msg.clock.sec >= 1 and not killed.is_set():  # t = 1 s: braking since 0.5 s
                    os.killpg(procs["slip_controller"].pid, signal.SIGKILL)
                    killed.set()

            node.create_subscription(
                Clock,
                "/clock",
                on_clock,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
            )
            deadline = time.monotonic() + 120
            while not killed.is_set() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=context)

        threading.Thread(target=watch, daemon=True).start()

    out = tmp_path / "killed"
    # the root namespace: the watcher listens to /clock
    graph = run_graph(
        config,
        "straight_dry",
        "abs",
        out,
        domain_id=dom,
        on_started=kill_when_braking,
        namespace="/",
        layout="processes",
    )
    assert killed.is_set()
    fallbacks = graph["fallbacks"]
    assert fallbacks and fallbacks[0]["controller"] == "slip_controller"
    assert fallbacks[0]["fallback"] == "driver request" and fallbacks[0]["time_s"] >= 1.0
    steps = graph["steps"]
    plant_topics = [
        "/" + t.name.lstrip("/") for t in STEP_TOPICS if t.publisher != "slip_controller"
    ]
    for name in plant_topics:
        assert graph["messages"][name] == steps
    assert graph["messages"]["/brake_torque"] < steps
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    events = [
        json.loads(deserialize_message(m.data, String).data)
        for m in BagReader(out).messages(["/diagnostics/events"])
    ]
    assert any(e["kind"] == "fallback" for e in events)
    # conventional braking from then on: the wheels lock and the stop is longer than with ABS
    _, reference = inprocess(config, "straight_dry", "abs")
    assert max(graph["max_slip"]) == 1.0
    assert graph["stopping_distance_m"] > reference["stopping_distance_m"]


def test_report_refuses_another_runs_metrics_beside_the_bag(straight_dry_run, tmp_path, capsys):
    """A metrics.json of another run beside a graph bag (two runs' files in one
    directory) is not taken for the bag's: the report is of the bag, marked incomplete,
    exit 1, saying whose files they are."""
    import shutil

    from abgs_ros.cli import main as abgs

    out, graph = straight_dry_run
    mixed = tmp_path / "mixed"
    shutil.copytree(out, mixed, ignore=shutil.ignore_patterns(".abgs-*"))
    other = dict(graph, run_id="0123456789ab", stopping_distance_m=1.0)
    (mixed / "metrics.json").write_text(json.dumps(other))
    assert abgs(["report", str(mixed), "--out", str(tmp_path / "report")]) == 1
    err = capsys.readouterr().err
    assert f"metrics.json is of run 0123456789ab, the bag of run {graph['run_id']}" in err, err
    text = (tmp_path / "report" / "report.md").read_text()
    assert repr(graph["stopping_distance_m"]) in text and "| 1.0 |" not in text


def test_report_on_a_graph_bag(straight_dry_run, tmp_path):
    """abgs report reads the bag itself (no timeseries.csv): every figure, and its numbers."""
    from test_report import EXPECTED, check_png

    from abgs_ros.cli import main as abgs

    out, graph = straight_dry_run
    assert not (out / "timeseries.csv").exists()
    assert abgs(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    for stem in EXPECTED:
        check_png(tmp_path / "report" / f"{stem}.png")
    text = (tmp_path / "report" / "report.md").read_text()
    assert repr(graph["stopping_distance_m"]) in text and repr(graph["braking_efficiency"]) in text


def test_a_run_on_a_fallback_exits_1_and_says_so(monkeypatch, capsys, tmp_path):
    """The run completed, but not with the controllers asked for: never status 0."""
    from abgs_ros import cli

    fallback = {
        "kind": "fallback",
        "controller": "slip_controller",
        "fallback": "driver request",
        "time_s": 1.234,
        "step": 1234,
    }

    def fake_run_one(config, scenario, mode, engine, out, progress=None, **_):
        return {
            "scenario": scenario,
            "mode": mode,
            "engine": engine,
            "steps": 10,
            "sim_time_s": 0.01,
            "fallbacks": [fallback],
        }

    monkeypatch.setattr(cli, "run_one", fake_run_one)
    status = cli.main(
        ["run", "--scenario", "straight_dry", "--engine", "graph", "--out", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1
    assert err[-1].startswith("abgs: error: the run completed on a fallback (slip_controller")
    assert "1.234 s" in err[-1]
