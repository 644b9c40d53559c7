"""Shared pytest fixtures for tests that start ROS 2 node processes.

* ``ros_domain``: a ROS_DOMAIN_ID of the test's own (1..100, from the pid and a
  counter), LOCALHOST discovery, set in ``os.environ`` for the test
  (monkeypatch) and yielded as an environment dict for child processes.
* ``spawn``: ``spawn(cmd, env=None, **popen_kwargs)`` starts a process in a new
  session (its own process group); at teardown, also after a failure, every
  group still alive gets SIGINT, then SIGKILL.
* Fast DDS 3 (rmw_fastrtps) keeps in /dev/shm, per participant, a segment
  ``fastdds_<16 hex>`` and its lock ``fastdds_<16 hex>_el``; per shared-memory
  port (one per participant's unicast port, e.g. ``fastdds_port7000``,
  ``fastdds_port26661`` for domain 77) the segment ``fastdds_port<N>``, the lock
  ``fastdds_port<N>_el`` and the semaphore ``sem.fastdds_port<N>_mutex``.
  Fast DDS 2 wrote the same names with ``fastrtps_``. A clean shutdown removes
  them; SIGKILL or a crash leaves them all, and a port can lose its lock file
  but keep segment and semaphore. :func:`clean_fastdds_shm` removes the files no
  live process uses, after each test that used ``spawn`` or ``ros_domain`` and
  at the end of the session.
"""

from __future__ import annotations

import fcntl
import itertools
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from abgs_ros.shutdown import die_with_parent

REPO_ROOT = Path(__file__).resolve().parents[1]
SHM_DIR = Path("/dev/shm")

# ---------------------------------------------------------------- domain ids
# Every test's domain comes from here: 1..228 (Fast DDS's port arithmetic allows 232),
# one block per pytest-xdist worker, so that tests running at once never share one.
_DOMAIN_FIRST, _DOMAIN_COUNT = 1, 228
_domain_counter = itertools.count()


def _worker() -> tuple[int, int]:
    """(this process's xdist worker index, the worker count); (0, 1) without xdist."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    return (int(name[2:]) if name.startswith("gw") else 0), max(count, 1)


def next_domain_id() -> int:
    """A domain id no other test of this session uses now: a block per worker, and
    the pid spreads parallel pytest runs within it."""
    index, count = _worker()
    block = _DOMAIN_COUNT // count
    n = next(_domain_counter)
    return _DOMAIN_FIRST + index * block + (os.getpid() * 7 + n) % block


def pytest_configure(config):
    """Tests that start nodes without the ros_domain fixture (run_graph's own default,
    abgs in-process runs) use a domain of this worker too, never the user's."""
    os.environ["ROS_DOMAIN_ID"] = str(next_domain_id())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def node_env(domain_id: int, base=None) -> dict:
    """Environment for a child node process on ``domain_id``, loopback discovery."""
    env = dict(os.environ if base is None else base)
    for name in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
        env.pop(name, None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    # the children import this checkout even when it is not installed
    paths = [str(REPO_ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return env


@pytest.fixture(scope="session", autouse=True)
def _temporary_files_under_basetemp(tmp_path_factory):
    """Whatever the code under test and its children put in the temporary directory
    (a failed graph run keeps its nodes' logs there, naming them) goes under pytest's
    basetemp, which pytest prunes, not into /tmp for good."""

    temporary = tmp_path_factory.getbasetemp() / "tmp"
    temporary.mkdir(exist_ok=True)
    before = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = str(temporary)
    tempfile.tempdir = None  # tempfile read TMPDIR once, at its first use
    yield
    if before is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = before
    tempfile.tempdir = None


@pytest.fixture
def ros_domain(monkeypatch):
    """Env dict for subprocesses on a ROS domain of this test; os.environ set too."""
    domain_id = next_domain_id()
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    yield node_env(domain_id)
    clean_fastdds_shm()


# ----------------------------------------------------------------- processes
def _die_with_test() -> None:
    die_with_parent(signal.SIGKILL)


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children started in sessions of their own too)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2 :].split()
            if fields[0] != "Z":
                parents[int(entry)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def stack_report(pid: int, settle_s: float = 1.0, tail_chars: int = 6000) -> str:
    """Every thread's stack of ``pid`` and of each process below it: SIGUSR1 (armed by
    abgs_ros/shutdown.py) makes each print them to its stderr, read back here through
    /proc (a node's stderr is its log file)."""
    pids = [pid, *sorted(descendants(pid))]
    before = {}
    for p in pids:
        try:
            before[p] = os.stat(f"/proc/{p}/fd/2").st_size
            os.kill(p, signal.SIGUSR1)
        except OSError:
            continue
    time.sleep(settle_s)
    parts = []
    for p, size in before.items():
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            with open(f"/proc/{p}/fd/2", "rb") as err:
                err.seek(size)
                text = err.read().decode(errors="replace")
        except OSError as exc:
            text, cmd = f"(unreadable: {exc})", str(p)
        parts.append(f"--- pid {p}: {cmd.strip()}\n{text[-tail_chars:]}")
    return "\n".join(parts)


class Hung(subprocess.TimeoutExpired):
    """A spawned process that did not exit in time, with every stack of its tree."""

    def __init__(self, cmd, timeout, report: str):
        super().__init__(cmd, timeout)
        self.report = report

    def __str__(self) -> str:
        return f"{super().__str__()}; the stacks of its processes:\n{self.report}"


def kill_process_group(proc: subprocess.Popen, grace_s: float = 3.0) -> None:
    """SIGINT the process's group, SIGKILL it after ``grace_s``; reap the leader."""
    pgid = proc.pid  # start_new_session=True: the leader's pid is the group id

    def signal_group(sig):
        try:
            os.killpg(pgid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    wait = getattr(proc, "plain_wait", proc.wait)  # no stack report while killing
    if proc.poll() is None:
        signal_group(signal.SIGINT)
        try:
            wait(grace_s)
        except subprocess.TimeoutExpired:
            pass
    # the leader may be gone while children of its group live on
    signal_group(signal.SIGKILL)
    try:
        wait(grace_s)
    except subprocess.TimeoutExpired:  # pragma: no cover - unkillable (D state)
        pass


class Spawner:
    """Callable that starts processes in their own session and remembers them."""

    def __init__(self):
        self.procs: list[subprocess.Popen] = []
        self._files = []

    def __call__(self, cmd, env=None, **kwargs) -> subprocess.Popen:
        """Popen(cmd) in a new session; stdout/stderr default to temp files.

        ``proc.out()`` / ``proc.err()`` read what the process wrote so far.
        """
        kwargs.setdefault("stdin", subprocess.DEVNULL)
        kwargs.setdefault("cwd", str(REPO_ROOT))
        captured = {}
        for name in ("stdout", "stderr"):
            if name not in kwargs:
                f = tempfile.TemporaryFile()  # noqa: SIM115 - closed by Spawner.close
                self._files.append(f)
                kwargs[name] = captured[name] = f
        # SIGKILLed with the test's process: a worker that pytest-timeout ends, or a
        # killed pytest, leaves no node behind (the launchers take theirs along)
        proc = subprocess.Popen(
            [str(c) for c in cmd],
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_test,
            **kwargs,
        )
        self.procs.append(proc)
        plain_wait = proc.wait

        def wait(timeout=None):
            """Popen.wait; on a timeout, the exception carries every stack of the tree
            (a hung run says where it hangs in the test's failure)."""
            try:
                return plain_wait(timeout)
            except subprocess.TimeoutExpired as exc:
                raise Hung(exc.cmd, exc.timeout, stack_report(proc.pid)) from None

        proc.plain_wait = plain_wait
        proc.wait = wait

        def reader(f):
            def read() -> str:
                if f is None:
                    return ""
                f.flush()
                return Path(f"/proc/self/fd/{f.fileno()}").read_bytes().decode(errors="replace")

            return read

        proc.out = reader(captured.get("stdout"))
        proc.err = reader(captured.get("stderr"))
        return proc

    def kill_all(self):
        for proc in reversed(self.procs):
            kill_process_group(proc)
        self.procs.clear()

    def close(self):
        self.kill_all()
        for f in self._files:
            f.close()
        self._files.clear()


@pytest.fixture
def spawn():
    """``spawn(cmd, env=None, **popen_kwargs) -> Popen``; all killed at teardown."""
    spawner = Spawner()
    try:
        yield spawner
    finally:
        spawner.close()
        clean_fastdds_shm()


def python_cmd(*args) -> list:
    """This interpreter (the venv's: the ROS wheels' bootstrapper is set up for it)."""
    return [sys.executable, *map(str, args)]


# ----------------------------------------------------------- Fast DDS shm
_FASTDDS_FILE = re.compile(r"^(sem\.)?(fastdds|fastrtps)_")


def _shm_names_in_use(shm_dir: Path):
    """Names in ``shm_dir`` that some live process maps or holds open."""
    prefix = str(shm_dir).rstrip("/") + "/"
    used = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps", encoding="utf-8", errors="replace") as maps:
                for line in maps:
                    i = line.find(prefix)
                    if i >= 0:
                        name = line[i + len(prefix) :].rstrip("\n")
                        used.add(
                            name[: -len(" (deleted)")] if name.endswith(" (deleted)") else name
                        )
        except OSError:
            pass
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith(prefix):
                used.add(target[len(prefix) :])
    return used


def _lock_is_held(path: Path) -> bool:
    """True when some process holds a flock on ``path`` (Fast DDS's liveness lock)."""
    try:
        with open(path, "rb") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
            return False
    except FileNotFoundError:
        return False
    except OSError:
        return True  # cannot tell: keep it


def _group_of(name: str) -> str:
    """'sem.fastdds_port7000_mutex', 'fastdds_port7000_el' -> 'fastdds_port7000'."""
    if name.startswith("sem."):
        name = name[4:]
    for suffix in ("_mutex", "_el", "_sl"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def clean_fastdds_shm(shm_dir: Path = SHM_DIR, min_age_s: float = 2.0) -> list:
    """Remove Fast DDS shared-memory files of processes that no longer exist.

    Files are taken per segment or port, all together: ``X``, ``X_el``,
    ``X_sl`` and ``sem.X_mutex`` (``fastdds_*``, and Fast DDS 2's
    ``fastrtps_*``). A group goes when all its files are ours (uid) and older
    than ``min_age_s``, no live process maps or holds open any of them
    (/proc/<pid>/maps and fd), and nobody holds the flock of its lock files.
    (Fast DDS opens a port's semaphore only while it opens the port, so a
    semaphore alone says nothing: the group's segment decides.) This also
    takes ports whose lock file is already gone, which ``fastdds shm clean``
    leaves. Returns the removed names.
    """
    try:
        names = [n for n in os.listdir(shm_dir) if _FASTDDS_FILE.match(n)]
    except OSError:
        return []
    if not names or not os.path.isdir("/proc/self/fd"):
        return []
    groups = {}
    for name in names:
        groups.setdefault(_group_of(name), []).append(name)
    in_use = _shm_names_in_use(shm_dir)
    now = time.time()
    uid = os.getuid()
    removed = []
    for _, members in sorted(groups.items()):
        if any(m in in_use for m in members):
            continue
        paths = [shm_dir / m for m in members]
        try:
            stats = [p.stat() for p in paths]
        except FileNotFoundError:
            continue
        if any(st.st_uid != uid or now - st.st_mtime < min_age_s for st in stats):
            continue
        if any(p.name.endswith(("_el", "_sl")) and _lock_is_held(p) for p in paths):
            continue
        for path in paths:
            try:
                path.unlink()
                removed.append(path.name)
            except OSError:
                pass
    return removed


def pytest_sessionfinish(session, exitstatus):
    clean_fastdds_shm()


# ----------------------------------------------------------- fault battery
# (test_faults.py, test_faults_io.py; the data is in faults_support.py)
@pytest.fixture(scope="module")
def fx(tmp_path_factory) -> Path:
    """The fixture files the fault cases name as {fx}/NAME."""
    from faults_support import BIG_BYTES, FILES, PARAMS

    root = tmp_path_factory.mktemp("faults")
    for name, data in FILES.items():
        (root / name).write_bytes(data)
    line = b"# " + b"x" * 1021 + b"\n"
    valid = (PARAMS + "    vehicle: {mass_kg: 1500.0}\n").encode()
    (root / "big.yaml").write_bytes(valid + line * (BIG_BYTES // len(line)))
    (root / "dir").mkdir()
    return root


@pytest.fixture
def tripwires(monkeypatch):
    """Everything that would start work raises WorkStarted (a refusal came too late)."""
    from faults_support import WorkStarted

    import abgs_ros.control.tuning as tuning
    import abgs_ros.ros.tools.bench as bench
    import abgs_ros.ros.tools.topic_tool as topic_tool
    import abgs_ros.sim.engine as engine
    from abgs_ros import cli

    def trip(*_args, **_kwargs):
        raise WorkStarted("the work started before the input was refused")

    monkeypatch.setattr(cli, "ensure_compiled", trip)
    monkeypatch.setattr(engine, "run_inprocess", trip)
    monkeypatch.setattr(bench, "measure", trip)
    monkeypatch.setattr(tuning, "analytic_ultimate", trip)
    monkeypatch.setattr(tuning, "ziegler_nichols", trip)
    monkeypatch.setattr(tuning, "relay", trip)
    monkeypatch.setattr(topic_tool, "_Session", trip)
