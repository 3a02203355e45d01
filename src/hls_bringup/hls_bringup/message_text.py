"""ROS messages to and from plain data, for the command line (``hls topic echo|pub``).

ros2cli does this with ``rosidl_runtime_py``, which no registry here serves; what the
``hls`` verbs need is small: a message class from its type name, a message as nested dicts
and lists (printed as YAML), and a message filled from such data (parsed from YAML, as
``ros2 topic pub`` takes it). The field names and types come from each generated class's
``get_fields_and_field_types()``.
"""

from __future__ import annotations

import array
import importlib
from typing import Any, Dict, Mapping

import yaml

from hls_common.errors import ParameterError
from hls_common.validation import integer, is_real_number

__all__ = ["message_class", "message_to_data", "fill_message", "yaml_text"]


def message_class(type_name: str, parameter: str = "type") -> type:
    """The class of ``type_name`` (``std_msgs/msg/Float64``, or ``std_msgs/Float64``).

    Raises
    ------
    ParameterError
        Naming ``parameter``: not of the form ``package/msg/Type``, or not installed.
    """
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ParameterError(parameter, f"expects a message type package/msg/Type, got {type_name!r}")
    package, _, name = parts
    try:
        module = importlib.import_module(f"{package}.msg")
        cls = getattr(module, name)
    except (ImportError, AttributeError):
        raise ParameterError(parameter, f"message type {type_name!r} is not installed") from None
    if not hasattr(cls, "get_fields_and_field_types"):
        raise ParameterError(parameter, f"{type_name!r} is not a message type")
    return cls


def message_to_data(message: Any) -> Dict[str, Any]:
    """``message`` as nested dicts (fields in order), lists and plain numbers and strings."""
    return {name: _to_data(getattr(message, name)) for name in message.get_fields_and_field_types()}


def _to_data(value: Any) -> Any:
    if hasattr(value, "get_fields_and_field_types"):
        return message_to_data(value)
    if isinstance(value, bytes):  # an octet (DiagnosticStatus.level) is one byte: a number
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, (list, tuple, array.array)):
        return [_to_data(item) for item in value]
    if hasattr(value, "tolist"):  # a NumPy array of a fixed-size field
        return value.tolist()
    return value


def fill_message(message: Any, data: Mapping[str, Any], path: str = "") -> Any:
    """Set the fields of ``message`` named in ``data`` (nested for nested messages); returns it.

    Raises
    ------
    ParameterError
        Naming the field (``header.stamp.sec``): not a field of the message, or a value its
        type refuses (the generated setter's own check, with its reason).
    """
    if not isinstance(data, Mapping):
        raise ParameterError(path or "values", f"expects a mapping of field names, got {data!r}")
    fields = message.get_fields_and_field_types()
    for name, value in data.items():
        where = f"{path}.{name}" if path else str(name)
        if name not in fields:
            raise ParameterError(
                where, f"is not a field of {type(message).__name__} (its fields: {', '.join(fields)})"
            )
        current = getattr(message, name)
        if hasattr(current, "get_fields_and_field_types"):
            fill_message(current, value, where)
            continue
        if "/" in fields[name]:  # a sequence or array of messages: each item from its mapping
            value = _message_items(fields[name], value, where)
        else:
            value = _plain_value(fields[name], value, where)
        try:
            setattr(message, name, value)
        except (AssertionError, TypeError, ValueError) as exc:
            raise ParameterError(where, f"{value!r} does not fit {fields[name]} ({exc})") from None
    return message


#: Integer field types and their ranges.
_INTEGER_RANGES = {
    f"{sign}int{bits}": ((0, 2**bits - 1) if sign else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1))
    for sign in ("", "u")
    for bits in (8, 16, 32, 64)
}
_INTEGER_RANGES.update({"char": (0, 255), "octet": (0, 255), "byte": (0, 255)})


def _plain_value(field_type: str, value: Any, where: str) -> Any:
    """``value`` checked and converted for a field of a plain type or a sequence or array of
    one (the generated setters check types only when ``ROS_PYTHON_CHECK_FIELDS`` is set)."""
    if field_type.startswith("sequence<") or field_type.endswith("]"):
        inner = (
            field_type[len("sequence<") :].split(",")[0].rstrip(">")
            if field_type.startswith("sequence<")
            else field_type.split("[")[0]
        )
        if not isinstance(value, list):
            raise ParameterError(where, f"{value!r} does not fit {field_type} (expects a list)")
        items = [_plain_value(inner, item, f"{where}[{i}]") for i, item in enumerate(value)]
        return b"".join(items) if inner in ("octet", "byte") else items
    base = field_type.split("<")[0]
    if base in ("double", "float"):
        if not is_real_number(value):
            raise ParameterError(where, f"{value!r} does not fit {field_type} (a number)")
        return float(value)  # NaN and infinity pass: a test of a node may send them on purpose
    if base in _INTEGER_RANGES:
        low, high = _INTEGER_RANGES[base]
        number = integer(where, value, minimum=low, maximum=high, error=_misfit(field_type))
        return bytes([number]) if base in ("octet", "byte") else number
    if base == "boolean":
        if not isinstance(value, bool):
            raise ParameterError(where, f"{value!r} does not fit boolean (true or false)")
        return value
    if base in ("string", "wstring"):
        if not isinstance(value, str):
            raise ParameterError(where, f"{value!r} does not fit {field_type} (a string)")
        return value
    return value


def _misfit(field_type: str):
    return lambda where, message: ParameterError(where, f"does not fit {field_type}: {message}")


def _message_items(field_type: str, value: Any, where: str) -> list:
    """The items of a field of type ``sequence<pkg/Type>`` (or ``pkg/Type[n]``), each a
    message filled from its mapping."""
    if not isinstance(value, list):
        raise ParameterError(where, f"expects a list, got {value!r}")
    inner = (
        field_type[len("sequence<") :].split(",")[0].rstrip(">")
        if field_type.startswith("sequence<")
        else field_type.split("[")[0]
    )
    item_class = message_class(inner, where)
    return [fill_message(item_class(), item, f"{where}[{i}]") for i, item in enumerate(value)]


def yaml_text(data: Any, flow: bool = False) -> str:
    """``data`` as YAML without a trailing newline: a scalar as its plain text (``2``, not
    ``2\\n...``), a mapping block style unless ``flow``, lists of numbers inline."""
    text = yaml.safe_dump(data, sort_keys=False, width=100, default_flow_style=True if flow else None).rstrip(
        "\n"
    )
    return text[:-3].rstrip("\n") if text.endswith("\n...") else text
