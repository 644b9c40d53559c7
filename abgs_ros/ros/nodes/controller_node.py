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
from ..transport.handshake import Membership, check_inputs
from ..transport.lockstep import (
    Inbox,
    deliver_all,
    publishers_matched,
    subscriptions_matched,
    wait_until,
)
from ..transport.messages import decode, encode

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
        self.required = list(stage.current)
        self.delayed = list(stage.delayed)
        self.before_start = {i.topic: i.before_start for i in stage.inputs}
        self.input_timeout_s = input_timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.lost: set[str] = set()
        self.last: dict = {}
        self.finished_steps: int | None = None
        self.steps = 0
        self.string_type = c.message_class(c.STRING)

    def expected_subscribers(self) -> dict[str, int]:
        return {name: len(c.CONSUMERS.get(name, ())) + 1 for name in self.pubs}  # + the recorder

    def start(self) -> None:
        expected = self.expected_subscribers()
        names = self.required + self.delayed

        def matched() -> bool:
            self.membership.check()
            return publishers_matched(self.pubs, expected) and subscriptions_matched(
                self.inbox, names
            )

        wait_until(
            matched, self.startup_timeout_s, f"{self.node.get_name()}'s topics to match their peers"
        )
        check_inputs(self.inbox, names, self.node)
        self.membership.ready()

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

    def run(self) -> int:
        self.start()
        inbox = self.inbox
        while True:
            got = inbox.take_step(self.required, IDLE_WAIT_S)
            if len(got) < len(self.required):
                # nothing of a step yet: put back what came, look at the run status
                for name, msg in got.items():
                    inbox.queues[name].appendleft(msg)
                self._status()
                if self.finished_steps is not None and (
                    self.steps >= self.finished_steps
                    or not any(inbox.queues[n] for n in self.required)
                ):  # the plant fell back
                    deliver_all(self.pubs.values(), 10.0)
                    return 0
                if self.finished_steps is None and self._plant_gone():
                    raise RunFailed(
                        f"the plant left run {self.membership.run_id} at step "
                        f"{self.steps} without finishing it"
                    )
                continue
            wanted = [n for n in self.delayed if n not in self.lost] if self.steps > 0 else []
            if wanted:
                extra = inbox.take_step(wanted, self.input_timeout_s)
                for name in wanted:
                    if name in extra:
                        self.last[name] = extra[name]
                    else:
                        self.lost.add(name)
                        self.node.get_logger().warning(
                            f"no {name} within {self.input_timeout_s:g} s: carrying on without it"
                        )
            values = {name: decode(name, data) for name, data in got.items()}
            for name in self.delayed:
                values[name] = (
                    decode(name, self.last[name]) if name in self.last else self.before_start[name]
                )
            for name, value in self.stepper.step(values).items():
                self.pubs[name].publish(encode(name, value))
            self.steps += 1
            if self.steps % CROWD_CHECK_STEPS == 0:
                check_inputs(self.inbox, self.required, self.node)
            if self.stepper.after_publish is not None:
                self.stepper.after_publish()
