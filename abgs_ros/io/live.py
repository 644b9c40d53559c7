"""The live view: a Foxglove WebSocket server (foxglove-sdk) that streams a run's topics.

Every channel is a bag topic: its CDR bytes as they are recorded, its schema the full
ros2msg definition the bag holds (io/msgdefs.py), its log times simulated time.  The
server binds loopback (127.0.0.1:8765) unless an address is named, says where it is
on one line of stderr, and a busy port is one line and exit status 1
(:class:`LiveError`).  The SDK sends from threads of its own (Rust): a ``log`` costs
about a microsecond and never waits for a viewer; each viewer may fall
:data:`BACKLOG_MESSAGES` behind before its oldest messages are dropped, and
:meth:`LiveServer.close` waits for the viewers to leave before the connections close.

:meth:`LiveServer.wait_for_viewer` holds the run before step 0 until one viewer has
subscribed to every channel (``abgs run --live-wait S``): what a test, or a person who
wants to see the first step, needs.  At the end :meth:`LiveServer.close` waits for the
viewers to leave (``S`` seconds at most; without ``--live-wait`` :data:`LINGER_S`), so
that a viewer that is behind still gets every message: the SDK drops what is queued
for a viewer when the server stops.
"""

from __future__ import annotations

import argparse
import ipaddress
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from ..errors import RunFailed
from .msgdefs import message_definition

DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
DEFAULT_ADDRESS = f"{DEFAULT_HOST}:{DEFAULT_PORT}"
#: messages a viewer may lag behind (a straight stop at --pace 0 is about 70 000)
BACKLOG_MESSAGES = 1 << 18
#: at the end of a run, how long the server waits for its viewers to leave, unless
#: ``--live-wait`` says longer [s]
LINGER_S = 1.0
#: the Foxglove protocol's subprotocol name as this SDK speaks it
SUBPROTOCOL = "foxglove.sdk.v1"


class LiveError(RunFailed):
    """The live server cannot start (a busy port, an address not of this machine)."""


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``HOST`` or ``PORT`` (``[::1]:PORT`` for IPv6) -> (host, port);
    what is left out is the default's (127.0.0.1, 8765).  An argparse ``type=``."""
    text = text.strip()
    host, port = DEFAULT_HOST, str(DEFAULT_PORT)
    if text.startswith("["):
        inside, _, rest = text[1:].partition("]")
        host, port = inside, rest.removeprefix(":") or port
    elif text.isdigit():
        port = text
    elif text.count(":") == 1:
        host, port = text.split(":")
        host = host or DEFAULT_HOST
    elif text:
        host = text
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: the port must be 1..65535")
    if not host or any(c.isspace() for c in host):
        raise argparse.ArgumentTypeError(f"{text!r}: not a host name or address")
    return host, int(port)


def loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


class _Subscriptions:
    """The SDK's listener: which channels each viewer subscribed to."""

    def __init__(self):
        self.by_client: dict[int, set[int]] = {}
        self.changed = threading.Condition()

    def on_subscribe(self, client, channel) -> None:
        with self.changed:
            self.by_client.setdefault(client.id, set()).add(channel.id)
            self.changed.notify_all()

    def on_unsubscribe(self, client, channel) -> None:
        with self.changed:
            self.by_client.get(client.id, set()).discard(channel.id)
            self.changed.notify_all()


class LiveServer:
    """One Foxglove WebSocket server and its channels (one SDK context of its own);
    the port opens at :meth:`serve`."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, name: str = "abgs"):
        import foxglove

        self.host, self.port, self.name = host, port, name
        self._context = foxglove.Context()
        self._subs = _Subscriptions()
        self._channels: dict[str, Any] = {}
        self._log: dict[str, Callable[[bytes, int], None]] = {}  # topic -> channel's log
        self._server: Any = None
        self._stopped = False

    def serve(self) -> None:
        """Open the port (once): after the channels are added, so that a viewer sees
        them all in its first advertisement (one that connects while channels are
        still being added may subscribe to one the server does not know yet)."""
        if self._server is not None or self._stopped:
            return
        import foxglove
        from foxglove.websocket import Capability

        try:
            self._server = foxglove.start_server(
                name=self.name,
                host=self.host,
                port=self.port,
                context=self._context,
                server_listener=self._subs,  # type: ignore[arg-type]  # a ServerListener
                capabilities=[Capability.Time],
                message_backlog_size=BACKLOG_MESSAGES,
            )
        except RuntimeError as exc:
            cause = str(exc).split(": ", 1)[-1]
            if "in use" in cause:
                cause = "the port is in use (another live server, or another program)"
            self._stopped = True
            where = f"{self.host}:{self.port}"
            raise LiveError(f"--live {where}: cannot serve there: {cause}") from None
        print(address_line(self.host, self._server.port), file=sys.stderr, flush=True)

    def add_channel(self, topic: str, type_name: str, definition: str | None = None) -> None:
        """Advertise ``topic`` (once) with the full ros2msg schema of ``type_name``."""
        if topic in self._channels:
            return
        import foxglove

        text = definition if definition is not None else message_definition(type_name).text
        schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=text.encode())
        channel = foxglove.Channel(
            topic, schema=schema, message_encoding="cdr", context=self._context
        )
        self._channels[topic] = channel
        self._log[topic] = channel.base.log

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        self._log[topic](bytes(data), log_time_ns)

    def time(self, sim_time_ns: int) -> None:
        """Tell the viewers the simulated time (the Time capability)."""
        if self._server is not None:
            self._server.broadcast_time(sim_time_ns)

    def viewer_ready(self) -> bool:
        """Some viewer has subscribed to every channel."""
        ids = {ch.id() for ch in self._channels.values()}
        with self._subs.changed:
            return any(ids <= got for got in self._subs.by_client.values())

    def watched(self) -> bool:
        """Some viewer is subscribed to some channel."""
        with self._subs.changed:
            return any(self._subs.by_client.values())

    def wait_for_viewer(self, timeout_s: float, stop: Callable[[], bool] | None = None) -> bool:
        """Until a viewer subscribed to every channel (True); LiveError after
        ``timeout_s``; False as soon as ``stop()`` says so (the bag writer's helper: its
        recorder was told to stop, or has gone).  A stop signal ends the wait here too."""
        from .. import shutdown

        deadline = time.monotonic() + timeout_s
        while not self.viewer_ready():
            shutdown.check()
            if stop is not None and stop():
                return False
            left = deadline - time.monotonic()
            if left <= 0:
                raise LiveError(
                    f"no viewer subscribed to every channel of ws://{_url_host(self.host)}:"
                    f"{self.port} within {timeout_s:g} s (--live-wait)"
                )
            with self._subs.changed:
                self._subs.changed.wait(min(left, 0.1))
        return True

    def close(self, linger_s: float = LINGER_S) -> None:
        """Close the connections and the port once every viewer has left, or after
        ``linger_s``: a viewer still receiving what is queued for it gets it, as long as
        it needs up to then (the SDK drops a viewer's queue when it closes)."""
        server, self._server, self._stopped = self._server, None, True
        if server is None:
            return
        deadline = time.monotonic() + linger_s
        with self._subs.changed:
            while any(self._subs.by_client.values()) and time.monotonic() < deadline:
                self._subs.changed.wait(min(deadline - time.monotonic(), 0.1))
        server.stop()


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def check_free(host: str, port: int) -> None:
    """LiveError now, in one line, when ``host:port`` cannot be served (a server there
    already, or an address not of this machine), before any run starts."""
    import errno
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise LiveError(f"--live {host}:{port}: unknown host ({exc.strerror})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            cause = (
                "the port is in use (another live server, or another program)"
                if exc.errno == errno.EADDRINUSE
                else exc.strerror
            )
            raise LiveError(f"--live {host}:{port}: cannot serve there: {cause}") from None


def address_line(host: str, port: int) -> str:
    """The line that says where the live view is."""
    reach = "loopback only" if loopback(host) else "reachable from the network, no login"
    return f"abgs: live: Foxglove WebSocket server on ws://{_url_host(host)}:{port} ({reach})"
