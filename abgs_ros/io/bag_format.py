"""What makes an MCAP file a rosbag2 bag: the names, QoS strings and metadata.yaml conventions.

Shared by :mod:`.bag_writer` (which writes them) and :mod:`.bag_reader` (which raises
:class:`BagError`); the layout itself is described in :mod:`.bag`.
"""

from __future__ import annotations

from typing import Any

import yaml
from mcap import __version__ as _MCAP_VERSION

#: ``rosbag2_bagfile_information.version`` written (rosbag2 in Jazzy and Kilted writes 9:
#: ``offered_qos_profiles`` is a YAML sequence in metadata.yaml, enum values as names).
METADATA_VERSION = 9
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
# the header's library string names bag.py, where the writer lived before it was split
# out: bags written today stay byte-identical to the ones written before
LIBRARY = f"abgs_ros bag.py (mcap-python {_MCAP_VERSION})"

_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE, as offers show


class BagError(ValueError):
    """A path that is not a bag, or a writer used wrongly."""


def qos_profiles_yaml(
    depth: int | None = None,
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
) -> str:
    """The ``offered_qos_profiles`` string for one publisher, as rosbag2 (version 9) writes it.

    ``depth=None`` gives history ``keep_all`` (depth 0); an int gives ``keep_last`` with
    that depth. Deadline, lifespan and liveliness lease are infinite (what a recorded
    default offer shows), liveliness ``automatic``. The result is a YAML sequence of one
    mapping, without trailing newline, like ``YAML::Dump`` in
    ``rosbag2_storage::serialize_rclcpp_qos_vector``.
    """
    if reliability not in ("reliable", "best_effort", "system_default"):
        raise ValueError(
            f"reliability must be reliable, best_effort or system_default: {reliability!r}"
        )
    if durability not in ("volatile", "transient_local", "system_default"):
        raise ValueError(
            f"durability must be volatile, transient_local or system_default: {durability!r}"
        )
    if depth is not None and (not isinstance(depth, int) or depth < 1):
        raise ValueError(f"keep_last depth must be a positive int: {depth!r}")
    profile = {
        "history": "keep_all" if depth is None else "keep_last",
        "depth": 0 if depth is None else depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(_INFINITE),
        "lifespan": dict(_INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False, default_flow_style=False).rstrip("\n")


def parse_qos(offered_qos_profiles: str) -> list[dict[str, Any]]:
    """The QoS string as the list metadata.yaml (version 9) wants; ValueError if not a list."""
    if not offered_qos_profiles.strip():
        return []
    try:
        value = yaml.safe_load(offered_qos_profiles)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not YAML: {exc}") from None
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise ValueError("offered_qos_profiles must be a YAML sequence of mappings")
    return value


def dump_yaml(data: Any) -> str:
    """YAML as metadata.yaml holds it: keys in order, block style, no line folding."""
    return yaml.safe_dump(
        data, sort_keys=False, default_flow_style=False, width=2**31 - 1, allow_unicode=True
    )
