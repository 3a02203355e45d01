"""Observation in batches (``observation_batch_steps``): the loop is the same, and the bag
reads the same.

* the same short lockstep run composed twice, per step and with the simulator's and the
  controller's observation in batches of 64: bit-identical positions and commands, and every
  per-step sample of ``true_state`` and ``controller_state`` in the batched bag, read by
  ``read_bag`` as the per-step bag's series;
* the batched bag holds ``<topic>_batch`` channels of ``ObservationBatch`` (decodable by
  rosbags alone) and no per-step ones, and the recorder counts each batch's samples;
* a batch size out of range is refused naming the parameter, by both nodes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hls_bringup.graph import Scenario, graph_description

STEPS = 700  # not a multiple of the batch: the last batch is a partial one
BATCH = 64
TRUE_STATE, CONTROLLER_STATE = "/ballscrew/true_state", "/ballscrew/controller_state"


def _run(tmp_path: Path, name: str, batch_steps: int):
    from hls_bringup.composed import ComposedGraph

    graph = graph_description("case2", "step", bag_path=tmp_path / name / "bag")
    duration_s = STEPS * 1.0e-4
    graph.node("ballscrew_sim").run_parameters["stop_time_s"] = duration_s
    graph.node("reference_node").parameters["start_time_s"] = 0.002  # the step inside the run
    if batch_steps > 1:
        graph.node("ballscrew_sim").parameters["observation_batch_steps"] = batch_steps
        graph.node("hls_controller").parameters["observation_batch_steps"] = batch_steps
    scenario = Scenario(graph.case, graph.scenario, duration_s, graph.nodes)
    with ComposedGraph(scenario, tmp_path / name / "params") as composed:
        composed.wait_ready(timeout_s=60.0)
        progress = composed.run(stall_timeout_s=20.0)
        bag = composed.finish()  # the controller's last samples go out here
        samples = composed.recorder.sample_counts
    assert progress.steps == STEPS
    return bag, samples


@pytest.mark.ros
@pytest.mark.slow
def test_batched_observation_gives_the_same_loop_and_the_same_series(tmp_path):
    from rosbags.highlevel import AnyReader

    from hls_tools.bag import read_bag, read_bag_metadata, read_joint_states
    from hls_tools.bag.definitions import jazzy_typestore

    per_step_bag, per_step_samples = _run(tmp_path, "per_step", 1)
    batched_bag, samples = _run(tmp_path, "batched", BATCH)
    assert per_step_samples == {}
    assert samples == {f"{TRUE_STATE}_batch": STEPS, f"{CONTROLLER_STATE}_batch": STEPS}

    counts = read_bag_metadata(batched_bag).message_counts
    assert TRUE_STATE not in counts and CONTROLLER_STATE not in counts
    assert counts["/ballscrew/joint_states"] == counts["/ballscrew/current_command"] == STEPS
    # Full batches, and partial ones from the flush timer and the finish: never more than
    # one sample's worth of messages, never fewer than full batches would take.
    for topic in (TRUE_STATE, CONTROLLER_STATE):
        assert -(-STEPS // BATCH) <= counts[f"{topic}_batch"] <= STEPS

    # Outside the suite's reader, rosbags decodes the batches from the bag's own definitions.
    with AnyReader([batched_bag], default_typestore=jazzy_typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == f"{TRUE_STATE}_batch"]
        assert conns[0].msgtype == "hls_interfaces/msg/ObservationBatch"
        stamps = []
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            assert msg.sample_type == "hls_interfaces/msg/PlantState"
            assert msg.values.size == msg.stamp_ns.size * len(msg.fields)
            stamps += msg.stamp_ns.tolist()
    assert stamps == sorted(stamps) and len(set(stamps)) == STEPS

    a, b = read_bag(per_step_bag), read_bag(batched_bag)
    # One topic alone reads the same too (hls identify, the spectrum).
    np.testing.assert_array_equal(
        read_joint_states(batched_bag, TRUE_STATE).position_m, a.true_state.position_m
    )
    # The loop: the same measurements and commands, bit for bit.
    np.testing.assert_array_equal(b.joint_states.position_m, a.joint_states.position_m)
    np.testing.assert_array_equal(b.current_command.data, a.current_command.data)
    # The observation: every sample, as the per-step bag has it.
    for name in ("stamp_s", "position_m", "velocity_m_s", "effort_n"):
        np.testing.assert_array_equal(getattr(b.true_state, name), getattr(a.true_state, name), err_msg=name)
    assert b.true_state.stamp_s.size == STEPS
    # A batched sample is received at its stamp; a per-step one when the executor came to the
    # recorder's reader, by then the same step or a few later in sim time.
    # (receipts are ns / 1e9, stamps sec + nanosec * 1e-9: equal to the last bits' rounding)
    np.testing.assert_allclose(b.true_state.receipt_s, b.true_state.stamp_s, rtol=0.0, atol=1.0e-15)
    late = a.true_state.receipt_s - a.true_state.stamp_s
    assert np.all(late >= -1.0e-15)
    for name, column in a.controller_state.fields.items():
        if name != "compute_time_s":  # wall time, another in every run
            np.testing.assert_array_equal(b.controller_state.fields[name], column, err_msg=name)
    assert np.all(np.isfinite(b.controller_state.fields["compute_time_s"]))


@pytest.mark.ros
@pytest.mark.parametrize("value", [0, 10_001])
def test_a_batch_size_out_of_range_is_refused_naming_the_parameter(value):
    import rclpy

    from ballscrew_sim.sim_node import SimNode
    from hls_common.errors import HlsError
    from hls_controller.controller_node import ControllerNode
    from rclpy.parameter import Parameter

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        overrides = [Parameter("observation_batch_steps", value=value)]
        for node_class in (SimNode, ControllerNode):
            with pytest.raises(HlsError, match="^observation_batch_steps: must be within"):
                node_class(context=context, parameter_overrides=overrides)
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.ros
@pytest.mark.slow
def test_hls_run_with_batches_waits_for_every_sample_and_records_them(tmp_path):
    """The process graph: the readiness check takes the batch publishers, the run waits until
    the recorder holds a sample per step of each batched topic, and the bag reads whole."""
    from hls_bringup.runner import run_scenario
    from hls_tools.bag import read_bag

    params = tmp_path / "batches.yaml"
    params.write_text(
        "".join(
            f"/**/{node}:\n  ros__parameters:\n    observation_batch_steps: {BATCH}\n"
            for node in ("ballscrew_sim", "hls_controller")
        )
    )
    summary = run_scenario(
        "case2", "step", tmp_path / "run", params_files=[params], show_progress=False, duration_s=STEPS * 1e-4
    )
    assert summary["steps"] == STEPS and not summary["node_errors"], summary["node_errors"]
    assert summary["recorded_samples"] == {f"{TRUE_STATE}_batch": STEPS, f"{CONTROLLER_STATE}_batch": STEPS}
    assert summary["parameters"]["ballscrew_sim"]["observation_batch_steps"] == BATCH
    data = read_bag(tmp_path / "run" / "bag")
    assert data.true_state.stamp_s.size == data.controller_state.fields["stamp_s"].size == STEPS
    np.testing.assert_array_equal(data.controller_state.fields["stamp_s"], data.joint_states.stamp_s)
