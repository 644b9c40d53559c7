"""``abgs bench``: performance figures from one run on this machine (docs/design.md section 8).

Measures, one after the other so they do not compete for the cores: the raw rclpy
round trip between two processes (ping-pong with a reused wait set, as the nodes
wait; the median over five process pairs); the graph on straight_dry at 1 kHz
control in each layout (composed, split, processes; ``--repeat`` runs each, the
median run's figures count): its wall time per lockstep step, the step's ratio to
the ping-pong, its real-time factor; and the in-process engine's real-time factor.
``--transports`` adds the multi-process layouts under each Fast DDS setting that
docs/design.md section 7 compares.  ``--sweep`` measures ``abgs sweep`` instead: runs
per second of a Monte Carlo of ABS stops (abgs_ros/sweep/bench.py); ``--live`` what
``--live`` adds to the step with a viewer subscribed, in-process and per layout
(ros/tools/bench_live.py).
Ratios measured in one run are what to compare; absolute times on a shared machine
are noise.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ...model.params import load_config, parse_override
from ..transport.env import TRANSPORT_DEFAULTS

PING_PONG_PAIRS = 5
LAYOUTS = ("composed", "split", "processes")
#: Fast DDS settings compared for the multi-process layouts (env variables; the first
#: is what the launcher sets by default, ros/transport/env.py)
TRANSPORTS = {
    "shm+udp, synchronous (default)": dict(TRANSPORT_DEFAULTS),
    "udpv4 only, synchronous": {**TRANSPORT_DEFAULTS, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
    "shm+udp, asynchronous": {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"},
}


@contextmanager
def environment(values: dict):
    """``os.environ`` with ``values`` set, for the graph's child processes."""
    saved = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def ping_pong(samples: int, progress) -> dict:
    from .bench_pingpong import measure_ping_pong

    # the round trip depends on whether the scheduler puts both processes on one core
    # (about 2x faster here) and that holds for a whole process pair: the median of
    # several pairs' medians is the figure that repeats
    blocks = max(1, min(PING_PONG_PAIRS, samples // 200))
    progress(f"ping-pong: {blocks} process pairs x {samples // blocks} round trips ...")
    pings = [
        measure_ping_pong(samples=samples // blocks, strategy="waitset") for _ in range(blocks)
    ]
    medians = sorted(p["median_us"] for p in pings)
    return {
        "median_us": statistics.median(medians),
        "p90_us": statistics.median(p["p90_us"] for p in pings),
        "pair_medians_us": medians,
    }


def graph_figures(config, scenario: str, mode: str, layout: str, repeat: int, ping_us: float):
    """The median of ``repeat`` graph runs in ``layout`` (by real-time factor)."""
    from .launcher import run_graph

    runs = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="abgs-bench-") as tmp:
            runs.append(run_graph(config, scenario, mode, Path(tmp) / "bag", layout=layout))
    runs.sort(key=lambda m: m["real_time_factor"])
    middle = runs[len(runs) // 2]
    return {
        "step_us": middle["median_step_us"],
        "step_to_pingpong_ratio": middle["median_step_us"] / ping_us,
        "rtf_1khz": middle["real_time_factor"],
        "rtf_runs": [m["real_time_factor"] for m in runs],
        "steps": middle["steps"],
    }


def measure(
    scenario: str = "straight_dry",
    mode: str = "integrated",
    samples: int = 2000,
    overrides: dict | None = None,
    progress=print,
    repeat: int = 3,
    layouts=LAYOUTS,
    transports: bool = False,
) -> dict:
    from ...sim.engine import run_inprocess
    from .bench_floor import measure_floor

    config = load_config(overrides=overrides)
    ping = ping_pong(samples, progress)
    figures = {}
    for layout in layouts:
        progress(f"graph: {scenario} / {mode}, {layout} layout, {repeat} run(s) ...")
        figures[layout] = graph_figures(config, scenario, mode, layout, repeat, ping["median_us"])
    compared = {}
    if transports:
        for name, values in TRANSPORTS.items():
            for layout in ("split", "processes"):
                progress(f"graph: {layout} layout, Fast DDS {name} ...")
                with environment(values):
                    compared.setdefault(name, {})[layout] = graph_figures(
                        config, scenario, mode, layout, repeat, ping["median_us"]
                    )
    progress("in-process engine ...")
    result = run_inprocess(config, scenario, mode)
    sim_time = result.series.arrays()["time_s"][-1]
    inprocess_step_us = 1e6 * result.wall_time_s / len(result.series)
    progress("the composed layout's transport floor (the topic contract, no physics) ...")
    floor = measure_floor()
    # the best a composed step can be: the contract's transport plus the physics and
    # control of the in-process engine, with no Python between them
    bound_us = floor["step_us"] + inprocess_step_us
    out = {
        "scenario": scenario,
        "mode": mode,
        "control_period_s": config.sim.control_period_s,
        "ping_pong_us": ping["median_us"],
        "ping_pong_p90_us": ping["p90_us"],
        "ping_pong_pair_medians_us": ping["pair_medians_us"],
        "layouts": figures,
        "inprocess_rtf": float(sim_time / result.wall_time_s),
        "inprocess_step_us": inprocess_step_us,
        "composed_floor": {
            "transport_us": floor["step_us"],
            "transport_p90_us": floor["p90_us"],
            "publishes_per_step": floor["publishes_per_step"],
            "takes_per_step": floor["takes_per_step"],
            "step_bound_us": bound_us,
            "rtf_bound": 1e6 * config.sim.control_period_s / bound_us,
        },
    }
    if compared:
        out["transports"] = compared
    return out


def main(argv: list[str] | None = None) -> int:
    from ...cliargs import Parser, name_list, number
    from ...model.params import MODES, ConfigError

    parser = Parser(prog="abgs bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    parser.add_argument("--scenario", default="straight_dry")
    parser.add_argument("--mode", default="integrated", choices=MODES)
    parser.add_argument(
        "--samples",
        type=number(1, 10_000_000, kind=int),
        default=2000,
        help="ping-pong round trips",
    )
    parser.add_argument(
        "--repeat",
        type=number(1, 100, kind=int),
        default=3,
        help="graph runs per layout (the median run counts)",
    )
    parser.add_argument(
        "--layouts",
        type=name_list,
        default=list(LAYOUTS),
        help=f"comma-separated (default: {','.join(LAYOUTS)})",
    )
    parser.add_argument(
        "--transports",
        action="store_true",
        help="also the split and processes layouts under each Fast DDS setting compared",
    )
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")
    _sweep_arguments(parser, number)
    args = parser.parse_args(argv)
    if args.sweep:
        return _bench_sweep(args)
    unknown = [name for name in args.layouts if name not in LAYOUTS]
    if unknown:
        raise ConfigError(
            "--layouts", f"unknown layout {unknown[0]!r}; allowed: {', '.join(LAYOUTS)}"
        )
    overrides = dict(parse_override(p) for p in (args.set or []))
    # a bad name or value must be refused before minutes of ping-pong, not after
    known = load_config(overrides=overrides).scenarios
    if args.scenario not in known:
        raise ConfigError(
            "--scenario",
            f"unknown scenario {args.scenario!r}; allowed: " + ", ".join(sorted(known)),
        )
    say = (lambda *_: None) if args.json else (lambda text: print(text, file=sys.stderr))
    if args.live:
        return _bench_live(args, say)
    figures = measure(
        args.scenario,
        args.mode,
        args.samples,
        overrides,
        say,
        repeat=args.repeat,
        layouts=tuple(dict.fromkeys(args.layouts)),
        transports=args.transports,
    )
    if args.json:
        print(json.dumps(figures))
        return 0
    _print_table(figures)
    return 0


def _print_table(figures: dict) -> None:
    print(f"ping-pong round trip (median)      {figures['ping_pong_us']:9.1f} us")
    print("layout       step [us]  step/ping-pong  real-time factor (1 kHz)")
    for layout, f in figures["layouts"].items():
        print(
            f"{layout:10} {f['step_us']:11.1f} {f['step_to_pingpong_ratio']:15.2f} "
            f"{f['rtf_1khz']:17.2f}"
        )
    for name, per_layout in figures.get("transports", {}).items():
        for layout, f in per_layout.items():
            print(f"{layout:10} {f['step_us']:11.1f} {f['rtf_1khz']:17.2f}   Fast DDS {name}")
    print(f"in-process real-time factor        {figures['inprocess_rtf']:9.1f}")
    floor = figures["composed_floor"]
    print(
        f"composed transport floor           {floor['transport_us']:9.1f} us "
        f"({floor['publishes_per_step']} publishes, {floor['takes_per_step']} takes a step); "
        f"with the in-process step {floor['step_bound_us']:.1f} us: "
        f"real-time factor at most {floor['rtf_bound']:.2f}"
    )


def _sweep_arguments(parser, number) -> None:
    from ...cliargs import jobs_arg

    parser.add_argument(
        "--live",
        action="store_true",
        help="instead: the step without --live, with it and nobody watching, and with a "
        "viewer subscribed; in-process and in each of --layouts, --repeat rounds",
    )
    parser.add_argument(
        "--sweep",
        action="store_true",
        help="instead: the runs per second of abgs sweep (a Monte Carlo of ABS stops)",
    )
    parser.add_argument(
        "--sweep-runs",
        type=number(1, 10_000_000, kind=int),
        default=200,
        help="--sweep: how many runs of the SPEC (default 200)",
    )
    jobs_arg(parser, "--sweep-jobs", "--sweep: local worker processes")
    parser.add_argument(
        "--sweep-spec",
        metavar="SPEC.yaml",
        help="--sweep: the SPEC (default config/sweeps/monte_carlo_abs.yaml)",
    )


def _bench_live(args, say) -> int:
    from .bench_live import BenchFailed, measure_live, report

    engines = ("inprocess", *dict.fromkeys(args.layouts))
    try:
        figures = measure_live(engines, args.scenario, args.mode, args.set or [], args.repeat, say)
    except BenchFailed as exc:
        print(f"abgs bench: error: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(figures) if args.json else report(figures))
    return 0


def _bench_sweep(args) -> int:
    from ...sweep.bench import measure_sweep, report

    spec = Path(args.sweep_spec) if args.sweep_spec else None
    figures = measure_sweep(spec, args.sweep_runs, args.sweep_jobs)
    print(json.dumps(figures) if args.json else report(figures))
    return 0
