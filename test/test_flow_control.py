"""The recorder outside the lockstep: flow control when it falls behind, and what
the plant and the recorder do when the other stops, is killed, or never begins
(docs/design.md section 3).  Graphs in the split layout (the recorder in a process of
its own, which can be stopped or killed alone), by ``abgs run`` or started by hand."""

from __future__ import annotations

import json
import time

import pytest
from conftest import python_cmd
from test_graph import physics
from test_isolation import (
    COASTING,
    COASTING_ARGS,
    abgs_run,
    exact_or_honest,
    finish,
    per_step_counts,
    pid_of,
    reference,
)
from test_signals import wait_for

from abgs_ros.ros.nodes.plant_node import RECORDER_CHECK_STEPS
from abgs_ros.ros.tools.launcher import MODULES
from abgs_ros.ros.transport.contract import RECORDER_SLACK_STEPS


def wait_for_steps(out, timeout_s: float = 60.0) -> None:
    """Until the bag holds recorded steps: the run is stepping.  The bag file stays
    empty until its writer ends a first chunk (a few hundred steps); a bag that exists
    says only that the recorder joined, and on a loaded machine the controllers may
    join seconds later (a recorder stopped then holds nothing: the run has not begun)."""
    wait_for(
        lambda: any(bag.stat().st_size > 0 for bag in out.glob("*.mcap")),
        timeout_s,
        f"a recorded step in {out}",
    )


#: how long the recorder is stopped: well past the 2000 steps of history at any speed
#: here, and below the DDS lease of 6 s less its 1 s announcement period (a recorder
#: silent for longer has left the graph, and the plant rightly fails the run)
STOP_S = 4.0


def test_a_recorder_that_falls_behind_holds_the_plant(spawn, ros_domain, tmp_path):
    """Stopped for STOP_S (more steps than the 2000 of history, at full speed): the
    plant holds its steps once the recorder is RECORDER_SLACK_STEPS behind, and resumes
    when it catches up, so nothing is lost and the run is exact.

    Now and then (1 run in 9 here, with a busy loop on the other core) Fast DDS's
    shared-memory delivery to a process that was stopped does not resume: the recorder
    then gets nothing more, and the plant fails the run after plant.recorder_timeout_s
    (30 s), or the recorder after recorder.idle_timeout_s (30 s), in one line that
    says so.  That outcome is honest and allowed; any other
    is not."""
    import os
    import signal

    out = tmp_path / "stalled"
    # split: the recorder in a process of its own, which can be stopped alone; 20 s of
    # coasting, so that the run is still going when it is stopped
    run = abgs_run(
        spawn, ros_domain, "split_mu", "integrated", out, "--layout", "split", *COASTING_ARGS
    )
    wait_for_steps(out)
    time.sleep(0.5)
    recorder = pid_of(MODULES["recorder"], run.pid)
    os.kill(recorder, signal.SIGSTOP)
    time.sleep(STOP_S)
    os.kill(recorder, signal.SIGCONT)
    status, _, err = finish(run)
    # the plant says it first, or the recorder (recorder.idle_timeout_s, also 30 s)
    stalled = "recorded nothing for 30 s" in err or "nothing arrived from the graph" in err
    if status != 0 and stalled:
        assert exact_or_honest(status, err, out, "split_mu", "integrated", COASTING)
        return
    assert status == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert physics(metrics) == physics(reference("split_mu", "integrated", COASTING))
    assert not metrics["missing_messages"] and not metrics["fallbacks"]
    assert set(per_step_counts(metrics).values()) == {metrics["steps"]}
    # flow control: the plant saw the stopped recorder fall behind, never by more than
    # the slack and one check interval (so no reader's history of 2000 overflowed), and
    # held its steps exactly when it was past the slack.  It may not have got that far:
    # publishing to a stopped process's full shared-memory port slows the plant down.
    lag, held = metrics["recorder_max_lag_steps"], metrics["recorder_held_s"]
    assert RECORDER_CHECK_STEPS < lag <= RECORDER_SLACK_STEPS + RECORDER_CHECK_STEPS, lag
    assert (held > 0) == (lag > RECORDER_SLACK_STEPS), (lag, held)


def split_by_hand(spawn, env, tmp_path, namespace="/by_hand", wait=True, **parameters):
    """The split layout started by hand (``ros2 run`` of the recorder, and of ``graph``
    for the lockstep half) on split_mu / integrated, 20 s of coasting: (recorder,
    lockstep, bag dir), with ``wait`` once it steps."""
    import yaml
    from test_composed import params_file

    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / "bag"
    params = params_file(tmp_path, out, "split_mu", "integrated", **COASTING, **parameters)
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
    if wait:
        wait_for_steps(out)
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
    # the recorder's 1000 steps of slack, then 1 s without progress; or, when the plant
    # is slowed down by publishing to the stopped process (to a sixth of its pace here), the
    # recorder's DDS lease (6 s) runs out first and it has left the graph
    assert time.monotonic() - started < 20
    err = lockstep.err()
    assert lockstep.returncode == 1, err
    behind = "the recorder is" in err and "plant.recorder_timeout_s" in err
    assert behind or "the recorder left the graph" in err, err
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
        spawn,
        ros_domain,
        tmp_path / "a",
        "/by_hand_a",
        wait=False,
        **{"plant.recorder_timeout_s": 120.0},
    )
    recorder_b, lockstep_b, out_b = split_by_hand(
        spawn, ros_domain, tmp_path / "b", "/by_hand_b", wait=False
    )
    wait_for_steps(out_a)  # both mid-run
    wait_for_steps(out_b)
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


@pytest.mark.parametrize("recorded, key", [(5, "recorder.idle_timeout_s"), (0, "startup")])
def test_a_silent_graph_ends_the_recorders_wait(recorded, key):
    """The plant still on the graph but nothing arriving: seen after a SIGSTOP, when DDS
    delivered neither the plant's last status nor its leaving and the recorder waited
    for ever.  After ``idle_timeout_s`` without a message (before step 0: the start-up
    timeout, as the plant may wait that long for its peers) the run fails naming it."""
    from types import SimpleNamespace

    from abgs_ros.errors import RunFailed
    from abgs_ros.ros.nodes.recorder_node import Recorder
    from abgs_ros.ros.transport import contract as c

    clock = SimpleNamespace(get_publisher_count=lambda: 1)  # the plant seems to be there
    recorder = object.__new__(Recorder)
    recorder.status = {"state": "running", "steps": 0}
    recorder.counts = {t.name: recorded for t in c.STEP_TOPICS}
    recorder.inbox = SimpleNamespace(subscriptions={c.CLOCK_TOPIC.name: clock})
    recorder.drain_timeout_s, recorder.out = 0.05, "bag"
    recorder.idle_timeout_s, recorder.startup_timeout_s = 0.2, 0.6
    recorder.drain = lambda: 0
    started = time.monotonic()
    with pytest.raises(RunFailed, match=key):
        recorder.wind_down(lambda: time.sleep(0.01))
    waited = time.monotonic() - started
    assert (0.2 if recorded else 0.6) <= waited < (0.2 if recorded else 0.6) + 1.0
