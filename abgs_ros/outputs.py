"""Output files that are either whole or absent.

A run killed by a full disk or a signal must not leave a ``metrics.json`` that looks
complete beside a truncated series: every output is written to a temporary name in
its own directory, flushed to the disk, then renamed over the final name (a rename
within one file system is atomic).
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import RunFailed, io_error

NAME_MAX = 255  # bytes of one path component on Linux file systems


#: what every temporary name matches (for clearing up after a killed writer)
TEMPORARY_GLOB = ".*.tmp-*"

#: the files a run of either engine leaves in its directory (and its bag's *.mcap)
#: a run's files; report/report.md is ``abgs report``'s by default, and says the figures
#: beside it are whole: an earlier run's must not stand for this run's
RUN_OUTPUTS = (
    "metrics.json",
    "metadata.yaml",
    "parameters.yaml",
    "timeseries.csv",
    "report/report.md",
)


def clear_run_outputs(directory: Path) -> None:
    """Remove an earlier run's outputs from ``directory``, which now belongs to a new run:
    an in-process run beside an old bag, or a graph run beside an old timeseries.csv,
    left files that ``abgs replay`` and ``abgs report`` took for the new run's."""
    for name in RUN_OUTPUTS:
        (directory / name).unlink(missing_ok=True)
    remove_bag(directory)


def remove_bag(directory: Path) -> None:
    """Remove the bag in ``directory``: its metadata.yaml and every *.mcap."""
    (directory / "metadata.yaml").unlink(missing_ok=True)
    for bag in directory.glob("*.mcap"):
        bag.unlink(missing_ok=True)


def claim_run_directory(directory: Path, config, scenario: str, mode: str) -> None:
    """``directory`` for a new run: created, emptied of an earlier run's outputs (a rerun
    that fails half-way must not leave the last run's metrics beside this run's files),
    and holding this run's parameters.yaml.  The in-process engine and the recorder
    both call it, so a run's directory holds the same file whichever wrote it."""
    import yaml

    from .model.params import parameter_file

    try:
        directory.mkdir(parents=True, exist_ok=True)
        clear_run_outputs(directory)
    except OSError as exc:
        raise io_error(exc, "create") from None
    params = parameter_file(config, {"run.scenario": scenario, "run.mode": mode})
    write_text_atomic(directory / "parameters.yaml", yaml.safe_dump(params, sort_keys=False))


def temporary_name(path: Path) -> Path:
    """``.NAME.tmp-PID`` beside ``path``: hidden, and never taken for the output itself."""
    suffix = f".tmp-{os.getpid()}"
    # a long final name must not fail only because its temporary name is longer
    room = NAME_MAX - len(suffix) - 1
    stem = path.name.encode()[:room].decode(errors="ignore")
    return path.with_name(f".{stem}{suffix}")


def _naming(exc: OSError, path: Path) -> OSError:
    """The same error, naming the file the user asked for instead of its temporary name."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write(temporary)`` then fsync and rename it to ``path``; an OSError removes the
    temporary file and becomes a RunFailed naming ``path``."""
    path = Path(path)
    temp = temporary_name(path)
    try:
        write(temp)
        fd = os.open(temp, os.O_RDONLY)
        try:
            os.fsync(fd)  # the data is on the disk before the name says it is whole
        finally:
            os.close(fd)
        os.replace(temp, path)
    except BaseException as exc:  # an interrupt leaves no temporary file behind either
        try:
            os.unlink(temp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise io_error(_naming(exc, path), "write") from None
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all (see the module doc)."""

    def write(temp: Path) -> None:
        with open(temp, "w", encoding="utf-8") as fh:
            fh.write(text)

    write_atomic(path, write)


def check_writable_dir(directory: Path) -> None:
    """Create ``directory`` and prove a file can be made in it, before any work starts;
    a RunFailed naming it otherwise (a file in the way, a read-only file system, a name
    too long, no permission)."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(_naming(exc, directory), "create") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".abgs-probe-", dir=directory)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise io_error(_naming(exc, directory), "write in") from None


def check_writable_file(path: Path) -> None:
    """As :func:`check_writable_dir` for the file's directory; and ``path`` itself must
    be a name the file system takes (not too long) and not a directory."""
    path = Path(path)
    check_writable_dir(path.parent)
    try:
        is_dir = stat.S_ISDIR(os.stat(path).st_mode)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise io_error(_naming(exc, path), "write") from None
    if is_dir:
        raise RunFailed(f"cannot write {path}: Is a directory")


class DirectoryLock:
    """An output directory held by one run: ``with DirectoryLock(out, "run"):``.

    An exclusive ``flock`` on ``out/.abgs-<role>.lock`` (the file stays; the lock dies
    with its process, so a killed run never leaves the directory locked).  A second
    run writing into the same directory would mix two runs' files, each looking
    whole: it is refused at once instead, naming the directory and the holder."""

    def __init__(self, directory: Path, role: str):
        self.path = Path(directory) / f".abgs-{role}.lock"
        self._fd: int | None = None

    def __enter__(self) -> DirectoryLock:
        import fcntl

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise io_error(exc, "lock") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise RunFailed(
                f"{self.path.parent} is in use by another run (pid {holder}): "
                "give each run its own --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.close(self._fd)  # releases the flock
            self._fd = None
