"""The rclpy internals the lockstep uses, in one place, checked at import.

The lockstep waits on all of a node's subscriptions in one rcl wait set and takes
messages straight from the subscription handles: no executor, no callbacks, message
order and counting left to us (lockstep.py).  rclpy's public API offers neither a
reusable wait set nor a take without an executor, so this module reaches for two
things rclpy does not promise to keep:

* ``rclpy.impl.implementation_singleton.rclpy_implementation.WaitSet(n_subs, 0, 0, 0,
  0, 0, context_handle)`` with ``clear_entities``, ``add_subscription`` and
  ``wait(timeout_ns)``;
* ``Subscription.handle.take_message(msg_class, raw) -> (msg, info) | None``;
* ``Node._parameter_overrides``: the parameters a node was given, declared or not;
* ``Publisher.handle.publish_raw(bytes)``: what ``Publisher.publish`` calls for bytes,
  without its per-call handle guard and type checks (a microsecond a message; the
  lockstep owns its publishers' lifetime, so the guard has nothing to guard).

:func:`check` fails with one line naming what moved; test/test_rclpy_adapter.py
drives both and fails loudly when the installed rclpy is not one of
:data:`TESTED_RCLPY_VERSIONS`, so an upgrade is a decision, not an accident.
"""

from __future__ import annotations

from ...shutdown import check as check_stop

#: rclpy releases (major.minor) these internals were checked against
TESTED_RCLPY_VERSIONS = ("9.1",)


def _implementation():
    from rclpy.impl.implementation_singleton import rclpy_implementation

    return rclpy_implementation


def check() -> None:
    """RuntimeError naming the missing piece when rclpy's internals moved."""
    try:
        impl = _implementation()
    except ImportError as exc:
        raise RuntimeError(
            f"rclpy has no implementation singleton any more ({exc}): "
            "abgs_ros/ros/transport/rclpy_adapter.py needs updating"
        ) from None
    missing = [
        name
        for name in ("clear_entities", "add_subscription", "wait")
        if not hasattr(getattr(impl, "WaitSet", None), name)
    ]
    if missing:
        raise RuntimeError(
            "rclpy's WaitSet lacks "
            + ", ".join(missing)
            + ": abgs_ros/ros/transport/rclpy_adapter.py needs updating"
        )


class WaitSet:
    """One rcl wait set over a fixed list of subscriptions, reused every step."""

    def __init__(self, subscriptions, context):
        self._handles = [sub.handle for sub in subscriptions]
        self._wait_set = _implementation().WaitSet(
            len(self._handles), 0, 0, 0, 0, 0, context.handle
        )

    def wait(self, handles, timeout_s: float) -> None:
        """Block until one of ``handles`` has data or ``timeout_s`` passes."""
        ws = self._wait_set
        ws.clear_entities()
        for handle in handles:
            ws.add_subscription(handle)
        ws.wait(int(timeout_s * 1e9))
        check_stop()  # a stop signal that a finaliser swallowed while waiting


def raw_publisher(publisher):
    """``publish(data: bytes)`` of an rclpy Publisher, straight to rcl."""
    return publisher.handle.publish_raw


def parameter_overrides(node) -> list[str]:
    """The names of the parameters ``node`` was given (``-p``, parameter files), declared
    or not: rclpy keeps them in ``Node._parameter_overrides`` and offers no accessor."""
    # no getattr default: a renamed attribute must fail (test_rclpy_adapter.py), not
    # turn the check for misspelt keys off without a word
    return list(node._parameter_overrides)


def take(handle, msg_class, raw: bool):
    """The next message of a subscription handle (bytes when ``raw``), or None."""
    taken = handle.take_message(msg_class, raw)
    return None if taken is None else taken[0]


check()
