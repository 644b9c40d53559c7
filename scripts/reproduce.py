"""Reproduce the paper's section 4 (Fig. 8-13) and its abstract's claim.

    python scripts/reproduce.py --out docs      (make reproduce)

runs the needed scenarios in-process (default configuration), draws
``OUT/figures/*.png`` and writes ``OUT/paper-reproduction.md``: for every number the
paper states, the paper's value, ours, the physical limit where one exists and why
they differ (docs/model.md section 9).  Every number in the document is computed here
from the runs, the configuration or the paper's own values (``PAPER``); nothing is
typed in by hand.  Takes about a minute on two cores.

A maintainer's tool, not part of the installed package.  The parts, beside this file:

* ``reproduce_runs.py``: the paper's values, the runs, the shared context and numbers;
* ``reproduce_figures.py``: one function per figure;
* ``reproduce_table.py``: the "Paper against simulation" table, one function per figure;
* ``reproduce_claim.py``: the abstract's claim, measure by measure;
* ``reproduce_text.py``: the other sections of the document.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

# This source tree's abgs_ros, not whichever one the interpreter has installed: the
# document describes the code beside it (python -m from the top did the same).
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

import reproduce_figures as figs  # noqa: E402 - after the path above
import reproduce_table as table  # noqa: E402
import reproduce_text as text  # noqa: E402
from reproduce_claim import claim  # noqa: E402
from reproduce_runs import (  # noqa: E402
    PAPER_SENSING,
    RUNS,
    SENSING_MODELS,
    Context,
    Numbers,
    paper_config,
    run_all,
)

from abgs_ros.exit_status import BAD_INPUT  # noqa: E402
from abgs_ros.model.params import ConfigError  # noqa: E402


def build(out: Path, jobs: int, keep: Path | None, say=print) -> Path:
    """Run, draw and write OUT/paper-reproduction.md; the path of the document."""
    t_start = time.perf_counter()
    config = paper_config()
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    say(
        f"reproduce: {len(RUNS)} in-process runs x {len(SENSING_MODELS)} sensing models "
        f"on {jobs} worker(s)"
    )
    runs = run_all(RUNS, jobs, keep, say)
    ctx = Context(config, runs[PAPER_SENSING], figdir, say, realistic=runs["realistic"])
    n = draw(ctx)
    claim_rows, verdict = claim(ctx.results)
    md = [
        *text.header(ctx),
        *table.paper_table(n, verdict),
        *text.claim_section(claim_rows, verdict),
        *text.why_they_differ(n),
        *text.figures_section(ctx),
        *text.every_run(ctx),
    ]
    doc = out / "paper-reproduction.md"
    doc.write_text("\n".join(md) + "\n")
    say(
        f"wrote {doc} and {len(ctx.figures)} figures in {figdir} "
        f"({time.perf_counter() - t_start:.1f} s)"
    )
    return doc


def draw(ctx: Context) -> Numbers:
    """Every figure, in the document's order; the numbers of the runs they show."""
    none = figs.fig08_no_controller(ctx)
    dry_runs = figs.fig09_dry_abs(ctx)
    wet_runs = figs.fig10_wet_abs(ctx)
    bump = figs.fig11_sprung(ctx)
    figs.fig12_unsprung(ctx, bump)
    steer_split, steer_turn = figs.fig13_steering(ctx)
    figs.slip_straight_dry_abs(ctx)
    figs.slip_split_mu_integrated(ctx)
    figs.brake_torque_split_mu_integrated(ctx)
    for sc in ("split_mu", "brake_in_turn_dry"):
        figs.path(ctx, sc)
    figs.comparisons(ctx)
    return Numbers(ctx, none, dry_runs, wet_runs, bump, steer_split, steer_turn)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python scripts/reproduce.py",
        description="Reproduce the paper's section 4 figures and numbers.",
    )
    p.add_argument(
        "--out",
        default="docs",
        help="directory for paper-reproduction.md and figures/ (default docs)",
    )
    p.add_argument("--jobs", type=int, default=min(os.cpu_count() or 1, 4), help="parallel runs")
    p.add_argument(
        "--keep-runs",
        metavar="DIR",
        help="also write every run's metrics.json and timeseries.csv here",
    )
    args = p.parse_args(list(argv) if argv is not None else None)
    try:
        build(Path(args.out), max(1, args.jobs), Path(args.keep_runs) if args.keep_runs else None)
    except ConfigError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    return 0


if __name__ == "__main__":
    sys.exit(main())
