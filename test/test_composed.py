"""The composed layout (four nodes in one process, ``graph``): what it gives up and
what it keeps.

A controller that hangs is still replaced by its fallback (the step runs under the
plant's fallback timeout); the nodes are still ROS nodes that an outside process can
list and echo while the graph runs; ``--nodes`` refuses what no host can drive.
"""

import json
import time

import pytest
import yaml
from conftest import REPO_ROOT, python_cmd

from abgs_ros.io.bag import BagReader
from abgs_ros.model.params import load_config, parameter_file

pytest.importorskip("rclpy")

SLIP_TOPICS = ("/brake_torque", "/wheel_slip", "/diagnostics/slip_target")


def params_file(tmp_path, out, scenario="straight_dry", mode="abs", **extra):
    params = parameter_file(load_config(), {"run.scenario": scenario, "run.mode": mode, **extra})
    params["/**"]["ros__parameters"]["recorder"] = {"output_dir": str(out)}
    path = tmp_path / "parameters.yaml"
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path


def composed_graph(spawn, env, params, namespace: str):
    """The composed ``graph`` executable on ``params``, its nodes and /clock in
    ``namespace`` (as abgs run places a graph)."""
    return spawn(
        python_cmd(
            "-m",
            "abgs_ros.ros.nodes.graph_node",
            "--ros-args",
            "--params-file",
            params,
            "-r",
            f"__ns:={namespace}",
            "-r",
            f"/clock:={namespace}/clock",
        ),
        env=env,
    )


def test_a_hung_controller_is_replaced_by_its_fallback(spawn, ros_domain, tmp_path):
    """The slip controller hangs at step 1000 (t = 1 s, braking): after the fallback
    timeout the plant applies the driver's request and the run finishes; the minute
    the controller would have slept is not waited for."""
    out = tmp_path / "bag"
    params = params_file(tmp_path, out, **{"plant.fallback_timeout_s": 0.5})
    started = time.monotonic()
    proc = spawn(
        python_cmd(
            REPO_ROOT / "test" / "stalling_graph.py", 1000, "--ros-args", "--params-file", params
        ),
        env=ros_domain,
    )
    status = proc.wait(timeout=50)
    # the run is recorded whole, and not the run asked for: status 1, as abgs run says
    lines = [x for x in proc.err().strip().splitlines() if not x.startswith(("[INFO]", "[WARN]"))]
    assert status == 1 and len(lines) == 1, proc.err()
    assert "the run completed on a fallback (slip_controller replaced" in lines[0], lines
    assert time.monotonic() - started < 50
    metrics = json.loads((out / "metrics.json").read_text())
    fallbacks = metrics["fallbacks"]
    assert [f["controller"] for f in fallbacks] == ["slip_controller"]
    assert fallbacks[0]["fallback"] == "driver request"
    assert fallbacks[0]["step"] == 1000 and "within 0.5 s" in fallbacks[0]["reason"]
    steps = metrics["steps"]
    counts = BagReader(out).message_counts()
    for topic in SLIP_TOPICS:
        assert counts[topic] == 1000, topic  # steps 0..999, then silence
    assert counts["/clock"] == steps and counts["/steering_correction"] == steps
    # conventional braking from t = 1 s: the wheels lock
    assert max(metrics["max_slip"]) == 1.0
    bag_diagnostics_say_the_fallback(out)


def bag_diagnostics_say_the_fallback(out) -> None:
    """/diagnostics in the bag, decoded by mcap_ros2 and by rosbags (neither is our
    code): the run's last status is WARN, names the fallback, and the slip
    controller's own status says it was replaced."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    mcap_file = next(out.glob("*.mcap"))
    last = [m.ros_msg for m in read_ros2_messages(str(mcap_file), topics=["/diagnostics"])][-1]
    status = {s.name: s for s in last.status}
    values = {v.key: v.value for v in status["abgs/run"].values}
    assert status["abgs/run"].level == 1 and values["fallbacks"] == "1", values
    assert "slip_controller" in values["fallback_0"], values
    assert status["abgs/slip_controller"].level == 1  # WARN
    store = get_typestore(Stores.LATEST)
    with Reader(out) as reader:
        connections = [c for c in reader.connections if c.topic == "/diagnostics"]
        raw = [r for _, _, r in reader.messages(connections=connections)][-1]
        msg = store.deserialize_cdr(raw, connections[0].msgtype)
    run = next(s for s in msg.status if s.name == "abgs/run")
    assert run.level == 1 and {v.key: v.value for v in run.values}["fallbacks"] == "1"


def test_outside_processes_see_the_composed_nodes(spawn, ros_domain, tmp_path):
    """While a composed graph runs, another process lists its topics and echoes one
    (the abgs topic tool; ros2cli's ``ros2 topic echo`` subscribes the same way)."""
    out = tmp_path / "bag"
    # 20 s of coasting, no braking: a few seconds of wall time to look at it
    params = params_file(tmp_path, out, **{"scenarios.straight_dry.brake_request_nm": 0.0})
    echo = spawn(
        python_cmd(
            "-m",
            "abgs_ros.ros.tools.topic_tool",
            "echo",
            "/echo_ns/wheel_speeds",
            "--count",
            "50",
            "--timeout",
            "60",
        ),
        env=ros_domain,
    )
    graph = composed_graph(spawn, ros_domain, params, "/echo_ns")
    assert echo.wait(timeout=90) == 0, echo.err()
    documents = [d for d in echo.out().split("---") if d.strip()]
    assert len(documents) == 50
    first = yaml.safe_load(documents[0])
    assert first["layout"]["dim"][0]["label"] == "wheel" and len(first["data"]) == 4
    assert graph.wait(timeout=90) == 0, graph.err()
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["missing_messages"]) == set() and not metrics["fallbacks"]
    assert metrics["namespace"] == "/echo_ns"


def test_a_dead_bag_writer_fails_the_run_in_one_line(spawn, ros_domain, tmp_path):
    """The recorder's helper process (io/bag_sink.py) killed mid-run: the run fails,
    saying so in one line; no metrics.json."""
    import os
    import signal

    from test_isolation import pid_of

    out = tmp_path / "run"
    run = spawn(
        python_cmd(
            "-m", "abgs_ros.cli", "run", "--engine", "graph", "--scenario", "split_mu",
            "--set", "scenarios.split_mu.brake_request_nm=0",
            "--set", "scenarios.split_mu.duration_s=120", "--out", out,
        ),
        env=ros_domain,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not any(f.stat().st_size > 100_000 for f in out.glob("*.mcap")):
        assert time.monotonic() < deadline and run.poll() is None, run.err()
        time.sleep(0.1)
    os.kill(pid_of("abgs_ros.io.bag_sink", run.pid), signal.SIGKILL)
    assert run.wait(timeout=60) == 1
    lines = run.err().strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.err(), run.err()
    assert lines[0].startswith("abgs: error:") and "bag writer process" in lines[0], lines
    assert not (out / "metrics.json").exists()


@pytest.mark.parametrize(
    "args, why",
    [
        (["--nodes", "plant,nobody"], "unknown node(s) nobody"),
        # it hosted one plant, which waited for nodes nobody started
        (["--nodes", "plant,plant"], "plant named twice"),
        (["--nodes", "recorder,slip_controller"], "without the plant"),
        (["--ros-args", "-p"], "--ros-args"),
        # a node's own numbers: a NaN timeout ended in the watchdog's traceback
        (["--ros-args", "-p", "plant.fallback_timeout_s:=.nan"], "plant.fallback_timeout_s"),
        (["--ros-args", "-p", "plant.recorder_timeout_s:=-5.0"], "plant.recorder_timeout_s"),
        (["--ros-args", "-p", "recorder.batch_period_s:=0.0"], "recorder.batch_period_s"),
        # misspelt keys of ours: ignored, they ran the defaults with status 0
        (["--ros-args", "-p", "vehicle.mas_kg:=2500.0"], "vehicle.mas_kg: unknown parameter"),
        (["--ros-args", "-p", "plant.fallbak_timeout_s:=1.0"], "plant.fallbak_timeout_s"),
        # read before rcl, which said two lines and exit 1
        (["--ros-args", "--params-file", "/nonexistent/p.yaml"], "/nonexistent/p.yaml"),
        (["--ros-args", "--params-file", str(REPO_ROOT / "README.md")], "README.md: malformed"),
    ],
)
def test_graph_refuses_a_set_it_cannot_drive(spawn, ros_domain, args, why):
    proc = spawn(python_cmd("-m", "abgs_ros.ros.nodes.graph_node", *args), env=ros_domain)
    assert proc.wait(timeout=30) == 2
    # the nodes built before the one refused may have logged (ROS logs go to stderr)
    lines = [line for line in proc.err().strip().splitlines() if not line.startswith("[INFO]")]
    assert len(lines) == 1 and why in lines[0], lines


def _inputs(node: str) -> set[str]:
    """The topics ``node`` must read: its stages' inputs (sim/schedule.py), for the
    recorder every per-step topic."""
    from abgs_ros.ros.transport import contract
    from abgs_ros.sim.schedule import STAGES

    if node == "recorder":
        return {t.name.lstrip("/") for t in contract.STEP_TOPICS}
    return {i.topic for stage in STAGES if stage.node == node for i in stage.inputs}


def _subscriptions(env: dict, namespace: str, nodes: tuple[str, ...], timeout_s: float = 60.0):
    """{node: topics it subscribes to} as the ROS graph shows them from outside, once
    every node shows all its lockstep inputs: discovery brings a node's subscriptions
    one by one, over up to a few seconds (waiting for the first one only, the test
    once looked before the steering controller's estimate/velocity had come)."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        watcher = rclpy.create_node("abgs_truth_watcher", context=context)
        deadline = time.monotonic() + timeout_s
        seen: dict[str, set[str]] = {}
        while time.monotonic() < deadline:
            for name in nodes:
                try:
                    found = watcher.get_subscriber_names_and_types_by_node(name, namespace)
                except Exception:  # not discovered yet
                    continue
                seen[name] = {topic for topic, _ in found}
            wanted = {name: {f"{namespace}/{t}" for t in _inputs(name)} for name in nodes}
            if all(wanted[name] <= seen.get(name, set()) for name in nodes):
                return seen
            time.sleep(0.1)
        raise AssertionError(f"the controllers' subscriptions did not show: {seen}")
    finally:
        rclpy.shutdown(context=context)


def test_no_controller_subscribes_to_the_ground_truth(spawn, ros_domain, tmp_path):
    """The controllers read what the sensors measure, never the simulation's truth
    (vehicle/twist, pose, accel, diagnostics/plant): their subscriptions, as an outside
    process sees them in the ROS graph, hold none of the ground-truth topics."""
    from abgs_ros.ros.transport import contract

    out = tmp_path / "bag"
    params = params_file(tmp_path, out, **{"scenarios.straight_dry.brake_request_nm": 0.0})
    graph = composed_graph(spawn, ros_domain, params, "/truth_ns")
    seen = _subscriptions(ros_domain, "/truth_ns", ("slip_controller", "steering_controller"))
    truth = {f"/truth_ns/{t.name}" for t in contract.ALL_TOPICS if t.ground_truth}
    assert truth == {
        "/truth_ns/vehicle/twist",
        "/truth_ns/vehicle/pose",
        "/truth_ns/vehicle/accel",
        "/truth_ns/diagnostics/plant",
    }
    for name, topics in seen.items():
        assert not topics & truth, f"{name} subscribes to {sorted(topics & truth)}"
    assert "/truth_ns/wheel_speeds" in seen["slip_controller"]
    assert "/truth_ns/estimate/velocity" in seen["steering_controller"]
    recorder = _subscriptions(ros_domain, "/truth_ns", ("recorder",))["recorder"]
    assert truth <= recorder  # the truth is there, for the recorder
    assert graph.wait(timeout=90) == 0, graph.err()
