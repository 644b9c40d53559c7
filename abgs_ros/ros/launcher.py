"""Start the four nodes as separate processes, wait for the run, clean up (``abgs run
--engine graph``).  ``launch/abgs.launch.py`` starts the same four executables with
the same parameter file for ``ros2 launch`` users.

Every child gets its own process group, so one signal reaches a node and anything it
started; on success, failure or Ctrl-C none is left running.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from ..model.params import Config, parameter_file
from .env import node_environment

NODES = ("recorder", "slip_controller", "steering_controller", "plant")
MODULES = {"plant": "abgs_ros.ros.plant_node", "slip_controller": "abgs_ros.ros.slip_controller_node",
           "steering_controller": "abgs_ros.ros.steering_controller_node",
           "recorder": "abgs_ros.ros.recorder_node"}


class GraphError(RuntimeError):
    pass


def node_command(name: str, params_file: Path, extra: list[str] = ()) -> list[str]:
    return [sys.executable, "-m", MODULES[name], "--ros-args", "--params-file", str(params_file), *extra]


def _stop(proc: subprocess.Popen, grace_s: float = 3.0) -> None:
    if proc.poll() is not None:
        return
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace_s)
            return
        except subprocess.TimeoutExpired:
            continue


def _tail(path: Path, lines: int = 5) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(text[-lines:])


def run_graph(config: Config, scenario: str, mode: str, out: Path | None, domain_id: int | None = None,
              start_delays_s: dict[str, float] | None = None, timeout_s: float | None = None,
              on_started=None, expendable: tuple[str, ...] = ()) -> dict:
    """Run one scenario through the node graph; returns the recorder's metrics.json.

    ``start_delays_s`` staggers the start of named nodes; ``on_started(procs)`` is called
    once all are running; a node in ``expendable`` may die by a signal without failing
    the run (the plant's fallback covers it).
    """
    if out is None:
        out = Path("runs") / f"{scenario}-{mode}-graph-{time.strftime('%Y%m%d-%H%M%S')}"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("metrics.json", "metadata.yaml"):
        (out / stale).unlink(missing_ok=True)
    params = parameter_file(config, {"run.scenario": scenario, "run.mode": mode})
    params["/**"]["ros__parameters"]["recorder"] = {"output_dir": str(out.resolve())}
    logs = Path(tempfile.mkdtemp(prefix="abgs-graph-"))
    params_file = logs / "parameters.yaml"
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    env = node_environment(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    sc = config.scenario(scenario)
    if timeout_s is None:
        timeout_s = 120.0 + 20.0 * min(sc.duration_s, config.sim.max_duration_s)
    delays = start_delays_s or {}
    procs: dict[str, subprocess.Popen] = {}
    started = time.monotonic()
    try:
        for name in sorted(NODES, key=lambda n: delays.get(n, 0.0)):
            wait = delays.get(name, 0.0) - (time.monotonic() - started)
            if wait > 0:
                time.sleep(wait)
            with open(logs / f"{name}.log", "wb") as log:
                procs[name] = subprocess.Popen(node_command(name, params_file), env=env, stdout=log,
                                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                               start_new_session=True)
        if on_started is not None:
            on_started(procs)
        deadline = started + timeout_s
        while True:
            codes = {n: p.poll() for n, p in procs.items()}
            failed = {n: rc for n, rc in codes.items()
                      if rc not in (None, 0) and not (n in expendable and rc < 0)}
            if failed:
                name, rc = next(iter(failed.items()))
                raise GraphError(f"{name} exited with status {rc} (logs in {logs}): {_tail(logs / f'{name}.log')}")
            if codes["recorder"] == 0 and codes["plant"] == 0:
                break
            if time.monotonic() > deadline:
                raise GraphError(f"the run did not finish within {timeout_s:.0f} s "
                                 f"(still running: {', '.join(n for n, rc in codes.items() if rc is None)})")
            time.sleep(0.05)
        for name in ("slip_controller", "steering_controller"):
            try:
                procs[name].wait(timeout=5.0)  # they leave by themselves once the plant finished
            except subprocess.TimeoutExpired:
                pass
    finally:
        for proc in procs.values():
            _stop(proc)
    metrics_path = out / "metrics.json"
    if not metrics_path.exists():
        raise GraphError(f"the recorder wrote no metrics.json (logs in {logs}): {_tail(logs / 'recorder.log')}")
    (out / "parameters.yaml").write_text(params_file.read_text())
    shutil.rmtree(logs, ignore_errors=True)  # kept only when the run failed (named in the error)
    return json.loads(metrics_path.read_text())
