"""The composed graph (hls_bringup.composed): every node in one process, one executor.

* a short lockstep run gives the bag a multi-process run gives: one measurement, command and
  controller_state per step, receipt stamps in sim time, and commands/positions that the
  offline fused loop reproduces bit for bit from the recorded references;
* bad graphs and bad parameters are refused with the node and parameter named;
* the benchmark's pure-Python loop is the compiled loop's code, with the same results.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hls_bringup.graph import NodeSpec, Scenario, graph_description

STEPS = 400


def _short_graph(tmp_path: Path, steps: int = STEPS, bag: bool = True) -> Scenario:
    graph = graph_description("case2", "step", bag_path=tmp_path / "bag" if bag else None)
    duration_s = steps * 1.0e-4
    graph.node("ballscrew_sim").run_parameters["stop_time_s"] = duration_s
    # The step at 10 ms would come after the run: start it at 2 ms instead.
    graph.node("reference_node").parameters["start_time_s"] = 0.002
    return Scenario(graph.case, graph.scenario, duration_s, graph.nodes)


def test_composed_module_imports_no_rclpy_until_used():
    code = (
        "import sys, hls_bringup.composed, bench, bench.offline, bench.design; "
        "sys.exit('rclpy' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[2]).returncode == 0


@pytest.mark.ros
def test_composed_lockstep_run_records_the_offline_loop_bit_for_bit(tmp_path):
    from ballscrew_sim.plant import PlantParameters
    from hls_tools.bag import read_bag
    from hls_tools.closed_loop import simulate_closed_loop
    from hls_bringup.composed import ComposedGraph
    from hls_controller.gains import ControllerGains

    graph = _short_graph(tmp_path)
    with ComposedGraph(graph, tmp_path / "params") as composed:
        # One /clock subscription drives the clocks of every node on sim time.
        on_sim_time = [n for n in composed.nodes.values() if n.get_parameter("use_sim_time").value]
        assert len(on_sim_time) >= 2  # controller and recorder (the reference node keeps no time)
        assert composed.shared_clocks == len(on_sim_time) - 1
        clock_subscribers = composed.sim.get_subscriptions_info_by_topic("/clock")
        # The shared time source, the recorder's raw reader, and the reference node's own
        # when it publishes per /clock tick (this graph's step reference is a trajectory).
        assert len(clock_subscribers) <= 3
        composed.wait_ready(timeout_s=60.0)
        progress = composed.run(stall_timeout_s=20.0)
        assert progress.finished and progress.steps == STEPS
        result = composed.design.result
        revision = composed.design.revision
        bag = composed.finish()
    assert (tmp_path / "params" / "ballscrew_sim.yaml").is_file()
    data = read_bag(bag)
    counts = data.message_counts
    for topic in (
        "/ballscrew/joint_states",
        "/ballscrew/true_state",
        "/ballscrew/current_command",
        "/ballscrew/controller_state",
    ):
        assert counts[topic] == STEPS, (topic, counts)
    assert counts["/clock"] >= STEPS and counts["/ballscrew/design_record"] == 1
    # Receipt stamps are the node clock under use_sim_time: sim time, not wall time.
    assert 0.0 <= data.controller_state.receipt_s.max() <= STEPS * 1.0e-4 + 1e-9
    states = data.controller_state
    assert np.all(states["design_revision"] == revision)
    assert states["reference_m"][-1] == pytest.approx(0.05 + 1.0e-3)
    gains = ControllerGains.from_design(result, revision=revision)
    offline = simulate_closed_loop(
        gains, PlantParameters.from_file(), states["reference_m"], states["reference_velocity_m_s"]
    )
    assert np.array_equal(offline["command_a"], data.current_command.data)
    assert np.array_equal(offline["command_a"], states["command_a"])
    assert np.array_equal(offline["true_position_m"], data.true_state.position_m)


@pytest.mark.ros
def test_run_composed_writes_the_runner_layout_and_refuses_an_existing_bag(tmp_path):
    import json

    from hls_bringup import composed

    summary = composed.run_composed("case2", "step", tmp_path, show_progress=False, ready_timeout_s=60.0)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["composed"] is True and run["steps"] == summary["steps"] > 0
    assert run["sim_time_s"] == pytest.approx(run["duration_s"])
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    with pytest.raises(composed.ComposedError, match="exists already"):
        composed.run_composed("case2", "step", tmp_path, show_progress=False)


@pytest.mark.ros
def test_bad_graphs_and_parameters_are_refused_naming_node_and_parameter(tmp_path):
    from hls_bringup.composed import ComposedError, ComposedGraph

    graph = _short_graph(tmp_path, bag=False)
    # Without its bag_path the recorder would create rosbag2_<time> in the working directory.
    graph = Scenario(
        graph.case, graph.scenario, graph.duration_s, [n for n in graph.nodes if n.name != "recorder"]
    )
    no_sim = Scenario(
        graph.case, graph.scenario, graph.duration_s, [n for n in graph.nodes if n.name != "ballscrew_sim"]
    )
    with pytest.raises(ComposedError, match="ballscrew_sim"):
        ComposedGraph(no_sim, tmp_path / "p1")

    stranger = NodeSpec("some_pkg", "some_exe", "stranger", [])
    with pytest.raises(ComposedError, match="stranger.*some_pkg some_exe"):
        ComposedGraph(
            Scenario(graph.case, graph.scenario, graph.duration_s, [*graph.nodes, stranger]), tmp_path / "p2"
        )

    graph.node("ballscrew_sim").parameters["substeps"] = 0
    with pytest.raises(ComposedError, match="ballscrew_sim.*substeps"):
        ComposedGraph(graph, tmp_path / "p3")

    with pytest.raises(ComposedError, match="executor"):
        ComposedGraph(graph, tmp_path / "p4", executor="threads")


def test_bench_interpreted_loop_is_the_compiled_loop():
    from bench.offline import _arguments, interpreted_closed_loop
    from hls_tools.closed_loop import _run

    compiled, _ = _arguments(300)
    python, _ = _arguments(300)
    _run(*compiled)
    interpreted_closed_loop()(*python)
    record = compiled[-3]  # then the controller's and the drive's soft limits
    assert np.abs(record[:, 1] - 0.05).max() > 1e-5  # the table moved: the step was applied
    assert np.array_equal(record, python[-3])
