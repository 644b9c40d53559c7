"""Start the graph's processes, wait for the run, clean up (``abgs run --engine graph
--layout L``).  ``launch/abgs.launch.py`` starts the same executables with the same
parameter file for ``ros2 launch`` users.

Layouts (:data:`LAYOUTS`): ``composed``, the four nodes in one process on one thread
(``graph``, ros/nodes/graph_node.py; the default: the fastest); ``split``, the plant
and both controllers in one process, the recorder in another; ``processes``, one
process per node, as four ``ros2 run``.  All three run the same stages of the same schedule, so
they give the same numbers bit for bit.

Isolation: every run gets a namespace of its own (``/abgs_<hex>`` unless the caller
names one), and ``/clock`` is remapped into it, so two runs on one ROS domain never
hear each other; inside one namespace the run handshake (handshake.py) refuses a
second graph.

Processes: every child gets its own process group (one signal reaches a node and
anything it started) and dies with this process (PR_SET_PDEATHSIG), so even a
SIGKILL of ``abgs`` leaves no node behind.  On success, failure or a stop signal
the nodes are stopped together: SIGINT (the recorder finishes the bag), then
SIGTERM, then SIGKILL, a few seconds at most.

Failures: the plant or the recorder failing fails the run.  A controller that exits
with an error fails it too (status 2, a refused configuration, is passed on as bad
input); a process of controllers only killed by a signal does not: the plant
replaces them by their fallback, the run completes, and the caller is told
(``metrics["fallbacks"]``).  In ``composed`` a killed process is the whole graph.
"""

from __future__ import annotations

import json
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import yaml

from ... import shutdown
from ...errors import COMPLETED_ON_FALLBACK, BadInput, Interrupted, RunFailed
from ...exit_status import BAD_INPUT
from ...model.params import Config, parameter_file
from ...outputs import DirectoryLock, clear_run_outputs, remove_bag, write_text_atomic
from ..transport.contract import CLOCK_TOPIC, STEPPING
from ..transport.env import node_environment

#: what the plant says when its recorder left mid-run: the recorder's reason comes first
RECORDER_LEFT = "the recorder left the graph"
NODES = ("recorder", "slip_controller", "steering_controller", "plant")
CONTROLLER_NODES = ("slip_controller", "steering_controller")
MODULES = {
    "plant": "abgs_ros.ros.nodes.plant_node",
    "slip_controller": "abgs_ros.ros.nodes.slip_controller_node",
    "steering_controller": "abgs_ros.ros.nodes.steering_controller_node",
    "recorder": "abgs_ros.ros.nodes.recorder_node",
}
GRAPH_MODULE = "abgs_ros.ros.nodes.graph_node"


@dataclass(frozen=True)
class Process:
    """One process of a layout: its name (its log is ``<name>.log``) and its nodes."""

    name: str
    nodes: tuple[str, ...]

    def command(self, params_file: Path, extra: list[str]) -> list[str]:
        if len(self.nodes) == 1:
            head = [sys.executable, "-m", MODULES[self.nodes[0]]]
        else:
            head = [sys.executable, "-m", GRAPH_MODULE, "--nodes", ",".join(self.nodes)]
        return [*head, "--ros-args", "--params-file", str(params_file), *extra]

    @property
    def controllers_only(self) -> bool:
        return all(n in CONTROLLER_NODES for n in self.nodes)


#: how the four nodes are put into processes, started in this order (docs/design.md
#: section 12): ``processes`` is what four ``ros2 run`` give; ``composed`` is ``ros2 run
#: abgs_ros graph``; ``split`` keeps the whole lockstep (plant and both controllers) in
#: one process and the recorder, which only listens, in another: of the two-process
#: splits measured it is the fastest (README, "Speed")
LAYOUTS = {
    "composed": (
        Process("graph", ("plant", "slip_controller", "steering_controller", "recorder")),
    ),
    "split": (
        Process("recorder", ("recorder",)),
        Process("lockstep", ("plant", "slip_controller", "steering_controller")),
    ),
    "processes": tuple(Process(n, (n,)) for n in NODES),
}
DEFAULT_LAYOUT = "composed"
#: escalation when stopping the nodes: (signal, seconds to wait for all of them)
STOP_STEPS = (("SIGINT", 4.0), ("SIGTERM", 2.0), ("SIGKILL", 2.0))


class GraphError(RunFailed):
    """The graph run failed (a node, a timeout); the message names which and why."""


def new_namespace() -> str:
    return f"/abgs_{uuid.uuid4().hex[:8]}"


_NAMESPACE = re.compile(r"/|(/[A-Za-z_][A-Za-z0-9_]*)+")


#: the longest name a graph makes under its namespace: a parameter service of its
#: longest-named node
LONGEST_NAME = "/steering_controller/set_parameters_atomically"
#: rcl's limit on a fully qualified service name (255 - 8: the DDS request suffix)
MAX_SERVICE_NAME = 255 - 8
MAX_NAMESPACE = MAX_SERVICE_NAME - len(LONGEST_NAME)


def check_namespace(namespace: str) -> str:
    """``namespace`` if ROS takes it as a node namespace, else BadInput (rcl would fail
    only once the nodes start, with a lexer message or a name too long)."""
    if not _NAMESPACE.fullmatch(namespace):
        raise BadInput(
            f"--namespace: {namespace!r} is not a ROS namespace: '/' or "
            "/name[/name...] of letters, digits and underscores, not starting "
            "with a digit"
        )
    if len(namespace) > MAX_NAMESPACE:
        raise BadInput(
            f"--namespace: {len(namespace)} characters; at most {MAX_NAMESPACE}, so that "
            f"every name under it (the longest: {LONGEST_NAME}) fits ROS's "
            f"{MAX_SERVICE_NAME}"
        )
    return namespace


def remappings(namespace: str) -> list[str]:
    """``--ros-args`` rules that put a whole node, /clock included, into ``namespace``."""
    if namespace in ("", "/"):
        return []
    return [
        "-r",
        f"__ns:={namespace}",
        "-r",
        f"/clock:={namespace}/clock",
        "-r",
        f"/diagnostics:={namespace}/diagnostics",
    ]


def stop_all(procs, steps=STOP_STEPS) -> None:
    """Stop every process group together, escalating; bounded by the sum of the waits."""
    import os
    import signal

    for sig_name, wait_s in steps:
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            return
        for proc in alive:
            try:
                os.killpg(proc.pid, getattr(signal, sig_name))
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait_s
        for proc in alive:
            try:
                proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                pass


def _error_line(log: Path) -> str:
    """The process's own one line (``<who>: error: ...`` or ``<who>: stopped: ...``),
    else its last lines."""
    try:
        lines = log.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    for line in reversed(lines):
        for marker in (": error: ", ": stopped: "):
            head, sep, rest = line.partition(marker)
            if sep and head and " " not in head:
                return rest
    return " | ".join(lines[-3:])


def _stepping(log: Path) -> bool:
    try:
        return STEPPING in log.read_text(errors="replace")
    except OSError:
        return False


def _failure(procs: dict, layout: tuple, logs: Path):
    """The error a finished-too-early process stands for, or None.  A controller process
    killed by a signal once the run has begun is no failure: the plant's fallback takes
    over."""
    by_name = {p.name: p for p in layout}
    plant_log = logs / f"{next(p.name for p in layout if 'plant' in p.nodes)}.log"
    codes = {n: p.poll() for n, p in procs.items()}
    bad = {
        n: rc for n, rc in codes.items() if rc is not None and not _ended_well(n, rc, layout, logs)
    }
    if any(rc < 0 for n, rc in bad.items() if by_name[n].controllers_only) and _stepping(plant_log):
        bad = {n: rc for n, rc in bad.items() if not (by_name[n].controllers_only and rc < 0)}
    if not bad:
        return None
    # the root cause first: a node that refused its input, one that was killed, the rest
    order = [p.name for p in layout]
    name = min(bad, key=lambda n: (bad[n] != BAD_INPUT, bad[n] > 0, order.index(n)))
    if bad[name] < 0:
        return GraphError(
            f"{name} was killed by {signal.Signals(-bad[name]).name} (logs in {logs})"
        )
    line = _error_line(logs / f"{name}.log")
    if RECORDER_LEFT in line and codes.get(_host_of("recorder", layout)) is None:
        return None  # the recorder's own exit, on its way, says why it left
    if bad[name] == BAD_INPUT:
        return BadInput(f"{name}: {line}")
    return GraphError(f"{name} exited with status {bad[name]} (logs in {logs}): {line}")


def _ended_well(name: str, rc: int | None, layout, logs: Path) -> bool:
    """Process ``name`` exited 0, or it hosts the recorder or the plant, which exit 1
    when the run completed with a controller replaced by its fallback (the recorder
    wrote the whole run's metrics.json; ``abgs run`` says so itself, from it)."""
    if rc == 0:
        return True
    return (
        rc == 1
        and name in (_host_of("recorder", layout), _host_of("plant", layout))
        and COMPLETED_ON_FALLBACK in _error_line(logs / f"{name}.log")
    )


def _start(procs: dict, name: str, cmd: list[str], env: dict, logs: Path) -> None:
    with open(logs / f"{name}.log", "wb") as log:
        procs[name] = subprocess.Popen(
            cmd,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=shutdown.die_with_parent,
        )


def _prepare(
    config: Config, scenario: str, mode: str, out: Path, watch: dict | None = None
) -> tuple[Path, Path]:
    """The output directory emptied of an earlier run's files (refused while a recorder
    holds it), and the nodes' parameter file in a new directory for the nodes' logs;
    returns (that directory, the file).  The run's parameters.yaml in ``out`` is the
    recorder's to write, once it has joined the run.  ``watch``: the plant's and the
    recorder's parameters of a live run (:func:`watching`)."""
    logs = Path(tempfile.mkdtemp(prefix="abgs-graph-"))
    try:
        return logs, _parameters(config, scenario, mode, out, logs, watch)
    except BaseException:
        shutil.rmtree(logs, ignore_errors=True)  # nothing ran: no log to keep
        raise


def _parameters(
    config: Config, scenario: str, mode: str, out: Path, logs: Path, watch: dict | None
) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    with DirectoryLock(out, "recorder"):  # a recorder started by hand may hold it
        clear_run_outputs(out)
    params = parameter_file(config, {"run.scenario": scenario, "run.mode": mode})
    params["/**"]["ros__parameters"]["recorder"] = {"output_dir": str(out.resolve())}
    for node, values in (watch or {}).items():
        params["/**"]["ros__parameters"].setdefault(node, {}).update(values)
    params_file = logs / "parameters.yaml"
    params_text = yaml.safe_dump(params, sort_keys=False)
    params_file.write_text(params_text)
    # out/parameters.yaml is the recorder's to write, once it has joined the run
    return params_file


def watching(live: tuple[str, int] | None, live_wait_s: float, pace: float) -> dict:
    """The nodes' parameters of a watched run (``abgs run --live``): the recorder serves
    the live view, the plant paces the steps; the start-up timeouts grow by the wait
    for a viewer, which comes before the recorder's ready."""
    startup_s = 60.0 + live_wait_s
    recorder = {"live": f"{live[0]}:{live[1]}" if live else "", "live_wait_s": float(live_wait_s)}
    return {
        "recorder": {**recorder, "startup_timeout_s": startup_s},
        "plant": {"pace": float(pace), "startup_timeout_s": startup_s},
    }


def _keep_interrupted_bag(out: Path) -> bool:
    """Whether an interrupted run's directory holds a bag of at least one step; a bag of
    none (a signal between the recorder's start and step 0) is no record of anything,
    and a reader would call it damaged: it goes (its nodes are stopped by now).  So does
    a file that holds no MCAP data at all (empty, or shorter than MCAP's magic: a
    recorder killed before its writer flushed anything).  A bag that cannot be read
    otherwise is kept: ``abgs report`` says what is wrong with it."""
    from ...io.bag import BagError, BagReader
    from ...io.mcap_records import MAGIC

    files = list(out.glob("*.mcap"))
    if not files:
        return False
    try:
        steps = BagReader(out).message_counts().get(CLOCK_TOPIC.name, 0)
    except (BagError, OSError):
        if not all(_size(f) < len(MAGIC) for f in files):
            return True
        steps = 0
    if steps:
        return True
    remove_bag(out)
    return False


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def run_graph(
    config: Config,
    scenario: str,
    mode: str,
    out: Path | None,
    domain_id: int | None = None,
    start_delays_s: dict[str, float] | None = None,
    timeout_s: float | None = None,
    on_started=None,
    namespace: str | None = None,
    log=None,
    layout: str = DEFAULT_LAYOUT,
    watch: dict | None = None,
) -> dict:
    """Run one scenario through the node graph; returns the recorder's metrics.json.

    ``layout`` names how the nodes share processes (:data:`LAYOUTS`); ``namespace``
    None gives the run a fresh one (``/`` for none); ``start_delays_s`` staggers the
    start of named processes; ``on_started(procs)`` is called once all run, with the
    processes by name; ``log(text)`` hears where the graph lives; ``watch``: the live
    view and the pace (:func:`watching`).
    """
    if layout not in LAYOUTS:
        raise BadInput(f"--layout: unknown layout {layout!r}; allowed: {', '.join(LAYOUTS)}")
    processes = LAYOUTS[layout]
    if out is None:
        out = Path("runs") / f"{scenario}-{mode}-graph-{time.strftime('%Y%m%d-%H%M%S')}"
    out = Path(out)
    namespace = new_namespace() if namespace is None else check_namespace(namespace)
    logs, params_file = _prepare(config, scenario, mode, out, watch)
    env = node_environment(domain_id)
    if log is not None:
        log(
            f"graph ({layout} layout) in namespace {namespace or '/'} "
            f"on ROS_DOMAIN_ID {env.get('ROS_DOMAIN_ID', '0')}"
        )
    sc = config.scenario(scenario)
    if timeout_s is None:
        timeout_s = 120.0 + 20.0 * min(sc.duration_s, config.sim.max_duration_s)
        if watch:  # the wait for a viewer, and a paced run's wall time
            pace = watch["plant"]["pace"]
            timeout_s += watch["recorder"]["live_wait_s"] + (
                sc.duration_s / pace if pace > 0 else 0.0
            )
    delays = start_delays_s or {}
    procs: dict[str, subprocess.Popen] = {}
    started = time.monotonic()
    try:
        for process in sorted(processes, key=lambda p: delays.get(p.name, 0.0)):
            wait = delays.get(process.name, 0.0) - (time.monotonic() - started)
            if wait > 0:
                time.sleep(wait)
            cmd = process.command(params_file, remappings(namespace))
            _start(procs, process.name, cmd, env, logs)
        if on_started is not None:
            on_started(procs)
        _wait_for_run(procs, processes, logs, started + timeout_s, timeout_s)
    except Interrupted as exc:
        shutdown.ignore_further()
        stop_all(list(procs.values()))
        (out / "metrics.json").unlink(missing_ok=True)
        shutil.rmtree(logs, ignore_errors=True)  # stopped, not failed: nothing to look into
        kept = _keep_interrupted_bag(out)
        raise Interrupted(
            exc.signum,
            f"{out} holds the bag up to the interruption, no metrics.json"
            if kept
            else "no bag written",
        ) from None
    except BaseException as exc:
        # a run that failed, whatever its nodes wrote, leaves no complete-looking directory
        stop_all(list(procs.values()))
        (out / "metrics.json").unlink(missing_ok=True)
        if str(logs) not in str(exc):
            shutil.rmtree(logs, ignore_errors=True)  # kept only where the error names them
        raise
    finally:
        stop_all(list(procs.values()))
    return _finish(out, logs, processes, layout)


def _finish(out: Path, logs: Path, processes, layout: str) -> dict:
    """The recorder's metrics.json of a run that ended well, with the layout added."""
    metrics_path = out / "metrics.json"
    if not metrics_path.exists():
        raise GraphError(
            f"the recorder wrote no metrics.json (logs in {logs}): "
            f"{_error_line(logs / (_host_of('recorder', processes) + '.log'))}"
        )
    metrics = json.loads(metrics_path.read_text())
    metrics["layout"] = layout  # the recorder cannot know it; metrics.json says it
    try:
        write_text_atomic(metrics_path, json.dumps(metrics, indent=2) + "\n")
    except RunFailed:
        metrics_path.unlink(missing_ok=True)  # still the last file: without it, no run
        shutil.rmtree(logs, ignore_errors=True)  # the error names the full disk, not them
        raise
    shutil.rmtree(logs, ignore_errors=True)  # kept only when the run failed (named in the error)
    return metrics


def _dump_stacks(procs, settle_s: float = 1.0) -> None:
    """Have each process print its threads' stacks into its log (shutdown.py), so that a
    run that hung says where."""
    import os

    for proc in procs:
        try:
            os.kill(proc.pid, shutdown.STACK_DUMP_SIGNAL)
        except ProcessLookupError:
            pass
    time.sleep(settle_s)


def _host_of(node: str, processes) -> str:
    return next(p.name for p in processes if node in p.nodes)


def _wait_for_run(procs: dict, processes, logs: Path, deadline: float, timeout_s: float) -> None:
    ends = {_host_of("recorder", processes), _host_of("plant", processes)}
    while True:
        failure = _failure(procs, processes, logs)
        if failure is not None:
            raise failure
        if all(_ended_well(n, procs[n].poll(), processes, logs) for n in ends):
            break
        shutdown.check()
        if time.monotonic() > deadline:
            running = [n for n, p in procs.items() if p.poll() is None]
            _dump_stacks([procs[n] for n in running])
            raise GraphError(
                f"the run did not finish within {timeout_s:.0f} s (still running: "
                f"{', '.join(running)}, their stacks in their logs; logs in {logs})"
            )
        time.sleep(0.05)
    for process in processes:
        try:
            procs[process.name].wait(timeout=5.0)  # they leave once the plant finished
        except subprocess.TimeoutExpired:
            pass
