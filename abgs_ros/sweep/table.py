"""The results table of a sweep, in Parquet: written as runs finish, whole at the end.

While the sweep runs, finished rows go to ``DIR/parts/part-*.parquet`` a few hundred
(or a couple of seconds) at a time, each file written under a temporary name and
renamed into place (outputs.write_atomic): a sweep stopped by a signal, a crash or a
full disk keeps every part it renamed, and a part is whole or absent.  At the end
:func:`compact` merges the parts (and an earlier ``results.parquet``: a resumed or
extended sweep) into ``results.parquet``, one row per run key, sorted by key, and the
machine-dependent columns (:data:`TIMING_COLUMNS`) into ``timings.parquet``; then the
parts are removed.  The results are then the same file however the runs were spread.
A sweep that will run anything first moves results.parquet back among the parts
(:func:`reopen`): a sweep stopped half-way leaves no whole-looking table.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from ..errors import RunFailed
from ..outputs import TEMPORARY_GLOB, write_atomic
from .worker import TIMING_KEYS

RESULTS = "results.parquet"
TIMINGS = "timings.parquet"
PARTS = "parts"
#: the columns every row starts with (then the varied parameters, TAIL, the metrics)
HEAD = ("key", "scenario", "mode", "sample", "seed")
TAIL = ("status", "error")
TIMING_COLUMNS = ("key", *TIMING_KEYS, "run_time_s", "worker")
FLUSH_ROWS = 256
FLUSH_S = 1.0


def _pq():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise RunFailed(f"abgs sweep needs pyarrow for its table ({exc})") from None
    return pa, pq


class PartWriter:
    """Rows as they come, into part files: every FLUSH_ROWS rows or FLUSH_S seconds."""

    def __init__(self, out: Path):
        self.directory = Path(out) / PARTS
        self._rows: list[dict] = []
        self._last = time.monotonic()
        self._count = 0
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFailed(f"cannot create {self.directory}: {exc.strerror}") from None

    def add(self, row: dict) -> None:
        self._rows.append(row)
        due = time.monotonic() - self._last >= FLUSH_S
        if len(self._rows) >= FLUSH_ROWS or due:
            self.flush()

    def flush(self) -> None:
        self._last = time.monotonic()
        if not self._rows:
            return
        self._count += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self._count:06d}.parquet"
        _write(self.directory / name, self._rows)
        self._rows = []


def _write(path: Path, rows: list[dict]) -> None:
    _, pq = _pq()
    table = _table(rows, _columns(rows))
    write_atomic(path, lambda temp: pq.write_table(table, temp))


def _columns(rows: list[dict], params: list[str] | tuple = ()) -> list[str]:
    """Every column of ``rows``, in an order that depends on their names only (not on
    which rows happened to share a part): HEAD, ``params``, TAIL, the rest sorted."""
    seen: set[str] = set()
    for row in rows:
        seen.update(row)
    fixed = [*HEAD, *params, *TAIL]
    return fixed + sorted(seen.difference(fixed))


def _table(rows: list[dict], columns: list[str]):
    """A pyarrow table of ``columns``; a column whose values mix kinds (a choice of a
    number and a name) is stored as text."""
    pa, _ = _pq()
    arrays = []
    for name in columns:
        values = [row.get(name) for row in rows]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):
            arrays.append(pa.array([None if v is None else str(v) for v in values]))
    return pa.Table.from_arrays(arrays, names=columns)


def part_files(out: Path) -> list[Path]:
    return sorted((Path(out) / PARTS).glob("part-*.parquet"))


def clear_temporaries(out: Path) -> None:
    """Remove what a killed writer left under a temporary name."""
    for directory in (Path(out), Path(out) / PARTS):
        for temp in directory.glob(TEMPORARY_GLOB):
            temp.unlink(missing_ok=True)


def _read(path: Path, columns: list[str] | None = None):
    _, pq = _pq()
    try:
        return pq.read_table(path, columns=columns)
    except OSError as exc:  # pyarrow's ArrowIOError and ArrowInvalid (a damaged file)
        raise RunFailed(f"cannot read {path}: {' '.join(str(exc).split())}") from None
    except Exception as exc:  # noqa: BLE001 - pyarrow raises its own kinds for bad data
        raise RunFailed(f"cannot read {path}: {' '.join(str(exc).split())}") from None


def _stored(out: Path) -> list[Path]:
    results = Path(out) / RESULTS
    return ([results] if results.exists() else []) + part_files(out)


def done_keys(out: Path) -> set[str]:
    """The keys of every run DIR holds a row of (finished or failed)."""
    keys: set[str] = set()
    for path in _stored(out):
        keys.update(_read(path, ["key"]).column("key").to_pylist())
    return keys


def ran_keys(out: Path) -> set[str]:
    """The keys of the rows DIR holds whose run produced metrics (a ``steps`` value):
    the runs that wrote, or would have written, a series."""
    keys: set[str] = set()
    for path in _stored(out):
        if "steps" not in _schema(path):  # no run of this file produced metrics
            continue
        table = _read(path, ["key", "steps"])
        columns = (table.column("key").to_pylist(), table.column("steps").to_pylist())
        for key, steps in zip(*columns, strict=True):
            if steps is not None:
                keys.add(key)
    return keys


def _schema(path: Path) -> list[str]:
    _, pq = _pq()
    try:
        return list(pq.read_schema(path).names)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises its own kinds for bad data
        raise RunFailed(f"cannot read {path}: {' '.join(str(exc).split())}") from None


def reopen(out: Path) -> None:
    """Before a sweep runs anything into DIR: results.parquet back among the parts
    (the record; the table is rebuilt whole at the end), so a sweep stopped half-way
    leaves no complete-looking table that disagrees with spec.yaml."""
    results = Path(out) / RESULTS
    if not results.exists():
        return
    directory = Path(out) / PARTS
    try:
        directory.mkdir(parents=True, exist_ok=True)
        # the earliest name: any part written after it (a later run of a key) wins
        os.replace(results, directory / f"part-{0:020d}-results.parquet")
    except OSError as exc:
        raise RunFailed(f"cannot move {results} into {directory}: {exc.strerror}") from None


def _rows(path: Path) -> list[dict[str, Any]]:
    return _read(path).to_pylist()


def compact(out: Path, keep: set[str], params: list[str]):
    """Merge results.parquet and the parts into results.parquet (the rows of the keys in
    ``keep``, one per key, sorted by key; ``params``: the varied keys, the columns after
    HEAD) and timings.parquet; remove the parts.
    Returns the results table."""
    out = Path(out)
    timings = out / TIMINGS
    by_key: dict[str, dict] = {}
    timing_rows: dict[str, dict] = {}
    if timings.exists():
        timing_rows = {r["key"]: r for r in _rows(timings)}
    parts = part_files(out)
    for path in _stored(out):
        for row in _rows(path):
            timing_rows.setdefault(row["key"], {}).update(
                {c: row.pop(c) for c in TIMING_COLUMNS[1:] if c in row}
            )
            by_key[row["key"]] = row  # a later part wins (none repeats a key but by a crash)
    rows = [by_key[k] for k in sorted(by_key) if k in keep]
    table = _table(rows, _columns(rows, params))
    _, pq = _pq()
    write_atomic(out / RESULTS, lambda temp: pq.write_table(table, temp))
    kept = [{"key": k, **timing_rows.get(k, {})} for k in sorted(by_key) if k in keep]
    timing_table = _table(kept, list(TIMING_COLUMNS))
    write_atomic(timings, lambda temp: pq.write_table(timing_table, temp))
    for path in parts:
        path.unlink(missing_ok=True)
    try:
        (out / PARTS).rmdir()
    except OSError:  # absent, or something else is in it: leave it
        pass
    return table


def read_results(out: Path):
    return _read(Path(out) / RESULTS)
