"""Where the runs run: this process, a local pool of processes, or a Dask cluster.

:func:`results` yields each task's result (:func:`.worker.execute`) as it finishes, in
whatever order they finish; the caller sorts if it needs to.  A stop signal in the
parent ends the workers (a pool's are killed, a cluster's tasks cancelled) and
propagates.  Nothing here depends on the order: each run's numbers depend on its own
configuration only, so 1 job, N jobs and a cluster give the same results.
"""

from __future__ import annotations

import contextlib
import itertools
import re
import signal
from collections.abc import Generator, Iterable, Iterator

from ..errors import BadInput, RunFailed
from .worker import Task, execute, failed_result, init_pool_worker, install_base

#: tasks handed out ahead per worker: enough that none waits for the parent, few
#: enough that a stop cancels little and the parent's memory does not grow with the sweep
AHEAD_PER_WORKER = 2
_ADDRESS = re.compile(r"^(tcp|tls|ucx|inproc)://[^\s/]+(:\d+)?$")


def results(
    tasks: Iterable[Task], base: dict, jobs: int = 1, scheduler: str | None = None
) -> Generator[dict, None, None]:
    """Each task's result as it finishes: on ``scheduler`` (a Dask address), else on
    ``jobs`` local processes (1: this one)."""
    if scheduler is not None:
        yield from _dask_results(tasks, base, scheduler)
    elif jobs <= 1:
        install_base(base)
        for task in tasks:
            yield execute(task)
    else:
        yield from _pool_results(tasks, base, jobs)


def _pool_results(tasks: Iterable[Task], base: dict, jobs: int) -> Iterator[dict]:
    """``jobs`` forked workers (the parent compiled the kernels: the workers inherit
    them), each given one task at a time over its own pipe, so the parent knows which
    task each holds: a worker that dies (killed, out of memory, a crash in native code)
    makes its task a failed row naming it, and a fresh worker takes its place; the
    sweep goes on and never waits for a result that cannot come.  On a stop signal or
    an error the workers are killed (they die with the parent anyway:
    shutdown.worker_init)."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    queue = iter(tasks)
    slots = [_Slot(context, base) for _ in range(jobs)]
    try:
        for slot in slots:
            slot.give(queue)
        while True:
            busy = {slot.conn: slot for slot in slots if slot.task is not None}
            if not busy:
                return
            for conn in _wait(list(busy)):
                slot = busy[conn]
                try:
                    result = conn.recv()
                except (EOFError, OSError):  # the worker died holding slot.task
                    assert slot.task is not None
                    result = failed_result(slot.task, slot.died())
                    slot.restart(context, base)
                slot.task = None
                slot.give(queue)  # before the caller sees the result: the worker keeps busy
                yield result
    finally:
        for slot in slots:
            slot.stop()


def _wait(connections: list):
    from multiprocessing.connection import wait

    return wait(connections)


class _Slot:
    """One pool worker: its process, the parent's end of its pipe, the task it holds."""

    def __init__(self, context, base: dict):
        self.task: Task | None = None
        self.restart(context, base)

    def restart(self, context, base: dict) -> None:
        if getattr(self, "conn", None) is not None:
            self.stop()
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_pool_worker, args=(child, base), daemon=True)
        self.process.start()
        child.close()  # the worker's end is the worker's alone: its death is EOF here
        self._context, self._base = context, base

    def give(self, queue: Iterator[Task]) -> None:
        self.task = next(queue, None)
        if self.task is None:
            with contextlib.suppress(OSError):
                self.conn.send(None)  # no more work: the worker exits
            return
        try:
            self.conn.send(self.task)
        except OSError:  # it died between tasks: a fresh one takes this task
            self.restart(self._context, self._base)
            self.conn.send(self.task)

    def died(self) -> str:
        self.process.join(5.0)
        code = self.process.exitcode
        pid = self.process.pid
        if code is not None and code < 0:
            how = f"killed by {signal.Signals(-code).name}"
        else:
            how = f"exit status {code}" if code is not None else "its pipe closed"
        return f"its worker process (pid {pid}) died ({how}) during the run"

    def stop(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()
        if self.process.is_alive():
            self.process.terminate()
        self.process.join(5.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()


def _pool_worker(conn, base: dict) -> None:
    """A pool worker's loop: a task in, its result out, until told there is no more."""
    init_pool_worker(base)
    while True:
        try:
            task = conn.recv()
        except EOFError:  # the parent is gone
            return
        if task is None:
            return
        try:
            result = execute(task)
        except BaseException as exc:  # noqa: BLE001 - the worker's to report, as a row
            result = failed_result(task, f"{type(exc).__name__}: {exc}")
        conn.send(result)


def check_address(address: str) -> str:
    """A Dask scheduler address, e.g. tcp://10.0.0.5:8786 (BadInput otherwise)."""
    if not _ADDRESS.match(address):
        raise BadInput(f"--scheduler: {address!r} is not a scheduler address; e.g. tcp://HOST:8786")
    port = re.search(r":(\d+)$", address.split("://", 1)[1])
    if port is not None and not 0 < int(port.group(1)) <= 65535:
        raise BadInput(f"--scheduler: port {port.group(1)} of {address!r} is not 1 to 65535")
    return address


def _connect(address: str):
    try:
        from distributed import Client
    except ImportError as exc:
        raise RunFailed(f"--scheduler needs dask distributed ({exc})") from None
    try:
        return Client(check_address(address), timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise RunFailed(f"cannot reach the Dask scheduler at {address}: {exc}") from None


def _dask_results(tasks: Iterable[Task], base: dict, address: str) -> Iterator[dict]:
    """The tasks on a Dask cluster, a bounded number in flight; the base configuration
    goes to every worker once (scattered), not with each task."""
    from distributed import as_completed

    client = _connect(address)
    try:
        workers = max(sum(client.nthreads().values()), 1)
        shared = client.scatter(base, broadcast=True, hash=False)
        queue = iter(tasks)
        given: dict = {}

        def submit(task: Task):
            future = client.submit(
                execute, task, shared, pure=False, key=f"abgs-{task.index}-{task.key}"
            )
            given[future.key] = task
            return future

        running = as_completed(
            [submit(t) for t in itertools.islice(queue, AHEAD_PER_WORKER * workers + 2)]
        )
        for future in running:
            task = given.pop(future.key)
            try:
                yield future.result()
            except Exception as exc:  # noqa: BLE001 - a worker died or the task was lost
                yield failed_result(task, f"the Dask task failed: {type(exc).__name__}: {exc}")
            future.release()
            following = next(queue, None)
            if following is not None:
                running.add(submit(following))
    finally:
        client.close(timeout=10)
