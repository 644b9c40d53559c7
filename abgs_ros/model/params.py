"""Parameters as data: the YAML loader and the validated configuration.

Every number the simulator uses comes from ``config/*.yaml`` (ROS 2 parameter-file
form, ``/**: ros__parameters: ...``), so the same files feed the in-process engine
and the nodes.  Defaults live in the YAML, never in the code (docs/model.md section 1:
every number is data in config/).  The parts:

* :mod:`.schema`: :class:`ParamSpec` (type, range or choices, unit, description of a key)
  and :class:`ConfigError`;
* :mod:`.schema_plant`, :mod:`.schema_control`: the tables of specs;
* :mod:`.sections`: :class:`Config` and its sections, the dataclasses a run reads;
* this module: reading parameter files and ``--set`` overrides, and :func:`load_config`,
  which checks every value once against its spec and builds the :class:`Config`; a bad
  value raises :class:`ConfigError` naming the key and what is allowed.

Every name of those modules that the rest of the package uses is importable from here.
"""

from __future__ import annotations

import dataclasses
import os
import re
import stat
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from .schema import MODES, ConfigError, ParamSpec
from .schema_control import CONTROL_SPECS
from .schema_estimator import ESTIMATOR_SPECS
from .schema_plant import PLANT_SPECS, SCENARIO_SPECS, SURFACE_SPECS
from .schema_sensors import SENSING_SPECS
from .sections import (
    Actuator,
    Config,
    Scenario,
    Sensing,
    SimSettings,
    SlipControl,
    SpeedEstimation,
    SteeringControl,
    SurfaceParams,
    Suspension,
    Tyre,
    Vehicle,
)

__all__ = [
    "CONFIG_FILES",
    "FIXED_SPECS",
    "MAX_PARAMETERS",
    "MAX_PARAMETER_FILE_BYTES",
    "MODES",
    "SCENARIO_SPECS",
    "SURFACE_SPECS",
    "Actuator",
    "Config",
    "ConfigError",
    "ParamSpec",
    "Scenario",
    "Sensing",
    "SimSettings",
    "SlipControl",
    "SpeedEstimation",
    "SteeringControl",
    "SurfaceParams",
    "Suspension",
    "Tyre",
    "Vehicle",
    "default_config_dir",
    "default_config_files",
    "flatten",
    "load_config",
    "load_flat",
    "parameter_file",
    "parse_override",
    "read_parameter_file",
    "spec_for",
    "with_overrides",
]

#: a parameter file is a few kB; anything this big is a wrong path, refused before reading
MAX_PARAMETER_FILE_BYTES = 1 << 20
#: aliases can make a small file expand into millions of keys; the schema has a few hundred
MAX_PARAMETERS = 100_000
CONFIG_FILES = (
    "vehicle.yaml",
    "surfaces.yaml",
    "controllers.yaml",
    "scenarios.yaml",
    "sensors.yaml",
)

#: the keys with a fixed name (the others are ``surfaces.NAME.x`` and ``scenarios.NAME.x``)
FIXED_SPECS: tuple[ParamSpec, ...] = (
    *PLANT_SPECS,
    *CONTROL_SPECS,
    *SENSING_SPECS,
    *ESTIMATOR_SPECS,
)


# ---------------------------------------------------------------------- loading
def default_config_dir() -> Path:
    """config/ of this source tree, or share/abgs_ros/config of an installed package."""
    here = Path(__file__).resolve().parents[2] / "config"
    if (here / CONFIG_FILES[0]).is_file():
        return here
    try:  # installed by colcon: share/abgs_ros/config
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("abgs_ros")) / "config"
    except Exception:  # noqa: BLE001 - ament_index absent or package not installed
        return here


def default_config_files() -> list[Path]:
    directory = Path(os.environ.get("ABGS_CONFIG_DIR", default_config_dir()))
    return [directory / name for name in CONFIG_FILES]


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to dotted keys, as ROS 2 does with parameter files."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
        if len(flat) > MAX_PARAMETERS:  # stop alias expansion before it eats the memory
            raise ConfigError("", f"more than {MAX_PARAMETERS} parameters")
    return flat


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, plus the floats of YAML 1.2 (and of rcl's parameter parser)
    that YAML 1.1 reads as strings: 1e3, 1E3, 1.0e3; a key given twice in one mapping
    is an error (PyYAML keeps the last silently: one of the two values is a mistake)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: set = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # ``<<: *base`` then a key: an override, as YAML means it
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:
                    continue  # an unhashable key: the base class says so
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"key {key!r} given twice",
                        key_node.start_mark,
                    )
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."),
)


def _yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def _one_line(text: Any) -> str:
    return " ".join(str(text).split())


def _read_text(path: Path) -> str:
    """The file's text; a directory, a huge file or non-UTF-8 bytes is a ConfigError."""
    limit = MAX_PARAMETER_FILE_BYTES
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(str(path), "is a directory, not a parameter file")
        if info.st_size > limit:
            raise ConfigError(
                str(path),
                f"{info.st_size} bytes; a parameter file may have at most {limit} bytes (1 MiB)",
            )
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)  # a pipe or device has no size to check
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read parameter file ({exc.strerror})") from None
    if len(data) > limit:
        raise ConfigError(str(path), f"a parameter file may have at most {limit} bytes (1 MiB)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            str(path), f"not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r})"
        ) from None


def read_parameter_file(path: Path) -> dict[str, Any]:
    """Read a ROS 2 parameter file; merge every node section's ``ros__parameters``."""
    path = Path(path)
    text = _read_text(path)
    try:
        document = _yaml_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or exc
        raise ConfigError(str(path), f"malformed YAML{where}: {_one_line(problem)}") from None
    except RecursionError:
        raise ConfigError(str(path), "malformed YAML: nested too deeply") from None
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ConfigError(
            str(path), "a parameter file must map node names to {ros__parameters: ...}"
        )
    flat: dict[str, Any] = {}
    for node, section in document.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ConfigError(
                f"{path}:{node}", "expected a 'ros__parameters' mapping under each node name"
            )
        params = section["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}:{node}.ros__parameters", "expected a mapping")
        try:
            flat.update(flatten(params))
        except RecursionError:  # aliases can nest a mapping in itself
            raise ConfigError(str(path), "parameters nested too deeply") from None
        except ConfigError as exc:
            raise ConfigError(str(path), exc.message) from None
    return flat


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` from ``--set``; the value is read as YAML (numbers, true/false, strings)."""
    if "=" not in text:
        raise ConfigError(text, "--set takes key=value, e.g. vehicle.mass_kg=1600")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(text, "--set takes key=value with a key, e.g. vehicle.mass_kg=1600")
    try:
        value = _yaml_load(raw) if raw.strip() else ""
    except (yaml.YAMLError, RecursionError):
        value = raw
    return key, value


def spec_for(
    key: str, surfaces: Iterable[str] = (), scenarios: Iterable[str] = ()
) -> ParamSpec | None:
    """The spec of a dotted key (fixed, ``surfaces.NAME.x`` or ``scenarios.NAME.x``)."""
    for spec in FIXED_SPECS:
        if spec.key == key:
            return spec
    parts = key.split(".")
    if len(parts) == 3 and parts[0] in ("surfaces", "scenarios"):
        table = SURFACE_SPECS if parts[0] == "surfaces" else SCENARIO_SPECS
        for spec in table:
            if spec.key == parts[2]:
                return dataclasses.replace(spec, key=key)
    return None


def load_flat(
    files: Iterable[Path] | None = None, overrides: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """config/*.yaml, then each of ``files`` on top (later files win), then ``overrides``."""
    flat: dict[str, Any] = {}
    for path in [*default_config_files(), *(files or [])]:
        flat.update(read_parameter_file(Path(path)))
    return with_overrides(flat, overrides)


def with_overrides(
    flat: Mapping[str, Any], overrides: Mapping[str, Any] | Iterable[tuple[str, Any]] | None
) -> dict[str, Any]:
    """A copy of ``flat`` with ``overrides`` set; a key neither has nor any spec names is
    a ConfigError (``abgs sweep`` lays each run's values on one loaded base this way)."""
    out = dict(flat)
    pairs = overrides.items() if isinstance(overrides, Mapping) else (overrides or ())
    for key, value in pairs:
        if key not in out and spec_for(key) is None:
            raise ConfigError(key, "unknown parameter; see config/*.yaml for the keys")
        out[key] = value
    return out


def load_config(
    files: Iterable[Path] | None = None,
    overrides: Mapping[str, Any] | None = None,
    flat: Mapping[str, Any] | None = None,
) -> Config:
    """Load, merge and validate.  Raises ConfigError on the first problem."""
    if flat is None:
        flat = load_flat(files, overrides)
    checked = _checked(flat)
    surface_names = _names(checked, "surfaces")
    surfaces = _table(checked, SurfaceParams, "surfaces", surface_names)
    scenarios = _table(checked, Scenario, "scenarios", _names(checked, "scenarios"))
    _check_scenario_surfaces(scenarios, surfaces, surface_names)
    config = Config(
        vehicle=_section(checked, Vehicle, "vehicle"),
        tyre=_section(checked, Tyre, "tyre"),
        suspension=_section(checked, Suspension, "suspension"),
        actuator=_section(checked, Actuator, "actuator"),
        sim=_section(checked, SimSettings, "sim"),
        slip=_section(checked, SlipControl, "slip"),
        steering=_section(checked, SteeringControl, "steering"),
        sensing=_section(checked, Sensing, "sensing"),
        speed_estimator=_section(checked, SpeedEstimation, "speed_estimator"),
        surfaces=surfaces,
        scenarios=scenarios,
        flat=checked,
    )
    _check_consistency(config)
    return config


def _checked(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Every key of ``flat`` checked against its spec, in the order of ``flat``."""
    flat = dict(flat)
    # scenario selection and mode travel with node parameters; they are not physics
    for extra in ("run.scenario", "run.mode", "run.surface_known", "use_sim_time"):
        flat.pop(extra, None)
    checked: dict[str, Any] = {}
    for key, value in flat.items():
        spec = spec_for(key)
        if spec is None:
            raise ConfigError(key, "unknown parameter; see config/*.yaml for the keys")
        checked[key] = spec.check(value)
    return checked


def _names(checked: Mapping[str, Any], table: str) -> list[str]:
    """The NAMEs of ``TABLE.NAME.x`` keys, sorted."""
    return sorted(
        {k.split(".")[1] for k in checked if k.startswith(f"{table}.") and k.count(".") == 2}
    )


def _section(checked: Mapping[str, Any], cls, prefix: str):
    """The dataclass ``cls`` from the keys ``PREFIX.FIELD``; every field must have one."""
    values = {}
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}"
        if key not in checked:
            raise ConfigError(key, "missing; every parameter needs a value in config/")
        values[f.name] = checked[key]
    return cls(**values)


def _table(checked: Mapping[str, Any], cls, prefix: str, names: Iterable[str]) -> dict:
    """{NAME: cls} from the keys ``PREFIX.NAME.FIELD`` (the field ``name`` is NAME)."""
    items = {}
    for name in names:
        values = {"name": name}
        for f in dataclasses.fields(cls):
            if f.name == "name":
                continue
            key = f"{prefix}.{name}.{f.name}"
            if key not in checked:
                raise ConfigError(key, "missing")
            values[f.name] = checked[key]
        items[name] = cls(**values)
    return items


def _check_scenario_surfaces(
    scenarios: Mapping[str, Scenario],
    surfaces: Mapping[str, SurfaceParams],
    surface_names: list[str],
) -> None:
    """Every surface a scenario names exists (``surface_after`` may be '', none)."""
    for sc in scenarios.values():
        for which in ("surface_left", "surface_right", "surface_after"):
            name = getattr(sc, which)
            if which == "surface_after" and name == "":
                continue
            if name not in surfaces:
                raise ConfigError(
                    f"scenarios.{sc.name}.{which}",
                    f"unknown surface {name!r}; allowed: {', '.join(surface_names)}",
                )


def _check_consistency(config: Config) -> None:
    """The rules that tie two keys together, which no single spec can check."""
    v = config.vehicle
    if v.sprung_mass_kg <= 0:
        raise ConfigError("vehicle.mass_kg", "must exceed the two unsprung masses together")
    if config.sim.max_substep_s > config.sim.control_period_s:
        raise ConfigError("sim.max_substep_s", "must not exceed sim.control_period_s")
    for sc in config.scenarios.values():
        # braking that starts when the run is over has nothing to measure
        if sc.brakes and sc.brake_onset_s >= sc.duration_s:
            raise ConfigError(
                f"scenarios.{sc.name}.brake_onset_s",
                f"{sc.brake_onset_s:g} s; allowed: before the scenario's "
                f"duration_s ({sc.duration_s:g} s)",
            )


def parameter_file(config: Config, run: Mapping[str, Any]) -> dict:
    """A ROS 2 parameter-file mapping (``/**: ros__parameters``) that reproduces this
    configuration and these run values on every node; nested as config/*.yaml is."""
    params: dict[str, Any] = {"use_sim_time": True}
    for key, value in {**config.flat, **run}.items():
        branch = params
        *parents, leaf = key.split(".")
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    return {"/**": {"ros__parameters": params}}
