"""RunTee: the one place every record of a run passes through on its way to the bag.

Every engine's messages meet here: the recorder's (a graph run; in the composed
layout inside the bag writer's helper process, io/bag_sink.py, so none of this costs
the lockstep's thread anything), the in-process engine's rows turned into the graph's
messages (io/runbag.py ``step_messages``, also in that helper) and io/runbag.py's own
bags.  A RunTee wraps a bag writer (or none) and

* makes the 3D view's markers from the messages passing (io/markers.py) and writes
  them into the bag as ``/markers``, like every topic, and, in a graph run, publishes
  them on the ROS graph from a small node of its own (ros/nodes/marker_publisher.py:
  ``<namespace>/viewer`` publishes ``<namespace>/markers``);
* with a live address, hands every message, the markers included, to the Foxglove
  server (io/live.py), channel by channel as the topics are added.

It has the writer's interface (``add_topic``, ``write``, ``write_many``, ``close``,
and the rest of the writer's attributes), so the recorder writes through it unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import markers as mk
from .bag_format import qos_profiles_yaml


@dataclass(frozen=True)
class ViewOptions:
    """What a RunTee adds to a bag (picklable: it crosses to the bag writer's helper)."""

    live: tuple[str, int] | None = None  # the live server's address, None: no server
    wait_s: float = 0.0  # before step 0, wait this long for a viewer (0: do not wait)
    markers: dict | None = None  # io.markers.marker_geometry(...), None: no markers
    #: the helper process at the lowest CPU priority: the in-process engine's live view,
    #: whose stepping thread must come first on a busy machine (the viewer may lag)
    background: bool = False
    #: a graph run's namespace: the markers also go on the ROS graph there (None: not)
    graph_namespace: str | None = None


class RunTee:
    """A bag writer (or None) with the markers and the live server beside it."""

    def __init__(self, writer, options: ViewOptions, name: str = "abgs"):
        from .live import LiveServer

        self.writer = writer
        self.options = options
        self.live = LiveServer(*options.live, name=name) if options.live else None
        self.markers = mk.MarkerFeed(options.markers) if options.markers else None
        self.graph_markers = None
        if self.markers is not None:
            self.add_topic(mk.TOPIC, mk.TYPE_NAME, qos_profiles_yaml(100))
            if options.graph_namespace is not None:
                from ..ros.nodes.marker_publisher import MarkerPublisher

                self.graph_markers = MarkerPublisher(options.graph_namespace)

    def __getattr__(self, name: str):  # mcap_path, message_counts, send, flush, ...
        return getattr(self.__dict__["writer"], name)

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: str = "") -> None:
        if self.writer is not None:
            self.writer.add_topic(topic, type_name, offered_qos_profiles)
        if self.live is not None:
            self.live.add_channel(topic, type_name)

    def write(self, topic: str, serialized: bytes, log_time_ns: int) -> None:
        if self.writer is not None:
            self.writer.write(topic, serialized, log_time_ns)
        self._view(topic, serialized, log_time_ns)

    def write_many(self, topic: str, messages: list, first_log_time_ns: int, step_ns: int) -> None:
        if self.writer is not None:
            self.writer.write_many(topic, messages, first_log_time_ns, step_ns)
        for i, data in enumerate(messages):
            self._view(topic, data, first_log_time_ns + i * step_ns)

    def _view(self, topic: str, data: bytes, log_time_ns: int) -> None:
        live = self.live
        if live is not None:
            live.serve()  # at the first message, if no wait for a viewer started it
            live.log(topic, data, log_time_ns)
            if topic == "/clock":
                live.time(log_time_ns)
        if self.markers is not None:
            for stamp_ns, array in self.markers.take(topic, data, log_time_ns):
                if self.writer is not None:
                    self.writer.write(mk.TOPIC, array, stamp_ns)
                if live is not None:
                    live.log(mk.TOPIC, array, stamp_ns)
                if self.graph_markers is not None:
                    self.graph_markers.publish(array)

    def idle_every_steps(self, period_ns: int) -> int:
        """With no bag and no viewer subscribed, only every n-th step matters (the
        markers' grid, so the paths are whole when a viewer comes): n; else 0."""
        if self.writer is not None or (self.live is not None and self.live.watched()):
            return 0
        every_ns = self.markers.every_ns if self.markers is not None else 0
        return max(1, every_ns // period_ns) if every_ns % period_ns == 0 else 0

    def wait_for_viewer(self, stop=None) -> bool:
        """With ``--live-wait``: until a viewer subscribed to every channel (LiveError);
        False if ``stop()`` ended the wait first (io/live.py)."""
        if self.live is not None and self.options.wait_s > 0:
            self.live.serve()
            return self.live.wait_for_viewer(self.options.wait_s, stop)
        return True

    def close(self, custom_metadata: dict | None = None, linger_s: float | None = None) -> None:
        """Close the bag, then the live server (once its viewers left: see close_live)."""
        try:
            if self.writer is not None:
                self.writer.close(custom_metadata)
        finally:
            self.close_live(linger_s)

    def close_live(self, linger_s: float | None = None) -> None:
        """The live server closed once its viewers left (at most ``linger_s``; None: at
        most ``wait_s``, or its default linger, io/live.py, and not at all once a stop
        signal came: a stopped run stops within seconds, whoever watches it); the
        markers' node stops publishing (it is destroyed at the process's end,
        ros/nodes/marker_publisher.py close_all)."""
        from .. import shutdown

        if self.graph_markers is not None:
            self.graph_markers.close()
            self.graph_markers = None
        if self.live is not None:
            if linger_s is None and shutdown.received() is not None:
                linger_s = 0.0
            if linger_s is None and self.options.wait_s > 0:
                linger_s = self.options.wait_s
            if linger_s is not None:
                self.live.close(linger_s)
            else:
                self.live.close()
