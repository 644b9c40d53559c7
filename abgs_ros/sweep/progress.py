"""A sweep's progress on stderr: a bar on a terminal, plain lines elsewhere.

On a terminal (and not under ``CI=true``) one line redrawn at most ten times a second::

    [##########..........] 5012/10000 runs, 3 failed, 19.8 runs/s, ETA 4 min 12 s

elsewhere (a pipe, a log, CI) a plain line every 10 % of the runs or 30 s, whichever
comes first, and one at the end.
"""

from __future__ import annotations

import os
import sys
import time
from typing import TextIO

BAR_WIDTH = 20
REDRAW_S = 0.1
LINE_EVERY_S = 30.0


def _duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    minutes, rest = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {rest} s"
    return f"{minutes // 60} h {minutes % 60} min"


def interactive(stream: TextIO) -> bool:
    return stream.isatty() and os.environ.get("CI", "").lower() not in ("true", "1")


class Progress:
    """``update(failed)`` once per finished run; ``finish()`` at the end."""

    def __init__(self, total: int, done_before: int = 0, stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        self.total, self.before = total, done_before
        self.now = 0  # runs finished by this invocation
        self.failed = 0
        self.start = time.monotonic()
        self.tty = interactive(self.stream)
        self._drawn = 0.0
        self._line_at = (0, self.start)  # runs and time of the last plain line

    @property
    def rate(self) -> float:
        elapsed = time.monotonic() - self.start
        return self.now / elapsed if elapsed > 0 else 0.0

    def text(self) -> str:
        done = self.before + self.now
        left = self.total - done
        rate = self.rate
        eta = f"ETA {_duration(left / rate)}" if rate > 0 and left else "ETA -"
        return f"{done}/{self.total} runs, {self.failed} failed, {rate:.1f} runs/s, {eta}"

    def update(self, failed: bool) -> None:
        self.now += 1
        self.failed += bool(failed)
        clock = time.monotonic()
        if self.tty:
            if clock - self._drawn >= REDRAW_S or self.before + self.now == self.total:
                self._drawn = clock
                done = (self.before + self.now) / max(self.total, 1)
                filled = int(BAR_WIDTH * done)
                bar = "#" * filled + "." * (BAR_WIDTH - filled)
                self.stream.write(f"\r[{bar}] {self.text()}\x1b[K")
                self.stream.flush()
            return
        runs, at = self._line_at
        step = max(self.total // 10, 1)
        if self.now - runs >= step or clock - at >= LINE_EVERY_S:
            self._line_at = (self.now, clock)
            print(f"abgs sweep: {self.text()}", file=self.stream, flush=True)

    def finish(self) -> None:
        if self.tty and self.now:
            self.stream.write("\n")
        elapsed = time.monotonic() - self.start
        print(
            f"abgs sweep: {self.now} runs in {_duration(elapsed)} ({self.rate:.2f} runs/s), "
            f"{self.failed} failed",
            file=self.stream,
            flush=True,
        )
