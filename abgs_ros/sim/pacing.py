"""Pacing: hold a run back to wall time, so that a person can watch it live.

``Pacer(pace, period_s).wait(step)`` sleeps until ``step * period_s / pace`` seconds of
wall time have passed since the first call.  ``pace`` 1 is real time, 2 twice as
fast; 0 (or below) never waits.  It only sleeps between steps: what a step computes
does not depend on when it runs, so a paced run gives the same numbers bit for bit.
A run that falls behind (a slow machine) is not made to catch up in a burst: the
schedule restarts from the late step.
"""

from __future__ import annotations

import time


class Pacer:
    def __init__(self, pace: float, period_s: float):
        self.step_wall_s = period_s / pace if pace > 0 else 0.0
        self._origin: tuple[float, int] | None = None  # (wall time, step) of the start

    def wait(self, step: int) -> None:
        if self.step_wall_s <= 0.0:
            return
        now = time.monotonic()
        if self._origin is None:
            self._origin = (now, step)
            return
        start, first = self._origin
        delay = start + (step - first) * self.step_wall_s - now
        if delay > 0:
            time.sleep(delay)
        elif delay < -0.25:  # a quarter second behind: start the schedule afresh
            self._origin = (now, step)


class PaceOnly:
    """A ``watch`` for the in-process engine (sim/engine.py) that only paces the run."""

    def __init__(self, pace: float, period_s: float):
        self.pacer = Pacer(pace, period_s)

    def step(self, series) -> None:
        self.pacer.wait(len(series))
