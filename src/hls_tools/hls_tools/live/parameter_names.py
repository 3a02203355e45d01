"""How the live view names ROS parameters for a Foxglove client, and converts their values.

A Foxglove parameter is named ``<node's fully qualified name>.<ROS parameter name>``:
``/ballscrew/design_node.weight.preset``, ``/x/hls_controller.feedforward.enabled``. ROS
node names and namespaces hold no dots, so the first dot always ends the node's name.

Values: Foxglove's JSON cannot tell ``1.0`` from ``1``; a value is therefore converted to the
type the ROS parameter has (an integer for a double parameter becomes a double, a list of
integers a double array), and a value that does not fit is refused naming the parameter.
"""

from __future__ import annotations

import math
from typing import Any, Tuple

__all__ = ["qualified_name", "split_name", "ros_value", "native_value", "foxglove_parameter"]

# rcl_interfaces/msg/ParameterType constants (the message's values, without importing it).
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = (
    range(10)
)
_TYPE_NAMES = {
    BOOL: "bool",
    INTEGER: "integer",
    DOUBLE: "double",
    STRING: "string",
    BYTE_ARRAY: "byte array",
    BOOL_ARRAY: "bool array",
    INTEGER_ARRAY: "integer array",
    DOUBLE_ARRAY: "double array",
    STRING_ARRAY: "string array",
}


def qualified_name(node: str, parameter: str) -> str:
    """``('/ballscrew/design_node', 'weight.preset')`` -> ``'/ballscrew/design_node.weight.preset'``."""
    return f"{node}.{parameter}"


def split_name(name: str) -> Tuple[str, str]:
    """The node's fully qualified name and the ROS parameter name of a Foxglove name.

    Raises
    ------
    ValueError
        ``name`` is not of the form ``/<namespace>/<node>.<parameter>``.
    """
    node, dot, parameter = name.partition(".")
    if not (dot and parameter and node.startswith("/") and len(node) > 1):
        raise ValueError(
            f"{name}: not a live-view parameter name; write "
            "'/<namespace>/<node>.<parameter>' (e.g. /ballscrew/design_node.weight.preset)"
        )
    return node, parameter


def native_value(value) -> Any:
    """The Python value of an ``rcl_interfaces/ParameterValue`` (None when not set)."""
    kind = value.type
    if kind == BOOL:
        return bool(value.bool_value)
    if kind == INTEGER:
        return int(value.integer_value)
    if kind == DOUBLE:
        return float(value.double_value)
    if kind == STRING:
        return str(value.string_value)
    if kind == BYTE_ARRAY:
        return bytes(b if isinstance(b, int) else ord(b) for b in value.byte_array_value)
    if kind == BOOL_ARRAY:
        return [bool(v) for v in value.bool_array_value]
    if kind == INTEGER_ARRAY:
        return [int(v) for v in value.integer_array_value]
    if kind == DOUBLE_ARRAY:
        return [float(v) for v in value.double_array_value]
    if kind == STRING_ARRAY:
        return [str(v) for v in value.string_array_value]
    return None


def _refuse(name: str, kind: int, given: Any) -> ValueError:
    what = _TYPE_NAMES.get(kind, "value")
    article = "an" if what[0] in "aeiou" else "a"
    return ValueError(f"{name}: must be {article} {what}, got {given!r}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (_is_int(v) or isinstance(v, float)) and math.isfinite(v)


def ros_value(name: str, kind: int, given: Any):
    """An ``rcl_interfaces/ParameterValue`` of type ``kind`` from a Foxglove value.

    Parameters
    ----------
    name : str
        The Foxglove name, for the error message.
    kind : int
        The ROS parameter's type (``ParameterType``).
    given : object
        The client's value, as a native Python object.

    Raises
    ------
    ValueError
        The value does not fit the parameter's type (named in the message).
    """
    from rcl_interfaces.msg import ParameterValue

    value = ParameterValue(type=kind)
    if kind == BOOL and isinstance(given, bool):
        value.bool_value = given
    elif kind == INTEGER and _is_int(given):
        value.integer_value = given
    elif kind == DOUBLE and _is_number(given):
        value.double_value = float(given)
    elif kind == STRING and isinstance(given, str):
        value.string_value = given
    elif kind == BYTE_ARRAY and isinstance(given, (bytes, bytearray)):
        value.byte_array_value = [bytes([b]) for b in given]
    elif kind in (BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY) and isinstance(given, list):
        check = {
            BOOL_ARRAY: lambda v: isinstance(v, bool),
            INTEGER_ARRAY: _is_int,
            DOUBLE_ARRAY: _is_number,
            STRING_ARRAY: lambda v: isinstance(v, str),
        }[kind]
        if not all(check(v) for v in given):
            raise _refuse(name, kind, given)
        if kind == BOOL_ARRAY:
            value.bool_array_value = list(given)
        elif kind == INTEGER_ARRAY:
            value.integer_array_value = list(given)
        elif kind == DOUBLE_ARRAY:
            value.double_array_value = [float(v) for v in given]
        else:
            value.string_array_value = list(given)
    else:
        raise _refuse(name, kind, given)
    return value


def foxglove_parameter(name: str, value):
    """A ``foxglove.websocket.Parameter`` of an ``rcl_interfaces/ParameterValue``.

    Doubles and double arrays carry the SDK's Float64 type hint, so that ``1.0`` reaches
    the client as a float and comes back as one.
    """
    from foxglove.websocket import Parameter, ParameterType

    native = native_value(value)
    if value.type == DOUBLE:
        return Parameter(name, value=native, type=ParameterType.Float64)
    if value.type == DOUBLE_ARRAY:
        return Parameter(name, value=native, type=ParameterType.Float64Array)
    if value.type == BYTE_ARRAY:
        return Parameter(name, value=native, type=ParameterType.ByteArray)
    return Parameter(name, value=native)
