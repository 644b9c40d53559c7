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
from ...exit_deadline import exit_deadline
from ...exit_status import FAILED
from ..transport.env import ensure_localhost_discovery, ensure_transport_defaults


def run_node(name: str, body: Callable, argv: list[str] | None = None) -> int:
    """Create node ``name`` with use_sim_time and call ``body(node)``; map errors to statuses."""
    return run_nodes(name, (name,), lambda nodes: body(nodes[name]), argv)


def run_nodes(label: str, names, body: Callable, argv: list[str] | None = None) -> int:
    """Create the nodes ``names`` in one context (one process, one DDS participant),
    each with use_sim_time, and call ``body({name: node})``; errors become one line
    ``label: error: ...`` and an exit status."""
    ensure_localhost_discovery()
    ensure_transport_defaults()
    shutdown.install(label)
    nodes: dict = {}
    status = FAILED
    try:
        import rclpy
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        args = sys.argv if argv is None else [label, *argv]
        check_params_files(args)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        for name in names:
            nodes[name] = rclpy.create_node(
                name, parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)]
            )
        status = int(body(nodes) or 0)
    except (Interrupted, Exception) as exc:
        status = _failure(label, shutdown.behind(exc))
    finally:
        shutdown.ignore_further()
        # the work is done and said: a teardown that deadlocks in DDS ends the process
        # with this status instead of keeping it alive (abgs_ros/exit_deadline.py)
        with exit_deadline(status):
            _close(list(nodes.values()))
        shutdown.restore()
    return status


def _failure(label: str, exc: BaseException) -> int:
    """Say ``exc`` in one line; its exit status (an error of another kind is a bug:
    raised, with its traceback)."""
    if isinstance(exc, Interrupted):
        print(f"{label}: stopped: {exc}", file=sys.stderr)
        return exc.exit_status
    if isinstance(exc, AbgsError):
        print(f"{label}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    if isinstance(exc, OSError):
        from ...errors import io_error

        print(f"{label}: error: {io_error(exc)}", file=sys.stderr)
        return FAILED
    if isinstance(exc, RuntimeError):  # rclpy's own failures (a bad --ros-args, a dead context)
        print(f"{label}: error: {exc}", file=sys.stderr)
        return FAILED
    raise exc


def check_params_files(args: list[str]) -> None:
    """Read every ``--ros-args --params-file F`` as the nodes will: a file rcl cannot
    parse is bad input (one line naming it and where, exit 2), not rcl's two lines
    and exit 1."""
    from pathlib import Path

    from ...model.params import read_parameter_file

    if "--ros-args" not in args:
        return
    ros = args[args.index("--ros-args") + 1 :]
    for i, arg in enumerate(ros):
        if arg == "--params-file" and i + 1 < len(ros):
            read_parameter_file(Path(ros[i + 1]))
        elif arg.startswith("--params-file="):
            read_parameter_file(Path(arg.partition("=")[2]))


def _close(nodes) -> None:
    import rclpy

    from .marker_publisher import close_all

    try:
        for node in nodes:
            node.destroy_node()
        close_all()
        if rclpy.ok():
            rclpy.shutdown()
    except Exception:  # noqa: BLE001 - leaving anyway; the context may be half torn down
        pass
