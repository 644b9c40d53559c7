"""The loop both controller nodes share: one stage of the lockstep schedule
(sim/schedule.py) over rclpy topics.

Per step: wait for one message of step k on each of the stage's current inputs, take
the delayed inputs' message of step k - 1 (their defaults at step 0), run the stage's
Stepper, publish one message on each output; until the plant reports the run
finished.  Delayed inputs are waited for at most ``input_timeout_s``; after that
their producer counts as lost and its last values stand in, so one dead controller
does not stall the other.
"""

from __future__ import annotations

import json

from rclpy.serialization import deserialize_message

from ...errors import RunFailed
from ...sim.schedule import Stepper
from ..transport import contract as c
from ..transport.handshake import (
    Membership,
    TwinWatch,
    awaited,
    check_inputs,
    check_outputs_alone,
    readers_to_match,
)
from ..transport.lockstep import (
    Inbox,
    deliver_all,
    publishers_matched,
    subscriptions_matched,
    wait_until,
)
from ..transport.messages import CODECS
from ..transport.rclpy_adapter import raw_publisher

IDLE_WAIT_S = 0.2
#: steps between two checks that each input still has exactly one publisher
CROWD_CHECK_STEPS = 1024


class ControllerLoop:
    def __init__(
        self,
        node,
        membership: Membership,
        stepper: Stepper,
        input_timeout_s: float = 0.5,
        startup_timeout_s: float = 60.0,
    ):
        self.node = node
        self.twins = TwinWatch(node)
        self.membership = membership
        self.stepper = stepper
        stage = stepper.stage
        self.inbox = Inbox(
            node, [c.BY_NAME[i.topic] for i in stage.inputs], raw=True, status=(c.RUN_STATUS,)
        )
        qos = c.lockstep_qos()
        self.pubs = {
            name: node.create_publisher(c.message_class(c.BY_NAME[name].type_name), name, qos)
            for name in stage.outputs
        }
        self._publish = {name: raw_publisher(pub) for name, pub in self.pubs.items()}
        self.required = list(stage.current)
        self._decoders = {i.topic: CODECS[i.topic][0] for i in stage.inputs}
        self._encoders = {name: CODECS[name][1] for name in stage.outputs}
        self.delayed = list(stage.delayed)
        self.before_start = {i.topic: i.before_start for i in stage.inputs}
        self.input_timeout_s = input_timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.lost: set[str] = set()
        self.last: dict = {}
        self.finished_steps: int | None = None
        self.steps = 0
        self.string_type = c.message_class(c.STRING)
        self._expected = self.expected_subscribers()
        #: set by a host that times this loop's steps (graph_node.Watchdog)
        self.watchdog = None

    def expected_subscribers(self) -> dict[str, int]:
        """Of the nodes the plant waits for (a plant told not to wait for the recorder
        never started: the controllers waited for it)."""
        return readers_to_match(self.pubs, awaited(self.membership.offer))

    def matched(self) -> bool:
        """Every output and input matched its peers (RunFailed when the run is off, or
        when a node of another graph turned up here)."""
        self.membership.check()
        self.twins.check()
        check_outputs_alone(self.node, self.pubs)
        return publishers_matched(self.pubs, self._expected) and subscriptions_matched(
            self.inbox, self.required + self.delayed
        )

    def begin(self) -> None:
        check_inputs(self.inbox, self.required + self.delayed, self.node)
        self.membership.ready()

    def start(self) -> None:
        wait_until(
            self.matched,
            self.startup_timeout_s,
            f"{self.node.get_name()}'s topics to match their peers",
        )
        self.begin()

    def _status(self) -> None:
        queue = self.inbox.queues[c.RUN_STATUS.name]
        while queue:
            try:
                status = json.loads(deserialize_message(queue.popleft(), self.string_type).data)
            except ValueError:
                continue
            if status.get("run_id") != self.membership.run_id:
                continue
            if status.get("state") == "finished":
                self.finished_steps = int(status.get("steps", 0))
            elif status.get("state") == "interrupted":
                raise RunFailed(
                    f"the plant stopped the run at step {status.get('steps')}: "
                    f"{status.get('reason')}"
                )

    def _plant_gone(self) -> bool:
        counts = self.inbox.publisher_counts()
        return all(counts[n] == 0 for n in self.required)

    def take_current(self, timeout_s: float) -> dict | None:
        """The messages of this step's current inputs, or None (what came is kept)."""
        got = self.inbox.take_each(self.required)
        if got is not None:
            return got
        got = self.inbox.take_step(self.required, timeout_s, poll_all=False)
        if len(got) == len(self.required):
            return got
        for name, msg in got.items():
            self.inbox.queues[name].appendleft(msg)
        return None

    def done(self) -> bool:
        """No step to serve now: True once the run is over (the plant finished, or fell
        back on this controller); RunFailed when the plant left without finishing."""
        self.inbox.poll()  # the run status too: stepping takes only the inputs
        self._status()
        inbox = self.inbox
        if self.finished_steps is not None and (
            self.steps >= self.finished_steps or not any(inbox.queues[n] for n in self.required)
        ):
            deliver_all(self.pubs.values(), 10.0)
            return True
        if self.finished_steps is None and self._plant_gone():
            raise RunFailed(
                f"the plant left run {self.membership.run_id} at step "
                f"{self.steps} without finishing it"
            )
        return False

    def step(self, got: dict) -> None:
        """One step from its current inputs ``got``: take the delayed ones, compute,
        publish, then the work that may wait (``after_publish``)."""
        decoders = self._decoders
        values = {name: decoders[name](data) for name, data in got.items()}
        if self.delayed:
            self._delayed_values(values)
        publish, encoders = self._publish, self._encoders
        outputs = self.stepper.step(values)
        watchdog = self.watchdog
        if watchdog is not None:
            watchdog.paused = True  # a publish blocked by a slow reader is no stall of ours
        for name, value in outputs.items():
            publish[name](encoders[name](value))
        if watchdog is not None:
            watchdog.paused = False
        self.steps += 1
        if self.steps % CROWD_CHECK_STEPS == 0:
            check_inputs(self.inbox, self.required, self.node)
        if self.stepper.after_publish is not None:
            self.stepper.after_publish()

    def producer_lost(self, node: str) -> None:
        """Node ``node`` is gone for good: its last values stand in from now on (what
        waiting ``input_timeout_s`` finds out for a producer in another process)."""
        for name in self.delayed:
            if c.PRODUCERS[name] == node and name not in self.lost:
                self.lost.add(name)
                self.node.get_logger().warning(f"{node} is gone: carrying on without {name}")

    def _delayed_values(self, values: dict) -> None:
        """The delayed inputs' values of step k - 1 (their defaults at step 0)."""
        wanted = [n for n in self.delayed if n not in self.lost] if self.steps > 0 else []
        if wanted:
            extra = self.inbox.take_each(wanted) or self.inbox.take_step(
                wanted, self.input_timeout_s, poll_all=False
            )
            for name in wanted:
                if name in extra:
                    self.last[name] = extra[name]
                else:
                    self.lost.add(name)
                    self.node.get_logger().warning(
                        f"no {name} within {self.input_timeout_s:g} s: carrying on without it"
                    )
        for name in self.delayed:
            values[name] = (
                self._decoders[name](self.last[name])
                if name in self.last
                else self.before_start[name]
            )

    def run(self) -> int:
        """The controller alone in its process: serve steps until the run is over."""
        self.start()
        while True:
            got = self.take_current(IDLE_WAIT_S)
            if got is not None:
                self.step(got)
            elif self.done():
                return 0
