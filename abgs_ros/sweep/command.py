"""``abgs sweep SPEC.yaml --out DIR [--jobs N] [--scheduler ADDRESS] [--dry-run]``.

Reads and checks the SPEC (:mod:`.spec`), leaves out the runs DIR already holds (a
resumed or extended sweep), runs the rest (:mod:`.executors`), writing their rows as
they finish (:mod:`.table`), then compacts the table and writes the summary
(:mod:`.summary`).  Exit status 0 when every run succeeded, 1 when any failed (each
failure is a row with its error) or on an I/O failure (a full disk: that run is not
stored), 2 for a bad SPEC or argument, 130 on SIGINT (what finished is kept: run the
same command again to resume).
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from .. import shutdown
from ..errors import BadInput, Interrupted, RunFailed
from .spec import Run, SweepSpec, describe, load_spec, runs
from .worker import TIMING_KEYS, Task, scalars

DRY_RUN_SHOWN = 5


def parser():
    from ..cliargs import Parser, jobs_arg

    p = Parser(prog="abgs sweep", description="parameter grids and Monte Carlo studies")
    p.add_argument("spec", metavar="SPEC.yaml", help="the sweep (config/sweeps/ has examples)")
    p.add_argument("--out", metavar="DIR", help="results directory (required unless --dry-run)")
    jobs_arg(p)
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster instead, e.g. tcp://HOST:8786 (dask scheduler)",
    )
    p.add_argument("--dry-run", action="store_true", help="print how many runs and a few")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.scheduler is not None:
        from .executors import check_address

        check_address(args.scheduler)
    spec = load_spec(Path(args.spec))
    planned = runs(spec)
    if args.dry_run:
        return _dry_run(spec, planned, Path(args.out) if args.out else None)
    if not args.out:
        raise BadInput("--out DIR is required (the results directory)")
    return sweep(spec, planned, Path(args.out), args.jobs, args.scheduler)


def _dry_run(spec: SweepSpec, planned: list[Run], out: Path | None) -> int:
    todo = _todo(spec, out, planned) if out is not None and out.is_dir() else planned
    done = len(planned) - len(todo)
    print(
        f"{len(planned)} runs ({len(spec.scenarios)} scenario(s) x {len(spec.modes)} mode(s) "
        f"x {_points(spec)} grid point(s) x {max(spec.samples, 1)} sample(s))"
        + (f"; {done} already in {out}" if done else "")
    )
    for run in planned[:DRY_RUN_SHOWN]:
        print(f"  {run.key[:12]}  {describe(run)}")
    if len(planned) > DRY_RUN_SHOWN:
        print(f"  ... and {len(planned) - DRY_RUN_SHOWN} more")
    return 0


def _points(spec: SweepSpec) -> int:
    count = 1
    for values in spec.grid.values():
        count *= len(values)
    return count


def _done(out: Path, planned: list[Run]) -> set[str]:
    """The keys DIR holds; BadInput if it holds runs this SPEC does not name (another
    sweep's results, which compacting would drop)."""
    from .table import done_keys

    done = done_keys(out)
    foreign = done - {r.key for r in planned}
    if foreign:
        raise BadInput(
            f"{out} holds {len(foreign)} run(s) that this SPEC does not name (another "
            "sweep's, or a SPEC since changed): give this sweep its own --out"
        )
    return done


def _todo(spec: SweepSpec, out: Path, planned: list[Run]) -> list[Run]:
    """The runs DIR does not hold yet: those without a row, and with ``keep_series``
    those whose run produced metrics but whose ``series/KEY/`` is not whole (a SPEC
    that now keeps the series, after a sweep that did not)."""
    from .table import ran_keys

    done = _done(out, planned)
    if spec.keep_series:
        series = out / "series"
        done -= {k for k in ran_keys(out) if not (series / k / "metrics.json").is_file()}
    return [r for r in planned if r.key not in done]


def _set_aside(out: Path) -> None:
    """Before anything runs into DIR: the summary and the table of an earlier sweep go
    (summary.md first, it says the summary is whole; results.parquet back among the
    parts, the record), so a sweep stopped half-way leaves nothing that looks whole and
    disagrees with spec.yaml.  _finish writes them again."""
    from .summary import FIGURE_NAMES, FIGURES, SUMMARY
    from .table import reopen

    try:
        (out / SUMMARY).unlink(missing_ok=True)
        for name in FIGURE_NAMES:
            (out / FIGURES / name).unlink(missing_ok=True)
    except OSError as exc:
        raise RunFailed(f"cannot remove {exc.filename}: {exc.strerror}") from None
    reopen(out)


def sweep(spec: SweepSpec, planned: list[Run], out: Path, jobs: int, scheduler) -> int:
    from ..outputs import DirectoryLock, check_writable_dir, write_text_atomic
    from .table import clear_temporaries

    if out.exists() and not out.is_dir():
        raise RunFailed(f"--out {out}: not a directory (a file of that name is in the way)")
    check_writable_dir(out)
    with DirectoryLock(out, "sweep"):
        clear_temporaries(out)
        todo = _todo(spec, out, planned)
        if todo:
            _set_aside(out)
        write_text_atomic(out / "spec.yaml", spec.path.read_text(encoding="utf-8"))
        if todo:
            _run_all(spec, todo, out, jobs, scheduler, len(planned) - len(todo))
        return _finish(spec, planned, out, len(todo))


def _run_all(spec, todo: list[Run], out: Path, jobs: int, scheduler, before: int) -> None:
    from ..jit import ensure_compiled
    from .executors import results
    from .progress import Progress
    from .table import PartWriter

    if scheduler is None:  # before the pool forks: the workers inherit the kernels
        ensure_compiled(lambda text: print(f"abgs sweep: {text}", file=sys.stderr, flush=True))
    base = spec.base_digest
    series = out / "series"
    tasks = (
        Task(
            i,
            r.key,
            r.scenario,
            r.mode,
            r.params,
            base,
            str(series / r.key) if spec.keep_series else None,
        )
        for i, r in enumerate(todo)
    )
    writer = PartWriter(out)
    progress = Progress(before + len(todo), before)
    finished = results(tasks, spec.base, min(jobs, len(todo)), scheduler)
    try:
        with contextlib.closing(finished):  # the workers end here, whatever ends the loop
            for result in finished:
                if result.get("io_error"):  # a full disk: the sweep's failure, not the run's
                    writer.flush()  # what finished is kept; this run is not
                    kept = before + progress.now
                    raise RunFailed(
                        f"{result['error']} ({kept} of {progress.total} runs kept in {out}; "
                        "run again to resume)"
                    )
                row = make_row(spec, todo[result["index"]], result)
                writer.add(row)
                progress.update(row["status"] != "ok")
                shutdown.check()
    except Interrupted as exc:
        writer.flush()  # what finished is kept
        kept = before + progress.now
        raise Interrupted(
            exc.signum, f"{kept} of {progress.total} runs kept in {out}; run again to resume"
        ) from None
    writer.flush()
    progress.finish()


def make_row(spec: SweepSpec, run: Run, result: dict) -> dict:
    """The table's row of one run: HEAD, its values, its metrics' scalars, its status."""
    row: dict = {
        "key": run.key,
        "scenario": run.scenario,
        "mode": run.mode,
        "sample": run.sample,
        "seed": spec.seed,
    }
    row.update(run.params)
    metrics = result["metrics"]
    error = result["error"]
    if metrics is not None:
        flat = scalars({k: v for k, v in metrics.items() if k not in ("scenario", "mode")})
        for name in TIMING_KEYS:  # to timings.parquet (table.compact)
            row[name] = flat.pop(name, None)
        row.update(flat)
        if error is None and metrics.get("stopped") is False:
            error = f"did not stop within {metrics['sim_time_s']:.1f} s"
    row["run_time_s"] = result["run_time_s"]
    row["worker"] = result["worker"]
    row["status"] = "ok" if error is None else "failed"
    row["error"] = error
    return row


def _finish(spec: SweepSpec, planned: list[Run], out: Path, ran: int) -> int:
    from .summary import write_summary
    from .table import RESULTS, compact

    table = compact(out, {r.key for r in planned}, spec.varied)
    if table.num_rows != len(planned):
        raise RunFailed(f"{out}/{RESULTS}: {table.num_rows} rows for {len(planned)} runs")
    summary = write_summary(out, table, spec)
    failed = sum(1 for s in table.column("status").to_pylist() if s != "ok")
    print(
        f"{len(planned)} runs ({ran} run now, {len(planned) - ran} before), {failed} failed; "
        f"wrote {out / RESULTS} and {summary}"
    )
    if failed:
        raise RunFailed(
            f"{failed} of {len(planned)} runs failed: see the error column of {out / RESULTS}"
        )
    return 0
