"""recorder: writes every topic of the graph to a rosbag2-style MCAP directory, from
the serialized bytes on the wire (no decode, no re-encode), then metrics.json.

The n-th message of a per-step topic belongs to step n, so its log time is
n * control_period (simulated time, exactly the stamp the plant gave that step);
events and status messages carry the time of the latest /clock.  The bag is
finished cleanly on SIGINT / SIGTERM too.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from rclpy.serialization import deserialize_message

from ... import shutdown
from ...errors import Interrupted, RunFailed, fallback_message
from ...io.bag import BagError, BagWriter, qos_profiles_yaml
from ...io.bag_sink import BagSink
from ...outputs import DirectoryLock, claim_run_directory, remove_bag, write_text_atomic
from ..transport import contract as c
from ..transport.handshake import (
    DISCOVERY_SETTLE_S,
    TwinWatch,
    check_alone,
    check_inputs,
    join_run,
)
from ..transport.lockstep import Inbox, subscriptions_matched, wait_until
from ..transport.messages import NS
from .node_main import run_node
from .node_params import declare_config

EXTRA_PARAMETERS = {
    "recorder.output_dir": ("", "bag directory to write (required)"),
    "recorder.drain_timeout_s": (
        15.0,
        "after the plant finished, wall time to wait for the last messages [s]",
    ),
    "recorder.startup_timeout_s": (
        60.0,
        "wall time to wait for every publisher before giving up [s]",
    ),
    "recorder.idle_timeout_s": (
        30.0,
        "after step 0, wall time with nothing from the graph before the run is void [s]",
    ),
    "recorder.batch_period_s": (
        0.02,
        "the recorder takes what arrived this often, not per message [s]",
    ),
    "recorder.live": ("", "HOST:PORT of a live Foxglove server of the run ('' for none)"),
    "recorder.live_wait_s": (
        0.0,
        "before step 0, wait this long for a viewer on every live channel (0: do not) [s]",
    ),
}


#: what the recorder takes as it comes (transient-local), after the steps they follow;
#: the run status last: its "finished" is the last word of a run
STATUS_TOPICS = (c.EVENTS, c.DIAGNOSTICS, c.RUN_STATUS)


class Recorder:
    """The recorder's side of the run: start-up handshake, batches written as they
    come (``drain``), and the end (``wind_down``: the last messages, then the bag's
    summary and metrics.json).  ``settle_s``: see Plant; ``offload``: write the bag
    from a helper process (io/bag_sink.py), for a recorder composed with the plant."""

    def __init__(self, node, settle_s: float = DISCOVERY_SETTLE_S, offload: bool = False):
        self.node = node
        self.twins = TwinWatch(node)
        declared = declare_config(node, EXTRA_PARAMETERS)
        run = declared.run
        out = run["recorder.output_dir"]
        if not out:
            from ...model.params import ConfigError

            raise ConfigError("recorder.output_dir", "required: the bag directory to write")
        self.out = Path(out)
        # one recorder per bag directory, held until this process ends (before the
        # writer below truncates anything)
        self._lock = DirectoryLock(self.out, "recorder").__enter__()
        self.drain_timeout_s = float(run["recorder.drain_timeout_s"])
        self.startup_timeout_s = float(run["recorder.startup_timeout_s"])
        self.idle_timeout_s = float(run["recorder.idle_timeout_s"])
        self.batch_period_s = float(run["recorder.batch_period_s"])
        check_alone(node, (), settle_s)
        # the plant's configuration, never this node's defaults: metrics describe the run
        self.membership = join_run(
            node, declared.values, declared.defaults, self.startup_timeout_s, settle_s
        )
        self.config = self.membership.config
        self.scenario, self.mode = self.membership.scenario, self.membership.mode
        # the directory is this run's now: an earlier run's metrics.json, timeseries.csv
        # or parameters.yaml beside the new bag was taken for this run's (abgs report
        # drew another run's series, exit 0); before the bag, long before metrics.json
        claim_run_directory(self.out, self.config, self.scenario, self.mode)
        self.period_ns = round(self.config.sim.control_period_s * NS)
        self.inbox = Inbox(node, c.STEP_TOPICS, raw=True, status=STATUS_TOPICS)
        self.writer = self._writer(run, offload)
        try:
            self._prepare(node)
        except BaseException:
            # stopped or failed before guard() is entered: no bag of no step is left
            # behind (nor an .mcap without its footer); what stopped it goes on
            with contextlib.suppress(OSError, BagError):
                self.writer.close({"abgs_status": "failed"})
            remove_bag(self.out)
            raise

    def _prepare(self, node) -> None:
        """The bag's topics and the run's offer in it; flow control's publisher."""
        self._send = getattr(self.writer, "send", lambda: None)
        for topic in c.STEP_TOPICS:
            self.writer.add_topic(
                self.bag_name(topic.name),
                topic.type_name,
                qos_profiles_yaml(c.LOCKSTEP_HISTORY_DEPTH),
            )
        for topic in (*STATUS_TOPICS, c.RUN_CONFIG):
            self.writer.add_topic(
                self.bag_name(topic.name),
                topic.type_name,
                qos_profiles_yaml(100, durability="transient_local"),
            )
        self._names = [t.name for t in c.STEP_TOPICS]
        self.counts = {t.name: 0 for t in c.ALL_TOPICS}
        self._record_offer()
        # flow control: the plant holds its steps while this is far behind
        self._progress_pub = node.create_publisher(
            c.message_class(c.UINT64), c.RECORDED_STEPS.name, c.progress_qos()
        )
        self._progress_msg = c.message_class(c.UINT64)()
        self.status: dict = {}
        self.events: list[dict] = []

    def _writer(self, run: dict, offload: bool):
        """The bag's writer, through a RunTee (io/run_tee.py: the markers, and the live
        server when ``recorder.live`` names one).  A recorder sharing the lockstep's
        thread writes through a helper process, the RunTee in it."""
        from argparse import ArgumentTypeError

        from ...io.live import parse_address
        from ...io.markers import marker_geometry
        from ...io.run_tee import RunTee, ViewOptions

        live = None
        if run["recorder.live"]:
            try:
                live = parse_address(run["recorder.live"])
            except ArgumentTypeError as exc:
                from ...model.params import ConfigError

                raise ConfigError("recorder.live", str(exc)) from None
        self.live_wait_s = float(run["recorder.live_wait_s"])
        view = ViewOptions(
            live,
            self.live_wait_s,
            marker_geometry(self.config, self.scenario),
            graph_namespace=self.node.get_namespace(),
        )
        if offload:
            return BagSink(self.out, overwrite=True, view=view)
        writer = BagWriter(self.out, overwrite=True)
        try:
            return RunTee(writer, view, name=f"abgs recorder {self.node.get_namespace()}")
        except BaseException:
            writer.close({"abgs_status": "failed"})
            raise

    def _record_offer(self) -> None:
        """The run's configuration goes into the bag: a bag says what run it holds."""
        from rclpy.serialization import serialize_message

        from ..transport.handshake import json_string

        # padded as the plant pads it, so that a replay of the bag gives the same bytes
        msg = json_string(self.membership.offer)
        self.writer.write("/" + c.RUN_CONFIG.name, serialize_message(msg), 0)
        self.counts[c.RUN_CONFIG.name] += 1

    @staticmethod
    def bag_name(topic: str) -> str:
        return topic if topic.startswith("/") else "/" + topic

    def _check_first_step(self, clock: bytes) -> None:
        """A bag's log times count steps from 0: a recorder that came to a run already
        under way (it missed step 0) would date every message wrong."""
        from ..transport.cdr import decode_clock

        stamp_ns = decode_clock(bytes(clock))
        if stamp_ns != 0:
            raise RunFailed(
                f"joined run {self.membership.run_id} after it began (its first /clock "
                f"is t = {stamp_ns / NS:.3f} s): a recorder must be ready before step 0, "
                f"so the bag in {self.out} is incomplete and no metrics.json was written"
            )

    def drain(self) -> int:
        """Write everything received so far; returns how many messages.  A stop signal
        waits until the batch is written: a chunk cut in half is a damaged bag."""
        with shutdown.deferred():
            return self._drain()

    def _drain(self) -> int:
        n = 0
        for topic in c.STEP_TOPICS:
            batch = self.inbox.take_all(topic.name)
            if batch:
                first = self.counts[topic.name]
                if first == 0 and topic is c.CLOCK_TOPIC:
                    self._check_first_step(batch[0])
                self.writer.write_many(
                    self.bag_name(topic.name), batch, first * self.period_ns, self.period_ns
                )
                self.counts[topic.name] = first + len(batch)
                n += len(batch)
        recorded = self.counts[c.CLOCK_TOPIC.name]
        if recorded != self._progress_msg.data:
            self._progress_msg.data = recorded
            self._progress_pub.publish(self._progress_msg)
        self.inbox.poll()  # events and status: after the steps they follow
        now_ns = max(recorded - 1, 0) * self.period_ns
        for topic in STATUS_TOPICS:
            queue = self.inbox.queues[topic.name]
            while queue:
                data = queue.popleft()
                self.writer.write(self.bag_name(topic.name), data, now_ns)
                self.counts[topic.name] += 1
                n += 1
                if topic is c.DIAGNOSTICS:
                    continue
                payload = json.loads(deserialize_message(data, c.message_class(c.STRING)).data)
                if topic is not c.RUN_STATUS:
                    self.events.append(payload)
                elif payload.get("run_id") == self.membership.run_id:
                    self.status = payload
        if self.status.get("state") == "interrupted":
            raise RunFailed(
                f"the plant stopped the run at step {self.status.get('steps')}: "
                f"{self.status.get('reason')}"
            )
        self._send()
        check_inputs(self.inbox, self._names, self.node)
        return n

    def complete(self) -> bool:
        """The plant finished and every message of its steps is here.  Of a controller
        the plant replaced at step k, the steps before k - 1: the plant had its command
        of step k - 1, so it had published all of step k - 2 (and what it sends late
        belongs to no step); waiting for more only ran the drain timeout out."""
        steps = self.status.get("steps")
        if self.status.get("state") != "finished" or steps is None:
            return False
        replaced = self._replaced()

        def expected(topic: c.Topic) -> int:
            at = replaced.get(topic.publisher)
            return steps if at is None else min(steps, max(at - 1, 0))

        return all(self.counts[t.name] >= expected(t) for t in c.STEP_TOPICS)

    def _replaced(self) -> dict[str, int]:
        """Controller -> the step at which the plant replaced it by its fallback."""
        replaced: dict[str, int] = {}
        for event in self.events:
            if event.get("kind") == "fallback":
                who, step = event.get("controller"), int(event.get("step", 0))
                replaced[who] = min(step, replaced.get(who, step))
        return replaced

    def matched(self) -> bool:
        self.membership.check()
        self.twins.check()
        return subscriptions_matched(self.inbox, self._names)

    def begin(self) -> None:
        check_inputs(self.inbox, self._names, self.node)
        if self.live_wait_s > 0:  # the plant waits for our ready: step 0 waits for a viewer
            self.writer.wait_for_viewer()
        self.membership.ready()
        self.node.get_logger().info(f"recording run {self.membership.run_id} in {self.out}")

    @contextmanager
    def guard(self):
        """A stopped or failed run still leaves a readable bag that says so."""
        try:
            yield
        except Interrupted:
            self._close_incomplete("interrupted")
            raise
        except RunFailed:
            self._close_incomplete("failed")
            raise
        except (OSError, BagError) as exc:  # a full disk, mostly, or the writer's helper gone
            failure = self._write_failure(exc)
            try:
                self.writer.close(self._custom_data("failed"))
            except (OSError, BagError):
                pass
            raise failure from None

    def _write_failure(self, exc: Exception) -> RunFailed:
        """One line naming the file and the cause of a failed bag write."""
        if isinstance(exc, OSError):
            path = exc.filename or self.writer.mcap_path
            return RunFailed(f"cannot write {path}: {exc.strerror or exc}")
        return RunFailed(f"cannot write the bag in {self.out}: {exc}")

    def run(self) -> int:
        """The recorder alone in its process: take batches until the run is complete."""
        with self.guard():
            wait_until(self.matched, self.startup_timeout_s, "every publisher of the graph")
            self.begin()
            # batches, not a wake-up per message: the recorder is not in the lockstep,
            # and on two cores every wake-up it saves is time the loop gets back
            self.wind_down(lambda: time.sleep(self.batch_period_s))
        return self.finish(interrupted=False)

    def wind_down(self, pause, plant_ended: bool = False) -> None:
        """Drain until the run is complete, ``pause()`` between batches; at most
        ``drain_timeout_s`` after the plant finished or left the graph (a dead
        controller's topics never complete; a plant's last status can be lost with it).
        ``plant_ended``: the plant of this process has already finished."""
        finished_at = time.monotonic() if plant_ended else None
        heard_at = time.monotonic()
        while not self.complete():
            if self.drain():
                heard_at = time.monotonic()
            if finished_at is None and (
                self.status.get("state") == "finished" or self._plant_left()
            ):
                finished_at = time.monotonic()
            if finished_at is not None and time.monotonic() - finished_at > self.drain_timeout_s:
                break  # record what came and say what is missing
            if finished_at is None:
                self._check_heard(time.monotonic() - heard_at)
            if not self.complete():
                pause()
        self.drain()

    def _check_heard(self, silent_s: float) -> None:
        """RunFailed after too long without a message while the plant seems to be on
        the graph.  A plant steps without pause, and holds only while this recorder is
        behind (it then has messages to take), so a silence means the plant stopped, or
        DDS stopped delivering to this process: seen after a SIGSTOP, when neither the
        plant's last status nor its leaving arrived, and the recorder waited for ever.
        Before step 0 the plant may wait for its peers up to its start-up timeout."""
        started = self.counts[c.CLOCK_TOPIC.name] > 0
        limit_s = self.idle_timeout_s if started else self.startup_timeout_s
        if silent_s > limit_s:
            key = "recorder.idle_timeout_s" if started else "recorder.startup_timeout_s"
            raise RunFailed(
                f"nothing arrived from the graph for {limit_s:g} s ({key}) after "
                f"{self.counts[c.CLOCK_TOPIC.name]} steps: the plant stopped, or DDS "
                f"stopped delivering to this process; the bag in {self.out} is incomplete "
                "and no metrics.json was written"
            )

    def _plant_left(self) -> bool:
        """The plant's publishers are gone from the graph: its end, said or not (its last
        status can be lost with it), from which the drain timeout counts.  Asked only
        once the recorder has begun, when every topic had its publisher: a plant killed
        between the handshake and step 0 has left too (the recorder waited for its steps
        for ever)."""
        return self.inbox.subscriptions[c.CLOCK_TOPIC.name].get_publisher_count() == 0

    def _close_incomplete(self, why: str) -> None:
        try:
            self.drain()
        except (RunFailed, OSError, BagError):
            pass  # what came is in the bag; the reason is already on its way out
        try:
            self.finish(interrupted=True, status=why)
        except RunFailed:
            pass  # the bag could not be finished either; the first reason stands
        if self.counts[c.CLOCK_TOPIC.name] == 0:
            # the run never started: a bag of no step is no record of anything (the
            # directory is this run's, claimed and cleared: its bag is the only one)
            remove_bag(self.out)

    def _custom_data(self, status: str) -> dict:
        return {
            "abgs_run_id": self.membership.run_id,
            "abgs_scenario": self.scenario,
            "abgs_mode": self.mode,
            "abgs_status": status,
            "abgs_parameters_sha256": self.config.sha256(),
        }

    def _unexplained(self, missing: dict) -> dict:
        """Missing messages no fallback accounts for (a replaced controller's topics
        end early; anything else lost means the bag does not hold the run)."""
        replaced = self._replaced()
        return {name: n for name, n in missing.items() if c.BY_NAME[name].publisher not in replaced}

    def finish(self, interrupted: bool, status: str = "complete") -> int:
        # only a finished status says how many steps the run had: a plant that left
        # without one (killed, or its last words lost with it) left an unknown run
        steps = self.status.get("steps") if self.status.get("state") == "finished" else None
        missing = {
            t.name: steps - self.counts[t.name]
            for t in c.STEP_TOPICS
            if steps is not None and self.counts[t.name] < steps
        }
        lost = {} if interrupted else self._unexplained(missing)
        with shutdown.deferred():
            incomplete = lost or (steps is None and not interrupted)
            try:
                self.writer.close(self._custom_data("incomplete" if incomplete else status))
            except (OSError, BagError) as exc:
                raise self._write_failure(exc) from None
        if interrupted:
            self.node.get_logger().warning(f"bag closed before the run finished: {self.out}")
            return 0
        if steps is None:
            raise RunFailed(
                f"no finished status from the plant within {self.drain_timeout_s:g} s of its "
                f"end (it left after {self.counts[c.CLOCK_TOPIC.name]} steps): the bag in "
                f"{self.out} is incomplete and no metrics.json was written"
            )
        if lost:
            listing = ", ".join(f"{n} of {name}" for name, n in lost.items())
            raise RunFailed(
                f"the recorder lost {sum(lost.values())} messages ({listing}) of "
                f"{steps} steps: it fell behind, or DDS stopped delivering to it (a "
                f"stopped or starved recorder process); the bag "
                f"in {self.out} is incomplete and no metrics.json was written"
            )
        from ...io.bag_series import read_bag
        from ...sim.metrics import compute_metrics

        recorded = read_bag(self.out, self.config)
        if recorded.problems:  # metrics of what reads back, never of a bag cut short
            raise RunFailed(
                f"the bag in {self.out} does not read back whole: {recorded.problems[0]}; "
                "no metrics.json was written"
            )
        series = recorded.series
        metrics = compute_metrics(
            self.config,
            self.scenario,
            self.mode,
            "graph",
            series,
            float(self.status.get("wall_time_s", 0.0)),
        )
        metrics["run_id"] = self.membership.run_id
        metrics["namespace"] = self.node.get_namespace()
        metrics["messages"] = {self.bag_name(t.name): self.counts[t.name] for t in c.ALL_TOPICS}
        # what the bag's writer made itself (the markers), as the bag read back counts it
        for topic in c.VIEW_TOPICS:
            name = self.bag_name(topic.name)
            metrics["messages"][name] = recorded.counts.get(name, 0)
        metrics["missing_messages"] = {self.bag_name(k): v for k, v in missing.items()}
        metrics["fallbacks"] = [e for e in self.events if e.get("kind") == "fallback"]
        metrics["events"] = self.events
        metrics["median_step_us"] = self.status.get("median_step_us")
        metrics["recorder_held_s"] = self.status.get("recorder_held_s")
        metrics["recorder_max_lag_steps"] = self.status.get("recorder_max_lag_steps")
        write_text_atomic(self.out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        self.node.get_logger().info(f"wrote {self.out} ({sum(self.counts.values())} messages)")
        if metrics["fallbacks"]:
            # the run is recorded whole, but it is not the run asked for: as abgs run,
            # status 1 (a graph started by hand ended 0 on a replaced controller)
            raise RunFailed(fallback_message(metrics["fallbacks"]))
        return 0


def main(argv: list[str] | None = None) -> int:
    return run_node("recorder", lambda node: Recorder(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
