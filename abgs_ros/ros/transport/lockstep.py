"""The lockstep's plumbing: take messages in arrival order per topic, one per step,
waiting in one rcl wait set (the rclpy internals behind rclpy_adapter.py).
No executor and no callbacks: the nodes take messages straight from their
subscriptions (``take_message``) after waiting on all of them at once.  That is the
cheapest way rclpy offers to wait for "the next message on each of these inputs",
and it leaves message order and counting entirely to us.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterable

from ...errors import RunFailed
from ...shutdown import check as check_stop
from . import rclpy_adapter
from .contract import STRING, Topic, lockstep_qos, message_class, progress_qos, status_qos
from .rclpy_adapter import take

READY_TOPIC = Topic("diagnostics/ready", STRING, "every node", per_step=False)


def _noop(_msg) -> None:  # subscriptions are read with take_message, never by callback
    pass


class Inbox:
    """Queues of received messages for a set of topics."""

    def __init__(
        self, node, topics: Iterable[Topic], raw: bool = False, status: Iterable[Topic] = ()
    ):
        self.node = node
        self.raw = raw
        self.subscriptions = {}
        self.types = {}
        self.queues: dict[str, deque] = {}
        for topic, qos in [(t, lockstep_qos()) for t in topics] + [
            (t, status_qos()) for t in status
        ]:
            cls = message_class(topic.type_name)
            self.types[topic.name] = cls
            self.subscriptions[topic.name] = node.create_subscription(
                cls, topic.name, _noop, qos, raw=raw
            )
            self.queues[topic.name] = deque()
        self._handles = [
            (name, sub.handle, self.types[name]) for name, sub in self.subscriptions.items()
        ]
        self._by_name = {name: handle for name, handle, _ in self._handles}
        self._wait_set = rclpy_adapter.WaitSet(self.subscriptions.values(), node.context)

    def poll(self) -> int:
        """Move every message already received into the queues; returns how many."""
        n = 0
        for name, handle, cls in self._handles:
            queue = self.queues[name]
            while True:
                taken = take(handle, cls, self.raw)
                if taken is None:
                    break
                queue.append(taken)
                n += 1
        return n

    def take_each(self, names: Iterable[str]) -> dict | None:
        """One message from each of ``names`` if every one is here already (queued, or
        received and not yet taken), without waiting; else None, and what was taken
        stays queued, in order.  The usual step of a consumer in its producer's process,
        where delivery happens inside ``publish()``: no loop, no clock, no wait set."""
        queues, by_name, types, raw = self.queues, self._by_name, self.types, self.raw
        got = {}
        for name in names:
            queue = queues[name]
            if queue:
                got[name] = queue.popleft()
                continue
            data = take(by_name[name], types[name], raw)
            if data is None:
                for taken_name, taken in got.items():
                    queues[taken_name].appendleft(taken)
                return None
            got[name] = data
        return got

    def take_all(self, name: str) -> list:
        """Every message of ``name`` received so far (queued ones first), in order."""
        queue = self.queues[name]
        out = list(queue)
        queue.clear()
        take_message, cls, raw = self._by_name[name].take_message, self.types[name], self.raw
        while True:
            taken = take_message(cls, raw)  # rclpy_adapter.take, inlined: a recorder's hot loop
            if taken is None:
                return out
            out.append(taken[0])

    def wait(self, timeout_s: float, names: Iterable[str] | None = None) -> None:
        """Block until one of ``names`` (default: any) has data or ``timeout_s`` passes."""
        self._wait_set.wait(
            [handle for name, handle, _ in self._handles if names is None or name in names],
            timeout_s,
        )

    def take_step(self, names: Iterable[str], timeout_s: float, poll_all: bool = True) -> dict:
        """One message from each of ``names``; those missing after ``timeout_s`` are absent.

        ``names`` in the order their producers publish them: waiting only for the last
        one still missing saves a wake-up per earlier input (they are sent first, so
        they are usually here by then; if not, the loop waits for them next).
        ``poll_all`` False takes only what is missing from ``names`` (no take of the
        other topics, no empty take of a topic already queued): a consumer that reads
        its inputs in order needs no more, and each take costs microseconds."""
        names = tuple(names)
        queues = self.queues
        deadline = None
        while True:
            if poll_all:
                self.poll()
            else:
                for name in names:
                    if not queues[name]:
                        taken = take(self._by_name[name], self.types[name], self.raw)
                        if taken is not None:
                            queues[name].append(taken)
            missing = [n for n in names if not queues[n]]
            if not missing:
                break
            now = time.monotonic()
            if deadline is None:
                deadline = now + timeout_s
            remaining = deadline - now
            if remaining <= 0:
                break
            self.wait(min(remaining, 0.25), missing[-1:])
        return {n: queues[n].popleft() for n in names if queues[n]}

    def publisher_counts(self) -> dict[str, int]:
        return {name: sub.get_publisher_count() for name, sub in self.subscriptions.items()}


class Progress:
    """The highest count seen on a std_msgs/UInt64 topic (the recorder's recorded steps),
    taken without waiting; ``wait`` blocks until a new one comes or ``timeout_s``."""

    def __init__(self, node, topic: Topic):
        self._cls = message_class(topic.type_name)
        self.subscription = node.create_subscription(self._cls, topic.name, _noop, progress_qos())
        self._wait_set = rclpy_adapter.WaitSet([self.subscription], node.context)
        self.value = 0
        self._seen = False  # a publisher has been matched

    def latest(self) -> int:
        handle = self.subscription.handle
        while (msg := take(handle, self._cls, False)) is not None:
            self.value = max(self.value, int(msg.data))
        return self.value

    def wait(self, timeout_s: float) -> None:
        self._wait_set.wait([self.subscription.handle], timeout_s)

    def gone(self) -> bool:
        """The publisher was here and has left (ended, killed, or stopped past its DDS
        lease); False while it was never seen (discovery may still be on its way)."""
        here = self.subscription.get_publisher_count() > 0
        self._seen = self._seen or here
        return self._seen and not here


def wait_until(predicate, timeout_s: float, what, poll_s: float = 0.005) -> None:
    """Poll ``predicate`` until true; RunFailed naming ``what`` (a string, or a callable
    that says what is still missing) after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        check_stop()
        if time.monotonic() > deadline:
            missing = what() if callable(what) else what
            raise RunFailed(f"timed out after {timeout_s:.0f} s waiting for {missing}")
        time.sleep(poll_s)


def publishers_matched(publishers: dict, expected: dict[str, int]) -> bool:
    return all(publishers[name].get_subscription_count() >= n for name, n in expected.items())


def subscriptions_matched(inbox: Inbox, names: Iterable[str]) -> bool:
    counts = inbox.publisher_counts()
    return all(counts[n] >= 1 for n in names)


def deliver_all(publishers, timeout_s: float) -> bool:
    """Wait until every reader acknowledged everything ``publishers`` sent (a writer
    destroyed earlier takes its unacknowledged samples with it, and the recorder may
    lag); at most ``timeout_s`` in all, since a dead reader never acknowledges."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    done = True
    for pub in publishers:
        remaining = max(deadline - time.monotonic(), 0.0)
        done = pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))) and done
    return done
