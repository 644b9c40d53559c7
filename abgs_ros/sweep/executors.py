"""Where the runs run: this process, a local pool of processes, or a Dask cluster.

:func:`results` yields each task's result (:func:`.worker.execute`) as it finishes, in
whatever order they finish; the caller sorts if it needs to.  A stop signal in the
parent ends the workers (a pool's are killed, a cluster's tasks cancelled) and
propagates.  Nothing here depends on the order: each run's numbers depend on its own
configuration only, so 1 job, N jobs and a cluster give the same results.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Iterator

from ..errors import BadInput, RunFailed
from .worker import Task, execute, failed_result, init_pool_worker, install_base

#: tasks handed out ahead per worker: enough that none waits for the parent, few
#: enough that a stop cancels little and the parent's memory does not grow with the sweep
AHEAD_PER_WORKER = 2
_ADDRESS = re.compile(r"^(tcp|tls|ucx|inproc)://[^\s/]+(:\d+)?$")


def results(
    tasks: Iterable[Task], base: dict, jobs: int = 1, scheduler: str | None = None
) -> Iterator[dict]:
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
    """A fork pool (the parent compiled the kernels: the workers inherit them); on a
    stop signal or an error the workers are killed (they die with the parent anyway:
    shutdown.worker_init)."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    pool = context.Pool(jobs, initializer=init_pool_worker, initargs=(base,))
    try:
        yield from pool.imap_unordered(execute, tasks)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def check_address(address: str) -> str:
    """A Dask scheduler address, e.g. tcp://10.0.0.5:8786 (BadInput otherwise)."""
    if not _ADDRESS.match(address):
        raise BadInput(f"--scheduler: {address!r} is not a scheduler address; e.g. tcp://HOST:8786")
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
