"""plant: the scenario driver and the vehicle physics; owns simulated time.

Per step k: publish /clock = t_k and the sensors of step k, take one command of
step k from each controller, integrate to t_(k+1).  A controller silent for
``fallback_timeout_s`` is replaced for the rest of the run (brake: the driver's
request, as a real ABS falls back to conventional braking; steering: no
correction) and the event is published on diagnostics/events.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from contextlib import contextmanager

from rclpy.serialization import serialize_message

from ...errors import Interrupted, RunFailed, fallback_message
from ...io.diagnostics import HEARTBEAT_S, RunDiagnostics
from ...shutdown import check as check_stop
from ...sim.pacing import Pacer
from ...sim.plant import PlantSession
from ...sim.schedule import ACT, SENSE
from ..transport import contract as c
from ..transport.handshake import (
    DISCOVERY_SETTLE_S,
    RunOffer,
    TwinWatch,
    check_alone,
    check_inputs,
    check_outputs_alone,
    json_string,
    readers_to_match,
)
from ..transport.lockstep import (
    Inbox,
    Progress,
    deliver_all,
    publishers_matched,
    subscriptions_matched,
    wait_until,
)
from ..transport.messages import NS, controller_messages, decode, recorder_messages
from ..transport.rclpy_adapter import raw_publisher
from .node_main import run_node
from .node_params import declare_config

# Publishing order: what the controllers wait for first, so they start computing while
# the plant is still publishing what only the recorder reads.
PLANT_TOPICS = tuple(c.BY_NAME[name] for name in SENSE.outputs) + (
    c.CLOCK_TOPIC,
    c.TWIST_TOPIC,
    c.POSE_TOPIC,
    c.ACCEL_TOPIC,
    c.PLANT_DIAGNOSTICS,
)
#: the act stage's inputs and the node each comes from
CONTROLLERS = {i.topic: c.PRODUCERS[i.topic] for i in ACT.inputs}
COMMANDS = tuple(CONTROLLERS)
#: steps between two checks that each input still has exactly one publisher
CROWD_CHECK_STEPS = 1024
#: steps between two looks at the recorder's progress (contract.RECORDER_SLACK_STEPS)
RECORDER_CHECK_STEPS = 128

EXTRA_PARAMETERS = {
    "plant.fallback_timeout_s": (
        2.0,
        "wall time a controller may take for one step before the fallback [s]",
    ),
    "plant.startup_timeout_s": (60.0, "wall time to wait for every peer before step 0 [s]"),
    "plant.pace": (
        0.0,
        "hold the steps to wall time: 1 = real time, 2 twice as fast, 0 = as fast as "
        "possible (abgs run --live: 1)",
    ),
    "plant.recorder_timeout_s": (
        30.0,
        "wall time a recorder far behind may go without progress before the run fails [s]",
    ),
    "plant.wait_for": (
        "slip_controller,steering_controller,recorder",
        "nodes whose ready handshake step 0 waits for (comma-separated; '' for none)",
    ),
}


class Plant:
    """The plant's stages (sense, act) and its side of the run handshake.

    ``settle_s`` is how long its start-up check listens to the ROS graph (a node
    composed with others in one process shares their discovery: once is enough).
    ``recorder_beside``: the recorder drains on this plant's thread (graph_node.py), so
    it is never behind and the plant does not watch its progress."""

    def __init__(self, node, settle_s: float = DISCOVERY_SETTLE_S, recorder_beside: bool = False):
        self.node = node
        self.twins = TwinWatch(node)
        declared = declare_config(node, EXTRA_PARAMETERS)
        self.config, run = declared.config, declared.run
        self.scenario, self.mode = run["run.scenario"], run["run.mode"]
        check_alone(
            node,
            [t.name for t in PLANT_TOPICS] + [c.EVENTS.name, c.RUN_STATUS.name, c.RUN_CONFIG.name],
            settle_s,
        )
        self.session = PlantSession(self.config, self.scenario)
        self.fallback_timeout_s = float(run["plant.fallback_timeout_s"])
        self.startup_timeout_s = float(run["plant.startup_timeout_s"])
        self.wait_for = {n.strip() for n in run["plant.wait_for"].split(",") if n.strip()}
        self.recorder_timeout_s = float(run["plant.recorder_timeout_s"])
        #: the recorder's progress, when the run waits for a recorder elsewhere
        self._recorded = (
            Progress(node, c.RECORDED_STEPS)
            if "recorder" in self.wait_for and not recorder_beside
            else None
        )
        self.recorder_held_s = 0.0  # wall time held for the recorder (flow control)
        self.recorder_max_lag_steps = 0  # the most steps the recorder was seen behind
        self.period_ns = round(self.config.sim.control_period_s * NS)
        qos = c.lockstep_qos()
        self.pubs = {
            t.name: node.create_publisher(c.message_class(t.type_name), t.name, qos)
            for t in PLANT_TOPICS
        }
        self._publish = {name: raw_publisher(pub) for name, pub in self.pubs.items()}
        self.events_pub = node.create_publisher(
            c.message_class(c.STRING), c.EVENTS.name, c.status_qos()
        )
        self.status_pub = node.create_publisher(
            c.message_class(c.STRING), c.RUN_STATUS.name, c.status_qos()
        )
        self.diagnostics_pub = node.create_publisher(
            c.message_class(c.DIAGNOSTICS.type_name), c.DIAGNOSTICS.name, c.status_qos()
        )
        self._pacer = Pacer(float(run["plant.pace"]), self.config.sim.control_period_s)
        self.inbox = Inbox(node, [c.BY_NAME[name] for name in CONTROLLERS], raw=True)
        self.offer = RunOffer(node, self.config, self.scenario, self.mode, self.wait_for)
        self.run_id = self.offer.run_id
        self.diagnostics = RunDiagnostics(self.run_id, self.scenario, self.mode)
        self._heartbeat_steps = max(1, round(HEARTBEAT_S / self.config.sim.control_period_s))
        self.lost: set[str] = set()  # controllers replaced by their fallback
        self.events: list[dict] = []
        self._opened = False
        self._expected = self.expected_subscribers()
        self._inputs = [n for n, who in CONTROLLERS.items() if who in self.wait_for]
        self._clock = time.perf_counter
        self._step_wall_s: list[float] = []

    def _string(self, payload: dict) -> bytes:
        """A std_msgs/String of ``payload`` as JSON (padded: handshake.json_string),
        serialized."""
        return serialize_message(json_string(payload))

    def event(self, **payload) -> None:
        payload.setdefault("step", self.session.step_index)
        payload.setdefault("time_s", self.session.time_s)
        self.events.append(payload)
        self.node.get_logger().warning(json.dumps(payload))
        self.events_pub.publish(self._string(payload))
        self.diagnostics.event(payload)
        self.publish_diagnostics()

    def publish_diagnostics(self, state: str | None = None, reason: str = "") -> None:
        """``/diagnostics`` now (io/diagnostics.py), stamped with simulated time; its
        ``steps`` counts the steps begun, as run_status does."""
        d = self.diagnostics
        if state is not None:
            d.state, d.reason = state, reason
        d.steps = self.session.step_index + 1
        self.diagnostics_pub.publish(d.encode(self.session.step_index * self.period_ns))

    def expected_subscribers(self) -> dict[str, int]:
        return readers_to_match([t.name for t in PLANT_TOPICS], self.wait_for)

    def open(self) -> None:
        """Offer the run (once): the other nodes join it from this offer."""
        if self._opened:
            return
        self._opened = True
        self.node.get_logger().info(
            f"run {self.run_id}: {self.scenario}/{self.mode}; "
            f"waiting for {sorted(self.wait_for) or 'nobody'}"
        )
        self.offer.publish()

    def matched(self) -> bool:
        """Every awaited peer answered ready and every topic matched (RunFailed on a
        refusal or a second plant)."""
        self.open()
        self.twins.check()
        check_outputs_alone(self.node, self.pubs)  # a second plant that started late
        return (
            self.wait_for <= self.offer.answers()
            and publishers_matched(self.pubs, self._expected)
            and subscriptions_matched(self.inbox, self._inputs)
        )

    def begin(self) -> None:
        check_inputs(self.inbox, self._inputs, self.node)
        self.offer.board.announce(self.run_id)

    def start(self) -> None:
        wait_until(self.matched, self.startup_timeout_s, self._still_missing)
        self.begin()

    def _still_missing(self) -> str:
        """What the ready handshake still waits for, and who answered instead (a node
        renamed by hand, say, is not the one plant.wait_for names)."""
        ready = self.offer.answers()
        missing = sorted(self.wait_for - ready)
        if not missing:
            return "the topics of the ready nodes to match (ready handshake)"
        others = sorted(ready - self.wait_for)
        return (
            f"{', '.join(missing)} (ready handshake; plant.wait_for names "
            f"{', '.join(sorted(self.wait_for))}"
            + (f"; ready but not awaited: {', '.join(others)}" if others else "")
            + ")"
        )

    def fall_back(self, who: str) -> None:
        """Replace controller ``who`` by its fallback for the rest of the run."""
        self.lost.add(who)
        for name in (n for n, w in CONTROLLERS.items() if w == who):
            self.event(
                kind="fallback",
                controller=who,
                topic=name,
                fallback="driver request" if name == c.BRAKE_TORQUE.name else "no correction",
                reason=f"no {name} within {self.fallback_timeout_s:g} s",
            )

    def commands(self, timeout_s: float) -> tuple[list[float], float]:
        """The controllers' commands of this step, or their fallbacks (a controller
        silent for ``timeout_s`` is replaced for the rest of the run)."""
        lost = self.lost
        got = None if lost else self.inbox.take_each(COMMANDS)
        if got is not None:
            self.inbox.poll()  # a second command of this step shows up here
        else:
            waiting = [n for n, who in CONTROLLERS.items() if who not in lost]
            got = self.inbox.take_step(waiting, timeout_s)
        for name, who in CONTROLLERS.items():
            queue = self.inbox.queues[name]
            if not queue and name in got:
                continue  # the usual step: one command, nothing more
            if who in lost:
                queue.clear()  # a lost controller's late messages belong to no step
            elif queue:
                self.event(
                    kind="rejected_command",
                    topic=name,
                    controller=who,
                    extra_messages=len(queue),
                    reason="more than one command in one step",
                )
                queue.clear()
            if who not in self.lost and name not in got:
                self.fall_back(who)
        torque = None
        if c.BRAKE_TORQUE.name in got:
            try:
                torque = decode(c.BRAKE_TORQUE.name, got[c.BRAKE_TORQUE.name])
            except ValueError as exc:
                self.event(kind="rejected_command", topic=c.BRAKE_TORQUE.name, reason=str(exc))
        if torque is None:
            torque = self.session.fallback_brake()
        correction = (
            decode(c.STEERING_CORRECTION.name, got[c.STEERING_CORRECTION.name])
            if c.STEERING_CORRECTION.name in got
            else 0.0
        )
        return torque, correction

    @contextmanager
    def guard(self):
        """What a stop, a failure or a blocked publish means for a run this plant drives:
        the others are told (so a graph started by hand does not wait for us)."""
        try:
            yield
        except (Interrupted, RunFailed) as exc:
            self._stopped(str(exc))
            raise
        except RuntimeError as exc:
            if "publish" not in str(exc):
                raise
            # a reliable keep-last writer blocks, then fails, when a reader has not
            # acknowledged its oldest sample: that reader is a full history behind
            failure = RunFailed(
                f"cannot publish at step {self.session.step_index}: a subscriber fell "
                f"{c.LOCKSTEP_HISTORY_DEPTH} messages behind (an overloaded machine or a "
                f"stalled node): {exc}"
            )
            self._stopped(str(failure))
            raise failure from None

    def _stopped(self, reason: str) -> None:
        try:
            self.status_pub.publish(
                self._string(
                    {
                        "state": "interrupted",
                        "run_id": self.run_id,
                        "reason": reason,
                        "steps": self.session.step_index,
                    }
                )
            )
            self.publish_diagnostics("interrupted", reason)
            deliver_all([self.status_pub, self.diagnostics_pub], 1.0)
        except RuntimeError:
            pass  # the context is going: the others see the plant leave instead

    def run(self) -> int:
        """The plant alone in its process: the lockstep over topics."""
        self.start()
        with self.guard():
            self.begin_stepping()
            while True:
                self.sense()
                if self.act(self.fallback_timeout_s):
                    break
            self.end_stepping()
        return self.outcome()

    def outcome(self) -> int:
        """0 for a run stepped with the controllers asked for.  One that completed with
        a controller replaced by its fallback is RunFailed (status 1), as the recorder
        and abgs run say: a plant started by hand exited 0 on it."""
        fallbacks = [e for e in self.events if e.get("kind") == "fallback"]
        if fallbacks:
            raise RunFailed(fallback_message(fallbacks))
        return 0

    def begin_stepping(self) -> None:
        self.status_pub.publish(
            self._string({"state": "running", "steps": 0, "run_id": self.run_id})
        )
        self.publish_diagnostics("running")
        self.node.get_logger().info(f"run {self.run_id}: {c.STEPPING}")  # the launcher reads it
        self._started = self._previous = self._clock()

    def sense(self) -> None:
        """The sense stage: publish step k's sensors, then what only the recorder reads."""
        check_stop()
        session, publish = self.session, self._publish
        sensors = session.sensors(diagnostics=False)
        for name, data in controller_messages(sensors, self.period_ns).items():
            publish[name](data)  # the controllers start on these ...
        session.add_diagnostics(sensors)
        for name, data in recorder_messages(sensors, self.period_ns).items():
            publish[name](data)  # ... while these go to the recorder

    def act(self, timeout_s: float) -> bool:
        """The act stage: take the commands, integrate to t_(k+1); True when finished."""
        session = self.session
        torque, correction = self.commands(timeout_s)
        if session.finished:
            return True
        session.advance(torque, correction)
        if session.step_index % CROWD_CHECK_STEPS == 0:
            check_inputs(self.inbox, self._inputs, self.node)
        if session.step_index % self._heartbeat_steps == 0:
            self.publish_diagnostics()
        if self._recorded is not None and session.step_index % RECORDER_CHECK_STEPS == 0:
            self._hold_for_recorder()
        self._pacer.wait(session.step_index)  # between steps: no number depends on it
        now = self._clock()
        self._step_wall_s.append(now - self._previous)
        self._previous = now
        return False

    def _hold_for_recorder(self) -> None:
        """Flow control: while the recorder is more than RECORDER_SLACK_STEPS behind, hold
        the steps until it is within half that.  Its readers hold LOCKSTEP_HISTORY_DEPTH
        messages: a recorder starved of CPU then slows the run instead of losing
        messages (and failing it).  Between steps, so no number depends on it.  A
        recorder that leaves the graph, or records nothing for
        ``plant.recorder_timeout_s``, fails the run."""
        recorded, step = self._recorded, self.session.step_index
        if recorded is None:
            return
        self._check_recorder_here()
        lag = step - recorded.latest()
        self.recorder_max_lag_steps = max(self.recorder_max_lag_steps, lag)
        if lag <= c.RECORDER_SLACK_STEPS:
            return
        started = progressed = self._clock()
        behind = seen = lag
        while step - recorded.latest() > c.RECORDER_SLACK_STEPS // 2:
            now = self._clock()
            if step - recorded.value < seen:
                seen, progressed = step - recorded.value, now
            elif now - progressed > self.recorder_timeout_s:
                raise RunFailed(
                    f"the recorder is {seen} steps behind at step {step} and recorded "
                    f"nothing for {self.recorder_timeout_s:g} s (stopped, or starved of "
                    "CPU): plant.recorder_timeout_s"
                )
            self._check_recorder_here()
            recorded.wait(0.05)
        held = self._clock() - started
        self.recorder_held_s += held
        self.node.get_logger().info(
            f"step {step}: held {held:.3f} s for the recorder ({behind} steps behind)"
        )

    def _check_recorder_here(self) -> None:
        """RunFailed once the recorder this run waits for has left the graph (killed, or
        stopped past its DDS lease of 6 s): a plant that carried on would end
        "finished", exit 0, with nothing recording the run."""
        if self._recorded is not None and self._recorded.gone():
            raise RunFailed(
                f"the recorder left the graph at step {self.session.step_index}: the run "
                "is not recorded"
            )

    def end_stepping(self) -> None:
        session = self.session
        self._check_recorder_here()
        self.publish_diagnostics("finished")  # before run_status: that is the last word
        wall = self._clock() - self._started
        steps = session.step_index + 1
        step_wall_s = self._step_wall_s
        self.status_pub.publish(
            self._string(
                {
                    "state": "finished",
                    "run_id": self.run_id,
                    "steps": steps,
                    "sim_time_s": session.time_s,
                    "wall_time_s": wall,
                    "stopped": session.stopped,
                    "fallbacks": self.events,
                    "median_step_us": 1e6 * statistics.median(step_wall_s) if step_wall_s else None,
                    "recorder_held_s": self.recorder_held_s,
                    "recorder_max_lag_steps": self.recorder_max_lag_steps,
                }
            )
        )
        deliver_all(
            [*self.pubs.values(), self.status_pub, self.events_pub, self.diagnostics_pub], 10.0
        )
        self.node.get_logger().info(
            f"finished: {steps} steps, {session.time_s:.3f} s simulated in {wall:.2f} s"
        )


def main(argv: list[str] | None = None) -> int:
    return run_node("plant", lambda node: Plant(node).run(), argv)


if __name__ == "__main__":
    sys.exit(main())
