"""The in-process engine's live view (``abgs run --live``, engine inprocess).

The engine records one row per step; :class:`InprocessLive` hands the new rows, a
block of :data:`BLOCK_S` of simulated time at a time, to a bag writer's helper process
without a bag (io/bag_sink.py), which turns them into the very messages a graph run
records (io/runbag.py ``step_messages``) and passes them through the same RunTee as
the graph's recorder does: the same channels, the same bytes, the same markers.  The
stepping thread only copies a few rows into a pipe, about half a microsecond a step;
the encoding and the server run on the other core.

``/diagnostics`` (io/diagnostics.py) and ``diagnostics/run_status`` say the run is
running at step 0 and finished at the end, as the plant node says them.
"""

from __future__ import annotations

import json
import time
import uuid

from ..sim.pacing import Pacer
from .bag_format import qos_profiles_yaml
from .bag_sink import SEND_ROWS_MAX, BagSink
from .diagnostics import RunDiagnostics
from .markers import marker_geometry
from .run_tee import ViewOptions

#: rows go on a block of this much simulated time (20 steps at 1 kHz), and no more often
#: than this much wall time: each send wakes the helper, which costs the stepping
#: thread its core for a moment on a busy machine [s]
BLOCK_S = 0.02
_NS = 1_000_000_000


class InprocessLive:
    """Rows to the live server as the engine makes them, and the run paced."""

    def __init__(self, config, scenario: str, mode: str, address, wait_s: float, pace: float):
        from . import runbag

        self.period_s = config.sim.control_period_s
        self.period_ns = round(self.period_s * _NS)
        self.block = max(1, round(BLOCK_S / self.period_s))
        self.wait_s = wait_s
        self.pacer = Pacer(pace, self.period_s)
        self.paced = pace > 0
        self.run_id = uuid.uuid4().hex[:12]
        geometry = marker_geometry(config, scenario)
        view = ViewOptions(address, wait_s, geometry, background=True)
        self.sink = BagSink(None, view=view)
        for topic, type_name in runbag.STEP_TOPICS + runbag.STATUS_TOPICS:
            self.sink.add_topic(topic, type_name, qos_profiles_yaml(100))
        nodes = ("plant", "slip_controller", "steering_controller")
        self.diagnostics = RunDiagnostics(self.run_id, scenario, mode, nodes)
        self.sent = 0  # rows handed to the helper
        self.next_send = self.block  # rows the series holds when to look again
        self.sent_at = 0.0  # wall time of the last send [s]

    def start(self) -> None:
        """Wait for a viewer (``--live-wait``), then say the run is running."""
        if self.wait_s > 0:
            self.sink.wait_for_viewer()
        self._status({"state": "running", "steps": 0, "run_id": self.run_id}, 0)

    def step(self, series) -> None:
        """After each step: the rows of a full block go on; then the pace's wait."""
        steps = len(series)
        if steps >= self.next_send:
            self.next_send = steps + self.block
            now = time.perf_counter()
            if now - self.sent_at >= BLOCK_S:  # at --pace 0 a send covers many blocks
                self.sent_at = now
                self._send(series, wait=False, waiting_rows=self.paced)
        self.pacer.wait(steps)

    def _send(self, series, wait: bool = True, waiting_rows: bool = True) -> None:
        """The rows not sent yet, those in the series' array first (a copy, no float
        converted); ``waiting_rows``: also those still in its list (converted, about
        50 ns a value: for a paced run, whose steps have the time).  Without ``wait`` only
        what the pipe has room for now: a helper that is behind gets the rest later."""
        while self.sent < series.stored:
            stop = min(series.stored, self.sent + SEND_ROWS_MAX)
            values = series.column_block(self.sent, stop)
            count = stop - self.sent
            if not self.sink.send_rows(
                self.sent, count, values, self.period_ns, wait, by_column=True
            ):
                return
            self.sent = stop
        if waiting_rows and len(series) > self.sent:
            count = len(series) - self.sent
            values = series.pending_bytes(self.sent)
            if self.sink.send_rows(self.sent, count, values, self.period_ns, wait):
                self.sent += count

    def finish(self, series, wall_time_s: float) -> None:
        """The last rows, the finished status, and the server closed (its viewers gone)."""
        try:
            self._send(series)
            steps = len(series)
            last_ns = max(steps - 1, 0) * self.period_ns
            status = {
                "state": "finished",
                "run_id": self.run_id,
                "steps": steps,
                "sim_time_s": last_ns / _NS,
                "wall_time_s": wall_time_s,
                "fallbacks": [],
            }
            self._status(status, last_ns)
        finally:
            self.close()

    def close(self) -> None:
        self.sink.close({"abgs_status": "complete"})

    def _status(self, status: dict, stamp_ns: int) -> None:
        from .runbag import encode_string

        self.diagnostics.state, self.diagnostics.steps = status["state"], status["steps"]
        self.sink.write("/diagnostics", self.diagnostics.encode(stamp_ns), stamp_ns)
        self.sink.write("/diagnostics/run_status", encode_string(json.dumps(status)), stamp_ns)
        self.sink.send()
