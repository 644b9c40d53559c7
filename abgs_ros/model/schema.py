"""What a parameter may be: :class:`ParamSpec` (type, range or choices, unit, description)
and :class:`ConfigError`, the one-line report of a value it refuses.

The tables of specs live beside it, by layer: :mod:`.schema_plant` (vehicle, tyre,
suspension, actuator, simulation, surfaces, scenarios) and :mod:`.schema_control`
(slip and steering controllers).  Defaults live in ``config/*.yaml``, never here
(docs/model.md section 1: every number is data in config/); :mod:`.params` loads the
files and checks every value against its spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import BadInput

#: the controller modes (run.mode), here so the abgs command can name them without
#: loading the model
MODES = ("none", "abs", "steer", "integrated")


class ConfigError(BadInput, ValueError):
    """A configuration problem; ``str()`` is one line naming the key and what is allowed."""

    def __init__(self, key: str, message: str):
        self.key, self.message = key, message
        # a key read from a file may hold a newline; the report must stay one line
        shown = repr(key) if isinstance(key, str) and not key.isprintable() else key
        super().__init__(f"{shown}: {message}" if key else message)

    def __reduce__(self):  # compare's workers send it back pickled: keep both arguments
        return (type(self), (self.key, self.message))


def _shown(value: Any, limit: int = 60) -> str:
    """repr() of a refused value, cut so that a pasted blob does not flood the line."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _as_number(text: str) -> int | float | None:
    """A string Python or YAML 1.2 reads as a number (1e3, 1_500, +3, .5, nan, -.inf), or None."""
    text = text.strip()
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}.get(
        text.lower()
    )


def _finite_float(value: int) -> float | None:
    try:
        return float(value)
    except OverflowError:
        return None


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` is 'float', 'int', 'bool' or 'str'."""

    key: str
    kind: str
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind in ("float", "int"):
            lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:g}"
            left = "(" if self.exclusive_minimum else "["
            return f"a {'number' if self.kind == 'float' else 'whole number'} in {left}{lo}, {hi}]"
        return "true or false" if self.kind == "bool" else "a string"

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to the spec's type, or raise ConfigError."""
        unit = f" ({self.unit})" if self.unit else ""
        bad = ConfigError(self.key, f"got {_shown(value)}; allowed: {self.allowed()}{unit}")
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            raise bad
        if self.kind == "str":
            if not isinstance(value, str):
                raise bad
            if self.choices is not None and value not in self.choices:
                raise bad
            return value
        # --set and quoted YAML: '1e3' is as much a number as 1e3
        if isinstance(value, str) and (parsed := _as_number(value)) is not None:
            value = parsed
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        number: int | float
        if isinstance(value, int) and self.kind == "int":
            number = value  # exact: float() of a 400-digit integer would overflow
        else:
            as_float = _finite_float(value) if isinstance(value, int) else value
            if as_float is None:  # an integer beyond any float is out of every range
                raise bad
            if not math.isfinite(as_float):
                raise ConfigError(
                    self.key,
                    f"got {_shown(value)}, not a finite number; allowed: {self.allowed()}{unit}",
                )
            if self.kind == "int":
                if not as_float.is_integer():
                    raise bad
                as_float = int(as_float)
            number = as_float
        if self.minimum is not None and (
            number < self.minimum or (self.exclusive_minimum and number == self.minimum)
        ):
            raise bad
        if self.maximum is not None and number > self.maximum:
            raise bad
        return number


# The tables' shorthands.  Ranges are physical plausibility bounds, wide enough for any car.
def real(key, unit, desc, lo=None, hi=None, positive=False) -> ParamSpec:
    """A float in [lo, hi], or in (lo, hi] when ``positive``."""
    return ParamSpec(key, "float", unit, desc, lo, hi, exclusive_minimum=positive)


def positive(key, unit, desc, hi) -> ParamSpec:
    """A float in (0, hi]: the most common range, a physical quantity that must not vanish."""
    return ParamSpec(key, "float", unit, desc, 0.0, hi, exclusive_minimum=True)


def string(key, desc, choices=None) -> ParamSpec:
    """A string, one of ``choices`` when they are given."""
    return ParamSpec(key, "str", "", desc, choices=choices)
