"""``hls param list|get|set|describe``: a node's parameters from a machine without ros2cli.

The same verbs and arguments as ``ros2 param``, over the node's own parameter services::

    hls param list /ballscrew/design_node
    hls param get /ballscrew/design_node q_sqrt
    hls param set /ballscrew/design_node q_sqrt "[800.0, 10.0]"
    hls param describe /ballscrew/ballscrew_sim plant.mass_kg

A value is YAML, typed as ROS types it (``1`` an integer, ``1.0`` a double, ``[800.0, 10.0]``
a double array). A refused value exits 1 with the node's reason, which names the parameter;
a node that does not answer exits 1 too.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, List, Optional

import yaml

from hls_common.errors import ParameterError
from hls_common.params_file import parse_ros_value

from .message_text import yaml_text
from .cli_node import CliNode, verb_main, verb_parser

__all__ = ["main"]

#: ``ParameterType`` numbers as ``ros2 param describe`` names them.
TYPE_NAMES = {
    0: "not set",
    1: "boolean",
    2: "integer",
    3: "double",
    4: "string",
    5: "byte array",
    6: "boolean array",
    7: "integer array",
    8: "double array",
    9: "string array",
}


def _parser() -> argparse.ArgumentParser:
    return verb_parser(
        "hls param",
        __doc__,
        {
            "list": ("the node's parameter names", {"node": None}),
            "get": ("a parameter's value", {"node": None, "name": None}),
            "set": ("set a parameter (YAML value)", {"node": None, "name": None, "value": None}),
            "describe": ("a parameter's type, description and range", {"node": None, "name": None}),
        },
    )


class _Remote:
    """The parameter services of one node, called from a :class:`CliNode`."""

    def __init__(self, graph: CliNode, node: str, timeout_s: float) -> None:
        from rclpy.parameter_client import AsyncParameterClient

        self.graph, self.node_name, self.timeout_s = graph, node, timeout_s
        self.client = AsyncParameterClient(graph.node, node)
        graph.wait_for(f"{node}: its parameter services", self.client.services_are_ready, timeout_s)

    def call(self, future) -> Any:
        return self.graph.answer(self.node_name, future, self.timeout_s)


def _value(remote: _Remote, name: str) -> Any:
    from rclpy.parameter import parameter_value_to_python

    values = remote.call(remote.client.get_parameters([name])).values
    if not values or values[0].type == 0:
        raise ParameterError(name, f"is not a parameter of {remote.node_name}")
    return parameter_value_to_python(values[0])


def _run(graph: CliNode, args) -> int:
    remote = _Remote(graph, args.node, args.timeout)
    if args.verb == "list":
        names = remote.call(remote.client.list_parameters()).result.names
        print("\n".join(f"  {name}" for name in sorted(names)))
        return 0
    if args.verb == "get":
        print(yaml_text(_value(remote, args.name), flow=True))
        return 0
    if args.verb == "describe":
        _value(remote, args.name)  # an unknown name is an error, not an empty descriptor
        descriptor = remote.call(remote.client.describe_parameters([args.name])).descriptors[0]
        lines = [
            f"Parameter name: {descriptor.name}",
            f"  Type: {TYPE_NAMES.get(descriptor.type, descriptor.type)}",
            f"  Description: {descriptor.description}",
        ]
        if descriptor.additional_constraints:
            lines.append(f"  Constraints: {descriptor.additional_constraints}")
        for kind, ranges in (
            ("floating point", descriptor.floating_point_range),
            ("integer", descriptor.integer_range),
        ):
            for r in ranges:
                lines.append(
                    f"  {kind.capitalize()} range: [{r.from_value:g}, {r.to_value:g}]"
                    + (f", step {r.step:g}" if r.step else "")
                )
        lines.append(f"  Read only: {str(descriptor.read_only).lower()}")
        print("\n".join(lines))
        return 0
    from rclpy.parameter import Parameter

    try:
        value = parse_ros_value(args.value)
    except yaml.YAMLError as exc:
        raise ParameterError(args.name, f"value {args.value!r} is not valid YAML ({exc})") from None
    try:
        parameter = Parameter(args.name, value=value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(args.name, f"{value!r} is not a ROS parameter value ({exc})") from None
    result = remote.call(remote.client.set_parameters([parameter])).results[0]
    if not result.successful:
        print(f"Setting parameter failed: {result.reason}", file=sys.stderr)
        return 1
    print("Set parameter successful")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    return verb_main("hls param", _parser(), argv, _run)


if __name__ == "__main__":
    sys.exit(main())
