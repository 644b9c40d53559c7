"""A plain Foxglove WebSocket client (the ``websockets`` package): connects, subscribes
to every channel the server advertises, keeps every message.  What test/test_live.py
checks a live stream with, and the viewer ``abgs bench --live`` measures a run under
(io/live.py is the server)."""

from __future__ import annotations

import json
import struct
import sys
import threading
import time

from .live import SUBPROTOCOL

_DATA = struct.Struct("<BIQ")  # opcode 1, subscription id, log time


class Viewer(threading.Thread):
    """``Viewer(port).start()``; after ``join()``: ``channels`` (id -> advertised
    channel) and ``messages`` (topic -> [(log time, payload)])."""

    def __init__(
        self,
        port: int,
        expected: dict[str, int],
        host: str = "127.0.0.1",
        connect_timeout_s: float = 120.0,
    ):
        """``expected``: topic -> messages; once every topic has them all, the viewer
        leaves (the server waits for that before it closes: see io/live.py)."""
        super().__init__(daemon=True)
        self.expected = dict(expected)
        self._missing = {t for t, n in self.expected.items() if n > 0}
        self.url = f"ws://{host}:{port}"
        self.connect_timeout_s = connect_timeout_s
        self.channels: dict[int, dict] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.error: BaseException | None = None
        self.closed = threading.Event()

    def _connect(self):
        from websockets.sync.client import connect

        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                return connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None)
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def run(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            with self._connect() as ws:
                by_subscription: dict[int, str] = {}
                try:
                    while True:
                        frame = ws.recv()
                        if isinstance(frame, str):
                            self._control(ws, json.loads(frame), by_subscription)
                        elif frame[0] == 1:
                            _, sub, log_time = _DATA.unpack_from(frame)
                            topic = by_subscription[sub]
                            got = self.messages[topic]
                            got.append((log_time, frame[_DATA.size :]))
                            if len(got) == self.expected.get(topic):
                                self._missing.discard(topic)
                                if not self._missing:
                                    break
                except ConnectionClosed:
                    pass
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            self.error = exc
        finally:
            self.closed.set()

    def _control(self, ws, message: dict, by_subscription: dict) -> None:
        if message.get("op") != "advertise":
            return
        new = []
        for channel in message["channels"]:
            if channel["id"] not in self.channels:
                self.channels[channel["id"]] = channel
                self.messages.setdefault(channel["topic"], [])
                new.append(channel)
        subscriptions = []
        for channel in new:
            sub = len(by_subscription) + 1
            by_subscription[sub] = channel["topic"]
            subscriptions.append({"id": sub, "channelId": channel["id"]})
        if subscriptions:
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def schemas(self) -> dict[str, tuple[str, str, str]]:
        """topic -> (schema name, schema encoding, schema text) as advertised."""
        return {
            c["topic"]: (c["schemaName"], c.get("schemaEncoding", ""), c["schema"])
            for c in self.channels.values()
        }


def main(argv: list[str]) -> int:
    """``python -m abgs_ros.io.live_client PORT STEPS``: watch the server on
    127.0.0.1:PORT until every per-step topic has STEPS messages (or the server
    closes); print the count per topic as one JSON object.  abgs bench --live runs it
    as a process of its own, at the lowest CPU priority: a viewer beside the run."""
    from .runbag import STEP_TOPICS

    port, steps = int(argv[0]), int(argv[1])
    viewer = Viewer(port, {topic: steps for topic, _ in STEP_TOPICS})
    viewer.run()
    if viewer.error is not None:
        print(f"live_client: error: {viewer.error}", file=sys.stderr)
        return 1
    print(json.dumps({topic: len(got) for topic, got in viewer.messages.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
