"""What each node of the suite declares, read from live instances of the nodes.

``python -m docsgen.nodes`` builds every node in one rclpy context, reads back its parameter
descriptors (type, range, read-only, description) and its publishers, subscriptions and
services (type and QoS), destroys it, and prints the lot as JSON. It runs as a child process
of the docs build (:func:`introspect`) with DDS discovery off, so that a build neither joins
nor disturbs a running graph, and so that rclpy's global state stays out of MkDocs.

The defaults shown are those of the package's params file (``config/<node>.yaml``), the one
source of truth the nodes declare from; an instance may be built with a harmless override
(the recorder's bag path, the live view's port) that the page must not show as a default.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

__all__ = ["NodeSpec", "NODES", "REPO", "describe_node", "introspect", "main"]

#: The repository's root (this package sits at its top).
REPO = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class NodeSpec:
    """One node of the suite, as the reference documents it.

    Attributes
    ----------
    package, executable : str
        ``ros2 run PACKAGE EXECUTABLE`` (``hls`` runs the same nodes from the venv).
    module, cls : str
        Where the node class lives.
    config : str
        Its package's params file, relative to the repository.
    summary : str
        One line: what the node is for.
    overrides : callable, optional
        ``(tmp_dir) -> {name: value}`` given to the instance only (not documented as defaults).
    """

    package: str
    executable: str
    module: str
    cls: str
    config: str
    summary: str
    overrides: Optional[Callable[[Path], Dict[str, Any]]] = field(default=None, compare=False)


NODES = (
    NodeSpec(
        "hls_design",
        "design_node",
        "hls_design.design_node",
        "DesignNode",
        "src/hls_design/config/design_node.yaml",
        "synthesises the loop-shaping controller and publishes it, latched",
    ),
    NodeSpec(
        "ballscrew_sim",
        "sim_node",
        "ballscrew_sim.sim_node",
        "SimNode",
        "src/ballscrew_sim/config/sim_node.yaml",
        "the ball-screw plant with friction and encoder (lifecycle-managed)",
    ),
    NodeSpec(
        "hls_controller",
        "controller_node",
        "hls_controller.controller_node",
        "ControllerNode",
        "src/hls_controller/config/controller_node.yaml",
        "the discrete controller, from the design or given gains (lifecycle-managed)",
    ),
    NodeSpec(
        "hls_controller",
        "reference_node",
        "hls_controller.reference_node",
        "ReferenceNode",
        "src/hls_controller/config/reference_node.yaml",
        "publishes the reference profiles (step, ramp, ...) as trajectories",
    ),
    NodeSpec(
        "hls_tools",
        "recorder",
        "hls_tools.recorder_node",
        "RecorderNode",
        "src/hls_tools/config/recorder.yaml",
        "records the graph's topics into a rosbag2 (MCAP or SQLite) bag",
        overrides=lambda tmp: {"bag_path": str(tmp / "bag")},
    ),
    NodeSpec(
        "hls_tools",
        "foxglove_bridge",
        "hls_tools.live.bridge_node",
        "FoxgloveBridgeNode",
        "src/hls_tools/config/foxglove_bridge.yaml",
        "the live view: serves the graph to Foxglove over a WebSocket",
        overrides=lambda tmp: {"port": 0},
    ),
)


def _range(descriptor) -> Optional[List[float]]:
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        if ranges:
            return [ranges[0].from_value, ranges[0].to_value]
    return None


def _qos(profile) -> Dict[str, Any]:
    return {
        "history": profile.history.short_key,
        "depth": profile.depth,
        "reliability": profile.reliability.short_key,
        "durability": profile.durability.short_key,
    }


def _type_name(msg_type) -> str:
    module = msg_type.__module__.split(".")
    return f"{module[0]}/{module[1]}/{msg_type.__name__}"


def describe_node(node, spec: NodeSpec) -> Dict[str, Any]:
    """The JSON-able description of one live node: parameters, endpoints, services."""
    from rclpy.parameter import Parameter

    from hls_common.params_file import load_ros_params

    defaults = load_ros_params(REPO / spec.config, node.get_name(), node.get_namespace())
    names = sorted(node._parameters)
    parameters = []
    for name, descriptor in zip(names, node.describe_parameters(names)):
        parameters.append(
            {
                "name": name,
                "type": Parameter.Type(descriptor.type).name.lower(),
                "default": defaults.get(name),
                "in_file": name in defaults,
                "range": _range(descriptor),
                "read_only": descriptor.read_only,
                "dynamic_typing": descriptor.dynamic_typing,
                "description": descriptor.description,
            }
        )

    def endpoints(items, name_attr):
        return sorted(
            (
                {"topic": getattr(e, name_attr), "type": _type_name(e.msg_type), "qos": _qos(e.qos_profile)}
                for e in items
            ),
            key=lambda e: e["topic"],
        )

    hidden = (
        "/describe_parameters",
        "/get_parameter_types",
        "/get_parameters",
        "/list_parameters",
        "/set_parameters",
        "/set_parameters_atomically",
        "/get_type_description",
    )
    services = sorted(
        (
            {"name": s.srv_name, "type": _type_name(s.srv_type)}
            for s in node.services
            if not s.srv_name.endswith(hidden)
        ),
        key=lambda s: s["name"],
    )
    return {
        "package": spec.package,
        "executable": spec.executable,
        "summary": spec.summary,
        "config": spec.config,
        "class": f"{spec.module}.{spec.cls}",
        "name": node.get_fully_qualified_name(),
        "parameters": parameters,
        "publishers": endpoints(node.publishers, "topic_name"),
        "subscriptions": endpoints(node.subscriptions, "topic_name"),
        "services": services,
    }


def _describe_all() -> List[Dict[str, Any]]:
    import rclpy
    from rclpy.parameter import Parameter

    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    described = []
    try:
        with tempfile.TemporaryDirectory(prefix="docsgen-") as tmp:
            for spec in NODES:
                cls = getattr(importlib.import_module(spec.module), spec.cls)
                overrides = spec.overrides(Path(tmp)) if spec.overrides else {}
                node = cls(
                    context=context,
                    parameter_overrides=[Parameter(name, value=value) for name, value in overrides.items()],
                )
                try:
                    described.append(describe_node(node, spec))
                finally:
                    node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return described


def introspect(timeout_s: float = 300.0) -> List[Dict[str, Any]]:
    """Run ``python -m docsgen.nodes`` in a child process and return its nodes.

    Raises
    ------
    RuntimeError
        The child failed (its stderr is in the message): a node that cannot be built with
        its package's defaults is a broken build, not a page to leave out.
    """
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF",
        "MPLBACKEND": "Agg",
        "PYTHONPATH": os.pathsep.join(filter(None, (str(REPO), os.environ.get("PYTHONPATH")))),
    }
    done = subprocess.run(
        [sys.executable, "-m", "docsgen.nodes"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    if done.returncode != 0:
        raise RuntimeError(f"python -m docsgen.nodes failed ({done.returncode}):\n{done.stderr}")
    return json.loads(done.stdout)


def main() -> int:
    json.dump(_describe_all(), sys.stdout, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
