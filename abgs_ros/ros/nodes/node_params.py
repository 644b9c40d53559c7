"""Declare every configuration key as a ROS parameter with a descriptor, read them back
and validate them into the same Config the in-process engine uses.

Defaults are the package's config/*.yaml; ``--ros-args --params-file F`` and
``-p key:=value`` override them as usual in ROS 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ...model.params import MODES, Config, ConfigError, load_config, load_flat, spec_for

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}

#: run-level parameters every node of the graph shares
RUN_PARAMETERS = {
    "run.scenario": ("straight_dry", "scenario name (see `abgs scenarios`)"),
    "run.mode": ("integrated", "controller mode: " + ", ".join(MODES)),
}


def _descriptor(key: str, value: Any) -> ParameterDescriptor:
    spec = spec_for(key)
    d = ParameterDescriptor(name=key, type=_TYPES[type(value)])
    if spec is None:
        return d
    unit = f" [{spec.unit}]" if spec.unit and spec.unit != "-" else ""
    d.description = f"{spec.description}{unit}; allowed: {spec.allowed()}"
    if spec.kind == "float" and spec.minimum is not None and spec.maximum is not None:
        d.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0
            )
        ]
    elif spec.kind == "int" and spec.minimum is not None and spec.maximum is not None:
        d.integer_range = [
            IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=0)
        ]
    return d


def _check_node_value(key: str, value: Any) -> None:
    """A node's own number (timeouts, waits, pace) is finite and not negative, and a
    period is more than 0: else ConfigError naming the key (a NaN timeout ended in a
    traceback from the watchdog's timer, a negative one in a misleading error)."""
    if not isinstance(value, float):
        return
    positive = key.endswith("_period_s")
    if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        allowed = "a finite number > 0" if positive else "a finite number >= 0"
        raise ConfigError(key, f"{value!r} is not allowed; allowed: {allowed}")


@dataclass
class Declared:
    """What a node was given: the validated Config, the run values (run.* and the
    node's own keys), and every declared value beside the package defaults (what the
    run handshake compares with the plant's)."""

    config: Config
    run: dict[str, Any]
    values: dict[str, Any]
    defaults: dict[str, Any]


def declare_config(node, extra: dict[str, tuple[Any, str]] | None = None) -> Declared:
    """Declare all parameters on ``node``; return them validated.

    Raises ConfigError (one line, naming the key) on any bad value.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    flat = load_flat()
    values: dict[str, Any] = {}
    for key, default in flat.items():
        try:
            values[key] = node.declare_parameter(key, default, _descriptor(key, default)).value
        except InvalidParameterTypeException as exc:
            raise ConfigError(
                key, f"wrong type ({exc}); write floats with a decimal point"
            ) from None
        except InvalidParameterValueException:
            raise ConfigError(key, f"out of range; allowed: {spec_for(key).allowed()}") from None
    run: dict[str, Any] = {}
    for key, (default, description) in {**RUN_PARAMETERS, **(extra or {})}.items():
        descriptor = ParameterDescriptor(
            name=key, type=_TYPES[type(default)], description=description
        )
        try:
            run[key] = node.declare_parameter(key, default, descriptor).value
        except InvalidParameterTypeException as exc:
            raise ConfigError(key, f"wrong type ({exc})") from None
        _check_node_value(key, run[key])
    config = load_config(flat=values)
    config.scenario(run["run.scenario"])
    if run["run.mode"] not in MODES:
        raise ConfigError(
            "run.mode", f"unknown mode {run['run.mode']!r}; allowed: {', '.join(MODES)}"
        )
    check_no_unknown(node, flat)
    defaults = {**flat, **{k: d for k, (d, _) in RUN_PARAMETERS.items()}}
    own = {**values, **{k: run[k] for k in RUN_PARAMETERS}}
    return Declared(config, run, own, defaults)


def node_keys() -> set[str]:
    """Every node-local key of the package's nodes (a parameter file for the whole graph
    gives each node the others' keys too)."""
    from . import plant_node, recorder_node, steering_controller_node

    keys = set(RUN_PARAMETERS)
    for module in (plant_node, recorder_node, steering_controller_node):
        keys.update(module.EXTRA_PARAMETERS)
    return keys


def check_no_unknown(node, flat: dict[str, Any]) -> None:
    """ConfigError for a parameter given to ``node`` (``-p``, a parameter file) that no
    node of the package declares but that is named like ours: a misspelt key
    (``vehicle.mas_kg``) was ignored, and the run went on with the default, exit 0.
    Keys of other packages (another first name) are left alone, as ROS 2 leaves any
    parameter a node does not declare."""
    from ..transport.rclpy_adapter import parameter_overrides

    known = set(flat) | node_keys()
    ours = {key.split(".")[0] for key in known} | {"slip_controller"}
    for key in sorted(parameter_overrides(node)):
        if node.has_parameter(key) or key in known or key.split(".")[0] not in ours:
            continue
        raise ConfigError(key, "unknown parameter; see config/*.yaml for the keys")
