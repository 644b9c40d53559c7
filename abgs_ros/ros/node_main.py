"""What every node executable shares: rclpy start-up on this host, one-line errors,
clean shutdown on SIGINT / SIGTERM."""
from __future__ import annotations

import signal
import sys
from typing import Callable

from ..exit_status import BAD_INPUT, FAILED
from ..model.params import ConfigError
from .env import ensure_localhost_discovery


class Stop(Exception):
    """Raised by the signal handlers so a node can finish its files and leave."""


def _raise_stop(signum, _frame):
    raise Stop(signal.Signals(signum).name)


def run_node(name: str, body: Callable, argv: list[str] | None = None) -> int:
    """Create node ``name`` with use_sim_time and call ``body(node)``; map errors to statuses."""
    ensure_localhost_discovery()
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    args = sys.argv if argv is None else [name, *argv]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_stop)
    signal.signal(signal.SIGTERM, _raise_stop)
    node = None
    try:
        node = rclpy.create_node(name, parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        return int(body(node) or 0)
    except ConfigError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    except Stop as exc:
        print(f"{name}: stopped by {exc}", file=sys.stderr)
        return 0
    except RuntimeError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return FAILED
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
