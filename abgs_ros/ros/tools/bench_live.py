"""``abgs bench --live``: what ``--live`` adds to a run's step at ``--pace 0``.

Each engine (the in-process engine, and the graph in each layout asked for) runs the
same scenario in pairs, one after the other so they never share the cores: ``abgs run``
without ``--live``, then with ``--live 127.0.0.1:PORT --pace 0 --live-wait`` and a
viewer subscribed to every channel (io/live_client.py, a plain Foxglove WebSocket
client, in a process of its own at the lowest CPU priority (SCHED_IDLE): a viewer beside the run,
which takes what the run leaves of the cores, as Foxglove on another machine or a
desktop's viewer would).  The step time is what
the run's metrics.json says: the in-process engine's stepping wall time per step, the
graph's median lockstep step.  The figures are the medians over the pairs and their
ratio, live to plain, and the ratio of the fastest runs of each (the figure this
machine's noise, which only ever adds, disturbs least); each pair's metrics must
agree (``--live`` changes no number), or the benchmark fails.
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
TIMING_KEYS = ("wall_time_s", "real_time_factor", "median_step_us")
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


def run_once(engine: str, live: bool, scenario: str, mode: str, sets: list, steps: int = 0):
    """One ``abgs run`` (``engine``: inprocess or a graph layout); its metrics.json.
    ``live``: a viewer subscribed (a process of its own at the lowest CPU priority, as
    a viewer beside the run) that leaves once it holds ``steps`` messages of every
    per-step topic."""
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
            cmd += ["--live", f"127.0.0.1:{port}", "--pace", "0", "--live-wait", "120"]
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


def measure_live(
    engines=("inprocess", "composed"),
    scenario: str = "straight_dry",
    mode: str = "integrated",
    sets: list | None = None,
    pairs: int = 5,
    progress=print,
) -> dict:
    """Per engine: median step without and with ``--live``, their ratio, every pair."""
    sets = list(sets or [])
    figures: dict = {"scenario": scenario, "mode": mode, "pairs": pairs, "engines": {}}
    for engine in engines:
        plain_us, live_us = [], []
        for k in range(pairs):
            progress(f"live: {engine}, pair {k + 1} of {pairs} ...")
            plain = run_once(engine, False, scenario, mode, sets)
            watched = run_once(engine, True, scenario, mode, sets, steps=plain["steps"])
            if _numbers(plain) != _numbers(watched):
                raise BenchFailed(f"{engine}: --live changed the run's metrics")
            plain_us.append(_step_us(plain))
            live_us.append(_step_us(watched))
        plain_median, live_median = statistics.median(plain_us), statistics.median(live_us)
        figures["engines"][engine] = {
            "plain_step_us": plain_median,
            "live_step_us": live_median,
            "live_to_plain_ratio": live_median / plain_median,
            # the fastest run of each: what noise from the machine adds least to
            "fastest_live_to_plain_ratio": min(live_us) / min(plain_us),
            "plain_runs_us": plain_us,
            "live_runs_us": live_us,
        }
    return figures


def _numbers(metrics: dict) -> dict:
    # the graph's metrics name the bag it wrote; the two runs wrote two
    skip = (*TIMING_KEYS, "bag", "output_dir", "run_id", "namespace")
    return {k: v for k, v in metrics.items() if k not in skip}


def report(figures: dict) -> str:
    lines = [
        f"--live at --pace 0, a viewer subscribed: {figures['scenario']} / {figures['mode']}, "
        f"median of {figures['pairs']} pairs",
        "engine       step [us]  live step [us]  live / plain  fastest live / plain",
    ]
    for engine, f in figures["engines"].items():
        lines.append(
            f"{engine:10} {f['plain_step_us']:11.1f} {f['live_step_us']:15.1f} "
            f"{f['live_to_plain_ratio']:13.3f} {f['fastest_live_to_plain_ratio']:21.3f}"
        )
    return "\n".join(lines)
