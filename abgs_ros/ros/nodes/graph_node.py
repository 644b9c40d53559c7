"""graph: several nodes of the graph in one process (ROS 2 composition for rclpy).

``ros2 run abgs_ros graph`` hosts all four nodes (plant, slip_controller,
steering_controller, recorder) in one process and one rclpy context: the same node
names, topics, QoS and parameters as four ``ros2 run``s, visible to ``ros2 node
list`` and ``ros2 topic echo`` from outside, but driven by the lockstep schedule
(sim/schedule.py) on one thread.  In one context Fast DDS hands a message to the
readers of the same participant during ``publish()``, so every stage finds its
inputs already there: a step costs the calls, not process wake-ups.

``graph --nodes plant,slip_controller,steering_controller`` is the lockstep half of the
``split`` layout (the recorder runs in a process of its own); any set holding the
plant works (the nodes it does not host are waited for over topics as usual), and so
does a set of controllers.  A recorder beside the plant writes its bag from a helper
process (io/bag_sink.py), so the MCAP writer does not share the stepping thread.

What composition gives up: a controller that crashes takes the process, and so the
graph, with it.  A controller that hangs is still replaced by its fallback: its step
runs under a timer of ``plant.fallback_timeout_s`` (SIGALRM), and when the timer fires
the step is abandoned and the plant carries on without that controller, as it does
when a controller process goes silent.  Compiled code that never returns to Python
cannot be interrupted; the caller's run timeout is the last resort there.
"""

from __future__ import annotations

import signal
import sys
import time
from contextlib import ExitStack, contextmanager

from ...errors import AbgsError, BadInput, RunFailed
from ..transport import rclpy_adapter
from ..transport.handshake import DISCOVERY_SETTLE_S
from ..transport.lockstep import wait_until
from . import slip_controller_node, steering_controller_node
from .controller_node import IDLE_WAIT_S, ControllerLoop
from .node_main import check_params_files, run_nodes
from .plant_node import Plant
from .recorder_node import Recorder

PLANT, RECORDER = "plant", "recorder"
CONTROLLERS = ("slip_controller", "steering_controller")  # the schedule's order
NODES = (PLANT, *CONTROLLERS, RECORDER)
BUILDERS = {
    "slip_controller": slip_controller_node.build,
    "steering_controller": steering_controller_node.build,
}
#: a recorder beside the plant takes what arrived every this many steps: often enough
#: that its readers' queues stay short (a publish costs more the more a reader holds),
#: seldom enough that the takes come in batches (the readers' history holds 2000)
STEPS_PER_BATCH = 32


class Stalled(Exception):
    """A hosted controller's step outlived the plant's fallback timeout."""


class Watchdog:
    """Abandons a hosted controller's step that takes longer than ``timeout_s``."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.armed = False
        #: set while a controller publishes: a publish that blocks on a reader a full
        #: history behind ends in rclpy's own error, and is no stall of the controller
        self.paused = False
        self._previous = signal.signal(signal.SIGALRM, self._fire)

    def _fire(self, _signum, _frame) -> None:
        if not self.armed:  # a late alarm after the step ended is no stall
            return
        if self.paused:
            signal.setitimer(signal.ITIMER_REAL, self.timeout_s)
            return
        self.armed = False
        raise Stalled

    def arm(self) -> None:
        self.armed = True
        signal.setitimer(signal.ITIMER_REAL, self.timeout_s)

    def disarm(self) -> None:
        self.armed = self.paused = False
        signal.setitimer(signal.ITIMER_REAL, 0.0)

    def close(self) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, self._previous)


@contextmanager
def as_node(name: str):
    """Errors of a hosted node name it: one process speaks for several nodes."""
    try:
        yield
    except BadInput as exc:
        raise BadInput(f"{name}: {exc}") from None
    except AbgsError as exc:
        raise RunFailed(f"{name}: {exc}") from None


def check_nodes(names) -> tuple[str, ...]:
    """The hosted nodes in the schedule's order; BadInput for a set no host can drive."""
    unknown = [n for n in names if n not in NODES]
    if unknown or not names:
        raise BadInput(
            f"--nodes: unknown node(s) {', '.join(unknown) or '(none)'}; "
            f"allowed: {', '.join(NODES)}"
        )
    twice = sorted({n for n in names if list(names).count(n) > 1})
    if twice:
        raise BadInput(f"--nodes: {', '.join(twice)} named twice; a process hosts a node once")
    if PLANT not in names and RECORDER in names and len(set(names)) > 1:
        raise BadInput(
            "--nodes: without the plant, a process hosts controllers only, or the "
            "recorder alone (it needs the plant's steps to pace it)"
        )
    return tuple(n for n in NODES if n in names)


class Host:
    """The hosted nodes' parts, started together and stepped on this thread."""

    def __init__(self, nodes: dict):
        settle = DISCOVERY_SETTLE_S  # one participant: one look at the graph is enough
        self.plant: Plant | None = None
        self.recorder: Recorder | None = None
        self.loops: dict[str, ControllerLoop] = {}
        if PLANT in nodes:
            with as_node(PLANT):
                self.plant = Plant(nodes[PLANT], settle, recorder_beside=RECORDER in nodes)
                self.plant.open()  # the others join from its offer
            settle = 0.0
        for name in CONTROLLERS:
            if name in nodes:
                with as_node(name):
                    self.loops[name] = BUILDERS[name](nodes[name], settle)
                settle = 0.0
        if RECORDER in nodes:
            with as_node(RECORDER):
                # beside the plant the recorder shares the lockstep's thread: its bag
                # is written from a helper process (io/bag_sink.py)
                self.recorder = Recorder(nodes[RECORDER], settle, offload=PLANT in nodes)

    def parts(self) -> dict:
        parts: dict = dict(self.loops)
        if self.recorder is not None:
            parts[RECORDER] = self.recorder
        if self.plant is not None:
            parts[PLANT] = self.plant  # last: it waits for the others' answers
        return parts

    def start(self) -> None:
        """Every hosted node's start-up handshake, interleaved on this thread."""
        pending = self.parts()
        timeout_s = self.plant.startup_timeout_s if self.plant else 60.0

        def all_begun() -> bool:
            for name, part in list(pending.items()):
                with as_node(name):
                    if part.matched():
                        part.begin()
                        del pending[name]
            return not pending

        wait_until(all_begun, timeout_s, "the graph's nodes to match (ready handshake)")

    def run(self) -> int:
        with ExitStack() as stack:
            if self.recorder is not None:
                stack.enter_context(self.recorder.guard())
            self.start()
            if self.plant is not None:
                self._drive()
            elif self.loops:
                self._serve()
        if self.recorder is not None:
            with as_node(RECORDER):
                return self.recorder.finish(interrupted=False)
        if self.plant is not None:
            with as_node(PLANT):
                return self.plant.outcome()
        return 0

    def _drive(self) -> None:
        """The plant is here: step the schedule, SENSE, SLIP, STEERING, ACT."""
        plant = self.plant
        recorder = self.recorder
        watchdog = Watchdog(plant.fallback_timeout_s)
        live = dict(self.loops)
        for loop in live.values():
            loop.watchdog = watchdog
        steps_since = 0
        try:
            with plant.guard():
                plant.begin_stepping()
                while True:
                    plant.sense()
                    if live:
                        self._controllers(live, watchdog)
                    finished = plant.act(plant.fallback_timeout_s)
                    steps_since += 1
                    if recorder is not None and (finished or steps_since >= STEPS_PER_BATCH):
                        recorder.drain()
                        steps_since = 0
                    if finished:
                        break
                plant.end_stepping()
        finally:
            watchdog.close()
        if recorder is not None:
            recorder.wind_down(lambda: time.sleep(recorder.batch_period_s), plant_ended=True)

    def _controllers(self, live: dict, watchdog: Watchdog) -> None:
        """The controllers' stages of one step, in order, within the plant's fallback
        timeout (as a plant in its own process waits for their commands); one that
        outlives it is abandoned and replaced by its fallback, the rest carry on."""
        timeout_s = self.plant.fallback_timeout_s
        order = list(live.items())
        done = 0
        while done < len(order):
            try:
                watchdog.arm()
                try:
                    for _name, loop in order[done:]:
                        got = loop.take_current(timeout_s)
                        if got is None:
                            raise Stalled
                        loop.step(got)
                        done += 1
                finally:
                    watchdog.disarm()
            except Stalled:
                name = order[done][0]
                done += 1
                del live[name]
                self.plant.fall_back(name)
                for other in live.values():
                    other.producer_lost(name)
            except AbgsError as exc:
                raise RunFailed(f"{order[done][0]}: {exc}") from None

    def _serve(self) -> None:
        """Controllers without the plant: serve each one's steps as their inputs come,
        in the schedule's order, waiting on all of them at once."""
        loops = list(self.loops.items())
        first = next(iter(self.loops.values()))
        # each loop's last current input: the plant publishes it after the others
        watched = [loop.inbox.subscriptions[loop.required[-1]] for _, loop in loops]
        wait_set = rclpy_adapter.WaitSet(watched, first.node.context)
        handles = [sub.handle for sub in watched]
        live = dict(loops)
        idle_since = time.monotonic()
        while live:
            progressed = False
            for name, loop in list(live.items()):
                with as_node(name):
                    got = loop.take_current(0.0)
                    if got is not None:
                        loop.step(got)
                        progressed = True
            if progressed:
                idle_since = time.monotonic()
                continue
            if time.monotonic() - idle_since >= IDLE_WAIT_S:
                for name, loop in list(live.items()):
                    with as_node(name):
                        if loop.done():
                            del live[name]
                idle_since = time.monotonic()
            wait_set.wait(handles, IDLE_WAIT_S)


def parse(argv: list[str]) -> tuple[tuple[str, ...], list[str]]:
    """(hosted nodes, the ROS arguments) from the command line."""
    from rclpy.utilities import remove_ros_args

    from ...cliargs import Parser, name_list

    parser = Parser(prog="graph", label="graph", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--nodes",
        type=name_list,
        default=list(NODES),
        help=f"comma-separated nodes to host (default: all: {','.join(NODES)})",
    )
    check_params_files(["graph", *argv])  # rcl's parse error is two lines of C
    try:
        own = remove_ros_args(args=["graph", *argv])[1:]
    except Exception as exc:  # noqa: BLE001 - rclpy's RCLInvalidROSArgsError and kin
        raise BadInput(f"--ros-args: {exc}".splitlines()[0]) from None
    args = parser.parse_args(own)
    ros = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    return check_nodes(args.nodes), ros


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        names, ros = parse(argv)
    except BadInput as exc:
        print(f"graph: error: {exc}", file=sys.stderr)
        return exc.exit_status
    return run_nodes("graph", names, lambda nodes: Host(nodes).run(), ros)


if __name__ == "__main__":
    sys.exit(main())
