"""The node reference page: parameters, topics and services of every node, from the nodes.

:func:`render_nodes` turns :func:`docsgen.nodes.introspect`'s description into Markdown:
per node, how to start it, its topics (type and QoS), its services, and every parameter
with its type, default (from the package's params file), range, whether it is read-only,
and its description (the file's comment, with the unit the name carries).
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, Sequence

__all__ = ["render_nodes", "format_value", "format_range"]


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def format_value(value: Any) -> str:
    """A default as a YAML file writes it (``''`` for an empty string, ``—`` for none)."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"`{value!r}`" if value == "" else f"`{value}`"
    if isinstance(value, (list, tuple)):
        return "`[" + ", ".join(format_value(v).strip("`") for v in value) + "]`"
    return f"`{value:g}`" if isinstance(value, float) else f"`{value}`"


def format_range(bounds: Sequence[float] | None) -> str:
    """``[low, high]`` with the largest double shown as ∞."""
    if not bounds:
        return ""

    def one(x: float) -> str:
        if isinstance(x, float) and (math.isinf(x) or abs(x) >= 1.7e308):
            return "∞" if x > 0 else "−∞"
        return f"{x:g}"

    return f"[{one(bounds[0])}, {one(bounds[1])}]"


def _qos(qos: Mapping[str, Any]) -> str:
    durability = "" if qos["durability"] == "volatile" else f", {qos['durability']}"
    return f"{qos['reliability']}, {qos['history']} {qos['depth']}{durability}"


def _endpoints(title: str, items: Sequence[Mapping[str, Any]]) -> List[str]:
    if not items:
        return []
    lines = [f"**{title}**", "", "| topic | type | QoS |", "|---|---|---|"]
    lines += [f"| `{e['topic']}` | `{e['type']}` | {_qos(e['qos'])} |" for e in items]
    return lines + [""]


def _anchor(node: Mapping[str, Any]) -> str:
    return f"{node['package']}-{node['executable']}".replace("_", "-")


def _node(node: Mapping[str, Any]) -> List[str]:
    lines = [
        f"## {node['executable']} ({node['package']}) {{ #{_anchor(node)} }}",
        "",
        f"{node['summary'][0].upper()}{node['summary'][1:]}. Node `{node['name']}` "
        f"(class `{node['class']}`), parameters from `{node['config']}`.",
        "",
        "```bash",
        f"ros2 run {node['package']} {node['executable']} --ros-args --params-file "
        "my_params.yaml   # ROS install",
        f".venv/bin/{node['executable']} --ros-args --params-file my_params.yaml   # venv (make venv)",
        "```",
        "",
    ]
    lines += _endpoints("Publishes", node["publishers"])
    lines += _endpoints("Subscribes", node["subscriptions"])
    if node["services"]:
        lines += ["**Services**", "", "| service | type |", "|---|---|"]
        lines += [f"| `{s['name']}` | `{s['type']}` |" for s in node["services"]] + [""]
    lines += [
        f"**Parameters** ({len(node['parameters'])})",
        "",
        "| name | type | default | range | flags | description |",
        "|---|---|---|---|---|---|",
    ]
    for p in node["parameters"]:
        kind = p["type"] if not p["dynamic_typing"] else "not set until given"
        flags = "read-only" if p["read_only"] else ""
        default = format_value(p["default"]) if p["in_file"] else "—"
        lines.append(
            f"| `{p['name']}` | {kind} | {default} | {format_range(p['range'])} | "
            f"{flags} | {_cell(p['description'])} |"
        )
    return lines + [""]


def render_nodes(nodes: Sequence[Dict[str, Any]]) -> str:
    """The Markdown of the node reference page."""
    lines = [
        "# Nodes",
        "",
        "Every node of the suite as it declares itself: generated when the site is built "
        "from an instance of each node with its package's defaults. Topics and services "
        "are shown as they resolve in the default namespace `/ballscrew`: the nodes use "
        "relative names, so another namespace (`-r __ns:=/x`) moves all but the global "
        "`/diagnostics`, `/clock` and `/parameter_events`; "
        "`read-only` parameters take effect at start-up only. Message types of "
        "`hls_interfaces`: [Messages](messages.md).",
        "",
        "| node | package | parameters | what it does |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| [{n['executable']}](#{_anchor(n)}) | {n['package']} | {len(n['parameters'])} "
        f"| {_cell(n['summary'])} |"
        for n in nodes
    ]
    lines.append("")
    for node in nodes:
        lines += _node(node)
    return "\n".join(lines) + "\n"
