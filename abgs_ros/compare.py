"""``abgs compare``: scenarios x modes x sensing models, as a markdown table, JSON and charts.

Each run is :func:`abgs_ros.cli.run_one` into ``OUT/<scenario>-<mode>`` (with more than
one sensing model, ``OUT/<scenario>-<mode>-<sensing>``); the in-process runs go to a
pool of ``--jobs`` workers.  ``compare.md`` and ``compare.json`` are written last: their
presence says the comparison is complete.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from . import shutdown
from .cli import _fmt, _overrides, ensure_compiled, load_config, run_one
from .cliargs import selected_layout
from .errors import AbgsError, BadInput, Interrupted
from .model.schema import MODES
from .outputs import TEMPORARY_GLOB, check_writable_dir, write_text_atomic

SENSING_MODELS = ("realistic", "ideal")

COMPARE_COLUMNS = (
    ("scenario", "scenario", None),
    ("mode", "mode", None),
    ("sensing", "sensing", None),
    ("stop m", "stopping_distance_m", 2),
    ("stop s", "stopping_time_s", 2),
    ("oracle m", "oracle_stopping_distance_m", 2),
    ("efficiency", "braking_efficiency", 3),
    ("path dev m", "path_deviation_m", 3),
    ("heading deg", "heading_change_deg", 2),
    ("max sideslip deg", "max_sideslip_deg", 2),
    ("v est RMS %", "speed_estimate_rms_error_pct", 2),
    ("v est max m/s", "speed_estimate_max_error_mps", 3),
    ("RTF", "real_time_factor", 1),
)


def _compare_job(job):
    """One run of a comparison; errors come back as values (AbgsError's subclasses
    take other constructor arguments than their message and do not unpickle)."""
    files, overrides, scenario, mode, engine, layout, out = job
    try:
        config = load_config(files, overrides)
        return run_one(
            config, scenario, mode, engine, out, write_series=engine == "inprocess", layout=layout
        )
    except Interrupted:
        raise  # the command's to report, not this run's
    except AbgsError as exc:
        return {
            "error": str(exc),
            "exit_status": exc.exit_status,
            "scenario": scenario,
            "mode": mode,
        }


def _compare_results(jobs: list, workers: int):
    """The jobs' metrics in order; on a stop signal or an error the workers are killed
    (they die with us anyway: shutdown.worker_init)."""
    if workers == 1:
        yield from map(_compare_job, jobs)
        return
    import multiprocessing

    pool = multiprocessing.get_context("fork").Pool(workers, initializer=shutdown.worker_init)
    try:
        yield from pool.imap(_compare_job, jobs)
        pool.close()
    finally:
        pool.terminate()
        pool.join()
        # a worker killed mid-write leaves its temporary file (outputs.temporary_name)
        for job in jobs:
            for temp in Path(job[-1]).glob(TEMPORARY_GLOB):  # the job's out
                temp.unlink(missing_ok=True)


def markdown_table(rows: list[dict]) -> str:
    head = "| " + " | ".join(c[0] for c in COMPARE_COLUMNS) + " |"
    rule = "|" + "|".join("---" if c[2] is None else "---:" for c in COMPARE_COLUMNS) + "|"
    lines = [head, rule]
    for m in rows:
        lines.append(
            "| "
            + " | ".join(
                _fmt(m.get(key), digits) if digits is not None else str(m.get(key))
                for _, key, digits in COMPARE_COLUMNS
            )
            + " |"
        )
    return "\n".join(lines)


def _selection(args, config) -> tuple[list[str], list[str], list[str]]:
    """The scenarios, modes and sensing models asked for, each checked (exit 2)."""
    # a name listed twice would be two runs writing one directory
    scenarios = (
        list(dict.fromkeys(args.scenarios))
        if args.scenarios
        else [n for n, s in config.scenarios.items() if s.brakes]
    )
    modes = list(dict.fromkeys(args.modes)) if args.modes else list(MODES)
    sensing = list(dict.fromkeys(args.sensing or SENSING_MODELS))
    for option, names, allowed in (
        ("--scenarios", scenarios, sorted(config.scenarios)),
        ("--modes", modes, MODES),
        ("--sensing", sensing, SENSING_MODELS),
    ):
        for name in names:
            if name not in allowed:
                raise BadInput(
                    f"{option}: unknown {option[2:].rstrip('s')} {name!r}; "
                    f"allowed: {', '.join(allowed)}"
                )
    return scenarios, modes, sensing


def cmd_compare(args) -> int:
    files = [Path(f) for f in args.params_file] if args.params_file else None
    overrides = _overrides(args.set)
    config = load_config(files, overrides)
    layout = selected_layout(args)
    scenarios, modes, sensing = _selection(args, config)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{time.strftime('%Y%m%d-%H%M%S')}"
    check_writable_dir(out)
    jobs = [
        (
            files,
            {**overrides, "sensing.model": model},
            s,
            m,
            args.engine,
            layout,
            out / (f"{s}-{m}" if len(sensing) == 1 else f"{s}-{m}-{model}"),
        )
        for s in scenarios
        for m in modes
        for model in sensing
    ]
    for model in sensing:  # each sensing model's configuration is valid, before any run
        load_config(files, {**overrides, "sensing.model": model})
    ensure_compiled(lambda text: print(text, file=sys.stderr, flush=True))  # before the workers
    rows = _run_all(jobs, 1 if args.engine == "graph" else max(1, min(args.jobs, len(jobs))))
    table = markdown_table(rows)
    charts = []
    try:
        from .io.report import compare_charts

        charts = compare_charts(rows, out)
    except ImportError:
        pass
    # last, as a run's metrics.json: the table says the comparison is complete
    write_text_atomic(out / "compare.md", f"# abgs compare ({args.engine} engine)\n\n{table}\n")
    write_text_atomic(out / "compare.json", json.dumps(rows, indent=2) + "\n")
    print(table)
    print(
        f"\nwrote {out}/compare.md, compare.json" + (f" and {len(charts)} charts" if charts else "")
    )
    return 0


def _run_all(jobs: list, workers: int) -> list[dict]:
    """Every job's metrics in order, with a progress line on a terminal; the first
    failed run ends the comparison with its error."""
    rows: list[dict] = []
    show = sys.stderr.isatty()
    for i, metrics in enumerate(_compare_results(jobs, workers), 1):
        if "error" in metrics:
            failure = AbgsError(f"{metrics['scenario']}/{metrics['mode']}: {metrics['error']}")
            failure.exit_status = metrics["exit_status"]
            raise failure
        rows.append(metrics)
        if show:
            sys.stderr.write(f"\r{i}/{len(jobs)} runs done")
            sys.stderr.flush()
    if show:
        sys.stderr.write("\n")
    return rows
