"""The run's ``/diagnostics``: diagnostic_msgs/DiagnosticArray, as ROS tools show them.

One :class:`RunDiagnostics` per run keeps what the array says: the run's state (one
status, ``abgs/run``), and each node's health (``abgs/<node>``): OK while it serves
its stage, WARN once the plant replaced it by its fallback or rejected a command of
it.  The plant node publishes it (at step 0, on every event, once a second of
simulated time and at the end); the in-process engine's live view and
io/runbag.py make the same array from the same class.  The JSON of
``diagnostics/events`` and ``diagnostics/run_status`` carries the same facts and stays
beside it for one release.
"""

from __future__ import annotations

from .msgdefs import dict_encoder

TYPE_NAME = "diagnostic_msgs/msg/DiagnosticArray"
OK, WARN, ERROR = 0, 1, 2
NODES = ("plant", "slip_controller", "steering_controller", "recorder")
#: a heartbeat this often (simulated time), so a viewer sees the run is alive [s]
HEARTBEAT_S = 1.0
_NS = 1_000_000_000


class RunDiagnostics:
    """What ``/diagnostics`` says about one run; :meth:`encode` serializes it."""

    def __init__(self, run_id: str, scenario: str, mode: str, nodes=NODES):
        self.run_id, self.scenario, self.mode = run_id, scenario, mode
        self.state = "starting"
        self.reason = ""
        self.steps = 0
        self.fallbacks: list[dict] = []
        self.rejected: list[dict] = []
        self.health = {name: (OK, "ready") for name in nodes}

    def event(self, payload: dict) -> None:
        """A plant event (``kind`` fallback or rejected_command) changes a node's health."""
        who = payload.get("controller", "plant")
        at = f"t = {float(payload.get('time_s', 0.0)):.3f} s"
        if payload.get("kind") == "fallback":
            self.fallbacks.append(payload)
            self.health[who] = (WARN, f"replaced by {payload.get('fallback')} at {at}")
        elif payload.get("kind") == "rejected_command":
            self.rejected.append(payload)
            if self.health.get(who, (OK,))[0] == OK:
                self.health[who] = (WARN, f"command rejected at {at}: {payload.get('reason')}")

    def encode(self, stamp_ns: int) -> bytes:
        """The DiagnosticArray now, stamped ``stamp_ns`` (simulated time)."""
        level = {"interrupted": ERROR, "failed": ERROR}.get(self.state, OK)
        if level == OK and self.fallbacks:
            level = WARN
        message = f"{self.state}, step {self.steps}"
        if self.fallbacks:
            message += f", {len(self.fallbacks)} fallback(s)"
        if self.reason:
            message += f": {self.reason}"
        values = {
            "state": self.state,
            "run_id": self.run_id,
            "scenario": self.scenario,
            "mode": self.mode,
            "steps": str(self.steps),
            "fallbacks": str(len(self.fallbacks)),
            "rejected_commands": str(len(self.rejected)),
        }
        for i, f in enumerate(self.fallbacks):
            values[f"fallback_{i}"] = (
                f"{f.get('controller')} -> {f.get('fallback')} at t = "
                f"{float(f.get('time_s', 0.0)):.3f} s ({f.get('reason')})"
            )
        status = [_status(level, "abgs/run", message, values)]
        for name, (node_level, text) in self.health.items():
            status.append(_status(node_level, f"abgs/{name}", text, {"run_id": self.run_id}))
        stamp = {"sec": stamp_ns // _NS, "nanosec": stamp_ns % _NS}
        return dict_encoder(TYPE_NAME)(
            {"header": {"stamp": stamp, "frame_id": ""}, "status": status}
        )


def _status(level: int, name: str, message: str, values: dict) -> dict:
    return {
        "level": level,
        "name": name,
        "message": message,
        "hardware_id": "abgs_ros",
        "values": [{"key": k, "value": str(v)} for k, v in values.items()],
    }
