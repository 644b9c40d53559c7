"""The ``abgs`` command (docs/design.md section 5).

Every failure ends with one line ``abgs: error: ...`` on stderr and a non-zero exit
status: 2 for bad input (unknown scenario, bad parameter, malformed YAML), 1 for a
run that failed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from . import shutdown
from .cliargs import (
    DEFAULT_LAYOUT,
    Parser,
    layout_arg,
    live_args,
    name_list,
    number,
    selected_layout,
)
from .errors import AbgsError, BadInput, Interrupted, RunFailed, fallback_message, io_error
from .exit_status import FAILED, INTERRUPTED
from .model.schema import MODES  # light: math and dataclasses only
from .outputs import DirectoryLock, check_writable_dir, claim_run_directory, write_text_atomic

# numba, numpy and the configuration load lazily (in the commands): the stop signals'
# handlers are then in place before the slow imports, not after them


def ensure_compiled(say) -> None:
    from .jit import ensure_compiled as compile_kernels

    compile_kernels(say)


def load_config(*args, **kwargs):
    from .model.params import load_config as load

    return load(*args, **kwargs)


def parse_override(text: str):
    from .model.params import parse_override as parse

    return parse(text)


class UsageError(BadInput):
    """Bad input that is not a configuration key (exit status 2)."""


# ------------------------------------------------------------------ helpers
def _overrides(pairs: list[str] | None) -> dict:
    return dict(parse_override(p) for p in (pairs or []))


def _config(args):
    files = [Path(f) for f in args.params_file] if getattr(args, "params_file", None) else None
    return load_config(files, _overrides(getattr(args, "set", None)))


def _progress_printer(label: str):
    if not sys.stderr.isatty():
        return None

    def show(t: float, limit: float) -> None:
        sys.stderr.write(f"\r{label}: t = {t:6.2f} s (limit {limit:.0f} s)")
        sys.stderr.flush()

    return show


def _default_out(scenario: str, mode: str, engine: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scenario}-{mode}-{engine}-{stamp}"


def _fmt(value, digits=3, unit=""):
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def summary_line(m: dict) -> str:
    head = f"{m['scenario']} / {m['mode']} ({m['engine']})"
    if m.get("stopping_distance_m") is not None:
        body = (
            f"stopped in {m['stopping_distance_m']:.2f} m, {m['stopping_time_s']:.2f} s "
            f"(mean {m['mean_decel_mps2']:.2f} m/s^2); "
            f"ideal {m['ideal_stopping_distance_m']:.2f} m, "
            f"oracle {m['oracle_stopping_distance_m']:.2f} m, "
            f"efficiency {m['braking_efficiency']:.3f}; "
            f"path deviation {m['path_deviation_m']:.3f} m, "
            f"heading change {m['heading_change_deg']:.2f} deg"
        )
    elif "stopped" in m and m.get("ideal_stopping_distance_m") is not None:
        body = f"did not stop within {m['sim_time_s']:.1f} s"
    else:
        body = f"{m['sim_time_s']:.2f} s simulated"
    rtf = m.get("real_time_factor")
    return (
        f"{head}: {body}; {m['steps']} steps, real-time factor {rtf:.1f}"
        if rtf
        else f"{head}: {body}"
    )


def run_one(
    config,
    scenario: str,
    mode: str,
    engine: str,
    out: Path | None,
    progress=None,
    write_series: bool = True,
    namespace: str | None = None,
    layout: str = DEFAULT_LAYOUT,
    live: dict | None = None,
) -> dict:
    """Run one scenario in one mode; write metrics.json (and the series or bag) to ``out``,
    which no other run may use meanwhile (outputs.DirectoryLock).  ``namespace`` and
    ``layout``: the graph engine's (ros/tools/launcher.py); ``live``: the live view
    (:func:`live_options`)."""
    import contextlib

    config.scenario(scenario)  # validates the name before anything starts
    graph = {"namespace": namespace, "layout": layout}
    with contextlib.ExitStack() as held:
        if out is not None:
            held.enter_context(DirectoryLock(out, "run"))
            if engine != "graph":
                # what a recorder writes, the in-process engine writes too: a recorder
                # started by hand into ``out`` holds it (a graph's own recorder takes
                # this lock in its process; the launcher looks before it clears out)
                held.enter_context(DirectoryLock(out, "recorder"))
        return _run_one(config, scenario, mode, engine, out, progress, write_series, graph, live)


def _run_one(config, scenario, mode, engine, out, progress, write_series, graph, live=None):
    # here, once: the graph's nodes and compare's workers then load them from the cache
    # (a graph's nodes need nothing of this process once every kernel is there)
    from .jit_cache import cache_complete
    from .sim.metrics import compute_metrics

    if engine != "graph" or not cache_complete():
        ensure_compiled(lambda text: print(text, file=sys.stderr, flush=True))
    if engine == "graph":
        from .ros.tools.launcher import run_graph

        def say(text: str) -> None:
            print(f"abgs: {text}", file=sys.stderr, flush=True)

        if live is not None:
            from .ros.tools.launcher import watching

            graph["watch"] = watching(live["address"], live["wait_s"], live["pace"])
        return run_graph(
            config,
            scenario,
            mode,
            out,
            log=say if progress is not None else None,
            **graph,
        )
    result = _run_inprocess(config, scenario, mode, progress, live)
    metrics = compute_metrics(config, scenario, mode, engine, result.series, result.wall_time_s)
    metrics["fallbacks"] = result.fallbacks
    metrics["messages"] = {}
    if out is not None:
        claim_run_directory(out, config, scenario, mode)  # an earlier graph run's bag too
        if write_series:
            result.series.write_csv(out / "timeseries.csv")
        # last: a metrics.json says the directory is complete
        write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


def _run_inprocess(config, scenario, mode, progress, live):
    """The in-process engine, with its live view when ``live`` asks for one."""
    from .sim.engine import run_inprocess

    if live is None:
        return run_inprocess(config, scenario, mode, progress)
    if live["address"] is None:  # --pace alone
        from .sim.pacing import PaceOnly

        paced = PaceOnly(live["pace"], config.sim.control_period_s)
        return run_inprocess(config, scenario, mode, progress, watch=paced)
    from .io.live_run import InprocessLive

    watch = InprocessLive(config, scenario, mode, live["address"], live["wait_s"], live["pace"])
    try:
        watch.start()
        result = run_inprocess(config, scenario, mode, progress, watch=watch)
        watch.finish(result.series, result.wall_time_s)
    finally:
        watch.close()  # idempotent: a failed run still closes the port
    return result


# ------------------------------------------------------------ abgs run --live
def live_arguments(p) -> None:
    """``--live [HOST:PORT]``, ``--live-wait S``, ``--pace R`` of ``abgs run``."""
    live_args(p)
    p.add_argument(
        "--pace",
        type=number(0.0, 1e6),
        metavar="R",
        help="hold the run to R x wall time (default with --live: 1.0, real time; "
        "without: 0, as fast as possible); changes no number of the run",
    )


def live_options(args) -> dict | None:
    """The live view asked for (its port checked now: a busy one is one line, exit 1)."""
    pace = args.pace if args.pace is not None else (1.0 if args.live else 0.0)
    if args.live is None:
        if args.live_wait:
            raise UsageError("--live-wait: applies with --live only")
        return None if pace == 0 else {"address": None, "wait_s": 0.0, "pace": pace}
    from .io.live import address_line, check_free

    check_free(*args.live)
    if args.engine == "graph":  # the recorder's server says it in its log; here too
        print(address_line(*args.live), file=sys.stderr, flush=True)
    return {"address": args.live, "wait_s": args.live_wait, "pace": pace}


# ----------------------------------------------------------------- commands
def cmd_run(args) -> int:
    config = _config(args)
    config.scenario(args.scenario)
    layout = selected_layout(args)
    out = Path(args.out) if args.out else _default_out(args.scenario, args.mode, args.engine)
    if args.engine == "graph" and args.namespace is not None:
        from .ros.tools.launcher import check_namespace

        check_namespace(args.namespace)
    check_writable_dir(out)  # before the run: a bad --out wastes no simulation
    progress = _progress_printer(f"{args.scenario}/{args.mode}")
    metrics = run_one(
        config,
        args.scenario,
        args.mode,
        args.engine,
        out,
        progress,
        namespace=getattr(args, "namespace", None),
        layout=layout,
        live=live_options(args),
    )
    if progress:
        sys.stderr.write("\n")
    print(summary_line(metrics))
    print(
        f"wrote {out}/metrics.json"
        + (" and the bag" if args.engine == "graph" else " and timeseries.csv")
    )
    if metrics.get("fallbacks"):
        raise RunFailed(fallback_message(metrics["fallbacks"]))
    return 0


def cmd_compare(args) -> int:
    from .compare import cmd_compare as compare

    return compare(args)


def cmd_scenarios(args) -> int:
    config = _config(args)
    width = max(len(n) for n in config.scenarios)
    for name, sc in config.scenarios.items():
        print(f"{name:<{width}}  {sc.description}")
    return 0


def _forward(module: str, argv: list[str]) -> int:
    import importlib

    return importlib.import_module(module).main(argv)


# ------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="abgs", description="AB-GS braking simulator (ROS 2).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def config_args(p):
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a parameter, e.g. --set slip.target_slip=0.12 (repeatable)",
        )
        p.add_argument(
            "--params-file",
            action="append",
            metavar="FILE",
            help="parameter file laid over config/*.yaml (repeatable, later wins)",
        )

    p = sub.add_parser("run", help="simulate one scenario")
    p.add_argument("--scenario", required=True)
    p.add_argument("--mode", default="integrated", choices=MODES)
    p.add_argument("--engine", default="inprocess", choices=("inprocess", "graph"))
    p.add_argument(
        "--out", help="output directory (default runs/<scenario>-<mode>-<engine>-<time>)"
    )
    p.add_argument(
        "--namespace",
        help="graph engine: ROS namespace of the nodes (default: a fresh "
        "/abgs_<hex> per run, so runs on one domain never mix; '/' for none)",
    )
    layout_arg(p)
    live_arguments(p)
    config_args(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("compare", help="scenarios x modes: markdown table, JSON and charts")
    p.add_argument(
        "--scenarios", type=name_list, help="comma-separated (default: every braking scenario)"
    )
    p.add_argument(
        "--modes", type=name_list, help="comma-separated (default: none,abs,steer,integrated)"
    )
    p.add_argument("--engine", default="inprocess", choices=("inprocess", "graph"))
    p.add_argument(
        "--sensing",
        type=name_list,
        default=["realistic", "ideal"],
        help="comma-separated sensing models, side by side (default: realistic,ideal); "
        "each sets sensing.model",
    )
    layout_arg(p)
    p.add_argument("--out")
    p.add_argument(
        "--jobs",
        type=number(1, kind=int),
        default=os.cpu_count() or 1,
        help="parallel in-process runs",
    )
    config_args(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("scenarios", help="list the scenarios")
    config_args(p)
    p.set_defaults(func=cmd_scenarios)

    for name, (_module, help_text) in FORWARDED.items():
        sub.add_parser(name, help=help_text, add_help=False)  # listed in --help; main() dispatches
    return parser


#: subcommands with parsers of their own: ``abgs NAME ARGS`` is ``MODULE.main(ARGS)``
FORWARDED = {
    "replay": ("abgs_ros.ros.tools.replay_node", "republish a bag with /clock"),
    "report": ("abgs_ros.io.report", "metrics and PNG figures of a bag or run directory"),
    "tune": ("abgs_ros.control.tuning", "Ziegler-Nichols / relay tuning of the slip PID"),
    "topic": ("abgs_ros.ros.tools.topic_tool", "topic list | topic echo TOPIC"),
    "bench": ("abgs_ros.ros.tools.bench", "performance figures"),
    "sweep": ("abgs_ros.sweep.command", "parameter grids and Monte Carlo: a Parquet table"),
}


def _failure(exc: BaseException) -> int:
    """Say ``exc`` in one line; its exit status.  An error of no kind the commands
    report is a bug: raised, with its traceback."""
    if isinstance(exc, Interrupted):
        shutdown.ignore_further()
        print(f"abgs: {exc}", file=sys.stderr)
        return exc.exit_status
    if isinstance(exc, AbgsError):  # BadInput 2, RunFailed 1
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    if isinstance(exc, KeyboardInterrupt):
        print("abgs: interrupted", file=sys.stderr)
        return INTERRUPTED
    if isinstance(exc, ModuleNotFoundError):
        print(f"abgs: error: {exc.name} is not available ({exc})", file=sys.stderr)
        return FAILED
    if isinstance(exc, RuntimeError):
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED
    if isinstance(exc, OSError):  # a read or write no command caught: name the path
        print(f"abgs: error: {io_error(exc)}", file=sys.stderr)
        return FAILED
    raise exc


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    shutdown.install("abgs", defer=True)  # a signal while parsing is raised below
    parser = build_parser()
    forwarded = FORWARDED.get(argv[0]) if argv else None
    try:
        args = None if forwarded else parser.parse_args(argv)
        shutdown.install("abgs")
        if forwarded:
            return int(_forward(forwarded[0], argv[1:]) or 0)
        return int(args.func(args) or 0)
    except (Interrupted, KeyboardInterrupt, Exception) as exc:
        return _failure(shutdown.behind(exc))
    finally:
        # after a stop signal the process is on its way out (compare's pool is still
        # being joined): a second signal stays ignored, or it would kill the exit
        if shutdown.received() is None:
            shutdown.restore()


if __name__ == "__main__":
    sys.exit(main())
