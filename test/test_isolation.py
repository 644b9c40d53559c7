"""Graphs that share a ROS domain, and nodes started by hand with their own parameters.

The reference for every number is the in-process engine with the configuration the
plant was given: a graph that heard another graph, or a recorder that used its own
defaults, would differ from it.
"""

import json
import time

import pytest
from conftest import python_cmd
from test_graph import physics  # what a graph run must share with the in-process one

from abgs_ros.io.runbag import STEP_TOPICS
from abgs_ros.model.params import load_config
from abgs_ros.ros.tools.launcher import MODULES
from abgs_ros.ros.transport.contract import RECORDER_SLACK_STEPS
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics


def reference(scenario: str, mode: str, overrides=None) -> dict:
    config = load_config(overrides=overrides)
    result = run_inprocess(config, scenario, mode)
    return compute_metrics(config, scenario, mode, "graph", result.series, result.wall_time_s)


def abgs_run(spawn, env, scenario, mode, out, *extra):
    cmd = python_cmd(
        "-m",
        "abgs_ros.cli",
        "run",
        "--engine",
        "graph",
        "--scenario",
        scenario,
        "--mode",
        mode,
        "--out",
        out,
        *extra,
    )
    return spawn(cmd, env=env)


def finish(proc, timeout_s=180):
    proc.wait(timeout=timeout_s)
    return proc.returncode, proc.out(), proc.err()


#: a first run that is still going when a second one starts: 20 s of coasting (about
#: 3 s of wall time composed, 14 s in four processes)
COASTING = {"scenarios.split_mu.brake_request_nm": 0.0, "scenarios.split_mu.duration_s": 20.0}
COASTING_ARGS = [a for k, v in COASTING.items() for a in ("--set", f"{k}={v}")]


def test_three_graphs_on_one_domain_give_their_solo_numbers(spawn, ros_domain, tmp_path):
    """One graph in each layout at once on one domain.  Never a mix: each run gives
    exactly its solo numbers.  Eight processes on two cores starve a recorder in a
    process of its own, and the plant holds its steps until it catches up (flow
    control): nothing is lost."""
    runs = [
        ("straight_dry", "integrated", "composed"),
        ("straight_wet", "abs", "split"),
        ("straight_dry_mu08", "none", "processes"),
    ]
    procs = [
        abgs_run(spawn, ros_domain, s, m, tmp_path / s, "--layout", layout) for s, m, layout in runs
    ]
    exact = []
    for (scenario, mode, layout), proc in zip(runs, procs, strict=True):
        status, _, err = finish(proc)
        assert status == 0, (layout, err)
        metrics = json.loads((tmp_path / scenario / "metrics.json").read_text())
        assert physics(metrics) == physics(reference(scenario, mode)), layout
        steps = metrics["steps"]
        per_step = per_step_counts(metrics)
        assert set(per_step.values()) == {steps}, metrics["messages"]
        exact.append(metrics["namespace"])
    assert exact and len(set(exact)) == len(exact)  # each in a namespace of its own


def per_step_counts(metrics: dict) -> dict:
    """metrics.json's message counts of the topics that carry one message per step (the
    contract says which: not the status topics, /diagnostics or the 20 Hz markers)."""
    names = {topic for topic, _ in STEP_TOPICS}
    assert names <= metrics["messages"].keys(), metrics["messages"]  # none went missing
    return {n: k for n, k in metrics["messages"].items() if n in names}


def exact_or_honest(status: int, err: str, out, scenario: str, mode: str, overrides=None):
    """A graph run's outcome is its solo numbers with status 0, or status 1 with one
    line and no metrics.json: never other numbers."""
    assert "Traceback" not in err, err
    if status == 0:
        metrics = json.loads((out / "metrics.json").read_text())
        assert physics(metrics) == physics(reference(scenario, mode, overrides))
        per_step = per_step_counts(metrics)
        assert set(per_step.values()) == {metrics["steps"]}, metrics["messages"]
        return None
    assert status == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("abgs: error:"), err
    assert not (out / "metrics.json").exists()
    return lines[0]


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_a_second_graph_in_one_namespace_refuses_at_once(spawn, ros_domain, tmp_path, layout):
    """A first graph in ``layout`` runs; a second (composed: one process, so that its
    start-up does not starve the first of the two cores) starts in the same namespace.
    It refuses within seconds, naming the namespace.  Each run gives its solo numbers
    or fails saying why, never a mix: if DDS discovery shows the two graphs to each
    other late (it took 0.1-2.5 s here), the second may run alone, or make the first
    void its run."""
    # four processes step at about real time: 10 s of coasting outlast the second's
    # start-up and refusal (a few seconds) as 20 s do composed
    coasting = (
        dict(COASTING, **{"scenarios.split_mu.duration_s": 10.0})
        if layout == "processes"
        else COASTING
    )
    first = abgs_run(
        spawn,
        ros_domain,
        "split_mu",
        "integrated",
        tmp_path / "first",
        "--namespace",
        "/shared",
        "--layout",
        layout,
        *[a for k, v in coasting.items() for a in ("--set", f"{k}={v}")],
    )
    deadline = time.monotonic() + 60
    while not list((tmp_path / "first").glob("*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.1)  # the recorder opens its bag once it joined the run
    time.sleep(0.5)
    started = time.monotonic()
    second = abgs_run(
        spawn, ros_domain, "straight_dry", "abs", tmp_path / "second", "--namespace", "/shared"
    )
    status, _, err = finish(second, 60)
    refusal = exact_or_honest(status, err, tmp_path / "second", "straight_dry", "abs")
    assert time.monotonic() - started < 20
    if refusal is not None:
        assert "namespace /shared" in refusal, refusal
    # a second graph that saw the first only after its plant's publishers were made may
    # void the first (two publishers on its inputs): honest, never mixed
    status, _, first_err = finish(first)
    exact_or_honest(status, first_err, tmp_path / "first", "split_mu", "integrated", coasting)


def node(spawn, env, name, *params):
    args = [a for p in params for a in ("-p", p)]
    return spawn(python_cmd("-m", MODULES[name], "--ros-args", *args), env=env)


def held(lock) -> bool:
    """Another process holds the flock on ``lock`` (outputs.DirectoryLock)."""
    import fcntl
    import os

    try:
        fd = os.open(lock, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # and with it our lock, if we got it
    return False


def test_nodes_started_by_hand_adopt_the_plants_parameters(spawn, ros_domain, tmp_path):
    """The plant alone is told the scenario and the mass; the metrics are of that run.

    The directory held an earlier in-process run (another scenario, another mass): the
    recorder clears its files and writes this run's parameters.yaml (the earlier
    timeseries.csv and parameters.yaml stayed, and ``abgs report`` drew that run's
    series under this run's title, exit 0).  While the recorder holds the directory, an
    in-process run into it is refused and touches nothing (it wrote beside the bag)."""
    from abgs_ros.cli import main as abgs_main
    from abgs_ros.model.params import read_parameter_file

    out = tmp_path / "by_hand"
    earlier = ["--scenario", "brake_in_turn_dry", "--mode", "abs", "--out", str(out)]
    assert abgs_main(["run", *earlier, "--set", "vehicle.mass_kg=2500"]) == 0
    assert (out / "timeseries.csv").is_file()
    recorder = node(spawn, ros_domain, "recorder", f"recorder.output_dir:={out}")
    wait = time.monotonic() + 30
    while not held(out / ".abgs-recorder.lock") and time.monotonic() < wait:
        time.sleep(0.05)
    before = sorted(p.name for p in out.iterdir())
    assert abgs_main(["run", "--scenario", "straight_dry", "--out", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir()) == before
    others = [
        recorder,
        node(spawn, ros_domain, "slip_controller"),
        node(spawn, ros_domain, "steering_controller"),
    ]
    plant = node(
        spawn,
        ros_domain,
        "plant",
        "run.scenario:=straight_wet",
        "run.mode:=abs",
        "vehicle.mass_kg:=1650.0",
    )
    assert finish(plant)[0] == 0, plant.err()
    for proc in others:
        assert finish(proc, 60)[0] == 0, proc.err()
    metrics = json.loads((out / "metrics.json").read_text())
    overrides = {"vehicle.mass_kg": 1650.0}
    assert metrics["scenario"] == "straight_wet" and metrics["mode"] == "abs"
    assert metrics["parameters_sha256"] == load_config(overrides=overrides).sha256()
    assert physics(metrics) == physics(reference("straight_wet", "abs", overrides))
    assert not (out / "timeseries.csv").exists()
    saved = read_parameter_file(out / "parameters.yaml")
    assert saved["run.scenario"] == "straight_wet" and saved["vehicle.mass_kg"] == 1650.0
    report = tmp_path / "report"
    assert abgs_main(["report", str(out), "--out", str(report)]) == 0
    assert "timeseries.csv" not in (report / "report.md").read_text()


@pytest.mark.parametrize(
    "who, given, key",
    [
        ("slip_controller", "run.mode:=none", "run.mode"),
        ("recorder", "run.scenario:=split_mu", "run.scenario"),
        ("steering_controller", "vehicle.mass_kg:=3000.0", "vehicle.mass_kg"),
    ],
)
def test_a_node_given_other_values_refuses_naming_the_keys(
    spawn, ros_domain, tmp_path, who, given, key
):
    out = tmp_path / "refused"
    params = {"recorder": [f"recorder.output_dir:={out}"]}
    if who in params:
        params[who].append(given)
    else:
        params[who] = [given]
    procs = {
        name: node(spawn, ros_domain, name, *params.get(name, []))
        for name in ("recorder", "slip_controller", "steering_controller", "plant")
    }
    started = time.monotonic()
    status, _, err = finish(procs[who], 60)
    assert status == 2, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"{who}: error: parameters differ from the plant's") and key in line
    status, _, err = finish(procs["plant"], 60)
    assert status == 1 and f"{who} refused the run" in err and key in err
    for name, proc in procs.items():
        finish(proc, 30)
        assert proc.returncode != 0, name
        assert "Traceback" not in proc.err(), name
    assert time.monotonic() - started < 30
    assert not (out / "metrics.json").exists()


def wait_for_node(name: str, env: dict, timeout_s: float = 60.0) -> None:
    """Until node ``name`` (fully qualified) shows in the ROS graph of ``env``'s domain."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        watcher = rclpy.create_node("abgs_test_watcher", context=context)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            names = {
                (ns.rstrip("/") + "/" + n) for n, ns in watcher.get_node_names_and_namespaces()
            }
            if name in names:
                return
            time.sleep(0.1)
        raise AssertionError(f"{name} did not appear within {timeout_s:g} s")
    finally:
        rclpy.shutdown(context=context)


def test_a_stray_node_cannot_join_a_new_run(spawn, ros_domain, tmp_path):
    """A slip controller left running: the next graph in its namespace refuses, or, if
    DDS discovery had not shown the two to each other yet (a new participant takes 0.1
    to 2.5 s to see an older one here; a composed graph may be done by then), runs
    exactly as if alone: the stray never joined it.  Never a mix."""
    stray = node(spawn, ros_domain, "slip_controller")
    wait_for_node("/slip_controller", ros_domain)  # a node of a dead run: there first
    run = abgs_run(spawn, ros_domain, "straight_dry", "abs", tmp_path / "run", "--namespace", "/")
    status, _, err = finish(run, 60)
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    if status == 0:
        metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
        assert physics(metrics) == physics(reference("straight_dry", "abs"))
        per_step = per_step_counts(metrics)
        assert set(per_step.values()) == {metrics["steps"]} and not metrics["events"]
        # still waiting for a plant, or refused once it saw the graph; never joined
        assert stray.poll() in (None, 1), stray.err()
        assert "refused" not in err
        return
    # refused by the new slip controller (its name is taken) or by a node that sees two
    # publishers on brake_torque, whichever looks first
    assert status == 1, err
    assert "/slip_controller" in err or "brake_torque has 2" in err, err
    assert not (tmp_path / "run" / "metrics.json").exists()
    assert stray.poll() is None or stray.returncode != 0


def test_two_runs_into_one_directory_refuse(spawn, ros_domain, tmp_path):
    """The second run into a directory in use is refused at once, whatever its engine."""
    out = tmp_path / "same"
    first = abgs_run(spawn, ros_domain, "split_mu", "integrated", out, *COASTING_ARGS)
    deadline = time.monotonic() + 60
    while not list(out.glob("*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.1)
    for engine in ("graph", "inprocess"):
        cmd = python_cmd(
            "-m",
            "abgs_ros.cli",
            "run",
            "--engine",
            engine,
            "--scenario",
            "straight_dry",
            "--out",
            out,
        )
        second = spawn(cmd, env=ros_domain)
        status, _, err = finish(second, 60)
        assert status == 1 and "in use by another run" in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    status, _, err = finish(first)
    assert status == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert physics(metrics) == physics(reference("split_mu", "integrated", COASTING))
    assert not (out / "timeseries.csv").exists()


def pid_of(module: str, parent: int) -> int:
    """The pid of the node process running ``module`` under the launcher ``parent``."""
    from pathlib import Path

    from conftest import descendants  # the one /proc walk of the tests

    for pid in descendants(parent):
        try:
            if module.encode() in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"):
                return pid
        except OSError:
            continue
    raise LookupError(module)


def wait_for_bag(out, timeout_s: float = 60.0) -> None:
    """Until the recorder opened its bag: it has joined the run."""
    deadline = time.monotonic() + timeout_s
    while not list(out.glob("*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.1)


def test_a_recorder_that_falls_behind_holds_the_plant(spawn, ros_domain, tmp_path):
    """Stopped for 3 s (3000 steps, more than the 2000 of history): the plant holds its
    steps once the recorder is RECORDER_SLACK_STEPS behind, and resumes when it catches
    up, so nothing is lost and the run is exact.

    Now and then (1 run in 9 here, with a busy loop on the other core) Fast DDS's
    shared-memory delivery to a process that was stopped does not resume: the recorder
    then gets nothing more, and the plant fails the run after plant.recorder_timeout_s
    (30 s), in one line that says so.  That outcome is honest and allowed; any other
    is not."""
    import os
    import signal

    out = tmp_path / "stalled"
    # split: the recorder in a process of its own, which can be stopped alone; 20 s of
    # coasting, so that the run is still going when it is stopped
    run = abgs_run(
        spawn, ros_domain, "split_mu", "integrated", out, "--layout", "split", *COASTING_ARGS
    )
    wait_for_bag(out)
    time.sleep(1.0)
    recorder = pid_of(MODULES["recorder"], run.pid)
    os.kill(recorder, signal.SIGSTOP)
    time.sleep(3.0)
    os.kill(recorder, signal.SIGCONT)
    status, _, err = finish(run)
    if status != 0 and "recorded nothing for 30 s" in err:
        assert exact_or_honest(status, err, out, "split_mu", "integrated", COASTING)
        return
    assert status == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert physics(metrics) == physics(reference("split_mu", "integrated", COASTING))
    assert not metrics["missing_messages"] and not metrics["fallbacks"]
    assert set(per_step_counts(metrics).values()) == {metrics["steps"]}
    # the plant waited for the stopped recorder: 3 s, less the time its steps took to get
    # RECORDER_SLACK_STEPS ahead (at its pace outside the holds; on a machine so busy
    # that it could not get that far ahead in 3 s, it had no reason to hold)
    held = metrics["recorder_held_s"]
    steps_per_s = metrics["steps"] / (metrics["wall_time_s"] - held)
    if 3.0 - RECORDER_SLACK_STEPS / steps_per_s > 1.5:
        assert held > 1.0, (held, steps_per_s)


def split_by_hand(spawn, env, tmp_path, namespace="/by_hand", **parameters):
    """The split layout started by hand (``ros2 run`` of the recorder, and of ``graph``
    for the lockstep half) on split_mu / integrated: (recorder, lockstep, bag dir)."""
    import yaml
    from test_composed import params_file

    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / "bag"
    params = params_file(tmp_path, out, "split_mu", "integrated", **parameters)
    document = yaml.safe_load(params.read_text())
    document["/**"]["ros__parameters"]["recorder"]["drain_timeout_s"] = 2.0
    params.write_text(yaml.safe_dump(document, sort_keys=False))
    ros = ["--ros-args", "--params-file", params, "-r", f"__ns:={namespace}"]
    ros += ["-r", f"/clock:={namespace}/clock"]
    recorder = spawn(python_cmd("-m", MODULES["recorder"], *ros), env=env)
    lockstep = spawn(
        python_cmd(
            "-m",
            "abgs_ros.ros.nodes.graph_node",
            "--nodes",
            "plant,slip_controller,steering_controller",
            *ros,
        ),
        env=env,
    )
    wait_for_bag(out)
    time.sleep(0.5)
    return recorder, lockstep, out


def assert_recorder_failed(recorder, out, *statuses: str) -> str:
    """The recorder exited 1 without metrics.json, its bag marked one of ``statuses``."""
    from abgs_ros.io.bag import BagReader

    recorder.wait(timeout=60)
    err = recorder.err()
    assert recorder.returncode == 1, err
    assert "Traceback" not in err, err
    assert not (out / "metrics.json").exists()
    assert BagReader(out).custom_data()["abgs_status"] in statuses
    return err


def test_a_recorder_that_stops_recording_fails_the_run(spawn, ros_domain, tmp_path):
    """The recorder stopped for good: after ``plant.recorder_timeout_s`` without progress
    the plant fails the run naming the recorder and the parameter, and the recorder,
    woken, closes its bag and writes no metrics.json.  Never a wait for ever, never a
    short run with status 0."""
    import os
    import signal

    recorder, lockstep, out = split_by_hand(
        spawn, ros_domain, tmp_path, **{"plant.recorder_timeout_s": 1.0}
    )
    os.kill(recorder.pid, signal.SIGSTOP)
    started = time.monotonic()
    try:
        lockstep.wait(timeout=60)
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
    # the recorder's 1000 steps of slack, then 1 s without progress
    assert time.monotonic() - started < 20
    err = lockstep.err()
    assert lockstep.returncode == 1, err
    assert "the recorder is" in err and "plant.recorder_timeout_s" in err, err
    assert "Traceback" not in err, err
    # the plant's "interrupted" reaches it ("failed"), or leaves with the plant
    assert_recorder_failed(recorder, out, "failed", "incomplete")


def test_a_killed_plant_or_recorder_fails_the_other(spawn, ros_domain, tmp_path):
    """Two graphs started by hand (split layout, namespaces of their own), one node
    killed mid-run in each; a killed process leaves the DDS graph only when its lease
    runs out (6 s, abgs_ros/ros/transport/fastdds_profile.xml), so both wait at once.
    - The recorder killed: the plant sees it leave and fails in one line; it used to
      run on and exit 0 with nothing recording the run.
    - The plant killed: its last status says "running", and the recorder must not take
      the steps it got for the run (it did, with status 0: a short run's metrics.json);
      it fails in one line once its drain timeout has passed."""
    import os
    import signal

    recorder_a, lockstep_a, out_a = split_by_hand(
        spawn, ros_domain, tmp_path / "a", "/by_hand_a", **{"plant.recorder_timeout_s": 120.0}
    )
    recorder_b, lockstep_b, out_b = split_by_hand(spawn, ros_domain, tmp_path / "b", "/by_hand_b")
    os.kill(recorder_a.pid, signal.SIGKILL)
    os.kill(lockstep_b.pid, signal.SIGKILL)
    lockstep_a.wait(timeout=90)
    err = lockstep_a.err()
    assert lockstep_a.returncode == 1, err
    assert "the recorder left the graph" in err and "Traceback" not in err, err
    assert not (out_a / "metrics.json").exists()
    err = assert_recorder_failed(recorder_b, out_b, "incomplete")
    assert "no finished status from the plant" in err, err


def test_a_plant_gone_before_step_0_ends_the_recorders_wait():
    """The window the by-hand test above hits only now and then: the plant killed after
    the recorder's ready but before its first step.  The recorder had counted the
    plant's leaving only after a recorded step, and waited for step 0 for ever (a CI run
    hung there).  Its wait must end ``drain_timeout_s`` after the plant's publishers
    are gone, whatever it has recorded."""
    from types import SimpleNamespace

    from abgs_ros.ros.nodes.recorder_node import Recorder
    from abgs_ros.ros.transport import contract as c

    clock = SimpleNamespace(get_publisher_count=lambda: 0)  # the plant has left
    recorder = object.__new__(Recorder)
    recorder.status = {"state": "running", "steps": 0}
    recorder.counts = {t.name: 0 for t in c.STEP_TOPICS}
    recorder.inbox = SimpleNamespace(subscriptions={c.CLOCK_TOPIC.name: clock})
    recorder.drain_timeout_s = 0.2
    recorder.drain = lambda: 0
    pauses = []

    def pause():
        pauses.append(time.monotonic())
        assert len(pauses) < 200, "the recorder still waits 2 s after the plant left"
        time.sleep(0.01)

    started = time.monotonic()
    recorder.wind_down(pause)
    assert 0.2 <= time.monotonic() - started < 1.5


def test_a_controller_killed_during_start_up_fails_the_run_at_once(spawn, ros_domain, tmp_path):
    import os
    import signal

    run = abgs_run(
        spawn, ros_domain, "straight_dry", "abs", tmp_path / "r", "--layout", "processes"
    )
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            victim = pid_of(MODULES["slip_controller"], run.pid)
            break
        except LookupError:
            time.sleep(0.05)
    time.sleep(0.3)
    os.kill(victim, signal.SIGKILL)
    started = time.monotonic()
    status, _, err = finish(run, 60)
    assert status == 1 and "slip_controller was killed by SIGKILL" in err, err
    assert time.monotonic() - started < 15
