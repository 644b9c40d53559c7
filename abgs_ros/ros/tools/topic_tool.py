"""``abgs topic list`` and ``abgs topic echo``: ros2cli's two verbs, for venvs.

On a machine with only the rclpy wheels there is no ``ros2`` command; these
two cover what is needed to look at a running graph::

    abgs topic list [-t] [-a] [--spin-time S]
    abgs topic echo TOPIC [--once] [--count N] [--timeout S]
                          [--qos-reliability auto|reliable|best_effort]
                          [--full-length | --truncate-length N]

``main(argv)`` takes the words after ``abgs topic`` (``['echo', '/clock',
'--once']``) and returns the exit status; ``python -m abgs_ros.ros.tools.topic_tool``
runs it too. ROS arguments (``--ros-args -r __ns:=/car1``) are passed to
``rclpy.init``.

QoS of ``echo``: a RELIABLE reader does not match a BEST_EFFORT writer (the
reader may not ask for more than the writer offers), and a TRANSIENT_LOCAL
reader does not match a VOLATILE writer. So, like ``ros2 topic echo``, the
subscription asks for RELIABLE only when every publisher found offers it
(else BEST_EFFORT, which matches both), and for TRANSIENT_LOCAL only when every
publisher offers it (then latched samples are received too).

Exit status: 0 on success, on Ctrl-C and on a closed output pipe; 2 when the
topic did not appear within ``--timeout`` or its name is not a ROS name (one line on
stderr); 1 when
``--once``/``--count`` did not get its messages within ``--timeout`` or on
another error (one line on stderr).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
import uuid
from collections.abc import Sequence

from ...exit_deadline import exit_deadline
from ...exit_status import BAD_INPUT
from ..transport.env import ensure_localhost_discovery
from . import msgfmt

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_NO_TOPIC = 2

DEFAULT_SPIN_TIME_S = 1.5
DEFAULT_TIMEOUT_S = 10.0
_POLL_S = 0.05


class _Failure(Exception):
    def __init__(self, message: str, status: int = EXIT_ERROR):
        super().__init__(message)
        self.status = status


def build_parser(prog: str = "abgs topic") -> argparse.ArgumentParser:
    from ...cliargs import Parser, number

    parser = Parser(
        prog=prog, description="List and echo ROS 2 topics (ros2cli subset, no daemon)."
    )
    sub = parser.add_subparsers(dest="verb", metavar="{list,echo}")
    sub.required = True

    p_list = sub.add_parser("list", help="print the topics of the graph")
    p_list.add_argument(
        "-t", "--show-types", action="store_true", help="also print each topic type"
    )
    p_list.add_argument(
        "-a",
        "--include-hidden-topics",
        action="store_true",
        help="include hidden topics (a name part starting with _)",
    )
    p_list.add_argument(
        "--spin-time",
        type=number(0.0, 3600.0),
        default=DEFAULT_SPIN_TIME_S,
        metavar="S",
        help=f"seconds to discover the graph (default {DEFAULT_SPIN_TIME_S})",
    )

    p_echo = sub.add_parser("echo", help="print the messages of one topic")
    p_echo.add_argument("topic_name", help="topic to echo, e.g. '/clock' or 'wheel_speeds'")
    p_echo.add_argument("--once", action="store_true", help="print one message and exit")
    p_echo.add_argument(
        "--count", type=_positive_int, default=None, metavar="N", help="print N messages and exit"
    )
    p_echo.add_argument(
        "--timeout",
        type=number(0.0, 86400.0),
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for the topic to appear, and with --once/--count "
        f"for the messages after that (default {DEFAULT_TIMEOUT_S:g})",
    )
    p_echo.add_argument(
        "--qos-reliability",
        choices=("auto", "reliable", "best_effort"),
        default="auto",
        help="auto: reliable when every publisher is reliable (default)",
    )
    p_echo.add_argument(
        "--qos-depth",
        type=_positive_int,
        default=100,
        metavar="N",
        help="subscription history depth (default 100)",
    )
    p_echo.add_argument(
        "-f", "--full-length", action="store_true", help="do not truncate long arrays and strings"
    )
    p_echo.add_argument(
        "-l",
        "--truncate-length",
        type=_positive_int,
        default=msgfmt.DEFAULT_TRUNCATE_LENGTH,
        metavar="N",
        help="truncate arrays and strings after N elements "
        f"(default {msgfmt.DEFAULT_TRUNCATE_LENGTH})",
    )
    return parser


def _positive_int(text: str) -> int:
    from ...cliargs import number

    return number(1, 1_000_000, kind=int)(text)  # rclpy's QoS depth must fit a C int


def _split_ros_args(argv: Sequence[str]):
    """(our words, rclpy.init args or None).

    ROS arguments are ``--ros-args ...`` up to a lone ``--`` or the end, as
    rclpy parses them; only when there are some does rclpy get this argv.
    """
    argv = list(argv)
    if "--ros-args" not in argv:
        return argv, None
    from rclpy.utilities import remove_ros_args

    program = "abgs-topic"
    return list(remove_ros_args([program, *argv])[1:]), [program, *argv]


def _node_name() -> str:
    return f"_abgs_topic_{os.getpid()}_{uuid.uuid4().hex[:8]}"


class _Session:
    """rclpy context + one hidden node, torn down on exit."""

    def __init__(self, init_args: Sequence[str] | None):
        import rclpy
        from rclpy.context import Context

        ensure_localhost_discovery()
        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(args=None if init_args is None else list(init_args), context=self.context)
        self.node = rclpy.create_node(
            _node_name(), context=self.context, start_parameter_services=False, enable_rosout=False
        )

    def close(self):
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - teardown is best effort
            pass
        try:
            if self.context.ok():
                self.rclpy.shutdown(context=self.context)
        except Exception:  # noqa: BLE001
            pass


def _visible_topics(node, include_hidden: bool):
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    topics = node.get_topic_names_and_types()
    return sorted(
        (name, list(types))
        for name, types in topics
        if include_hidden or not topic_or_service_is_hidden(name)
    )


def _cmd_list(args, session: _Session, out) -> int:
    deadline = time.monotonic() + max(0.0, args.spin_time)
    while time.monotonic() < deadline and session.context.ok():
        time.sleep(_POLL_S)
    for name, types in _visible_topics(session.node, args.include_hidden_topics):
        if args.show_types:
            out.write(f"{name} [{', '.join(types)}]\n")
        else:
            out.write(f"{name}\n")
    out.flush()
    return EXIT_OK


def choose_qos(publishers_info, reliability: str = "auto", depth: int = 100):
    """The echo subscription's QoS for the publishers found (see the module doc)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    infos = list(publishers_info)
    n_reliable = sum(1 for i in infos if i.qos_profile.reliability == ReliabilityPolicy.RELIABLE)
    n_latched = sum(
        1 for i in infos if i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    )
    if reliability == "reliable":
        rel = ReliabilityPolicy.RELIABLE
    elif reliability == "best_effort":
        rel = ReliabilityPolicy.BEST_EFFORT
    else:
        rel = (
            ReliabilityPolicy.RELIABLE
            if n_reliable == len(infos)
            else ReliabilityPolicy.BEST_EFFORT
        )
    dur = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if infos and n_latched == len(infos)
        else DurabilityPolicy.VOLATILE
    )
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel, durability=dur)


def _resolve(node, topic: str) -> str:
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        name = expand_topic_name(topic, node.get_name(), node.get_namespace())
        name = node.resolve_topic_name(name) if hasattr(node, "resolve_topic_name") else name
        validate_full_topic_name(name)
    except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds
        # bad input (2), in one line, without the rcl source location rclpy appends
        why = str(exc).splitlines()[0].split(", at /")[0] if str(exc) else type(exc).__name__
        raise _Failure(f"invalid topic name {topic!r}: {why}", BAD_INPUT) from None
    return name


def _cmd_echo(args, session: _Session, out) -> int:
    node = session.node
    context = session.context
    topic = _resolve(node, args.topic_name)
    timeout = max(0.0, args.timeout)
    deadline = time.monotonic() + timeout

    types = None
    while True:
        for name, found in node.get_topic_names_and_types():
            if name == topic and found:
                types = list(found)
        if types is not None and node.get_publishers_info_by_topic(topic):
            break
        if time.monotonic() >= deadline or not context.ok():
            break
        time.sleep(_POLL_S)
    if types is None:
        raise _Failure(f"topic {topic} not found within {timeout:g} s", EXIT_NO_TOPIC)
    if len(types) > 1:
        raise _Failure(f"topic {topic} has more than one type: {', '.join(types)}")
    try:
        msg_class = msgfmt.get_message_class(types[0])
    except (ImportError, ValueError) as exc:
        raise _Failure(f"cannot echo {topic}: {exc}") from None

    qos = choose_qos(node.get_publishers_info_by_topic(topic), args.qos_reliability, args.qos_depth)
    truncate = None if args.full_length else args.truncate_length
    want = 1 if args.once else args.count
    received = 0

    def on_message(msg):
        nonlocal received
        if want is not None and received >= want:
            return
        out.write(msgfmt.format_message(msg, truncate))
        out.flush()
        received += 1

    node.create_subscription(msg_class, topic, on_message, qos)

    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        msg_deadline = time.monotonic() + timeout
        while context.ok() and (want is None or received < want):
            before = received
            executor.spin_once(timeout_sec=0.1)
            if want is None:
                continue
            now = time.monotonic()
            if received > before:
                msg_deadline = now + timeout
            elif now >= msg_deadline:
                raise _Failure(
                    f"no message on {topic} within {timeout:g} s ({received} of {want} received)"
                )
    finally:
        executor.shutdown(timeout_sec=0)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``abgs topic ...``: argv is the words after ``topic``; returns the exit status."""
    if argv is None:
        argv = sys.argv[1:]
    ours, init_args = _split_ros_args(argv)
    args = build_parser().parse_args(ours)
    sessions: list[_Session] = []
    status = _run(args, init_args, sessions)
    if sessions:
        # the answer is out: a teardown that deadlocks in DDS ends the process with this
        # status instead of keeping it alive (abgs_ros/exit_deadline.py)
        with exit_deadline(status), contextlib.suppress(KeyboardInterrupt):
            sessions[0].close()
    return status


def _run(args, init_args, sessions: list) -> int:
    """The verb's work and its exit status; the session it opened goes into ``sessions``
    (closed by the caller)."""
    out = sys.stdout
    try:
        sessions.append(_Session(init_args))
        if args.verb == "list":
            return _cmd_list(args, sessions[0], out)
        return _cmd_echo(args, sessions[0], out)
    except _Failure as exc:
        print(f"abgs topic {args.verb}: {exc}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        return EXIT_OK
    except BrokenPipeError:
        # the reader went away (| head): stop quietly, without a second error at exit
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except OSError:
            pass
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the CLI contract is a one-line reason
        if _is_external_shutdown(exc):
            return EXIT_OK
        print(f"abgs topic {args.verb}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR


def _is_external_shutdown(exc: BaseException) -> bool:
    try:
        from rclpy.executors import ExternalShutdownException
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, ExternalShutdownException)


if __name__ == "__main__":
    sys.exit(main())
