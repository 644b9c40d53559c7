"""``abgs compare``: scenarios x modes x sensing models, as a markdown table, JSON and charts.

A fixed grid on the machinery of ``abgs sweep`` (abgs_ros/sweep/): each run is a
:class:`~abgs_ros.sweep.worker.Task` that :func:`abgs_ros.cli.run_one` runs into
``OUT/<scenario>-<mode>`` (with more than one sensing model,
``OUT/<scenario>-<mode>-<sensing>``); the in-process runs go to the sweep's pool of
``--jobs`` workers.  ``compare.md`` and ``compare.json`` are written last: their
presence says the comparison is complete (an earlier comparison's are removed before
the first run).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from . import cli
from .cli import _fmt, _overrides, load_config
from .cliargs import selected_layout
from .errors import AbgsError, BadInput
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


def _compare_results(tasks: list, base: dict, workers: int):
    """The tasks' results as they finish: the sweep's executors (one code path with
    ``abgs sweep``); a worker killed mid-write leaves its temporary file
    (outputs.temporary_name), cleared here."""
    from .sweep.executors import results

    try:
        yield from results(tasks, base, workers)
    finally:
        for task in tasks:
            for temp in Path(task.out).glob(TEMPORARY_GLOB):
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
    from .model.params import load_flat
    from .sweep.worker import Task, install_base

    files = [Path(f) for f in args.params_file] if args.params_file else None
    overrides = _overrides(args.set)
    config = load_config(files, overrides)
    layout = selected_layout(args)
    scenarios, modes, sensing = _selection(args, config)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{time.strftime('%Y%m%d-%H%M%S')}"
    check_writable_dir(out)
    base = load_flat(files, overrides)
    for model in sensing:  # each sensing model's configuration is valid, before any run
        load_config(flat={**base, "sensing.model": model})
    digest = install_base(base)
    _clear_summary(out)
    # the fixed grid: scenarios x modes x sensing models, each run into its directory
    grid = [(s, m, model) for s in scenarios for m in modes for model in sensing]
    tasks = [
        Task(
            i,
            f"{s}-{m}-{model}",
            s,
            m,
            (("sensing.model", model),),
            digest,
            str(out / (f"{s}-{m}" if len(sensing) == 1 else f"{s}-{m}-{model}")),
            args.engine,
            layout,
        )
        for i, (s, m, model) in enumerate(grid)
    ]
    # through the module, at call time: what cli.ensure_compiled is now (a test's
    # tripwire replaces it), not what it was when this module was first imported
    cli.ensure_compiled(lambda text: print(text, file=sys.stderr, flush=True))  # before the workers
    workers = 1 if args.engine == "graph" else max(1, min(args.jobs, len(tasks)))
    rows = _run_all(tasks, base, workers)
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


SUMMARY_FILES = ("compare.md", "compare.json")


def _clear_summary(out: Path) -> None:
    """An earlier comparison's compare.md and compare.json go before any run: they say a
    comparison is complete, and one stopped half-way must not leave them beside runs of
    another configuration.  Written again, whole, at the end."""
    from .errors import io_error

    for name in SUMMARY_FILES:
        try:
            (out / name).unlink(missing_ok=True)
        except OSError as exc:
            raise io_error(exc, "remove") from None


def _run_all(tasks: list, base: dict, workers: int) -> list[dict]:
    """Every task's metrics in the grid's order, with a progress line on a terminal; the
    first failed run ends the comparison with its error."""
    rows: list[dict | None] = [None] * len(tasks)
    show = sys.stderr.isatty()
    for i, result in enumerate(_compare_results(tasks, base, workers), 1):
        if result["error"] is not None:
            task = tasks[result["index"]]
            failure = AbgsError(f"{task.scenario}/{task.mode}: {result['error']}")
            failure.exit_status = result["exit_status"]
            raise failure
        rows[result["index"]] = result["metrics"]
        if show:
            sys.stderr.write(f"\r{i}/{len(tasks)} runs done")
            sys.stderr.flush()
    if show:
        sys.stderr.write("\n")
    return [r for r in rows if r is not None]
