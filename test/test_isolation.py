"""Graphs that share a ROS domain (nodes started by hand: test_by_hand.py).

The reference for every number is the in-process engine with the configuration the
plant was given: a graph that heard another graph, or a recorder that used its own
defaults, would differ from it.
"""

import json
import signal
import time

import pytest
from conftest import python_cmd
from test_graph import physics  # what a graph run must share with the in-process one

from abgs_ros.io.runbag import STEP_TOPICS
from abgs_ros.model.params import load_config
from abgs_ros.ros.tools.launcher import MODULES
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


def test_a_controller_killed_during_start_up_fails_the_run_at_once(spawn, ros_domain, tmp_path):
    import os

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
