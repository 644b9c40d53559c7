"""Argument parsing shared by every abgs command: one-line errors, checked numbers.

:class:`Parser` reports a bad argument as one line ``abgs: error: ...`` (exit status
2) instead of argparse's usage dump.  The ``type=`` helpers refuse NaN, infinity and
values out of range before any work starts.
"""

from __future__ import annotations

import argparse
import math
import sys

from .exit_status import BAD_INPUT


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error and status 2 (``--help`` still prints usage).
    ``label`` starts the line: ``abgs`` for the command's parts, a node's name for a
    node executable."""

    def __init__(self, *args, label: str = "abgs", **kwargs):
        super().__init__(*args, **kwargs)
        self.label = label

    def error(self, message: str):  # noqa: D102 - argparse's hook
        head = (
            f"{self.label}: error:"
            if self.label == self.prog
            else f"{self.label}: error: {self.prog}:"
        )
        print(f"{head} {message}", file=sys.stderr)
        sys.exit(BAD_INPUT)


def _number(text: str, kind):
    try:
        value = kind(text.strip())
    except (TypeError, ValueError):
        try:
            as_float = float(text.strip())  # 1e3 for an int argument
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if kind is int and math.isfinite(as_float) and as_float.is_integer():
            return int(as_float)
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def number(
    minimum: float | None = None,
    maximum: float | None = None,
    kind=float,
    exclusive_minimum: bool = False,
):
    """argparse ``type=`` for a finite number in [minimum, maximum]."""

    def parse(text: str):
        value = _number(text, kind)
        low_ok = minimum is None or (value > minimum if exclusive_minimum else value >= minimum)
        if not low_ok or (maximum is not None and value > maximum):
            left = "(" if exclusive_minimum else "["
            lo = "-inf" if minimum is None else f"{minimum:g}"
            hi = "inf" if maximum is None else f"{maximum:g}"
            raise argparse.ArgumentTypeError(f"{text!r} is not in {left}{lo}, {hi}]")
        return value

    parse.__name__ = "number" if kind is float else "whole number"
    return parse


def name_list(text: str) -> list[str]:
    """argparse ``type=`` for ``a,b,c``: no empty list, no empty item."""
    items = [item.strip() for item in text.split(",")]
    if not text.strip() or any(not item for item in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of names, got {text!r}")
    return items


#: the graph engine's layouts (ros/tools/launcher.py LAYOUTS; named here so that the
#: command line is built without importing the launcher)
LAYOUT_NAMES = ("composed", "split", "processes")
DEFAULT_LAYOUT = LAYOUT_NAMES[0]


def jobs_arg(p, flag: str = "--jobs", help: str = "local worker processes") -> None:
    """``--jobs N``: worker processes, 1 to 4096, default the cores."""
    import os

    p.add_argument(
        flag,
        type=number(1, 4096, kind=int),
        default=os.cpu_count() or 1,
        help=f"{help} (default: the cores)",
    )


def layout_arg(p) -> None:
    p.add_argument(
        "--layout",
        choices=LAYOUT_NAMES,
        help="graph engine: how the four nodes share processes: composed (one process, "
        "the fastest; the default), split (plant and controllers / recorder), "
        "processes (one each, as ros2 run gives)",
    )


def selected_layout(args) -> str:
    """The graph engine's layout; BadInput when one is given for the in-process engine
    (it would be ignored, and the user would believe the run used it)."""
    if args.layout is not None and args.engine != "graph":
        from .errors import BadInput

        raise BadInput(f"--layout {args.layout}: applies to --engine graph only")
    return args.layout or DEFAULT_LAYOUT


def live_args(p, what: str = "the run") -> None:
    """``--live [HOST:PORT]`` and ``--live-wait S`` (io/live.py) of ``abgs run`` and
    ``abgs replay``."""
    from .io.live import DEFAULT_ADDRESS, parse_address

    p.add_argument(
        "--live",
        nargs="?",
        const=DEFAULT_ADDRESS,
        type=parse_address,
        metavar="HOST:PORT",
        help=f"stream {what} to Foxglove over WebSocket (default {DEFAULT_ADDRESS}: "
        "loopback; another address only when named)",
    )
    p.add_argument(
        "--live-wait",
        type=number(0.0, 86400.0),
        default=0.0,
        metavar="S",
        help="with --live: hold the start until a viewer subscribed to every channel, and "
        "the end until it left, at most S seconds each (then a start fails); 0 (default): "
        "start at once",
    )
