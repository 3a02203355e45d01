"""Typed, described, ranged ROS parameters, declared from the package's params file.

Every node declares its parameters from its package's ``config/<node>.yaml`` (the one source
of truth). This module gives each one the descriptor ``ros2 param describe`` shows:

* its type, that of the default (``dynamic_typing`` only for a parameter without a
  default, "not set" until given); a value of another type, from a params file or ``-p``, is
  refused with a :class:`~hls_common.errors.ParameterError` naming the parameter;
* a description: the file's comment for that key (the comment on its line, else the
  comment block just above it, else the block that opens its group), and its unit, read
  from the name's suffix (:func:`unit_of`);
* a range (``FloatingPointRange`` / ``IntegerRange``) where the node gives one;
* ``read_only`` for parameters that only take effect at start-up.
"""

from __future__ import annotations

import sys
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple

from .errors import ParameterError
from .params_file import parameter_comments

__all__ = [
    "UNIT_SUFFIXES",
    "unit_of",
    "parameter_comments",
    "describe",
    "declare_parameters",
    "override_value",
]

#: Name suffix -> unit, longest first (``_n_s_per_m`` before ``_m``).
UNIT_SUFFIXES: Tuple[Tuple[str, str], ...] = (
    ("_m_s2_per_a", "m/s² per A"),
    ("_n_m_per_a", "N·m/A"),
    ("_n_s_per_m", "N·s/m"),
    ("_m_per_rad", "m/rad"),
    ("_n_per_a", "N/A"),
    ("_rad_s", "rad/s"),
    ("_m_s2", "m/s²"),
    ("_m_s", "m/s"),
    ("_bytes", "bytes"),
    ("_deg", "deg"),
    ("_db", "dB"),
    ("_hz", "Hz"),
    ("_pct", "%"),
    ("_kg", "kg"),
    ("_n", "N"),
    ("_a", "A"),
    ("_s", "s"),
    ("_m", "m"),
)


def unit_of(name: str) -> Optional[str]:
    """The unit a dotted parameter name carries in its suffix (``plant.mass_kg`` -> ``kg``)."""
    leaf = name.rsplit(".", 1)[-1]
    for suffix, unit in UNIT_SUFFIXES:
        if leaf.endswith(suffix):
            return unit
    return None


def describe(name: str, comment: str) -> str:
    """A description with its unit: ``'table mass M [kg]'``."""
    unit = unit_of(name)
    text = comment.strip() or name
    return f"{text} [{unit}]" if unit and f"[{unit}]" not in text else text


def _type_of(value: Any):
    from rclpy.parameter import Parameter

    return Parameter.Type.from_parameter_value(value)


def declare_parameters(
    node,
    defaults: Mapping[str, Any],
    *,
    comments: Mapping[str, str],
    ranges: Optional[Mapping[str, Tuple[float, float]]] = None,
    read_only: Iterable[str] = (),
    types: Optional[Mapping[str, Any]] = None,
    descriptions: Optional[Mapping[str, str]] = None,
    error=ParameterError,
) -> Dict[str, Any]:
    """Declare ``defaults`` on ``node`` with typed, described, ranged descriptors.

    Parameters
    ----------
    node : rclpy.node.Node
    defaults : mapping
        ``{dotted name: default}``. A ``None`` default is a parameter that is not set until
        given (the controller's standalone gains): its descriptor names its type in
        ``types`` and allows dynamic typing, because rclpy's services do not answer for a
        typed parameter that has no value.
    comments : mapping
        :func:`parameter_comments` of the package's params file.
    ranges : mapping, optional
        ``{name: (low, high)}``, inclusive; ``math.inf`` is the largest double.
    read_only : iterable of str
        Parameters that only take effect at start-up.
    types : mapping, optional
        ``{name: rclpy.parameter.Parameter.Type}`` where the default does not say (an empty
        list, None).
    descriptions : mapping, optional
        Descriptions that replace the file's comments.
    error : type
        The :class:`ParameterError` subclass raised for a value of the wrong type or out of
        range.

    Returns
    -------
    dict
        ``{name: value in force}``.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.parameter import Parameter

    ranges, types, descriptions = ranges or {}, types or {}, descriptions or {}
    fixed = set(read_only)
    values: Dict[str, Any] = {}
    for name, default in defaults.items():
        ptype = types.get(name) or _type_of(default)
        descriptor = ParameterDescriptor(
            name=name,
            type=ptype.value,
            read_only=name in fixed,
            description=describe(name, descriptions.get(name) or comments.get(name, "")),
        )
        if name in ranges:
            low, high = ranges[name]
            if ptype == Parameter.Type.INTEGER:
                descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
            else:
                big = sys.float_info.max
                descriptor.floating_point_range = [
                    FloatingPointRange(
                        from_value=max(float(low), -big), to_value=min(float(high), big), step=0.0
                    )
                ]
        if default is None:
            # No default: the parameter is "not set" until given, and then of its type. rclpy
            # cannot declare a typed parameter without a value that its services still
            # answer for (GetParameters raises on it), so this is the one dynamic case.
            descriptor.dynamic_typing = True
        try:
            if isinstance(default, list) and not default and name in types:
                node.declare_parameter(name, ptype, descriptor)
            else:
                node.declare_parameter(name, default, descriptor)
        except InvalidParameterTypeException:
            given = _override(node, name)
            wanted = Parameter.Type(ptype).name.lower().replace("_", " ")
            hint = (
                f" (write {given!r}.0)"
                if ptype == Parameter.Type.DOUBLE and isinstance(given, int) and not isinstance(given, bool)
                else ""
            )
            raise error(name, f"must be a {wanted}, got {given!r}{hint}") from None
        except InvalidParameterValueException:
            low, high = ranges[name]
            raise error(name, f"must be within [{low:g}, {high:g}], got {_override(node, name)!r}") from None
        parameter = node.get_parameter(name)
        values[name] = parameter.value if parameter.type_ != Parameter.Type.NOT_SET else None
    _describe_use_sim_time(node)
    return values


#: rclpy declares ``use_sim_time`` itself, without a description.
USE_SIM_TIME_DESCRIPTION = (
    "run this node's clock on /clock (sim time, published by the "
    "lockstep simulator) instead of the system clock"
)


def _describe_use_sim_time(node) -> None:
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    if node.has_parameter("use_sim_time") and not node.describe_parameter("use_sim_time").description:
        node.set_descriptor(
            "use_sim_time",
            ParameterDescriptor(
                name="use_sim_time", type=ParameterType.PARAMETER_BOOL, description=USE_SIM_TIME_DESCRIPTION
            ),
        )


def override_value(node, name: str) -> Any:
    """The value a params file or ``-p`` gives ``name`` on ``node``, None if none does.

    Known before the parameter is declared: a node whose other defaults depend on it (the
    ``axis_file`` of the nodes that describe an axis) reads it first.
    """
    override = getattr(node, "_parameter_overrides", {}).get(name)
    return None if override is None else override.value


_override = override_value
