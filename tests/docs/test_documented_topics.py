"""The topic tables of the docs and the package READMEs name the graph's topics and types.

Each table row that starts with a topic (``| `/ballscrew/joint_states` | sensor_msgs/JointState |
...``) is checked against the nodes themselves: the suite's nodes built with their packages'
defaults (``docsgen.nodes``, the generator of the node reference), and a controller with a
drive in its process (``drive.plugin: simulated``), whose publishers exist only then.
"""

from __future__ import annotations

import re
from typing import Dict, List, Set, Tuple

import pytest

from tests.docs.test_readme_tour import REPO

pytestmark = [pytest.mark.ros]

#: A topic row: the topic, an optional (pub)/(sub), then the type as the cell's first word.
_ROW = re.compile(r"^\| `(/[\w/]+)`(?: \((pub|sub)\))? \| ([^|,;]*)", re.M)
_TYPE = re.compile(r"^`?(\w+/(?:msg/)?\w+)`?")


def documented_rows() -> List[Tuple[str, str, str]]:
    """``(file, topic, type as written)`` of every topic row in docs/ and the package READMEs."""
    rows = []
    for path in sorted((REPO / "docs").glob("*.md")) + sorted((REPO / "src").glob("*/README.md")):
        for match in _ROW.finditer(path.read_text()):
            rows.append((str(path.relative_to(REPO)), match.group(1), match.group(3).strip()))
    return rows


def _type_name(msg_type) -> str:
    package, _, _ = msg_type.__module__.split(".")
    return f"{package}/{msg_type.__name__}"


def _graph_topics(context) -> Dict[str, Set[str]]:
    """``{topic: {package/Type}}`` of every publisher and subscription of the nodes."""
    from rclpy.parameter import Parameter

    from docsgen.nodes import introspect
    from hls_controller.controller_node import ControllerNode

    graph: Dict[str, Set[str]] = {}
    for node in introspect():
        for endpoint in node["publishers"] + node["subscriptions"]:
            graph.setdefault(endpoint["topic"], set()).add(endpoint["type"].replace("/msg/", "/"))
    controller = ControllerNode(
        context=context,
        parameter_overrides=[
            Parameter("drive.plugin", value="simulated"),
            Parameter("autostart", value=False),
        ],
    )
    try:
        for endpoint in list(controller.publishers) + list(controller.subscriptions):
            graph.setdefault(endpoint.topic_name, set()).add(_type_name(endpoint.msg_type))
    finally:
        controller.destroy_node()
    return graph


def test_every_documented_topic_is_on_the_graph_with_its_type(rclpy_context):
    rows = documented_rows()
    assert len(rows) >= 15, rows
    graph = _graph_topics(rclpy_context)
    wrong = []
    for where, topic, written in rows:
        typed = _TYPE.match(written)
        if typed is None:
            wrong.append(f"{where}: {topic}: the type {written!r} does not name its package")
        elif topic not in graph:
            wrong.append(f"{where}: {topic} is on no node of the graph")
        elif typed.group(1).replace("/msg/", "/") not in graph[topic]:
            wrong.append(f"{where}: {topic} is {written!r} in the docs, {sorted(graph[topic])} on the graph")
    assert not wrong, "\n".join(wrong)


def test_a_row_whose_type_names_no_package_is_caught():
    text = "| `/ballscrew/true_state` (pub) | JointState | true position |\n"
    [match] = _ROW.finditer(text)
    assert match.group(1) == "/ballscrew/true_state"
    assert _TYPE.match(match.group(3).strip()) is None  # no package: reported
