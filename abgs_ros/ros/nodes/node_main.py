"""What every node executable shares: rclpy start-up on this host, one-line errors,
clean shutdown on SIGINT / SIGTERM / SIGHUP.

The first stop signal raises :class:`~abgs_ros.errors.Interrupted` in the node's
loop, so it can finish its files and leave with status 128 + the signal's number
(130, 143, 129); later signals are ignored while it does (abgs_ros/shutdown.py).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from ... import shutdown
from ...errors import AbgsError, Interrupted
from ...exit_status import FAILED
from ..transport.env import ensure_localhost_discovery


def run_node(name: str, body: Callable, argv: list[str] | None = None) -> int:
    """Create node ``name`` with use_sim_time and call ``body(node)``; map errors to statuses."""
    ensure_localhost_discovery()
    shutdown.install(name)
    node = None
    try:
        import rclpy
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        args = sys.argv if argv is None else [name, *argv]
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(
            name, parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)]
        )
        return int(body(node) or 0)
    except Interrupted as exc:
        print(f"{name}: stopped: {exc}", file=sys.stderr)
        return exc.exit_status
    except AbgsError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:
        from ...errors import io_error

        print(f"{name}: error: {io_error(exc)}", file=sys.stderr)
        return FAILED
    except RuntimeError as exc:  # rclpy's own failures (a bad --ros-args, a dead context)
        print(f"{name}: error: {exc}", file=sys.stderr)
        return FAILED
    finally:
        shutdown.ignore_further()
        _close(node)
        shutdown.restore()


def _close(node) -> None:
    import rclpy

    try:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    except Exception:  # noqa: BLE001 - leaving anyway; the context may be half torn down
        pass
