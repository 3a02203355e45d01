"""The launch file and `hls run` start the same graph.

`launch`/`launch_ros` are not installable here, so the launch file is executed against
minimal stand-ins that record what it asks for; the result must equal the graph that the
runner starts, node for node and parameter for parameter.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from hls_bringup.graph import GraphError, graph_description, load_scenarios, write_params_files
from tests.packaging.test_workspace import declared_console_scripts

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "src/hls_bringup/launch/ballscrew_graph.launch.py"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


def _fake_launch_modules(monkeypatch):
    names = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {
            n: type(n, (_Recorded,), {})
            for n in ("DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler")
        },
        "launch.event_handlers": {"OnProcessExit": type("OnProcessExit", (_Recorded,), {})},
        "launch.events": {"Shutdown": type("Shutdown", (_Recorded,), {})},
        "launch.substitutions": {"LaunchConfiguration": _LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": type("Node", (_Recorded,), {})},
    }
    for mod_name, attrs in names.items():
        mod = types.ModuleType(mod_name)
        for key, value in attrs.items():
            setattr(mod, key, value)
        monkeypatch.setitem(sys.modules, mod_name, mod)


def _launch_nodes(monkeypatch, **launch_args):
    _fake_launch_modules(monkeypatch)
    spec = importlib.util.spec_from_file_location("ballscrew_graph_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    declared = {
        a.args[0] if a.args else a.kwargs["name"]: a.kwargs.get("default_value")
        for a in description.args[0]
        if type(a).__name__ == "DeclareLaunchArgument"
    }
    opaque = [a for a in description.args[0] if type(a).__name__ == "OpaqueFunction"]
    assert len(opaque) == 1
    context = types.SimpleNamespace(launch_configurations={**declared, **launch_args})
    actions = opaque[0].kwargs["function"](context)
    return [a for a in actions if type(a).__name__ == "Node"]


@pytest.mark.parametrize("case", ["case1", "case2", "eq9", "pid"])
@pytest.mark.parametrize("scenario", ["step", "ramp", "sine"])
def test_launch_file_starts_the_runner_graph(monkeypatch, tmp_path, case, scenario):
    bag = str(tmp_path / "bag")
    nodes = _launch_nodes(monkeypatch, case=case, scenario=scenario, bag_path=bag, params="", axes="")
    graph = graph_description(case, scenario, bag_path=Path(bag))
    launched = {n.kwargs["name"]: n.kwargs for n in nodes}
    assert set(launched) == {s.name for s in graph.nodes} | {"supervisor"}
    for spec in graph.nodes:
        node = launched[spec.name]
        assert (node["package"], node["executable"]) == (spec.package, spec.executable)
        assert node["namespace"] == spec.namespace
        package_file, overrides, run = node["parameters"]
        assert [package_file] == [str(p) for p in spec.params_files]
        assert overrides == spec.layered_overrides() and run == spec.run_parameters
        assert spec.executable in declared_console_scripts(spec.package)
    sup = launched["supervisor"]
    assert sup["arguments"] == ["--duration", str(graph.duration_s)]
    assert (sup["package"], sup["executable"]) == ("hls_bringup", "supervisor")
    assert "supervisor" in declared_console_scripts("hls_bringup")


def test_launch_file_namespaces_each_axis(monkeypatch, tmp_path):
    """axes:=x,y: one group of nodes per axis namespace, one recorder, and the supervisor
    told the axes; the per-axis sections of a params file reach their axis only."""
    mine = tmp_path / "axes.yaml"
    mine.write_text("/y/ballscrew_sim:\n  ros__parameters: {plant: {mass_kg: 0.7}}\n")
    nodes = _launch_nodes(
        monkeypatch, case="case2", scenario="step", bag_path="", params=str(mine), axes="x,y"
    )
    placed = sorted(
        (n.kwargs["namespace"], n.kwargs["name"]) for n in nodes if n.kwargs["name"] != "supervisor"
    )
    assert placed == sorted(
        [("/", "recorder")]
        + [
            (f"/{a}", name)
            for a in "xy"
            for name in ("design_node", "ballscrew_sim", "hls_controller", "reference_node")
        ]
    )
    sims = {
        n.kwargs["namespace"]: n.kwargs["parameters"] for n in nodes if n.kwargs["name"] == "ballscrew_sim"
    }
    assert sims["/y"][1]["plant.mass_kg"] == 0.7 and "plant.mass_kg" not in sims["/x"][1]
    assert sims["/x"][2]["publish_clock"] is True and sims["/y"][2]["publish_clock"] is False
    supervisor = next(n for n in nodes if n.kwargs["name"] == "supervisor")
    assert supervisor.kwargs["arguments"][-2:] == ["--axes", "x,y"]


def test_scenario_overrides_reach_the_nodes(tmp_path):
    graph = graph_description("case1", "ramp", bag_path=tmp_path / "bag")
    data = load_scenarios()
    assert graph.node("design_node").parameters["weight.preset"] == "case1"
    assert (
        graph.node("ballscrew_sim").run_parameters["stop_time_s"] == data["scenarios"]["ramp"]["duration_s"]
    )
    assert graph.node("recorder").run_parameters["bag_path"] == str(tmp_path / "bag")
    for name in ("hls_controller", "recorder"):
        assert graph.node(name).run_parameters["use_sim_time"] is True
    # Nodes that keep no time are spared the 10 kHz /clock subscription of sim time.
    for name in ("design_node", "reference_node"):
        assert graph.node(name).run_parameters.get("use_sim_time", False) is False
    path, run_path = write_params_files(graph.node("design_node"), tmp_path)
    assert run_path.name == "design_node.run.yaml"
    import yaml

    section = yaml.safe_load(path.read_text())["/ballscrew/design_node"]
    assert section["ros__parameters"]["weight"]["preset"] == "case1"


def test_unknown_case_or_scenario_is_named():
    with pytest.raises(GraphError, match="case7"):
        graph_description("case7", "step")
    with pytest.raises(GraphError, match="zigzag"):
        graph_description("case2", "zigzag")


def test_view_adds_the_live_view_in_the_root_namespace_told_every_axis(monkeypatch, tmp_path):
    """``hls run --view`` / ``view:=true``: one foxglove_bridge for all axes; without it, none."""
    assert "foxglove_bridge" not in {s.name for s in graph_description("case2", "step").nodes}
    graph = graph_description("case2", "step", axes=["x", "y"], view=True)
    bridge = graph.node("foxglove_bridge")
    assert (bridge.package, bridge.executable, bridge.namespace) == ("hls_tools", "foxglove_bridge", "/")
    assert bridge.run_parameters["namespaces"] == "/x,/y"
    assert bridge.executable in declared_console_scripts("hls_tools")
    assert bridge.flat_parameters()["port"] == 8765
    nodes = _launch_nodes(
        monkeypatch, case="case2", scenario="step", bag_path="", params="", axes="x,y", view="true"
    )
    launched = [n.kwargs for n in nodes if n.kwargs["name"] == "foxglove_bridge"]
    assert len(launched) == 1 and launched[0]["namespace"] == "/"
    assert launched[0]["parameters"][2] == {"namespaces": "/x,/y"}
