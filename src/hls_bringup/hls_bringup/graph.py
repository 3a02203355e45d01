"""The experiment graph as data: which nodes run, with which parameter files and overrides.

`hls run` (``runner.py``) and the launch file both call :func:`graph_description`, so a
scenario means the same thing on this machine and under ``ros2 launch`` on a Jazzy install.
No rclpy or launch import here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from hls_common.errors import HlsError
from hls_common import ament
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.params_file import dump_params_file, load_ros_params, section_applies
from hls_common.topics import DEFAULT_NAMESPACE, axis_namespace

__all__ = [
    "START_ORDER",
    "AXIS_NODES",
    "GLOBAL_NODES",
    "VIEW_NODE",
    "CLOCK_OWNER_PARAMETER",
    "GraphError",
    "NodeSpec",
    "Scenario",
    "load_scenarios",
    "graph_description",
    "package_config",
    "write_params_files",
]


#: Start (and construction) order of a graph's nodes: the recorder first, so that it is
#: subscribed to every topic before anything is published on it; the live view next.
START_ORDER = (
    "recorder",
    "foxglove_bridge",
    "design_node",
    "ballscrew_sim",
    "hls_controller",
    "reference_node",
)
#: The nodes of one axis: one of each per namespace (``/ballscrew``, or ``/x``, ``/y``, ...).
AXIS_NODES = ("design_node", "ballscrew_sim", "hls_controller", "reference_node")
#: The nodes of the whole machine, in the root namespace: one recorder writes every axis, one
#: live view serves every axis.
GLOBAL_NODES = ("recorder", "foxglove_bridge")
#: The live view (Foxglove WebSocket server): in the graph only when asked for (``view``).
VIEW_NODE = "foxglove_bridge"
#: The simulator parameter that makes one simulator the owner of ``/clock`` (the first axis).
CLOCK_OWNER_PARAMETER = "publish_clock"


class GraphError(HlsError):
    """A case, scenario or graph file that cannot be used."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: what ``ros2 run`` would start and with which parameters.

    The parameters come in four layers, later ones winning (:meth:`ros_args`):

    1. ``params_files``: the package's ``config/<executable>.yaml`` (every default);
    2. ``parameters``: the case's and the scenario's overrides (ROS dotted names);
    3. ``user_params_files``: the user's ``--params`` files (explicit beats implicit);
    4. ``run_parameters``: what the run itself needs (lockstep, a paused start, sim time,
       ``stop_time_s``, ``bag_path``: ``common`` of ``config/scenarios.yaml``).
    """

    package: str
    executable: str
    name: str
    params_files: List[Path]
    parameters: Dict[str, Any] = field(default_factory=dict)
    user_params_files: List[Path] = field(default_factory=list)
    run_parameters: Dict[str, Any] = field(default_factory=dict)
    #: The node's namespace (``/`` for the machine-wide recorder).
    namespace: str = DEFAULT_NAMESPACE

    @property
    def fully_qualified_name(self) -> str:
        """``/<namespace>/<name>``: what params-file sections and ``ros2 node`` name it by."""
        return f"{self.namespace.rstrip('/')}/{self.name}"

    @property
    def label(self) -> str:
        """Short unique name in a run's files (logs, ``run.json``): the node name in the root
        or default namespace, ``<axis>/<name>`` in another axis."""
        if self.namespace in ("/", DEFAULT_NAMESPACE):
            return self.name
        return self.fully_qualified_name.strip("/")

    def ros_args(self, override_file: Optional[Path] = None, run_file: Optional[Path] = None) -> List[str]:
        """Command-line arguments for the executable (``--ros-args ...``).

        ``override_file`` holds layers 2 and 3 merged, ``run_file`` layer 4, both in a
        section of the node's fully qualified name (:func:`write_params_files`). The user's
        files are merged here rather than passed on, because rcl applies a node's own
        section after every wildcard one whatever the file order: a user's ``/**/node``
        section would otherwise lose to the case's overrides.
        """
        args = ["--ros-args", "-r", f"__node:={self.name}", "-r", f"__ns:={self.namespace}"]
        for path in [*self.params_files, override_file, run_file]:
            if path is not None:
                args += ["--params-file", str(path)]
        return args

    def layered_overrides(self) -> Dict[str, Any]:
        """Layers 2 and 3: the case's and scenario's overrides, then the user's files."""
        flat: Dict[str, Any] = dict(self.parameters)
        for path in self.user_params_files:
            flat.update(load_ros_params(path, self.name, self.namespace, required=False))
        return flat

    def flat_parameters(self, with_run_parameters: bool = True) -> Dict[str, Any]:
        """The node's parameters as the node sees them at start: every layer, in order."""
        flat: Dict[str, Any] = {}
        for path in self.params_files:
            flat.update(load_ros_params(path, self.name, self.namespace))
        flat.update(self.parameters)
        for path in self.user_params_files:
            flat.update(load_ros_params(path, self.name, self.namespace, required=False))
        if with_run_parameters:
            flat.update(self.run_parameters)
        if self.name in NODE_PARAMETERS:
            # As the node does at start: the axis parameters nothing sets, from its axis file.
            flat = with_axis_values(self.name, flat)
        return flat


@dataclass(frozen=True)
class Scenario:
    case: str
    scenario: str
    duration_s: float
    nodes: List[NodeSpec]
    #: What the user's ``--params`` files set that the run fixes (and so does not take).
    warnings: List[str] = field(default_factory=list)

    #: The axes' namespaces, in order (``['/ballscrew']`` for a single axis).
    namespaces: List[str] = field(default_factory=lambda: [DEFAULT_NAMESPACE])

    def node(self, name: str) -> NodeSpec:
        """The node called ``name`` (unique in a one-axis graph) or with that fully
        qualified name (``/x/ballscrew_sim``).

        Raises
        ------
        KeyError
            No such node, or ``name`` names one node in each of several axes.
        """
        found = [spec for spec in self.nodes if name in (spec.fully_qualified_name, spec.name)]
        if len(found) != 1:
            raise KeyError(
                name
                if not found
                else f"{name} is in {len(found)} axes: use a fully qualified name "
                f"({', '.join(spec.fully_qualified_name for spec in found)})"
            )
        return found[0]

    def axis_nodes(self, namespace: str) -> List[NodeSpec]:
        """The nodes of one axis, in start order."""
        return [spec for spec in self.nodes if spec.namespace == namespace]


def package_config(package: str, filename: str) -> Path:
    """A package's ``config/<filename>`` (:func:`hls_common.ament.package_config`).

    Raises
    ------
    GraphError
        The file is not installed.
    """
    try:
        return ament.package_config(package, filename)
    except ament.PackageNotFound as exc:
        raise GraphError(str(exc)) from None


def load_scenarios(path: Optional[Path] = None) -> Dict[str, Any]:
    """Parse the scenario description (default: this package's ``config/scenarios.yaml``)."""
    path = Path(path) if path else package_config("hls_bringup", "scenarios.yaml")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise GraphError(f"{path}: malformed YAML: {exc}") from exc
    for key in ("nodes", "cases", "scenarios"):
        if not isinstance(data, dict) or key not in data:
            raise GraphError(f"{path}: missing top-level key {key!r}")
    return data


def _merge(
    target: Dict[str, Dict[str, Any]], overrides: Mapping[str, Any], where: str, node_names: Sequence[str]
) -> None:
    for node, params in (overrides or {}).items():
        if node in ("duration_s",):
            continue
        if node not in node_names:
            raise GraphError(f"{where}: unknown node {node!r} (graph nodes: {', '.join(node_names)})")
        if not isinstance(params, dict):
            raise GraphError(f"{where}.{node}: expected a mapping of parameters, got {params!r}")
        target.setdefault(node, {}).update(params)


def graph_description(
    case: str,
    scenario: str,
    bag_path: Optional[Path] = None,
    extra_params_files: Sequence[Path] = (),
    scenarios_file: Optional[Path] = None,
    duration_s: Optional[float] = None,
    axes: Sequence[str] = (),
    view: bool = False,
) -> Scenario:
    """The nodes of one run.

    Parameters
    ----------
    case : str
        Key of ``cases`` (``case1``, ``case2``, ``eq9``, ``pid``).
    scenario : str
        Key of ``scenarios`` (``step``, ``ramp``, ``sine``).
    bag_path : Path, optional
        Where the recorder writes the bag.
    extra_params_files : sequence of Path
        User params files (``--params``), applied after the package defaults and the
        case/scenario overrides, before what the run needs (see :class:`NodeSpec`); each may
        hold sections for several nodes.
    duration_s : float, optional
        Sim time to run [s], instead of the scenario's ``duration_s``.
    axes : sequence of str
        Axis names (``['x', 'y']``): one design node, simulator, controller and reference
        node per axis, each group in the namespace ``/<axis>``, and one recorder for all.
        Empty: one axis in the default namespace ``/ballscrew``. In lockstep the first
        axis's simulator owns ``/clock`` (``publish_clock``); the others publish none, so
        that the graph has one time (see docs/architecture.md, "Several axes").
    view : bool
        Add the live view (``hls_tools foxglove_bridge``, root namespace), told the axes'
        namespaces (``hls run --view``).
    """
    data = load_scenarios(scenarios_file)
    if case not in data["cases"]:
        raise GraphError(f"unknown case {case!r}; choose one of {', '.join(data['cases'])}")
    if scenario not in data["scenarios"]:
        raise GraphError(f"unknown scenario {scenario!r}; choose one of {', '.join(data['scenarios'])}")
    scen = data["scenarios"][scenario]
    try:
        duration_s = float(scen["duration_s"] if duration_s is None else duration_s)
    except (KeyError, TypeError, ValueError) as exc:
        raise GraphError(f"scenario {scenario!r}: duration_s missing or not a number") from exc
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise GraphError(f"scenario {scenario!r}: duration_s must be > 0, got {duration_s}")
    names = [n["name"] for n in data["nodes"]]
    overrides: Dict[str, Dict[str, Any]] = {}
    _merge(overrides, data["cases"][case], f"cases.{case}", names)
    _merge(overrides, scen, f"scenarios.{scenario}", names)
    run: Dict[str, Dict[str, Any]] = {}
    _merge(run, data.get("common", {}), "common", names)
    run.setdefault("ballscrew_sim", {})["stop_time_s"] = duration_s
    if bag_path is not None:
        run.setdefault("recorder", {})["bag_path"] = str(bag_path)
    user_files = [Path(p) for p in extra_params_files]
    try:
        namespaces = [axis_namespace(axis) for axis in axes] or [DEFAULT_NAMESPACE]
    except ValueError as exc:
        raise GraphError(f"axes: {exc}") from None
    if len(set(namespaces)) != len(namespaces):
        raise GraphError(f"axes: {list(axes)} names an axis twice")
    entries = {entry["name"]: entry for entry in data["nodes"] if view or entry["name"] != VIEW_NODE}
    if view:
        if VIEW_NODE not in entries:
            raise GraphError(f"view: the graph description has no node {VIEW_NODE!r}")
        run.setdefault(VIEW_NODE, {})["namespaces"] = ",".join(namespaces)
    placed = [
        (name, "/") if name in GLOBAL_NODES else (name, namespace)
        for name in START_ORDER
        if name in entries
        for namespace in (["/"] if name in GLOBAL_NODES else namespaces)
    ]
    nodes, warnings = [], []
    for name, namespace in placed:
        entry = entries[name]
        fixed = dict(run.get(name, {}))
        if name == "ballscrew_sim" and len(namespaces) > 1:
            fixed[CLOCK_OWNER_PARAMETER] = namespace == namespaces[0]
        for path in user_files:
            for parameter, value in load_ros_params(path, name, namespace, required=False).items():
                if parameter in fixed and value != fixed[parameter]:
                    where = f"{namespace.rstrip('/')}/{name}"
                    warnings.append(
                        f"{path}: {where}.{parameter} = {value!r} is fixed by hls run "
                        f"to {fixed[parameter]!r}; the run uses {fixed[parameter]!r}"
                    )
        nodes.append(
            NodeSpec(
                entry["package"],
                entry["executable"],
                name,
                [package_config(entry["package"], f"{entry['executable']}.yaml")],
                dict(overrides.get(name, {})),
                list(user_files),
                fixed,
                namespace,
            )
        )
    _refuse_unmatched_sections(user_files, nodes)
    return Scenario(case, scenario, duration_s, nodes, warnings, namespaces)


def _refuse_unmatched_sections(paths: Sequence[Path], nodes: Sequence[NodeSpec]) -> None:
    """A ``--params`` section that sets no node of the graph is a mistake, not a no-op.

    The most likely one: a bare ``design_node:`` (which ROS reads as ``/design_node``) for
    a node that runs in ``/ballscrew``; ``/**/design_node`` or ``/ballscrew/design_node``
    is meant.
    """
    from hls_common.params_file import section_names

    for path in paths:
        for section in section_names(path):
            if not any(section_applies(section, spec.name, spec.namespace) for spec in nodes):
                names = ", ".join(spec.fully_qualified_name for spec in nodes)
                raise GraphError(
                    f"{path}: section {section!r} sets no node of the graph (its nodes: {names}); "
                    f"a name without a leading '/' is taken from the root namespace, as ROS "
                    f"does: write '/**/{section.strip('/').split('/')[-1]}' for every axis or "
                    f"the node's fully qualified name"
                )


def write_params_files(spec: NodeSpec, directory: Path) -> Tuple[Path, Path]:
    """Write a node's case/scenario overrides with the user's files over them, and its run
    parameters, as ROS 2 params files:
    ``<directory>/<name>.yaml`` and ``<directory>/<name>.run.yaml`` (``<axis>.<name>...``
    for an axis other than ``/ballscrew``), each in a section of the node's fully qualified
    name; returns both paths."""
    directory = Path(directory)
    section = spec.fully_qualified_name
    stem = spec.label.replace("/", ".")
    return (
        dump_params_file({section: spec.layered_overrides()}, directory / f"{stem}.yaml"),
        dump_params_file({section: spec.run_parameters}, directory / f"{stem}.run.yaml"),
    )
