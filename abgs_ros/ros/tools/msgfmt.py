"""Message text in the style of ``ros2 topic echo``, without rosidl_runtime_py.

rosidl_runtime_py (what ros2cli uses) is not on PyPI, so this module walks a
message's ``get_fields_and_field_types()`` itself and feeds PyYAML the same
ordered mapping with the same dump options (block style, no line wrapping,
``allow_unicode``), which gives the same text: nested fields indented two
spaces, arrays as ``- item`` lists, strings and arrays longer than
``truncate_length`` (echo's default: 128) cut with ``...``, and ``---``
after every message.

No rclpy import at module level: it works on any generated message class.
"""

from __future__ import annotations

import array
import importlib
import sys
from collections import OrderedDict
from typing import Any

import yaml

#: ``ros2 topic echo``'s default ``--truncate-length``
DEFAULT_TRUNCATE_LENGTH = 128

SEPARATOR = "---"


class _EchoDumper(yaml.SafeDumper):
    """SafeDumper that writes OrderedDicts as plain mappings in field order."""


def _represent_ordered(dumper, data):
    return dumper.represent_mapping("tag:yaml.org,2002:map", list(data.items()))


_EchoDumper.add_representer(OrderedDict, _represent_ordered)
# ros2cli dumps with the default Dumper, which writes tuples as !!python/tuple;
# messages hold no tuples, but keep the text plain if one turns up.
_EchoDumper.add_representer(tuple, lambda d, v: d.represent_list(list(v)))


def _is_message(value: Any) -> bool:
    return hasattr(type(value), "get_fields_and_field_types")


def _is_numpy(value: Any) -> bool:
    return type(value).__module__ == "numpy"


def _convert(value: Any, truncate_length: int | None) -> Any:
    """One field value -> str/int/float/bool/list/OrderedDict, as ros2cli does."""
    if isinstance(value, bytes):
        text = "".join(chr(c) for c in value)
        if truncate_length is not None and len(value) > truncate_length:
            text = text[:truncate_length] + "..."
        return text
    if isinstance(value, str):
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if _is_numpy(value) and getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        return value.item()  # numpy scalar (np.float64 is also a float)
    if isinstance(value, (bool, int, float)):
        return value
    if _is_message(value):
        return _message_to_ordered(value, truncate_length)
    if isinstance(value, (list, tuple, array.array)) or (
        _is_numpy(value) and hasattr(value, "tolist") and getattr(value, "ndim", 0) > 0
    ):
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        out = [_convert(v, truncate_length) for v in items]
        if cut:
            out.append("...")
        return out
    if isinstance(value, dict):
        return OrderedDict(
            (_convert(k, None), _convert(v, truncate_length)) for k, v in value.items()
        )
    return value


def _message_to_ordered(msg: Any, truncate_length: int | None) -> OrderedDict:
    out = OrderedDict()
    for name in msg.get_fields_and_field_types():
        out[name] = _convert(getattr(msg, name, None), truncate_length)
    return out


def message_to_dict(msg: Any) -> dict:
    """Nested plain dict of a message: field order kept, no truncation.

    Scalars become Python bool/int/float/str (``byte``/``char`` as in ros2cli:
    bytes become text), arrays and sequences become lists, nested messages dicts.
    """

    def plain(value):
        if isinstance(value, OrderedDict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value

    return plain(_message_to_ordered(msg, None))


def message_to_yaml(msg: Any, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH) -> str:
    """The YAML block ``ros2 topic echo`` prints for one message (no separator).

    Ends with a newline. ``truncate_length=None`` is echo's ``--full-length``.
    """
    data = _message_to_ordered(msg, truncate_length)
    if not data:  # a message without fields: ros2cli prints '{}'
        return "{}\n"
    return yaml.dump(
        data, Dumper=_EchoDumper, allow_unicode=True, width=sys.maxsize, default_flow_style=False
    )


def format_message(msg: Any, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH) -> str:
    """One message as ``ros2 topic echo`` prints it: the YAML block, then ``---``."""
    return message_to_yaml(msg, truncate_length) + SEPARATOR + "\n"


def format_messages(msgs, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH) -> str:
    """Several messages, each followed by ``---``."""
    return "".join(format_message(m, truncate_length) for m in msgs)


def split_type_name(type_name: str) -> tuple:
    """'std_msgs/msg/Float64' or 'std_msgs/Float64' -> ('std_msgs', 'msg', 'Float64')."""
    parts = [p for p in type_name.strip().split("/")]
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] not in ("msg", "srv", "action"):
        raise ValueError(f"invalid message type name {type_name!r} (expected 'package/msg/Type')")
    return tuple(parts)


def get_message_class(type_name: str):
    """Import and return the message class for 'std_msgs/msg/Float64'.

    Raises ValueError for a malformed name, ImportError when the interface
    package or type is not installed.
    """
    package, kind, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ImportError as exc:
        raise ImportError(f"cannot import {package}.{kind} for {type_name}: {exc}") from exc
    try:
        cls = getattr(module, name)
    except AttributeError:
        raise ImportError(f"{package}.{kind} has no type {name!r}") from None
    if kind == "msg" and not _is_message_class(cls):
        raise ImportError(f"{type_name} is not a message type")
    return cls


def _is_message_class(cls) -> bool:
    return isinstance(cls, type) and hasattr(cls, "get_fields_and_field_types")
