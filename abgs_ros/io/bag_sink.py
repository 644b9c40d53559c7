"""BagSink: a :class:`~.bag_writer.BagWriter` in a helper process, for a recorder that
shares its process (and Python's one interpreter lock) with the lockstep.

The MCAP writer is pure Python, about 4 us a message; a composed graph publishes 12
messages a step, so writing in the stepping thread would cost half the step.  The
sink keeps the recorder's own work to taking the bytes off the wire: it collects them
and hands each batch through a pipe to ``python -m abgs_ros.io.bag_sink``, which runs
the one BagWriter on the other core (as rosbag2's recorder writes from a thread of
its own).  The bag is the same bag, byte for byte.  With view options (io/run_tee.py)
the helper writes through a RunTee: the markers, and the live server of ``--live``,
then cost the lockstep's thread nothing; without a directory it writes no bag and
serves the in-process engine's live view (:meth:`BagSink.send_rows`).  The helper
takes requests on a thread of its own, looking every :data:`READ_EVERY_S`, so that a
sender never waits on a full pipe and is not woken off its core by each write.

Failures come back as they happened: the helper reports an ``OSError`` (a full disk,
a read-only directory) with its errno, strerror and path, and the sink raises it at
the next call, so the recorder names the path and the cause as it does when it
writes itself.  A helper that died is a :class:`~.bag_format.BagError`.  The helper
ignores stop signals (the recorder decides when the bag ends, and ends it with
:meth:`close`); if the recorder closes the pipe without that, the bag is ended as
``abgs_status: incomplete``; if the recorder's process dies, the helper is killed
with it (PR_SET_PDEATHSIG), and the bag, without its summary, reads as damaged.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from .bag_format import BagError

#: wall time to wait for the helper's answer to a start or a close [s]
ANSWER_TIMEOUT_S = 120.0


class BagSink:
    """The recorder's end: the BagWriter calls it needs, and :meth:`send`."""

    def __init__(
        self,
        directory: str | os.PathLike[str] | None,
        overwrite: bool = False,
        view=None,
    ):
        """``directory`` None: no bag, only what ``view`` (a run_tee.ViewOptions) adds:
        the in-process engine's live view (:meth:`send_rows`)."""
        from .. import shutdown

        self.directory = Path(directory) if directory is not None else Path("(no bag)")
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", __name__, str(to_child_r), str(from_child_w)],
            pass_fds=(to_child_r, from_child_w),
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # a Ctrl-C at the terminal is the recorder's to handle
            # killed with the recorder: a bag without its summary reads as damaged, as
            # it would had the recorder written it itself
            preexec_fn=lambda: shutdown.die_with_parent(signal.SIGKILL),
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._pipe_bytes = _widen(to_child_w)
        self._out = Connection(to_child_w, readable=False)
        self._in = Connection(from_child_r, writable=False)
        self._topics: dict[str, int] = {}
        # (topic index, first log time, log time step, messages)
        self._batch: list[tuple[int, int, int, list[bytes]]] = []
        self._closed = False
        self._view_wait_s = 0.0 if view is None else view.wait_s
        bag = None if directory is None else str(self.directory)
        try:
            answer = self._call(("open", bag, overwrite, view))
        except BaseException:  # a stop signal, a busy port: the helper goes now
            self._abandon()
            raise
        self.mcap_path = Path(answer.get("mcap_path", ""))
        self.metadata_path = Path(answer.get("metadata_path", ""))

    # -- the pipe

    def _post(self, request) -> None:
        try:
            self._out.send_bytes(pickle.dumps(request, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:  # EPIPE: the helper is gone; say why if it told us
            self._raise_reported(wait_s=1.0)
            raise BagError(f"the bag writer process for {self.directory} died") from None

    def _call(self, request) -> dict:
        self._post(request)
        answer = self._answer(ANSWER_TIMEOUT_S)
        if answer is None:
            raise BagError(
                f"the bag writer process for {self.directory} did not answer within "
                f"{ANSWER_TIMEOUT_S:g} s"
            )
        return answer

    def _answer(self, wait_s: float) -> dict | None:
        try:
            if not self._in.poll(wait_s):
                return None
            answer = pickle.loads(self._in.recv_bytes())
        except (EOFError, OSError):
            raise BagError(f"the bag writer process for {self.directory} died") from None
        if "errno" in answer:
            raise OSError(answer["errno"], answer["strerror"], answer["filename"])
        if "live_error" in answer:  # the live server's own one line (a busy port)
            from .live import LiveError

            raise LiveError(answer["live_error"])
        if "error" in answer:
            raise BagError(answer["error"])
        return answer

    def _raise_reported(self, wait_s: float = 0.0) -> None:
        """Raise what the helper reported, if it did (a write fails there, not here)."""
        self._answer(wait_s)

    # -- what the recorder calls

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: str = "") -> None:
        self._call(("topic", topic, type_name, offered_qos_profiles))
        self._topics[topic] = len(self._topics)

    def write(self, topic: str, serialized: bytes, log_time_ns: int) -> None:
        """Queue one message; :meth:`send` hands the queue over."""
        self._batch.append((self._topics[topic], log_time_ns, 0, [serialized]))

    def write_many(self, topic: str, messages: list, first_log_time_ns: int, step_ns: int) -> None:
        """Queue messages of one topic at log times ``first + i * step``."""
        self._batch.append((self._topics[topic], first_log_time_ns, step_ns, messages))

    def send_rows(
        self,
        first_step: int,
        count: int,
        values,
        period_ns: int,
        wait: bool = True,
        by_column: bool = False,
    ) -> bool:
        """``count`` series rows of steps ``first_step``... as contiguous float64 values
        (bytes or an array), row after row (``by_column``: column after column, as the
        series' array holds them: no transposing copy here): the helper makes the graph's
        messages of them (io/runbag.py step_messages) and writes those (the in-process
        live view).  The values go as they are, after a small pickled header: no pickle
        copies them.  Without ``wait``, rows that would not fit into the pipe now are not
        sent (False): the stepping thread then never waits for a helper that is behind."""
        self._raise_reported()
        if not wait and _queued(self._out) > self._pipe_bytes // 2:
            return False  # SEND_ROWS_MAX rows fit into the other half
        header = ("rows", first_step, count, period_ns, by_column)
        try:
            self._out.send_bytes(pickle.dumps(header, protocol=pickle.HIGHEST_PROTOCOL))
            self._out.send_bytes(values)
        except OSError:
            self._raise_reported(wait_s=1.0)
            raise BagError(f"the bag writer process for {self.directory} died") from None
        return True

    def wait_for_viewer(self) -> None:
        """Until the helper's live server has a viewer on every channel (see RunTee).
        A stop signal ends the wait at once, the helper's too (it would otherwise wait
        out ``--live-wait`` and answer the close only then)."""
        from .. import shutdown
        from ..errors import Interrupted

        self._post(("wait_viewer",))
        deadline = time.monotonic() + self._view_wait_s + ANSWER_TIMEOUT_S
        try:
            while self._answer(min(max(deadline - time.monotonic(), 0.0), 0.1)) is None:
                shutdown.check()  # a signal swallowed by a finaliser (the poll wakes for one)
                if time.monotonic() > deadline:
                    raise BagError(f"the bag writer process for {self.directory} did not answer")
        except Interrupted:
            self._stop_waiting()
            raise

    def _stop_waiting(self) -> None:
        """Tell the helper to stop waiting for a viewer, and take its answer to the wait
        (whatever it is: the stop signal is what this run ends with)."""
        from .live import LiveError

        try:
            self._out.send_bytes(pickle.dumps(("stop_waiting",)))
            self._answer(STOP_WAIT_S)
        except (OSError, BagError, LiveError):
            pass

    def send(self) -> None:
        """Hand the queued messages to the helper (and raise what it reported)."""
        self._raise_reported()
        if self._batch:
            batch, self._batch = self._batch, []
            self._post(("write", batch))

    def close(self, custom_metadata: dict[str, Any] | None = None) -> None:
        """Write what is queued, finish the bag (summary, metadata.yaml), end the helper.
        After a stop signal its live server does not wait for its viewers to leave."""
        from .. import shutdown

        if self._closed:
            return
        self._closed = True
        linger_s = 0.0 if shutdown.received() is not None else None
        try:
            self.send()
            self._call(("close", custom_metadata, linger_s))
        finally:
            self._end(10.0)

    def _abandon(self) -> None:
        """The helper ended without a close (its open failed or was interrupted): its
        pipes closed, it leaves at once (a bag it opened is ended as incomplete)."""
        self._closed = True
        self._in.close()  # its next answer meets a closed pipe: it ends quietly
        self._end(2.0)

    def _end(self, wait_s: float) -> None:
        self._out.close()
        try:
            self._proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        if not self._in.closed:
            self._in.close()


#: wall time to wait for the helper to stop waiting for a viewer [s] (it looks every 0.1 s)
STOP_WAIT_S = 5.0
#: how often the helper looks for requests [s]
READ_EVERY_S = 0.005
#: the pipe to the helper holds this much (Linux's default limit for a pipe's size)
PIPE_BYTES = 1 << 20
#: rows of one :meth:`BagSink.send_rows` at most (about 450 kB: less than half a pipe)
SEND_ROWS_MAX = 800


def _widen(fd: int) -> int:
    """Make the pipe hold :data:`PIPE_BYTES` if the system allows; returns its size."""
    import fcntl

    try:
        return fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
    except (OSError, AttributeError):
        return 65536  # Linux's default


def _queued(connection: Connection) -> int:
    """Bytes written to the pipe that the helper has not read yet."""
    import fcntl
    import struct
    import termios

    raw = fcntl.ioctl(connection.fileno(), termios.FIONREAD, b"\0\0\0\0")
    return struct.unpack("i", raw)[0]


def lowest_priority() -> None:
    """Every thread of this process, and those it starts, at the lowest CPU priority
    Linux has (SCHED_IDLE: it runs on what the other processes leave; nice 19 still
    took a few per cent of the stepping thread's core when the scheduler balanced a
    busy helper's threads onto it)."""
    for tid in os.listdir("/proc/self/task") if os.path.isdir("/proc/self/task") else ["0"]:
        try:
            os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))
        except (OSError, AttributeError):  # not Linux, or not allowed: the next best
            try:
                os.setpriority(os.PRIO_PROCESS, int(tid), 19)
            except OSError:
                pass


def _requests(requests: Connection, stop_waiting):
    """The recorder's requests as they come, read on a thread of their own: a helper
    that is busy writing never leaves the pipe full, so the sender never waits.  A
    "stop_waiting" request, and the recorder's end, set ``stop_waiting`` (an Event) at
    once: the wait for a viewer, under way in the helper's loop, then ends."""
    import queue
    import threading

    pending: queue.SimpleQueue = queue.SimpleQueue()

    def read() -> None:
        try:
            while True:
                # a look every READ_EVERY_S, not a wake-up per write: a reader woken by
                # each write takes the writer's core from it for a moment
                while not requests.poll(0):
                    time.sleep(READ_EVERY_S)
                request = pickle.loads(requests.recv_bytes())
                if request[0] == "stop_waiting":
                    stop_waiting.set()
                    continue
                if request[0] == "rows":  # its values follow as they are
                    request = (*request, requests.recv_bytes())
                pending.put(request)
        except (EOFError, OSError):
            stop_waiting.set()
            pending.put(None)

    threading.Thread(target=read, daemon=True).start()
    while True:
        request = pending.get()
        if request is None:
            return
        yield request


def _open(request):
    """The writer an "open" request asks for: a BagWriter, wrapped in a RunTee when the
    request has view options (markers, live server), or a RunTee alone (no bag)."""
    from .bag_writer import BagWriter

    _, directory, overwrite, view = request
    writer = BagWriter(directory, overwrite=overwrite) if directory is not None else None
    if view is None:
        return writer
    from .run_tee import RunTee

    if view.background:
        lowest_priority()

    try:
        return RunTee(writer, view)
    except BaseException:
        if writer is not None:
            writer.close({"abgs_status": "failed"})
        raise


def _serve(requests: Connection, answers: Connection) -> int:
    """The helper's loop: one BagWriter (or RunTee), driven by the recorder's requests."""
    import threading

    writer = None
    names: list[str] = []
    stop_waiting = threading.Event()

    def answer(payload: dict) -> None:
        try:
            answers.send_bytes(pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:  # EPIPE: the recorder has gone (a stop signal), nobody to tell
            raise _RecorderGone from None

    for request in _requests(requests, stop_waiting):
        kind = request[0]
        try:
            if kind == "open":
                writer = _open(request)
                paths = {
                    key: str(getattr(writer, key))
                    for key in ("mcap_path", "metadata_path")
                    if getattr(writer, "writer", writer) is not None
                }
                answer(paths)
            elif kind == "topic":
                writer.add_topic(*request[1:])
                names.append(request[1])
                answer({})
            elif kind == "write":
                for index, first_ns, step_ns, messages in request[1]:
                    writer.write_many(names[index], messages, first_ns, step_ns)
            elif kind == "rows":
                from .runbag import step_messages

                _, first, count, period_ns, by_column, values = request
                rows = _rows(values, count, by_column)
                every = writer.idle_every_steps(period_ns)  # no viewer: the markers' steps
                for k, row in enumerate(rows, start=first):
                    if every and k % every:
                        continue
                    for topic, payload in step_messages(k, row, period_ns):
                        writer.write(topic, payload, k * period_ns)
            elif kind == "wait_viewer":
                ready = writer.wait_for_viewer(stop_waiting.is_set)
                answer({} if ready else {"stopped_waiting": True})
            elif kind == "close":
                _close(writer, request[1], request[2])
                answer({})
                _close_graph(0)
                return 0
        except _RecorderGone:
            break
        except OSError as exc:
            try:
                answer({"errno": exc.errno, "strerror": exc.strerror, "filename": exc.filename})
            except _RecorderGone:
                pass
            return 1
        except Exception as exc:  # noqa: BLE001 - reported to the recorder, in one line
            from .live import LiveError

            try:
                if isinstance(exc, LiveError):
                    answer({"live_error": str(exc)})
                else:
                    answer({"error": f"{type(exc).__name__}: {exc}"})
            except _RecorderGone:
                pass
            return 1
    # the recorder left without closing: a bag that says so (and no viewer waited for)
    if writer is not None:
        _close(writer, {"abgs_status": "incomplete"}, 0.0)
    _close_graph(1)
    return 1


class _RecorderGone(Exception):
    """The recorder closed its end of the answers' pipe: it has gone."""


def _close(writer, metadata: dict | None, linger_s: float | None) -> None:
    """A BagWriter closed, or a RunTee with its live server's linger (None: its own)."""
    from .run_tee import RunTee

    if isinstance(writer, RunTee):
        writer.close(metadata, linger_s)
    else:
        writer.close(metadata)


def _rows(values: bytes, count: int, by_column: bool) -> list[list[float]]:
    """The rows of a "rows" request as lists of floats (bit for bit the values sent)."""
    import numpy as np

    flat = np.frombuffer(values, dtype=np.float64)
    if not count:
        return []
    table = flat.reshape(-1, count).T if by_column else flat.reshape(count, -1)
    return table.tolist()


def _close_graph(status: int) -> None:
    """The markers' ROS node, if the RunTee made one, destroyed under a deadline (its
    DDS teardown can deadlock: abgs_ros/exit_deadline.py); the bag is complete."""
    if "abgs_ros.ros.nodes.marker_publisher" not in sys.modules:
        return
    from ..exit_deadline import exit_deadline
    from ..ros.nodes.marker_publisher import close_all

    with exit_deadline(status):
        close_all()


def main(argv: list[str]) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    requests = Connection(int(argv[0]), writable=False)
    answers = Connection(int(argv[1]), readable=False)
    return _serve(requests, answers)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
