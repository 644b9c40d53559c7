"""replay: republish a bag's recorded bytes on their topics, with /clock, paced by
simulated time.

    abgs replay BAG [--rate R] [--loop] [--topics T ...] [--wait-for-subscribers N]
    ros2 run abgs_ros replay --ros-args -p bag:=PATH -p rate:=1.0 [-p loop:=true]

Every message goes out on its topic with its recorded type and QoS, as the recorded
bytes (no decode, no re-encode), in file order.  ``rate`` 1 is real time, 2 twice as
fast, 0 as fast as possible: then the reliable topics are published keep-all, so
DDS flow control holds the replay back to what a keep-all subscriber takes, and
nothing is overwritten while order is kept.
A bag without /clock gets one synthesized from the log times.  A truncated bag
(the recorder was killed) replays what is readable and says what was missing; it,
and a bag of a run that did not finish (``abgs_status`` interrupted, incomplete or
failed), end with exit status 1 once all of it went out.
"""

from __future__ import annotations

import sys
import time

import yaml

from ... import shutdown
from ...cliargs import Parser, live_args, number
from ...errors import AbgsError, BadInput, Interrupted
from ...exit_deadline import exit_deadline
from ...exit_status import BAD_INPUT, FAILED
from ...io.bag import BagError, BagReader
from ..transport.contract import CLOCK, message_class
from ..transport.env import ensure_localhost_discovery

#: the fastest --rate (0: as fast as possible)
MAX_RATE = 1e6


def qos_from_profile(text: str):
    """An rclpy QoSProfile from a bag's offered_qos_profiles (the first one)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profile = {}
    try:
        profiles = yaml.safe_load(text) if text else None
        if isinstance(profiles, list) and profiles:
            profile = profiles[0]
    except yaml.YAMLError:
        pass
    history = (
        HistoryPolicy.KEEP_ALL
        if str(profile.get("history", "")).lower() in ("keep_all", "2")
        else HistoryPolicy.KEEP_LAST
    )
    depth = int(profile.get("depth", 10) or 10)
    reliability = (
        ReliabilityPolicy.BEST_EFFORT
        if str(profile.get("reliability", "")).lower() in ("best_effort", "2")
        else ReliabilityPolicy.RELIABLE
    )
    durability = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if str(profile.get("durability", "")).lower() in ("transient_local", "1")
        else DurabilityPolicy.VOLATILE
    )
    return QoSProfile(history=history, depth=depth, reliability=reliability, durability=durability)


def replay(
    node,
    bag: str,
    rate: float,
    loop: bool,
    topics: list[str] | None,
    log=print,
    discovery_s: float = 1.0,
    wait_for_subscribers: int = 0,
    wait_timeout_s: float = 30.0,
    live=None,
) -> int:
    """Publish the bag (``loop``: again and again); ``live``, a RunTee without a bag
    (io/run_tee.py), also gets every message, as a run's own live view does."""
    from rclpy.qos import HistoryPolicy, ReliabilityPolicy

    reader = BagReader(bag)
    info = reader.topics()
    selected = {t: i for t, i in info.items() if not topics or t in topics}
    if topics:
        unknown = sorted(set(topics) - set(info))
        if unknown:
            log(f"replay: not in the bag: {', '.join(unknown)} (it has {', '.join(sorted(info))})")
            return BAD_INPUT

    def qos(profile: str):
        q = qos_from_profile(profile)
        if rate == 0 and q.reliability == ReliabilityPolicy.RELIABLE:
            q.history = HistoryPolicy.KEEP_ALL
        return q

    encodings = reader.message_encodings()
    for t, i in selected.items():
        if encodings.get(t) != "cdr" or i.type_name.count("/") != 2:
            raise BagError(
                f"{t} is not a ROS 2 topic (encoding {encodings.get(t)!r}, schema "
                f"{i.type_name!r}): a replay publishes CDR messages of pkg/msg/Type schemas"
            )
    pubs = {
        t: node.create_publisher(message_class(i.type_name), t, qos(i.offered_qos_profiles))
        for t, i in selected.items()
    }
    synthesize_clock = "/clock" not in info
    clock_pub = (
        node.create_publisher(message_class(CLOCK), "/clock", qos_from_profile(""))
        if synthesize_clock
        else None
    )
    if live is not None:
        for t, i in selected.items():
            live.add_topic(t, i.type_name)
        if synthesize_clock:
            live.add_topic("/clock", CLOCK)
        live.wait_for_viewer()
    time.sleep(discovery_s)  # let subscribers that already run match the new publishers
    if wait_for_subscribers > 0 and not _wait_for_subscribers(
        pubs, wait_for_subscribers, wait_timeout_s, log
    ):
        return FAILED
    while True:
        _publish_once(reader, selected, pubs, clock_pub, rate, log, live)
        if reader.problems:  # what was readable went out; a damaged bag is no success
            log(f"replay: error: the bag {bag} is damaged: {reader.problems[0]}")
            return FAILED
        closed_as = reader.custom_data().get("abgs_status", "complete")
        if closed_as != "complete":  # whole as a file, but not a whole run
            log(
                f"replay: error: the bag {bag} holds a run that did not finish "
                f"(abgs_status: {closed_as}): everything in it was published"
            )
            return FAILED
        if not loop:
            return 0
        reader = BagReader(bag)


def _wait_for_subscribers(pubs: dict, count: int, timeout_s: float, log) -> bool:
    """True once every publisher has ``count`` subscribers; False (said) after the timeout."""
    deadline = time.monotonic() + timeout_s
    while any(p.get_subscription_count() < count for p in pubs.values()):
        shutdown.check()
        if time.monotonic() > deadline:
            short = sorted(t for t, p in pubs.items() if p.get_subscription_count() < count)
            log(
                f"replay: error: after {timeout_s:g} s, fewer than {count} "
                f"subscribers on {', '.join(short)}"
            )
            return False
        time.sleep(0.01)
    return True


def _publish_once(reader, selected: dict, pubs: dict, clock_pub, rate: float, log, live) -> int:
    """Every selected message of the bag once, paced by its log time; returns the count."""
    from rclpy.duration import Duration

    from ..transport import cdr

    start_wall = time.monotonic()
    first_ns = None
    last_clock = None
    sent = 0
    for message in reader.messages(list(selected)):
        shutdown.check()
        if first_ns is None:
            first_ns = message.log_time_ns
        if rate > 0:
            due = start_wall + (message.log_time_ns - first_ns) / 1e9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        if clock_pub is not None and message.log_time_ns != last_clock:
            clock = cdr.encode_clock(message.log_time_ns)
            clock_pub.publish(clock)
            if live is not None:
                live.write("/clock", clock, message.log_time_ns)
            last_clock = message.log_time_ns
        pubs[message.topic].publish(message.data)
        if live is not None:
            live.write(message.topic, message.data, message.log_time_ns)
        sent += 1
    for pub in pubs.values():
        pub.wait_for_all_acked(Duration(seconds=10))
    log(
        f"replay: {sent} messages on {len(pubs)} topics "
        f"in {time.monotonic() - start_wall:.3f} s "
        f"(rate {rate:g}{', synthesized /clock' if clock_pub is not None else ''})"
    )
    for problem in reader.problems:
        log(f"replay: the bag is incomplete: {problem}")
    return sent


def _declared(node, name: str, default, description: str):
    """A declared parameter's value; BadInput (one line, exit 2) for one of another type."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException

    try:
        descriptor = ParameterDescriptor(description=description)
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException:
        kind = type(default).__name__
        hint = "; write floats with a decimal point" if kind == "float" else ""
        raise BadInput(f"{name}: wrong type, a {kind} is needed{hint}") from None


def _ros_main(argv: list[str]) -> int:
    from ..nodes.node_main import run_node

    def body(node):
        bag = _declared(node, "bag", "", "bag directory or .mcap")
        rate = _declared(node, "rate", 1.0, "speed-up over simulated time; 0 = as fast as possible")
        loop = _declared(node, "loop", False, "replay again and again")
        if not 0.0 <= rate <= MAX_RATE:
            raise BadInput(f"rate: {rate:g} is out of range; allowed: 0 to {MAX_RATE:g}")
        if not bag:
            print("replay: error: bag: required (-p bag:=PATH)", file=sys.stderr)
            return BAD_INPUT
        try:
            return _checked(
                lambda: replay(node, bag, float(rate), bool(loop), None, log=node.get_logger().info)
            )
        except Interrupted as exc:  # a replay that is stopped has done its job: no message
            return exc.exit_status

    return run_node("replay", body, argv)


def _checked(call) -> int:
    try:
        return call()
    except BagError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return BAD_INPUT


def open_live(args):
    """A RunTee with the live server only (the bag's markers are in it already), or None."""
    if args.live is None:
        return None
    from ...io.live import check_free
    from ...io.run_tee import RunTee, ViewOptions

    check_free(*args.live)
    return RunTee(None, ViewOptions(live=args.live, wait_s=args.live_wait), name="abgs replay")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--ros-args" in argv:
        return _ros_main(argv)
    parser = Parser(prog="abgs replay", description="republish a bag with /clock")
    parser.add_argument("bag", help="bag directory (or its .mcap file)")
    parser.add_argument(
        "--rate",
        type=number(0.0, MAX_RATE),
        default=1.0,
        help="1 = real time; 0 = as fast as possible",
    )
    parser.add_argument("--loop", action="store_true")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC")
    live_args(parser, "the bag")  # the replay's pace is --rate
    parser.add_argument(
        "--wait-for-subscribers",
        type=number(0, 1000, kind=int),
        default=0,
        metavar="N",
        help="start only when every topic has N subscribers (default: after 1 s of discovery)",
    )
    args = parser.parse_args(argv)
    try:
        BagReader(args.bag)
    except BagError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    try:
        live = open_live(args)
    except AbgsError as exc:  # a busy port: one line
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    ensure_localhost_discovery()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    shutdown.install("replay")  # before rclpy's, which would shut the context under us
    node = None
    status = FAILED
    try:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("replay")
        status = _checked(
            lambda: replay(
                node,
                args.bag,
                args.rate,
                args.loop,
                args.topics,
                log=lambda text: print(text, file=sys.stderr),
                wait_for_subscribers=args.wait_for_subscribers,
                live=live,
            )
        )
    except Interrupted as exc:  # a replay that is stopped has done its job: no message
        status = exc.exit_status
    except AbgsError as exc:  # no viewer within --live-wait
        print(f"abgs: error: {exc}", file=sys.stderr)
        status = exc.exit_status
    finally:
        if live is not None:
            live.close()  # after the server sent what it holds
        shutdown.ignore_further()
        # the replay is over: a teardown that deadlocks in DDS ends the process with
        # its status instead of keeping it alive (abgs_ros/exit_deadline.py)
        with exit_deadline(status):
            if node is not None:
                node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
