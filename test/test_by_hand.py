"""Nodes started by hand, the ROS way: each node a process of its own, given its own
parameters (or none), started in any order and in any number.

The reference for every number is the in-process engine with the configuration the
plant was given: a node that used its own defaults would differ from it.
"""

import json
import signal
import time

import pytest
from conftest import python_cmd
from test_graph import physics  # what a graph run must share with the in-process one
from test_isolation import (
    COASTING,
    finish,
    node,
    per_step_counts,
    reference,
    wait_for_node,
)

from abgs_ros.model.params import load_config
from abgs_ros.ros.tools.launcher import MODULES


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


def test_a_plant_started_twice_by_hand_refuses_the_second_and_keeps_the_first(
    spawn, ros_domain, tmp_path
):
    """A plant waits for its controllers; a user starts a second plant in its
    namespace.  The second refuses, naming the node; the first keeps waiting (it used
    to see the twin and quit, leaving the newcomer to carry on), and its run, once the
    other nodes come, gives its solo numbers.  The second's discovery settle is made
    longer than the slowest discovery seen here (2.5 s), inside the first's grace."""
    first = node(spawn, ros_domain, "plant", "run.scenario:=straight_dry", "run.mode:=abs")
    wait_for_node("/plant", ros_domain)
    second = spawn(
        python_cmd("-m", MODULES["plant"], "--ros-args", "-p", "run.scenario:=straight_wet"),
        env=dict(ros_domain, ABGS_DISCOVERY_SETTLE_S="2.5"),
    )
    status, _, err = finish(second, 60)
    assert status == 1, err
    assert "another node /plant is running in namespace /" in err.strip().splitlines()[-1], err
    time.sleep(1.0)  # the first would have quit by now
    assert first.poll() is None, first.err()
    out = tmp_path / "first"
    others = [
        node(spawn, ros_domain, "recorder", f"recorder.output_dir:={out}"),
        node(spawn, ros_domain, "slip_controller"),
        node(spawn, ros_domain, "steering_controller"),
    ]
    assert finish(first)[0] == 0, first.err()
    for proc in others:
        assert finish(proc, 60)[0] == 0, proc.err()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "straight_dry" and metrics["mode"] == "abs"
    assert physics(metrics) == physics(reference("straight_dry", "abs"))
    assert set(per_step_counts(metrics).values()) == {metrics["steps"]}


def renamed_recorder(spawn, env, name: str, out):
    """A recorder started by hand as ``name`` (``-r __node:=name``), recording to ``out``."""
    return spawn(
        python_cmd(
            "-m", MODULES["recorder"], "--ros-args", "-r", f"__node:={name}",
            "-p", f"recorder.output_dir:={out}",
        ),
        env=env,
    )  # fmt: skip


def test_a_recorder_renamed_by_hand_is_named_by_the_plant(spawn, ros_domain, tmp_path):
    """``-r __node:=rec_a`` renamed the recorder's marker node too (rclpy applies a
    process's remaps to every node in it): "Publisher already registered" and, in a
    run, a twin of itself.  The plant, which awaits "recorder", timed out naming no one;
    it now says who answered instead."""
    out = tmp_path / "renamed"
    recorder = renamed_recorder(spawn, ros_domain, "rec_a", out)
    others = [node(spawn, ros_domain, n) for n in ("slip_controller", "steering_controller")]
    plant = node(spawn, ros_domain, "plant", "plant.startup_timeout_s:=15.0")
    status, _, err = finish(plant, 90)
    assert status == 1, err
    line = err.strip().splitlines()[-1]
    assert "waiting for recorder (ready handshake" in line, line
    assert "ready but not awaited: rec_a" in line, line
    for proc in [recorder, *others]:
        proc.send_signal(signal.SIGINT)
        finish(proc, 30)
        assert "already registered" not in proc.err() and "another node" not in proc.err()
        assert "Traceback" not in proc.err()


def test_a_recorder_that_comes_to_a_run_under_way_refuses_it(spawn, ros_domain, tmp_path):
    """A second recorder (renamed) started mid-run counted its first message as step 0,
    so every log time in its bag was early by the steps it missed.  (The run is then
    stopped: that a run carries on when a node comes is test_isolation's.)"""
    coast = [f"{k}:={v}" for k, v in COASTING.items()]
    first = tmp_path / "first"
    others = [
        node(spawn, ros_domain, "recorder", f"recorder.output_dir:={first}"),
        node(spawn, ros_domain, "slip_controller"),
        node(spawn, ros_domain, "steering_controller"),
    ]
    plant = node(spawn, ros_domain, "plant", "run.scenario:=split_mu", *coast)
    deadline = time.monotonic() + 60
    while "step 0 begins" not in plant.err():
        assert time.monotonic() < deadline and plant.poll() is None, plant.err()
        time.sleep(0.05)
    late = tmp_path / "late"
    recorder = renamed_recorder(spawn, ros_domain, "rec2", late)
    status, _, err = finish(recorder, 120)
    assert status == 1, err
    assert "after it began (its first /clock is t = " in err.strip().splitlines()[-1], err
    assert not (late / "metrics.json").exists()
    for proc in [plant, *others]:
        proc.send_signal(signal.SIGINT)
    for proc in [plant, *others]:
        finish(proc, 60)
        assert "Traceback" not in proc.err()


def test_a_plant_told_not_to_wait_for_a_recorder_runs_without_one(spawn, ros_domain):
    """``plant.wait_for`` without the recorder: the controllers waited for a recorder to
    read their outputs, so step 0 never came and the plant blamed the controllers."""
    controllers = [node(spawn, ros_domain, n) for n in ("slip_controller", "steering_controller")]
    plant = node(
        spawn,
        ros_domain,
        "plant",
        "plant.wait_for:=slip_controller,steering_controller",
        "plant.startup_timeout_s:=30.0",
    )
    assert finish(plant, 120)[0] == 0, plant.err()
    for proc in controllers:
        assert finish(proc, 60)[0] == 0, proc.err()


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
        if name != who and "joined run" not in proc.err():
            # the plant came and went before this node saw its offer (a slow start on
            # a loaded machine): it waits for a plant, as a node started by hand should
            proc.send_signal(signal.SIGINT)
        finish(proc, 30)
        assert proc.returncode != 0, name
        assert "Traceback" not in proc.err(), name
    assert time.monotonic() - started < 30
    assert not (out / "metrics.json").exists()


def test_nodes_started_by_hand_say_a_run_completed_on_a_fallback(spawn, ros_domain, tmp_path):
    """The slip controller, started by hand, is killed mid-run: the plant falls back
    to the driver's torque and completes the run.  Neither the plant nor the recorder
    exits 0 on it (the plant did): the numbers are not those of the graph started.
    The steering controller, whose lagged inputs stop with it, carries on (0.5 s,
    inside the plant's 2 s fallback timeout)."""
    import os
    import signal

    out = tmp_path / "by_hand"
    coast = [f"{k}:={v}" for k, v in COASTING.items()]
    recorder = node(spawn, ros_domain, "recorder", f"recorder.output_dir:={out}")
    slip = node(spawn, ros_domain, "slip_controller")
    steering = node(spawn, ros_domain, "steering_controller")
    plant = node(spawn, ros_domain, "plant", "run.scenario:=split_mu", *coast)
    deadline = time.monotonic() + 60
    while "step 0 begins" not in plant.err():
        assert time.monotonic() < deadline and plant.poll() is None, plant.err()
        time.sleep(0.05)
    os.kill(slip.pid, signal.SIGKILL)
    for proc in (plant, recorder):
        status, _, err = finish(proc, 120)
        assert status == 1, err
        line = err.strip().splitlines()[-1]
        assert "the run completed on a fallback (slip_controller replaced by driver" in line
    assert finish(steering, 60)[0] == 0, steering.err()
    metrics = json.loads((out / "metrics.json").read_text())
    assert [f["controller"] for f in metrics["fallbacks"]] == ["slip_controller"]
