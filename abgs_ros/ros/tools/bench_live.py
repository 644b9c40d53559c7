"""``abgs bench --live``: what ``--live`` adds to a run's step at ``--pace 0``.

Each engine (the in-process engine, and the graph in each layout asked for) runs the
same scenario in rounds of three, one after the other so they never share the cores:
``abgs run`` without ``--live``; with ``--live 127.0.0.1:PORT --pace 0`` and nobody
connected (what the server and the markers cost); and with ``--live-wait`` and a
viewer subscribed to every channel (io/live_client.py, a plain Foxglove WebSocket
client, in a process of its own at the lowest CPU priority (SCHED_IDLE): a viewer beside the run,
which takes what the run leaves of the cores, as Foxglove on another machine or a
desktop's viewer would).  The step time is what
the run's metrics.json says: the in-process engine's stepping wall time per step, the
graph's median lockstep step.  The figures are the medians over the rounds, their
ratios to the plain run's, and the ratio of the fastest watched and plain runs (the
figure this machine's noise, which only ever adds, disturbs least); a round's metrics
must agree (``--live`` changes no number), or the benchmark fails.
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from ...io.bag_sink import lowest_priority

#: metrics that measure the machine, not the run
TIMING_KEYS = (
    "wall_time_s",
    "real_time_factor",
    "median_step_us",
    "recorder_held_s",
    "recorder_max_lag_steps",
)
#: wall time one run may take here [s]
RUN_TIMEOUT_S = 600.0


class BenchFailed(RuntimeError):
    """A run of the benchmark failed, or ``--live`` changed its numbers."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _step_us(metrics: dict) -> float:
    if metrics.get("median_step_us"):
        return float(metrics["median_step_us"])
    return 1e6 * metrics["wall_time_s"] / metrics["steps"]


def run_once(engine: str, live: str, scenario: str, mode: str, sets: list, steps: int = 0) -> dict:
    """One ``abgs run`` (``engine``: inprocess or a graph layout); its metrics.json.
    ``live``: "" (no --live), "unwatched" (a server nobody connects to) or "watched"
    (a viewer subscribed, a process of its own at the lowest CPU priority, that leaves
    once it holds ``steps`` messages of every per-step topic)."""
    from ...io.runbag import STEP_TOPICS

    with tempfile.TemporaryDirectory(prefix="abgs-bench-live-") as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "abgs_ros.cli", "run", "--scenario", scenario]
        cmd += ["--mode", mode, "--out", str(out)]
        if engine != "inprocess":
            cmd += ["--engine", "graph", "--layout", engine]
        for item in sets:
            cmd += ["--set", item]
        viewer = None
        if live:
            port = _free_port()
            cmd += ["--live", f"127.0.0.1:{port}", "--pace", "0"]
        if live == "watched":
            cmd += ["--live-wait", "120"]
            viewer = subprocess.Popen(
                [sys.executable, "-m", "abgs_ros.io.live_client", str(port), str(steps)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                preexec_fn=lowest_priority,
            )
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        try:
            _finish(proc, f"{engine}: abgs run")
            if viewer is not None:
                counts = json.loads(_finish(viewer, f"{engine}: the viewer"))
                short = [t for t, _ in STEP_TOPICS if counts.get(t) != steps]
                if short:
                    raise BenchFailed(f"{engine}: the viewer missed messages of {short[0]}")
        finally:
            for p in (proc, viewer):
                if p is not None and p.poll() is None:
                    p.kill()
                    p.wait()
        return json.loads((out / "metrics.json").read_text())


def _finish(proc, what: str) -> str:
    """``proc``'s stdout once it exited 0 (BenchFailed with its last line if not)."""
    try:
        out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise BenchFailed(f"{what} took over {RUN_TIMEOUT_S:g} s") from None
    if proc.returncode != 0:
        last = (err.decode(errors="replace").strip().splitlines() or ["(nothing said)"])[-1]
        raise BenchFailed(f"{what} exited {proc.returncode}: {last}")
    return out.decode() if out is not None else ""


#: the runs of one round, in order: without --live, --live with nobody connected,
#: --live with a viewer subscribed
KINDS = ("plain", "unwatched", "watched")


def measure_live(
    engines=("inprocess", "composed"),
    scenario: str = "straight_dry",
    mode: str = "integrated",
    sets: list | None = None,
    rounds: int = 5,
    progress=print,
) -> dict:
    """Per engine: the median step of each kind of run (:data:`KINDS`) over ``rounds``
    rounds, the ratios to the plain run's, and every run's step."""
    sets = list(sets or [])
    figures: dict = {"scenario": scenario, "mode": mode, "rounds": rounds, "engines": {}}
    for engine in engines:
        steps_us: dict[str, list[float]] = {kind: [] for kind in KINDS}
        for k in range(rounds):
            progress(f"live: {engine}, round {k + 1} of {rounds} ...")
            plain = run_once(engine, "", scenario, mode, sets)
            runs = {"plain": plain}
            for kind in KINDS[1:]:
                runs[kind] = run_once(engine, kind, scenario, mode, sets, steps=plain["steps"])
                if _numbers(plain) != _numbers(runs[kind]):
                    raise BenchFailed(f"{engine}: --live ({kind}) changed the run's metrics")
            for kind, metrics in runs.items():
                steps_us[kind].append(_step_us(metrics))
        medians = {kind: statistics.median(v) for kind, v in steps_us.items()}
        figures["engines"][engine] = {
            **{f"{kind}_step_us": medians[kind] for kind in KINDS},
            **{f"{kind}_to_plain_ratio": medians[kind] / medians["plain"] for kind in KINDS[1:]},
            # the fastest run of each: what noise from the machine adds least to
            "fastest_watched_to_plain_ratio": min(steps_us["watched"]) / min(steps_us["plain"]),
            "runs_us": steps_us,
        }
    return figures


def _numbers(metrics: dict) -> dict:
    # the graph's metrics name the bag it wrote; the two runs wrote two
    skip = (*TIMING_KEYS, "bag", "output_dir", "run_id", "namespace")
    return {k: v for k, v in metrics.items() if k not in skip}


def report(figures: dict) -> str:
    lines = [
        f"--live at --pace 0: {figures['scenario']} / {figures['mode']}, "
        f"median of {figures['rounds']} rounds",
        "engine       step [us]   unwatched [us]  / plain   watched [us]  / plain  fastest / plain",
    ]
    for engine, f in figures["engines"].items():
        lines.append(
            f"{engine:10} {f['plain_step_us']:11.1f} {f['unwatched_step_us']:16.1f} "
            f"{f['unwatched_to_plain_ratio']:8.3f} {f['watched_step_us']:14.1f} "
            f"{f['watched_to_plain_ratio']:8.3f} {f['fastest_watched_to_plain_ratio']:16.3f}"
        )
    return "\n".join(lines)
