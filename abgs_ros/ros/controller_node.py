"""The loop both controller nodes share: wait for one message of step k on each input,
compute, publish one message on each output, until the plant reports the run finished.

Inputs marked delayed (the steering controller's slip-controller inputs) are read one
step late: at step k the (k-1)-th message, none at step 0 (see sim/engine.py), so
both controllers compute in parallel.  They are waited for at most
``input_timeout_s``; after that their producer counts as lost and the last values
(or defaults) stand in, so one dead controller does not stall the other.
"""
from __future__ import annotations

import json

from rclpy.serialization import deserialize_message
from typing import Callable, Sequence

from ..errors import RunFailed
from . import contract as c
from .handshake import Membership, check_inputs
from .lockstep import Inbox, deliver_all, publishers_matched, subscriptions_matched, wait_until

IDLE_WAIT_S = 0.2
#: steps between two checks that each input still has exactly one publisher
CROWD_CHECK_STEPS = 1024


class ControllerLoop:
    def __init__(self, node, membership: Membership, inputs: Sequence[c.Topic],
                 outputs: Sequence[c.Topic],
                 compute: Callable[[dict], dict], delayed: Sequence[str] = (),
                 input_timeout_s: float = 0.5, startup_timeout_s: float = 60.0,
                 after_publish: Callable[[], None] | None = None):
        self.node = node
        self.membership = membership
        self.inbox = Inbox(node, inputs, raw=True, status=(c.RUN_STATUS,))
        qos = c.lockstep_qos()
        self.pubs = {t.name: node.create_publisher(c.message_class(t.type_name), t.name, qos) for t in outputs}
        self.required = [t.name for t in inputs if t.name not in delayed]
        self.delayed = list(delayed)
        self.compute = compute
        self.after_publish = after_publish  # work that can wait until the command is out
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
            return publishers_matched(self.pubs, expected) and subscriptions_matched(self.inbox, names)
        wait_until(matched,
                   self.startup_timeout_s, f"{self.node.get_name()}'s topics to match their peers")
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
                raise RunFailed(f"the plant stopped the run at step {status.get('steps')}: "
                                f"{status.get('reason')}")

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
                        or not any(inbox.queues[n] for n in self.required)):  # the plant fell back
                    deliver_all(self.pubs.values(), 10.0)
                    return 0
                if self.finished_steps is None and self._plant_gone():
                    raise RunFailed(f"the plant left run {self.membership.run_id} at step "
                                    f"{self.steps} without finishing it")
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
                            f"no {name} within {self.input_timeout_s:g} s: carrying on without it")
                got.update(extra)
            for name in self.delayed:
                if name not in got and name in self.last:
                    got[name] = self.last[name]
            for name, msg in self.compute(got).items():
                self.pubs[name].publish(msg)
            self.steps += 1
            if self.steps % CROWD_CHECK_STEPS == 0:
                check_inputs(self.inbox, self.required, self.node)
            if self.after_publish is not None:
                self.after_publish()
