"""Which parameters a run takes: precedence of the layers, fixed run parameters, typos refused."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hls_bringup.graph import graph_description, write_params_files
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.params_file import load_ros_params


def _effective(spec, tmp_path: Path) -> dict:
    """The parameters rcl would give the node: the params files of its command line, in order."""
    override, run_file = write_params_files(spec, tmp_path / "params")
    args = spec.ros_args(override, run_file)
    files = [Path(args[i + 1]) for i, arg in enumerate(args) if arg == "--params-file"]
    merged = {}
    for path in files:
        merged.update(load_ros_params(path, spec.name, spec.namespace, required=False))
    if spec.name in NODE_PARAMETERS:
        # and what the node takes from its axis file for the axis parameters nothing sets
        merged = with_axis_values(spec.name, merged)
    return merged


def test_a_user_file_beats_the_case_and_the_scenario_but_not_what_the_run_needs(tmp_path):
    mine = tmp_path / "mine.yaml"
    mine.write_text(
        "/**/reference_node:\n  ros__parameters: {amplitude_m: 2.0e-3}\n"
        "/ballscrew/design_node:\n  ros__parameters: {weight: {preset: eq9}}\n"
        "/**:\n  ros__parameters: {}\n"
        "ballscrew:\n  ballscrew_sim:\n"
        "    ros__parameters: {mode: realtime, friction: {static_n: 120.0}}\n"
    )
    graph = graph_description("case1", "step", extra_params_files=[mine])
    assert _effective(graph.node("reference_node"), tmp_path)["amplitude_m"] == 2.0e-3
    assert _effective(graph.node("design_node"), tmp_path)["weight.preset"] == "eq9"
    sim = _effective(graph.node("ballscrew_sim"), tmp_path)
    assert sim["friction.static_n"] == 120.0
    assert sim["mode"] == "lockstep" and sim["autostart"] is False
    assert graph.warnings == [
        f"{mine}: /ballscrew/ballscrew_sim.mode = 'realtime' is fixed by "
        "hls run to 'lockstep'; the run uses 'lockstep'"
    ]


def test_a_bare_node_name_sets_no_node_of_the_graph_and_is_refused(tmp_path):
    """ROS reads ``design_node:`` as ``/design_node``; the nodes run in /ballscrew, so such a
    section would be ignored by every node. hls run says so instead of ignoring it."""
    from hls_bringup.graph import GraphError

    bare = tmp_path / "bare.yaml"
    bare.write_text("design_node:\n  ros__parameters: {gamma_factor: 1.2}\n")
    with pytest.raises(
        GraphError,
        match=r"section 'design_node' sets no node of the graph.*"
        r"'/\*\*/design_node'",
    ):
        graph_description("case2", "step", extra_params_files=[bare])


def test_two_axes_have_one_group_each_and_a_section_per_axis(tmp_path):
    """hls run --axes x,y: one design node, simulator, controller and reference node per
    namespace, one recorder; a fully qualified section sets one axis, /** both."""
    mine = tmp_path / "axes.yaml"
    mine.write_text(
        "/x/ballscrew_sim:\n  ros__parameters: {plant: {mass_kg: 0.6}}\n"
        "/y/design_node:\n  ros__parameters: {weight: {preset: eq9}}\n"
        "/**/reference_node:\n  ros__parameters: {amplitude_m: 2.0e-3}\n"
    )
    graph = graph_description("case2", "step", extra_params_files=[mine], axes=["x", "y"])
    assert graph.namespaces == ["/x", "/y"]
    assert [spec.fully_qualified_name for spec in graph.nodes] == [
        "/recorder",
        "/x/design_node",
        "/y/design_node",
        "/x/ballscrew_sim",
        "/y/ballscrew_sim",
        "/x/hls_controller",
        "/y/hls_controller",
        "/x/reference_node",
        "/y/reference_node",
    ]
    x_sim, y_sim = (
        _effective(graph.node("/x/ballscrew_sim"), tmp_path),
        _effective(graph.node("/y/ballscrew_sim"), tmp_path),
    )
    assert x_sim["plant.mass_kg"] == 0.6 and y_sim["plant.mass_kg"] == 0.49
    # One clock owner: the first axis's simulator publishes /clock, the other none.
    assert x_sim["publish_clock"] is True and y_sim["publish_clock"] is False
    assert _effective(graph.node("/x/design_node"), tmp_path)["weight.preset"] == "case2"
    assert _effective(graph.node("/y/design_node"), tmp_path)["weight.preset"] == "eq9"
    assert all(
        _effective(graph.node(f"/{a}/reference_node"), tmp_path)["amplitude_m"] == 2.0e-3 for a in "xy"
    )
    args = graph.node("/y/hls_controller").ros_args()
    assert args[:5] == ["--ros-args", "-r", "__node:=hls_controller", "-r", "__ns:=/y"]
    with pytest.raises(KeyError, match="in 2 axes"):
        graph.node("ballscrew_sim")


def test_without_a_user_file_the_scenario_and_the_case_apply(tmp_path):
    graph = graph_description("case1", "step")
    assert _effective(graph.node("reference_node"), tmp_path)["amplitude_m"] == 1.0e-3
    assert _effective(graph.node("design_node"), tmp_path)["weight.preset"] == "case1"
    assert graph.warnings == []


def _hls_run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "hls_bringup.cli",
            "run",
            "--case",
            "case2",
            "--scenario",
            "step",
            "--duration",
            "0.02",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )


@pytest.mark.ros
def test_hls_run_takes_the_users_file_and_records_the_effective_parameters(tmp_path):
    far = tmp_path / "far.yaml"
    far.write_text("/**/reference_node:\n  ros__parameters: {amplitude_m: 2.0e-3}\n")
    result = _hls_run(tmp_path, "--params", str(far))
    assert result.returncode == 0, result.stderr
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["parameters"]["reference_node"]["amplitude_m"] == 2.0e-3
    assert run["parameters"]["design_node"]["weight.preset"] == "case2"
    assert run["parameters"]["ballscrew_sim"]["mode"] == "lockstep"
    assert run["parameters"]["hls_controller"]["use_sim_time"] is True
    assert run["node_errors"] == [] and all(code == 0 for code in run["exit_codes"].values())


@pytest.mark.ros
def test_hls_run_refuses_a_typo_in_a_params_file_naming_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/design_node:\n  ros__parameters:\n    gama_factor: 1.2\n")
    result = _hls_run(tmp_path, "--params", str(bad))
    assert result.returncode == 1
    assert "node design_node exited early with code 1" in result.stderr
    assert "gama_factor: is not a design parameter (did you mean 'gamma_factor'?)" in result.stderr
