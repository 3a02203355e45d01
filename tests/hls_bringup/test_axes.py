"""Two axes in one graph (``hls run --axes x,y``): one bag, each axis its own loop.

Each axis has its own plant (a heavier table on y) and design (Eq. 9 on y); the bag's stream
of each axis must equal, bit for bit, the fused offline loop of that axis's parameters
(:mod:`hls_tools.sweep.case`, the loop ``hls sweep`` runs), and ``hls report`` must write
metrics per axis.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hls_bringup.graph import graph_description
from hls_tools.bag import bag_namespaces, read_bag, read_bag_metadata
from hls_tools.sweep.case import LOOP_NODES, CaseInputs, case_design, case_signals

DURATION_S = 0.3
AXES_PARAMS = (
    "/y/ballscrew_sim:\n  ros__parameters: {plant: {mass_kg: 0.7}}\n"
    "/y/design_node:\n  ros__parameters: {weight: {preset: eq9}}\n"
)


@pytest.mark.ros
@pytest.mark.slow
def test_two_axes_with_different_plants_each_match_their_own_offline_loop(tmp_path):
    params = tmp_path / "axes.yaml"
    params.write_text(AXES_PARAMS)
    out = tmp_path / "run"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "hls_bringup.cli",
            "run",
            "--axes",
            "x,y",
            "--case",
            "case2",
            "--scenario",
            "step",
            "--duration",
            str(DURATION_S),
            "--params",
            str(params),
            "--quiet",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    bag = out / "bag"
    metadata = read_bag_metadata(bag)
    assert bag_namespaces(metadata) == ["/x", "/y"]
    steps = int(round(DURATION_S / 1e-4))
    for axis in ("/x", "/y"):
        for topic in ("joint_states", "true_state", "current_command", "controller_state"):
            assert metadata.message_counts[f"{axis}/{topic}"] == steps, (axis, topic)
    # One clock owner for the graph: one /clock message per step of the first axis.
    assert metadata.message_counts["/clock"] == steps

    graph = graph_description(
        "case2", "step", extra_params_files=[params], axes=["x", "y"], duration_s=DURATION_S
    )
    positions = {}
    for axis in ("/x", "/y"):
        inputs = CaseInputs(
            DURATION_S, {name: graph.node(f"{axis}/{name}").flat_parameters() for name in LOOP_NODES}
        )
        design = case_design(inputs)
        offline = case_signals(inputs, design)
        data = read_bag(bag, namespace=axis)
        assert np.array_equal(data.true_state.position_m, offline["true_position_m"]), axis
        assert np.array_equal(data.joint_states.position_m, offline["position_m"]), axis
        assert np.array_equal(data.current_command.data, offline["command_a"]), axis
        assert data.design["weight"]["preset"] == ("case2" if axis == "/x" else "eq9")
        positions[axis] = data.true_state.position_m
    # Different plants and designs give different motions: the streams are not one copy.
    assert not np.array_equal(positions["/x"], positions["/y"])

    report = subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", "report", str(bag), "--out", str(tmp_path / "report")],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert report.returncode == 0, report.stdout + report.stderr
    metrics = {
        json.loads(p.read_text())["axis"]: json.loads(p.read_text())
        for p in (tmp_path / "report").glob("*/metrics.json")
    }
    assert set(metrics) == {"/x", "/y"}
    assert all(m["n_sim_steps"] == steps for m in metrics.values())
    assert metrics["/x"]["label"] != metrics["/y"]["label"]  # Case 2 and Eq. 9
