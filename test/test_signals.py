"""Stop signals: every command stops within seconds, leaves no process behind, finishes
its bag, says so in one line and exits 128 + the signal's number.

Each command is started in a session of its own and signalled alone (as ``kill PID``
does); a terminal's Ctrl-C is the double-SIGINT case.  The processes it started are
listed from /proc before the signal and must all be gone after it.
"""

import os
import signal
import time
from pathlib import Path

import pytest
from conftest import descendants, python_cmd

from abgs_ros.io.bag import BagReader

ABGS = ("-m", "abgs_ros.cli")


def alive(pids) -> set[int]:
    left = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        if state[state.rindex(")") + 2] != "Z":
            left.add(pid)
    return left


def wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def stop_and_check(proc, signals, expected_status, settle_s=15.0):
    """Send ``signals`` (0.2 s apart), then: status, one stderr line, no process left."""
    children = descendants(proc.pid)
    for sig in signals:
        os.kill(proc.pid, sig)
        time.sleep(0.2)
    started = time.monotonic()
    proc.wait(timeout=settle_s)
    assert time.monotonic() - started < settle_s
    assert proc.returncode == expected_status, proc.err()
    wait_for(lambda: not alive(children), 5.0, f"the children {sorted(alive(children))} to end")
    err = proc.err()
    assert "Traceback" not in err and "Traceback" not in proc.out()
    return err.strip().splitlines()


STOP_CASES = [
    ("sigterm", [signal.SIGTERM], 143),
    ("sigint", [signal.SIGINT], 130),
    ("double_sigint", [signal.SIGINT, signal.SIGINT], 130),
    ("sighup", [signal.SIGHUP], 129),
]


#: a graph run that lasts (two minutes of coasting, no braking): the signal comes mid-run
LONG_GRAPH_RUN = (
    "run",
    "--engine",
    "graph",
    "--scenario",
    "split_mu",
    "--set",
    "scenarios.split_mu.brake_request_nm=0",
    "--set",
    "scenarios.split_mu.duration_s=120",
)
#: processes of each layout below ``abgs``: the nodes' processes (and the composed
#: recorder's bag writer)
LAYOUT_PROCESSES = {"composed": 2, "split": 2, "processes": 4}
GRAPH_CASES = [(layout, *case) for case in STOP_CASES for layout in ("composed",)] + [
    (layout, *case)
    for layout in ("split", "processes")
    for case in STOP_CASES
    if case[0] in ("sigterm", "double_sigint")
]


@pytest.mark.parametrize(
    "layout, name, signals, status", GRAPH_CASES, ids=[f"{c[0]}-{c[1]}" for c in GRAPH_CASES]
)
def test_graph_run_stops_cleanly(spawn, ros_domain, tmp_path, layout, name, signals, status):
    out = tmp_path / "run"
    temporary = tmp_path / "tmp"  # where the launcher keeps its nodes' logs while they run
    temporary.mkdir()
    proc = spawn(
        python_cmd(*ABGS, *LONG_GRAPH_RUN, "--layout", layout, "--out", out),
        env=dict(ros_domain, TMPDIR=str(temporary)),
    )
    # the run is under way once the bag holds a few seconds of steps
    wait_for(
        lambda: any(f.stat().st_size > 600_000 for f in out.glob("*.mcap")), 90, "the bag to grow"
    )
    assert len(descendants(proc.pid)) >= LAYOUT_PROCESSES[layout]
    lines = stop_and_check(proc, signals, status)
    assert len(lines) == 1 and lines[0].startswith(f"abgs: interrupted by {signals[0].name}")
    assert not (out / "metrics.json").exists()
    assert not list(temporary.iterdir())  # a stopped run is no failure to look into
    counts = BagReader(out).message_counts()  # closed by the recorder: readable, no damage
    assert counts["/clock"] > 200
    assert not BagReader(out).problems
    from mcap.reader import make_reader  # an independent reader agrees

    with open(next(out.glob("*.mcap")), "rb") as f:
        seen = sum(1 for _ in make_reader(f).iter_messages())
    assert seen == sum(counts.values())


def test_a_graph_run_stopped_before_step_0_leaves_no_empty_bag(spawn, ros_domain, tmp_path):
    """SIGTERM as soon as the recorder has opened its bag, mostly before step 0.  It
    used to say "holds the bag up to the interruption" over a bag of no message and no
    abgs_status, which abgs report then called damaged.  Now: no bag and a line that
    says so, or a bag of recorded steps."""
    out = tmp_path / "run"
    proc = spawn(
        python_cmd(*ABGS, *LONG_GRAPH_RUN, "--layout", "composed", "--out", out),
        env=ros_domain,
    )
    wait_for(lambda: any(out.glob("*.mcap")), 90, "the bag")
    lines = stop_and_check(proc, [signal.SIGTERM], 143)
    assert len(lines) == 1 and lines[0].startswith("abgs: interrupted by SIGTERM"), lines
    assert not (out / "metrics.json").exists()
    if lines[0].endswith("no bag written"):
        assert not any(out.glob("*.mcap")) and not (out / "metadata.yaml").exists()
    else:
        assert "holds the bag up to the interruption" in lines[0], lines
        assert BagReader(out).message_counts().get("/clock", 0) > 0


@pytest.mark.parametrize("name, signals, status", STOP_CASES, ids=[c[0] for c in STOP_CASES])
def test_inprocess_run_stops_and_writes_nothing(spawn, tmp_path, name, signals, status):
    out = tmp_path / "run"
    # 300 s without braking: tens of seconds of wall time, so the signal comes mid-run
    proc = spawn(
        python_cmd(
            *ABGS,
            "run",
            "--scenario",
            "split_mu",
            "--set",
            "scenarios.split_mu.duration_s=300",
            "--set",
            "sim.max_duration_s=300",
            "--set",
            "scenarios.split_mu.brake_request_nm=0",
            "--out",
            out,
        )
    )
    time.sleep(4.0)
    assert proc.poll() is None, proc.err()
    lines = stop_and_check(proc, signals, status)
    assert lines == [f"abgs: interrupted by {signals[0].name}"]
    assert not (out / "metrics.json").exists() and not (out / "timeseries.csv").exists()


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_killed_abgs_takes_its_nodes_along(spawn, ros_domain, tmp_path, layout):
    out = tmp_path / "run"
    proc = spawn(
        python_cmd(*ABGS, *LONG_GRAPH_RUN, "--layout", layout, "--out", out),
        env=ros_domain,
    )
    wait_for(
        lambda: any(f.stat().st_size > 100_000 for f in out.glob("*.mcap")), 90, "the bag to grow"
    )
    children = descendants(proc.pid)
    assert len(children) >= LAYOUT_PROCESSES[layout]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=5)
    wait_for(lambda: not alive(children), 10.0, "the nodes to die with their parent")
    assert BagReader(out).message_counts()["/clock"] > 0  # the recorder closed it on SIGTERM


@pytest.mark.parametrize("name, signals, status", STOP_CASES, ids=[c[0] for c in STOP_CASES])
def test_compare_stops_its_workers(spawn, tmp_path, name, signals, status):
    proc = spawn(python_cmd(*ABGS, "compare", "--jobs", "2", "--out", tmp_path / "cmp"))
    wait_for(lambda: len(descendants(proc.pid)) >= 2, 60, "the workers")
    time.sleep(2.0)
    lines = stop_and_check(proc, signals, status)
    assert lines == [f"abgs: interrupted by {signals[0].name}"]
    assert not (tmp_path / "cmp" / "compare.md").exists()
    assert not list((tmp_path / "cmp").glob("*/.*.tmp-*"))  # no temporary file left


def clock_bag(path: Path, seconds: int) -> Path:
    """A bag of /clock alone, 1 kHz for ``seconds`` of simulated time (no ROS needed)."""
    from abgs_ros.io.bag import BagWriter, qos_profiles_yaml
    from abgs_ros.ros.transport import cdr
    from abgs_ros.ros.transport.contract import CLOCK

    writer = BagWriter(path)
    writer.add_topic("/clock", CLOCK, qos_profiles_yaml(10))
    for k in range(seconds * 1000):
        writer.write("/clock", cdr.encode_clock(k * 1_000_000), k * 1_000_000)
    writer.close()
    return path


@pytest.mark.parametrize("name, signals, status", STOP_CASES, ids=[c[0] for c in STOP_CASES])
def test_replay_ends_quietly(spawn, ros_domain, tmp_path, name, signals, status):
    bag = clock_bag(tmp_path / "bag", seconds=20)
    proc = spawn(python_cmd(*ABGS, "replay", bag, "--rate", "0.5"), env=ros_domain)
    time.sleep(4.0)
    assert proc.poll() is None, proc.err()
    stop_and_check(proc, signals, status)
    assert "error" not in proc.err()


def test_sigusr1_prints_a_waiting_nodes_stacks_and_it_carries_on(spawn, ros_domain):
    """A node that waits (here the plant alone, for the rest of its graph) answers
    SIGUSR1 with every thread's stack on stderr and keeps waiting; SIGINT still stops it
    as before.  The launcher sends it to the nodes still running at a run's deadline."""
    from abgs_ros.ros.tools.launcher import MODULES

    plant = spawn(python_cmd("-m", MODULES["plant"]), env=ros_domain)
    deadline = time.monotonic() + 30
    while "plant" not in plant.err() and time.monotonic() < deadline:
        time.sleep(0.2)  # its first line: it is up and waiting
    os.kill(plant.pid, signal.SIGUSR1)
    time.sleep(1.0)
    assert plant.poll() is None, plant.err()
    err = plant.err()
    assert "most recent call first" in err and "plant_node.py" in err, err
    os.kill(plant.pid, signal.SIGINT)
    assert plant.wait(timeout=20) == 128 + signal.SIGINT, plant.err()


HUNG_TEARDOWN = """
import itertools, sys
from abgs_ros import exit_deadline
from abgs_ros.ros.nodes import node_main

exit_deadline.TEARDOWN_TIMEOUT_S = 1.0

def hung_close(nodes):
    print("teardown begins", file=sys.stderr, flush=True)
    # a C loop that holds the interpreter lock, as Fast DDS's set_listener spin did
    sum(itertools.repeat(1, 10**13))

node_main._close = hung_close
sys.exit(node_main.run_node("hung_teardown", lambda node: 3))
"""


def test_a_teardown_that_hangs_ends_with_the_nodes_status(spawn, ros_domain):
    """A node whose DDS teardown deadlocks (here: a C loop holding the interpreter
    lock, as Fast DDS's did) still ends, within the teardown deadline, with the status
    its work decided; it prints where it hung; SIGTERM meanwhile (ignored once the
    shutdown is under way) changes nothing."""
    proc = spawn(python_cmd("-c", HUNG_TEARDOWN), env=ros_domain)
    wait_for(lambda: "teardown begins" in proc.err(), 60.0, "the teardown")
    began = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=30) == 3, proc.err()
    assert time.monotonic() - began < 10.0
    err = proc.err()
    assert "Timeout" in err and "hung_close" in err, err


#: a stop signal that lands while a finaliser runs: Python does not propagate an
#: exception raised in ``__del__`` (it goes to sys.unraisablehook), so without a
#: check in the loop the Interrupted is lost and the run steps on to its end
SIGNAL_IN_A_FINALISER = """
import os, signal, sys, time
from pathlib import Path

MARK = Path(sys.argv[1])
armed_at = time.monotonic() + float(sys.argv[2])


class Finaliser:
    def __del__(self):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # its handler runs here, in __del__
            for _ in range(10000):
                pass
        except BaseException as exc:
            MARK.write_text(type(exc).__name__)  # it did land in the finaliser
            raise


def trigger():
    if time.monotonic() > armed_at and not MARK.exists():
        Finaliser()  # dies at once: its __del__ runs now


def patched(owner, name):
    original = getattr(owner, name)

    def call(*args, **kwargs):
        trigger()
        return original(*args, **kwargs)

    setattr(owner, name, call)
"""

FINALISER_IN_A_RUN = (
    SIGNAL_IN_A_FINALISER
    + """
from abgs_ros import cli
from abgs_ros.sim import timeseries

patched(timeseries.TimeSeries, "append")
sys.exit(cli.main(["run", "--scenario", "split_mu", "--set", "scenarios.split_mu.duration_s=300",
    "--set", "sim.max_duration_s=300", "--set", "scenarios.split_mu.brake_request_nm=0",
    "--out", sys.argv[3]]))
"""
)

FINALISER_IN_A_WAITING_NODE = (
    SIGNAL_IN_A_FINALISER
    + """
from abgs_ros.ros.nodes import slip_controller_node

patched(time, "sleep")
sys.exit(slip_controller_node.main([]))
"""
)


#: a command during which a stop signal lands in a module's init: pybind11 (rclpy's
#: _rclpy_pybind11) reports the Interrupted raised there as an ImportError
STOP_TURNED_INTO_IMPORT_ERROR = """
import os, signal, sys, time, types
from abgs_ros import cli
from abgs_ros.errors import Interrupted

def main(argv):
    try:
        os.kill(os.getpid(), getattr(signal, argv[0]))
        time.sleep(5)
    except Interrupted as exc:
        raise ImportError("initialization failed") from exc
    return 0

sys.modules["stops_in_an_import"] = types.ModuleType("stops_in_an_import")
sys.modules["stops_in_an_import"].main = main
cli.FORWARDED["stops"] = ("stops_in_an_import", "")
sys.exit(cli.main(["stops", sys.argv[1]]))
"""


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_stop_a_library_turned_into_its_own_error_is_still_a_stop(spawn, name):
    """A Ctrl-C that landed in ``import rclpy`` was an ImportError traceback, exit 1."""
    proc = spawn(python_cmd("-c", STOP_TURNED_INTO_IMPORT_ERROR, name))
    assert proc.wait(timeout=60) == 128 + getattr(signal, name), proc.err()
    assert proc.err().strip().splitlines() == [f"abgs: interrupted by {name}"], proc.err()


def test_a_stop_signal_that_lands_in_a_finaliser_stops_an_inprocess_run(spawn, tmp_path):
    mark, out = tmp_path / "landed", tmp_path / "run"
    proc = spawn(python_cmd("-c", FINALISER_IN_A_RUN, mark, 2.0, out))
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM, proc.err()
    assert mark.read_text() == "Interrupted"
    assert proc.err().strip().splitlines() == ["abgs: interrupted by SIGTERM"]
    assert not (out / "metrics.json").exists()


def test_a_stop_signal_that_lands_in_a_finaliser_stops_a_waiting_node(spawn, ros_domain, tmp_path):
    """A controller started by hand, waiting for a plant (the ROS way), is stopped."""
    mark = tmp_path / "landed"
    proc = spawn(python_cmd("-c", FINALISER_IN_A_WAITING_NODE, mark, 2.0), env=ros_domain)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM, proc.err()
    assert mark.read_text() == "Interrupted"
    assert "Traceback" not in proc.err() and "Exception ignored" not in proc.err()


RECORDER_STOPPED_AS_ITS_BAG_OPENS = """
import os, signal, sys
from abgs_ros.ros.nodes import recorder_node

offer = recorder_node.Recorder._record_offer


def stop_here(self):
    offer(self)  # the bag exists and holds the run's offer, no step yet
    os.kill(os.getpid(), signal.SIGTERM)


recorder_node.Recorder._record_offer = stop_here
sys.exit(recorder_node.main(sys.argv[1:]))
"""


def test_a_recorder_stopped_while_its_bag_opens_leaves_no_bag(spawn, ros_domain, tmp_path):
    """Between the bag's creation and the recorder's guard: a signal there left an
    .mcap without its footer (a recorder started by hand; no launcher cleans up)."""
    out = tmp_path / "run"
    spawn(python_cmd("-m", "abgs_ros.ros.nodes.plant_node"), env=ros_domain)
    recorder = spawn(
        python_cmd(
            "-c",
            RECORDER_STOPPED_AS_ITS_BAG_OPENS,
            "--ros-args",
            "-p",
            f"recorder.output_dir:={out}",
        ),
        env=ros_domain,
    )
    assert recorder.wait(timeout=60) == 128 + signal.SIGTERM, recorder.err()
    assert "Traceback" not in recorder.err()
    assert out.is_dir() and not any(out.glob("*.mcap")), sorted(out.iterdir())
    assert not (out / "metadata.yaml").exists()


@pytest.mark.parametrize("content", [b"", b"\x89MC"], ids=["empty", "shorter_than_the_magic"])
def test_an_interrupted_run_keeps_no_bag_file_without_mcap_data(tmp_path, content):
    """A recorder killed before its writer flushed anything leaves an .mcap of no MCAP
    data (0 bytes, seen after a stop during --live-wait): it records nothing, so it goes
    and abgs run says "no bag written" (it used to keep it as a bag it could not read,
    which abgs report then refused as no MCAP file).  A file of data that cannot be read
    as a bag is kept, for abgs report to say what it is."""
    from abgs_ros.ros.tools.launcher import _keep_interrupted_bag

    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "empty_0.mcap").write_bytes(content)
    assert _keep_interrupted_bag(empty) is False
    assert not any(empty.glob("*.mcap"))

    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "damaged_0.mcap").write_bytes(b"not the MCAP magic, but data" * 4)
    assert _keep_interrupted_bag(damaged) is True
    assert any(damaged.glob("*.mcap"))
