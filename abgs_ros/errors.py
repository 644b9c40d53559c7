"""The errors every abgs command and node reports as one line, and the exit status of each.

``abgs`` and the node executables catch :class:`AbgsError` and :class:`Interrupted`
at the top and print ``str(exc)`` as one line; the class says the status:

* :class:`BadInput` (2): a parameter, name, file or argument is not acceptable; the
  message names it and what is allowed.
* :class:`RunFailed` (1): an I/O failure (naming the path) or a run that could not
  finish (naming the cause).
* :class:`Interrupted` (128 + signal number: 130 for SIGINT, 143 for SIGTERM, 129 for
  SIGHUP): a signal asked the command to stop.
"""

from __future__ import annotations

import signal

from .exit_status import BAD_INPUT, FAILED


class AbgsError(Exception):
    """Root of every error abgs reports to its user as one line."""

    exit_status = FAILED


class BadInput(AbgsError):
    """Input the user can correct (exit status 2)."""

    exit_status = BAD_INPUT


class RunFailed(AbgsError):
    """An I/O failure or a run that did not complete (exit status 1)."""

    exit_status = FAILED


#: how a run that completed with a controller replaced by its fallback is reported
COMPLETED_ON_FALLBACK = "the run completed on a fallback"


def fallback_message(fallbacks: list[dict]) -> str:
    """One line: the run completed, but not with the controllers it was meant to have
    (metrics.json says so in ``fallbacks``; ``abgs run``, the plant and the recorder exit 1)."""
    parts = [
        f"{f.get('controller')} replaced by {f.get('fallback')} at t = {f.get('time_s', 0):.3f} s"
        for f in fallbacks
    ]
    return (
        f"{COMPLETED_ON_FALLBACK} ("
        + "; ".join(parts)
        + "): metrics.json describes that run, not the controllers asked for"
    )


class Interrupted(BaseException):
    """A signal asked us to stop; the exit status is 128 + its number.

    Like KeyboardInterrupt it is no Exception, so no ``except Exception`` (ours around
    a bag read or a metric, or a library's) can take the stop for a failure of the work
    it guards: it reaches the command's top, which catches it by name."""

    def __init__(self, signum: int, detail: str = ""):
        self.signum = int(signum)
        text = f"interrupted by {signal.Signals(self.signum).name}"
        super().__init__(f"{text}; {detail}" if detail else text)

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def io_error(exc: OSError, what: str = "") -> RunFailed:
    """A RunFailed naming the path and the cause of an OSError, e.g.
    ``cannot write runs/a/metrics.json: No space left on device``."""
    path = exc.filename if exc.filename is not None else ""
    cause = exc.strerror or str(exc)
    head = f"cannot {what} " if what else ""
    return RunFailed(f"{head}{path}: {cause}" if path else f"{head}{cause}".strip())
