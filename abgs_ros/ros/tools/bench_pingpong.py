"""Raw rclpy round trip between two processes (ping-pong).

:func:`measure_ping_pong` starts an echo node in a second process (this interpreter,
``python -m abgs_ros.ros.tools.bench_pingpong --echo``), sends a ``std_msgs/Float64MultiArray``
(four wheels, one labelled dimension, as the lockstep topics carry) on reliable QoS, waits
for the echo, and repeats; it returns the median and 90th percentile round trip in
microseconds.

Both processes use the same *strategy* for waiting on the next message:

============== ==============================================================
``single``     ``SingleThreadedExecutor.spin_once(timeout_sec=T)`` loop
``events``     ``rclpy.experimental.EventsExecutor.spin_once(timeout_sec=T)``
``spin_once``  ``rclpy.spin_once(node, executor=..., timeout_sec=T)``: adds and
               removes the node on every call, as ``rclpy.spin_once(node)`` does
``single_nb``  ``SingleThreadedExecutor.spin_once(timeout_sec=0)`` busy loop
``events_nb``  ``EventsExecutor.spin_once(timeout_sec=0)`` busy loop
``waitset``    one reused rcl wait set, ``wait()`` then ``take_message``
               directly (no executor, no callback, no Python generator)
``poll``       ``take_message`` in a busy loop, no wait at all (burns a core
               per process: only meaningful with fewer processes than cores)
``hybrid``     ``poll`` for up to HYBRID_SPIN_US, then ``waitset``
============== ==============================================================

``raw=True`` makes both sides take and (the echo) republish the serialized bytes instead
of Python message objects.

``python -m abgs_ros.ros.tools.bench_pingpong [--samples N] [--strategy S,S,...|all]``
prints a table of all of them.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

#: the strategies: through an rclpy executor, then taking from the subscription directly
_EXECUTOR_STRATEGIES = ("single", "events", "spin_once", "single_nb", "events_nb")
STRATEGIES = _EXECUTOR_STRATEGIES + ("waitset", "poll", "hybrid")
#: how long ``hybrid`` polls before it blocks in the wait set
HYBRID_SPIN_US = 300
EXECUTORS = {"single": "single", "events": "events"}

#: CPU placement of the two processes: None (the scheduler's choice), 'same'
#: (both on the first allowed CPU) or 'split' (this on the first, echo on the second)
PIN_MODES = ("same", "split")

_SPIN_TIMEOUT_S = 0.5
_MATCH_TIMEOUT_S = 20.0


def _qos():
    from ..transport.contract import reliable_qos

    return reliable_qos(10)


def _message(seq: float = 0.0):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="wheel", size=4, stride=4)]
    msg.data = [seq, 1.0, 2.0, 3.0]
    return msg


class _Waiter:
    """Blocks until the next message on one subscription arrives, one strategy."""

    def __init__(self, strategy: str, node, msg_type, topic: str, raw: bool):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ..transport import rclpy_adapter

        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; one of {', '.join(STRATEGIES)}")
        self.strategy = strategy
        self._got, self._node, self._rclpy = None, node, rclpy
        context = node.context
        self.sub = node.create_subscription(msg_type, topic, self._callback, _qos(), raw=raw)
        self._executor = None
        if strategy in ("single", "single_nb", "spin_once"):
            self._executor = SingleThreadedExecutor(context=context)
        elif strategy in ("events", "events_nb"):
            from rclpy.experimental import EventsExecutor

            self._executor = EventsExecutor(context=context)
        if strategy in ("single", "single_nb", "events", "events_nb"):
            self._executor.add_node(node)
        self._ws = None
        if strategy in ("waitset", "hybrid"):
            self._ws = rclpy_adapter.WaitSet([self.sub], context)
        self._handle, self._type, self._raw = self.sub.handle, msg_type, raw

    def _callback(self, msg):
        self._got = msg

    def next(self, deadline: float):
        """The next message (object or bytes); TimeoutError after ``deadline``."""
        from ..transport import rclpy_adapter

        s = self.strategy
        if s in ("single", "events"):
            ex = self._executor
            while self._got is None:
                ex.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
                if time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        elif s in ("single_nb", "events_nb"):
            ex = self._executor
            n = 0
            while self._got is None:
                ex.spin_once(timeout_sec=0.0)
                n += 1
                if not n & 0x3FF and time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        elif s == "spin_once":
            spin_once, node, ex = self._rclpy.spin_once, self._node, self._executor
            while self._got is None:
                spin_once(node, executor=ex, timeout_sec=_SPIN_TIMEOUT_S)
                if time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        elif s == "waitset":
            ws, handle, typ, raw = self._ws, self._handle, self._type, self._raw
            take, handles = rclpy_adapter.take, [handle]
            while True:
                taken = take(handle, typ, raw)
                if taken is not None:
                    return taken
                ws.wait(handles, _SPIN_TIMEOUT_S)
                if time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        elif s == "hybrid":
            ws, handle, typ, raw = self._ws, self._handle, self._type, self._raw
            take, handles = rclpy_adapter.take, [handle]
            perf = time.perf_counter_ns
            spin_until = perf() + HYBRID_SPIN_US * 1000
            while True:
                taken = take(handle, typ, raw)
                if taken is not None:
                    return taken
                if perf() < spin_until:
                    continue
                ws.wait(handles, _SPIN_TIMEOUT_S)
                if time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        else:  # poll
            handle, typ, raw = self._handle, self._type, self._raw
            take = rclpy_adapter.take
            n = 0
            while True:
                taken = take(handle, typ, raw)
                if taken is not None:
                    return taken
                n += 1
                if not n & 0xFFF and time.monotonic() > deadline:
                    raise TimeoutError("no reply")
        got, self._got = self._got, None
        return got

    def close(self):
        if self._executor is not None:
            with contextlib.suppress(Exception):  # best effort at teardown
                self._executor.shutdown()


def _init_context(domain_id: int | None = None):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from ..transport.env import ensure_localhost_discovery

    ensure_localhost_discovery()
    context = Context()
    kwargs = {} if domain_id is None else {"domain_id": int(domain_id)}
    rclpy.init(args=None, context=context, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    return context


def _node(name: str, context):
    """A node without rosout and parameter services: nothing on the wire but the pings."""
    import rclpy

    return rclpy.create_node(
        name, context=context, enable_rosout=False, start_parameter_services=False
    )


def _wait_matched(pub, sub, deadline: float, what: str):
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: publisher/subscription not matched")
        time.sleep(0.005)


def _percentile(sorted_values, q: float) -> float:
    if not sorted_values:
        return float("nan")
    k = (len(sorted_values) - 1) * q
    lo = int(k)
    hi = min(lo + 1, len(sorted_values) - 1)
    return sorted_values[lo] + (sorted_values[hi] - sorted_values[lo]) * (k - lo)


def measure_ping_pong(
    samples: int = 2000,
    executor: str = "events",
    *,
    strategy: str | None = None,
    raw: bool = False,
    warmup: int = 200,
    domain_id: int | None = None,
    timeout_s: float = 60.0,
    pin: str | None = None,
) -> dict:
    """Median round trip of a Float64MultiArray between this and an echo process.

    ``executor`` is 'events' (rclpy.experimental.EventsExecutor) or 'single'
    (SingleThreadedExecutor); ``strategy`` overrides it with any of :data:`STRATEGIES`.
    Both processes use the same strategy. ``domain_id`` None keeps ROS_DOMAIN_ID as
    inherited. The first ``warmup`` round trips (and the matching) are not counted.
    ``pin`` (see :data:`PIN_MODES`) pins both processes to CPUs for the measurement (this
    process's affinity is restored afterwards).

    Returns a dict with ``median_us``, ``p90_us``, ``mean_us``, ``min_us``, ``max_us``,
    ``samples``, ``strategy``, ``raw``, and the CPU seconds that the measuring process
    used per round trip (``cpu_us_per_rt``).
    """
    if strategy is None:
        if executor not in EXECUTORS:
            raise ValueError(f"executor must be 'events' or 'single', got {executor!r}")
        strategy = EXECUTORS[executor]
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; one of {', '.join(STRATEGIES)}")
    samples = int(samples)
    if samples < 1:
        raise ValueError("samples must be >= 1")
    from std_msgs.msg import Float64MultiArray

    old_affinity, my_cpus, echo_cpus = _placement(pin)
    tag = f"{os.getpid()}_{time.monotonic_ns() % 1_000_000}"
    ping, pong = f"/abgs_bench/ping_{tag}", f"/abgs_bench/pong_{tag}"
    echo, echo_err = _start_echo(strategy, ping, pong, raw, echo_cpus, domain_id)
    context = node = waiter = None
    try:
        if my_cpus:
            os.sched_setaffinity(0, my_cpus)
        context = _init_context(domain_id)
        node = _node(f"abgs_bench_ping_{tag}", context)
        pub = node.create_publisher(Float64MultiArray, ping, _qos())
        waiter = _Waiter(strategy, node, Float64MultiArray, pong, raw)
        t_end = time.monotonic() + timeout_s
        msg = _message()
        _first_reply(echo, echo_err, pub, waiter, msg, t_end)
        times, cpu = _round_trips(pub, waiter, msg, warmup, samples, raw, t_end)
    finally:
        _close(waiter, node, context)
        _stop(echo)
        echo_err.close()
        if old_affinity:
            os.sched_setaffinity(0, old_affinity)
    return _result(times, cpu, samples, strategy, raw, pin)


# the steps of measure_ping_pong, in the order it takes them
def _placement(pin: str | None) -> tuple:
    """(affinity to restore afterwards, CPUs for this process, for the echo), or Nones."""
    if pin is not None and pin not in PIN_MODES:
        raise ValueError(f"pin must be None or one of {PIN_MODES}, got {pin!r}")
    old_affinity = os.sched_getaffinity(0) if pin else None
    my_cpus = echo_cpus = None
    if pin:
        allowed = sorted(old_affinity)
        my_cpus = {allowed[0]}
        echo_cpus = {allowed[0]} if pin == "same" or len(allowed) < 2 else {allowed[1]}
    return old_affinity, my_cpus, echo_cpus


def _start_echo(strategy: str, ping: str, pong: str, raw: bool, echo_cpus, domain_id):
    """(the echo process, in a session of its own for :func:`_stop`; its stderr's file)."""
    from ..transport.env import node_command, node_environment

    cmd = node_command(
        "abgs_ros.ros.tools.bench_pingpong",
        ["--echo", "--strategy", strategy, "--ping", ping, "--pong", pong]
        + (["--raw"] if raw else [])
        + (["--cpus", ",".join(map(str, sorted(echo_cpus)))] if echo_cpus else []),
    )
    env = node_environment(domain_id)
    env.setdefault("PYTHONPATH", "")
    # the echo must import this package even when it is not installed
    pkg_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (pkg_root, env["PYTHONPATH"]) if p)
    echo_err = tempfile.TemporaryFile()  # noqa: SIM115 - closed by measure_ping_pong
    quiet = subprocess.DEVNULL
    echo = subprocess.Popen(
        cmd, env=env, stdin=quiet, stdout=quiet, stderr=echo_err, start_new_session=True
    )
    return echo, echo_err


def _first_reply(echo, echo_err, pub, waiter, msg, t_end: float) -> None:
    """Match, publish ``msg`` until the echo answers, swallow the replies to the resends."""
    _wait_matched(pub, waiter.sub, min(t_end, time.monotonic() + _MATCH_TIMEOUT_S), "ping-pong")
    while True:  # the echo's own matching may lag ours: resend until the first reply
        if echo.poll() is not None:
            echo_err.seek(0)
            raise RuntimeError(
                "echo process exited: " + echo_err.read().decode(errors="replace")[-2000:]
            )
        pub.publish(msg)
        try:
            waiter.next(time.monotonic() + 0.2)
            break
        except TimeoutError:
            if time.monotonic() > t_end:
                raise TimeoutError("echo never answered") from None
    while True:  # swallow the replies to the resent pings
        try:
            waiter.next(time.monotonic() + 0.05)
        except TimeoutError:
            return


def _round_trips(pub, waiter, msg, warmup: int, samples: int, raw: bool, t_end: float):
    """(the last ``samples`` of ``warmup + samples`` round trips in us, their CPU seconds)."""
    times = []
    perf = time.perf_counter_ns
    cpu0 = time.process_time()
    for i in range(warmup + samples):
        if i == warmup:
            cpu0 = time.process_time()
        msg.data[0] = float(i)
        t0 = perf()
        pub.publish(msg)
        reply = waiter.next(t_end)
        t1 = perf()
        if i >= warmup:
            times.append((t1 - t0) / 1000.0)
        if not raw and reply.data[0] != float(i):
            raise RuntimeError(f"out of step: sent {i}, got {reply.data[0]}")
    return times, time.process_time() - cpu0


def _close(waiter, node, context) -> None:
    """Close what :func:`measure_ping_pong` opened (None: not opened yet)."""
    if waiter is not None:
        waiter.close()
    if node is not None:
        node.destroy_node()
    if context is not None:
        import rclpy

        with contextlib.suppress(Exception):  # best effort at teardown
            rclpy.shutdown(context=context)


def _result(times: list, cpu: float, samples: int, strategy: str, raw: bool, pin) -> dict:
    """The dict :func:`measure_ping_pong` returns."""
    times.sort()
    return {
        "strategy": strategy,
        "executor": strategy if strategy in ("single", "events") else None,
        "raw": bool(raw),
        "samples": len(times),
        "median_us": statistics.median(times),
        "p90_us": _percentile(times, 0.9),
        "mean_us": statistics.fmean(times),
        "min_us": times[0],
        "max_us": times[-1],
        "cpu_us_per_rt": cpu / samples * 1e6,
        "pin": pin,
    }


def _stop(proc: subprocess.Popen, grace_s: float = 3.0):
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _echo_main(strategy: str, ping: str, pong: str, raw: bool, cpus=None) -> int:
    """Child side: republish every ping on pong until SIGTERM/SIGINT or the parent dies."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    parent = os.getppid()
    if cpus:
        os.sched_setaffinity(0, cpus)
    context = _init_context()
    node = _node(f"abgs_bench_echo_{os.getpid()}", context)
    pub = node.create_publisher(Float64MultiArray, pong, _qos())
    waiter = _Waiter(strategy, node, Float64MultiArray, ping, raw)
    try:
        while not stop and os.getppid() == parent:
            try:
                msg = waiter.next(time.monotonic() + 1.0)
            except TimeoutError:
                continue
            pub.publish(msg)
    finally:
        waiter.close()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return 0


def _table(results) -> str:
    head = ("strategy", "raw", "pin", "median_us", "p90_us", "min_us", "cpu_us/rt")
    lines = ["{:<10} {:<5} {:<5} {:>10} {:>9} {:>8} {:>10}".format(*head)]
    for r in results:
        lines.append(
            f"{r['strategy']:<10} {str(r['raw']):<5} {str(r['pin'] or '-'):<5}"
            f" {r['median_us']:>10.1f} {r['p90_us']:>9.1f} {r['min_us']:>8.1f}"
            f" {r['cpu_us_per_rt']:>10.1f}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m abgs_ros.ros.tools.bench_pingpong",
        description="rclpy round trip between two processes",
    )
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument(
        "--strategy", default="single,events", help=f'comma list of {",".join(STRATEGIES)} or "all"'
    )
    parser.add_argument("--raw", action="store_true", help="serialized bytes on both sides")
    parser.add_argument("--both", action="store_true", help="typed and raw for each strategy")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=None)
    parser.add_argument("--json", action="store_true")
    pin_help = "same: both processes on CPU 0; split: this on 0, echo on 1"
    parser.add_argument("--pin", choices=PIN_MODES, default=None, help=pin_help)
    # child mode
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--ping", help=argparse.SUPPRESS)
    parser.add_argument("--pong", help=argparse.SUPPRESS)
    parser.add_argument("--cpus", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo:
        cpus = {int(c) for c in args.cpus.split(",")} if args.cpus else None
        return _echo_main(args.strategy, args.ping, args.pong, args.raw, cpus)
    names = STRATEGIES if args.strategy == "all" else tuple(args.strategy.split(","))
    raws = (False, True) if args.both else (args.raw,)
    results = []
    common = dict(warmup=args.warmup, domain_id=args.domain_id, pin=args.pin)
    for _ in range(args.repeat):
        for name in names:
            for raw in raws:
                results.append(measure_ping_pong(args.samples, strategy=name, raw=raw, **common))
                if not args.json:
                    print(_table(results[-1:]).splitlines()[-1], flush=True)
    if args.json:
        import json

        print(json.dumps(results, indent=2))
    else:
        print(_table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
