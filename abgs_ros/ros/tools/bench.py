"""``abgs bench``: performance figures from one run on this machine (docs/design.md section 8).

Measures, one after the other so they do not compete for the cores: the raw rclpy
round trip between two processes (ping-pong with a reused wait set, as the nodes
wait; the median over five process pairs), the graph's wall time per lockstep step
on straight_dry at 1 kHz control, their ratio, the graph's real-time factor, and the
in-process engine's real-time factor.
Ratios measured in one run are what to compare; absolute times on a shared machine
are noise.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
from pathlib import Path

from ...model.params import load_config, parse_override

PING_PONG_PAIRS = 5


def measure(
    scenario: str = "straight_dry",
    mode: str = "integrated",
    samples: int = 2000,
    overrides: dict | None = None,
    progress=print,
) -> dict:
    from ...sim.engine import run_inprocess
    from .bench_pingpong import measure_ping_pong
    from .launcher import run_graph

    config = load_config(overrides=overrides)
    # the round trip depends on whether the scheduler puts both processes on one core
    # (about 2x faster here) and that holds for a whole process pair: the median of
    # several pairs' medians is the figure that repeats
    blocks = max(1, min(PING_PONG_PAIRS, samples // 200))
    progress(f"ping-pong: {blocks} process pairs x {samples // blocks} round trips ...")
    pings = [
        measure_ping_pong(samples=samples // blocks, strategy="waitset") for _ in range(blocks)
    ]
    medians = sorted(p["median_us"] for p in pings)
    ping = {
        "median_us": statistics.median(medians),
        "p90_us": statistics.median(p["p90_us"] for p in pings),
        "pair_medians_us": medians,
    }
    progress(f"graph: {scenario} / {mode}, four processes ...")
    with tempfile.TemporaryDirectory(prefix="abgs-bench-") as tmp:
        graph = run_graph(config, scenario, mode, Path(tmp) / "bag")
    progress("in-process engine ...")
    result = run_inprocess(config, scenario, mode)
    sim_time = result.series.arrays()["time_s"][-1]
    step_us = graph["median_step_us"]
    return {
        "scenario": scenario,
        "mode": mode,
        "control_period_s": config.sim.control_period_s,
        "ping_pong_us": ping["median_us"],
        "ping_pong_p90_us": ping["p90_us"],
        "ping_pong_pair_medians_us": ping["pair_medians_us"],
        "graph_step_us": step_us,
        "step_to_pingpong_ratio": step_us / ping["median_us"],
        "graph_rtf_1khz": graph["real_time_factor"],
        "graph_steps": graph["steps"],
        "inprocess_rtf": float(sim_time / result.wall_time_s),
        "inprocess_step_us": 1e6 * result.wall_time_s / len(result.series),
    }


def main(argv: list[str] | None = None) -> int:
    from ...cliargs import Parser, number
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
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    overrides = dict(parse_override(p) for p in (args.set or []))
    # a bad name or value must be refused before minutes of ping-pong, not after
    known = load_config(overrides=overrides).scenarios
    if args.scenario not in known:
        raise ConfigError(
            "--scenario",
            f"unknown scenario {args.scenario!r}; allowed: " + ", ".join(sorted(known)),
        )
    say = (lambda *_: None) if args.json else (lambda text: print(text, file=sys.stderr))
    figures = measure(args.scenario, args.mode, args.samples, overrides, say)
    if args.json:
        print(json.dumps(figures))
        return 0
    print(f"ping-pong round trip (median)   {figures['ping_pong_us']:9.1f} us")
    print(f"graph time per lockstep step    {figures['graph_step_us']:9.1f} us")
    print(f"step / ping-pong                {figures['step_to_pingpong_ratio']:9.2f}")
    print(f"graph real-time factor (1 kHz)  {figures['graph_rtf_1khz']:9.2f}")
    print(f"in-process real-time factor     {figures['inprocess_rtf']:9.1f}")
    return 0
