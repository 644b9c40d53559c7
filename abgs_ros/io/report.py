"""``abgs report RUN_DIR|FILE.mcap [--out DIR]``: PNG figures and a markdown report of one run.

A run directory holds ``metrics.json`` and either ``timeseries.csv`` (in-process
engine) or a rosbag2 directory's ``metadata.yaml`` / ``*.mcap`` (graph engine, read
by :func:`abgs_ros.io.bag_series.read_bag` with the report's configuration).  A path
to the ``.mcap`` file itself reports that file; its directory is the run directory
(``metrics.json`` and ``parameters.yaml`` beside it are used when present, else the
bag's own ``custom_data`` names the scenario and mode).  The report goes to ``--out``
(default ``RUN_DIR/report``): ``report.md`` and the figures of :mod:`abgs_ros.io.figures`.

The metrics table of ``report.md`` prints every value of metrics.json exactly
(:func:`exact`, Python's shortest round-trip ``repr`` for floats), so it can be
checked against the file; a short summary table above it uses :func:`fixed`.

A damaged bag (decided for issue 9): a truncated file, a chunk that fails its CRC or
does not decompress, a missing summary section, per-step topics with unequal counts
(other than a controller the plant's fallback replaced, which its fallback event
says), a message whose stamp is not its step's, and counts in the file's summary,
``metadata.yaml`` or ``metrics.json`` that disagree with what could be read.  Then:

* only what is readable is read, and only that is reported: figures and metrics come
  from the N steps every plant topic has whole; the metrics are computed from them
  (metrics.json's numbers, which describe the whole run, are not shown: no message
  count, stop or distance the bag does not hold), ``messages`` is what was read;
* ``report.md`` starts with ``**Incomplete bag**: read N of M steps; <problem>`` and
  lists every problem;
* one line ``abgs: warning: ...`` goes to stderr and the exit status is 1, so that
  scripts notice; the partial report is still written, marked as above;
* with fewer than two readable steps nothing is written (an earlier report.md in the
  output directory is removed first, as for every report): ``abgs: error: ...``,
  status 1.

metrics.json must be of the series beside it: :func:`~.report_load.metrics_mismatch`
recomputes the metrics from the series (when the configuration is the run's) and
names the first value that differs.  Beside ``timeseries.csv`` that is exit 1 and no
report; beside a bag it is one more problem of the bag (its own metrics reported,
marked incomplete, exit 1).

Outputs are never partial files that look whole: each figure is written under a
temporary name and renamed, a previous ``report.md`` is removed before the figures
are drawn, and the new ``report.md`` is written (the same way) last.

Exit status: 0 a report of a whole run; 1 a damaged bag (report marked incomplete),
a metrics.json not of the run's series, or an I/O failure; 2 bad input (no such path,
no metrics.json, a foreign file).

:func:`compare_charts` draws the bar charts of ``abgs compare`` (stopping distance with the
oracle and ideal limits, braking efficiency, path deviation, heading change).

The code lives in :mod:`.report_load` (what is read: run directory, bag, metrics.json,
configuration) and :mod:`.report_doc` (the figures and report.md); this module is the
command line and re-exports their public names.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .. import shutdown
from ..errors import AbgsError, Interrupted, io_error
from ..exit_status import FAILED
from ..model.params import parse_override
from .report_doc import (
    FIGURES,
    SUMMARY,
    exact,
    figure_builders,
    fixed,
    flatten_metrics,
    run_figures,
    write_report,
)
from .report_load import (
    ReportError,
    computed_metrics,
    first_problem,
    load,
    load_run,
    load_series,
    locate,
    read_metrics,
    read_run_bag,
    run_config,
    run_from_series,
)

__all__ = [
    "FIGURES",
    "SUMMARY",
    "ReportError",
    "build_parser",
    "compare_charts",
    "computed_metrics",
    "exact",
    "figure_builders",
    "fixed",
    "flatten_metrics",
    "load",
    "load_run",
    "load_series",
    "locate",
    "main",
    "read_metrics",
    "read_run_bag",
    "run_config",
    "run_figures",
    "run_from_series",
    "write_report",
]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise ReportError(message)


# ------------------------------------------------------------ compare charts
def compare_charts(rows: list[dict], out: Path) -> list[Path]:
    """Bar charts of stopping distance (oracle and ideal marked), braking efficiency, path
    deviation and heading change per scenario and mode, from the metrics dicts of
    ``abgs compare``; one PNG each in ``out`` (rows without braking are left out).
    Returns the paths written."""
    from .figures import compare_figures, save

    out = Path(out)
    return [save(fig, out / f"{name}.png") for name, fig in compare_figures(rows).items()]


# ----------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="abgs report",
        description="Figures (PNG) and report.md of a run directory or bag. Exit "
        "status 1 for a damaged bag: the report of what was readable, "
        "marked incomplete.",
    )
    p.add_argument(
        "run_dir",
        metavar="RUN_DIR",
        help="directory with metrics.json and timeseries.csv or a bag; or a bag's .mcap",
    )
    p.add_argument(
        "--out", help="output directory (default RUN_DIR/report; for FILE.mcap, report/ beside it)"
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="the run's parameter overrides (for the steering ratio, masses and scenario)",
    )
    p.add_argument(
        "--params-file", action="append", metavar="FILE", help="the run's parameter files"
    )
    return p


def _warning(target: Path, damage, out: Path) -> str:
    return (
        f"abgs: warning: {target}: incomplete bag, {damage.steps_read()}: "
        f"{first_problem(damage)}; the partial report in {out / 'report.md'} is marked "
        f"incomplete"
    )


def _write_failure(exc: OSError, out: Path | None) -> str:
    """The one line of a failed write: its path (the report's directory when the
    error names none) and its cause."""
    if exc.filename is None and out is not None:
        exc.filename = str(out)
        return str(io_error(exc, "write the report in"))
    return str(io_error(exc, "write the report"))


def _stop_point(before: int | None):
    """A check that raises Interrupted once a stop signal has come: a library that
    catches every Exception (figure drawing, font caches) may swallow the one the
    handler raised, and the report must then not go on to a whole-looking report.md.
    ``before``: a signal already noted when the report began (not this report's)."""

    def check() -> None:
        shutdown.check()
        signum = shutdown.received()
        if signum is not None and before is None:
            raise Interrupted(signum)

    return check


def main(argv: Sequence[str] | None = None) -> int:
    out = None
    try:
        args = build_parser().parse_args(list(argv) if argv is not None else None)
        target = Path(args.run_dir)
        run_dir, _ = locate(target)
        out = Path(args.out) if args.out else run_dir / "report"
        overrides = dict(parse_override(s) for s in (args.set or []))
        files = [Path(f) for f in args.params_file] if args.params_file else None
        # an earlier report.md says figures are whole: none until the new one is
        (out / "report.md").unlink(missing_ok=True)
        config, config_source = run_config(run_dir, files, overrides)
        run, source, damage = load(target, config)
        run.config_source = config_source
        print(f"abgs report: {run.label} from {target} ({source}, {len(run.t)} steps)")
        stop_point = _stop_point(shutdown.received())
        stop_point()
        written = write_report(run, source, target, out, damage=damage, check=stop_point)
        stop_point()
        print(f"wrote {out}/report.md and {len(written) - 1} figures")
        if damage is not None and damage.damaged:
            sys.stdout.flush()
            print(_warning(target, damage, out), file=sys.stderr)
            return FAILED
        return 0
    except Interrupted as exc:
        print(f"abgs: {exc}", file=sys.stderr)
        return exc.exit_status
    except AbgsError as exc:  # ReportError, ConfigError: bad input (2); RunFailed (1)
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:
        print(f"abgs: error: {_write_failure(exc, out)}", file=sys.stderr)
        return FAILED
    except RuntimeError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED


if __name__ == "__main__":
    sys.exit(main())
