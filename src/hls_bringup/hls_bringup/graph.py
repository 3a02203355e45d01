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

from hls_common import ament
from hls_common.params_file import dump_params_file, load_ros_params

__all__ = ["START_ORDER", "GraphError", "NodeSpec", "Scenario", "load_scenarios", "graph_description",
           "package_config", "write_params_files"]


#: Start (and construction) order of a graph's nodes: the recorder first, so that it is
#: subscribed to every topic before anything is published on it.
START_ORDER = ("recorder", "design_node", "ballscrew_sim", "hls_controller", "reference_node")


class GraphError(ValueError):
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

    def ros_args(self, override_file: Optional[Path] = None,
                 run_file: Optional[Path] = None) -> List[str]:
        """Command-line arguments for the executable (``--ros-args ...``), layers in order.

        ``override_file`` and ``run_file`` hold :attr:`parameters` and :attr:`run_parameters`
        (:func:`write_params_files`).
        """
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        files = [*self.params_files, override_file, *self.user_params_files, run_file]
        for path in files:
            if path is not None:
                args += ["--params-file", str(path)]
        return args

    def flat_parameters(self, with_run_parameters: bool = True) -> Dict[str, Any]:
        """The node's parameters as the node sees them at start: every layer, in order."""
        flat: Dict[str, Any] = {}
        for path in self.params_files:
            flat.update(load_ros_params(path, self.name))
        flat.update(self.parameters)
        for path in self.user_params_files:
            flat.update(load_ros_params(path, self.name, required=False))
        if with_run_parameters:
            flat.update(self.run_parameters)
        return flat


@dataclass(frozen=True)
class Scenario:
    case: str
    scenario: str
    duration_s: float
    nodes: List[NodeSpec]
    #: What the user's ``--params`` files set that the run fixes (and so does not take).
    warnings: List[str] = field(default_factory=list)

    def node(self, name: str) -> NodeSpec:
        for spec in self.nodes:
            if spec.name == name:
                return spec
        raise KeyError(name)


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


def _merge(target: Dict[str, Dict[str, Any]], overrides: Mapping[str, Any], where: str,
           node_names: Sequence[str]) -> None:
    for node, params in (overrides or {}).items():
        if node in ("duration_s",):
            continue
        if node not in node_names:
            raise GraphError(f"{where}: unknown node {node!r} (graph nodes: {', '.join(node_names)})")
        if not isinstance(params, dict):
            raise GraphError(f"{where}.{node}: expected a mapping of parameters, got {params!r}")
        target.setdefault(node, {}).update(params)


def graph_description(case: str, scenario: str, bag_path: Optional[Path] = None,
                      extra_params_files: Sequence[Path] = (),
                      scenarios_file: Optional[Path] = None,
                      duration_s: Optional[float] = None) -> Scenario:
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
    nodes, warnings = [], []
    for entry in data["nodes"]:
        name = entry["name"]
        fixed = dict(run.get(name, {}))
        for path in user_files:
            for parameter, value in load_ros_params(path, name, required=False).items():
                if parameter in fixed and value != fixed[parameter]:
                    warnings.append(f"{path}: {name}.{parameter} = {value!r} is fixed by hls run "
                                    f"to {fixed[parameter]!r}; the run uses {fixed[parameter]!r}")
        nodes.append(NodeSpec(entry["package"], entry["executable"], name,
                              [package_config(entry["package"], f"{entry['executable']}.yaml")],
                              dict(overrides.get(name, {})), list(user_files), fixed))
    return Scenario(case, scenario, duration_s, nodes, warnings)


def write_params_files(spec: NodeSpec, directory: Path) -> Tuple[Path, Path]:
    """Write a node's case/scenario overrides and its run parameters as ROS 2 params files:
    ``<directory>/<name>.yaml`` and ``<directory>/<name>.run.yaml``; returns both paths."""
    directory = Path(directory)
    return (dump_params_file({spec.name: spec.parameters}, directory / f"{spec.name}.yaml"),
            dump_params_file({spec.name: spec.run_parameters}, directory / f"{spec.name}.run.yaml"))
