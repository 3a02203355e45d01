"""Bag-based regression tests on the golden bags in tests/data/golden/ (`make golden`).

- Format: the bag opens with rosbags' AnyReader with no registration (the MCAP holds the
  definitions of the hls_interfaces messages); MCAP, metadata version 9; one message per
  simulated step on every per-step topic.
- Older format: the golden bags of the previous release (tests/data/golden_v1/: JSON on
  /hls/design and /hls/controller, Float64 commands, a Float64MultiArray controller state)
  still read and replay exactly, as long as older bags matter.
- Offline replay: the recorded measurements and the reference the controller used for each
  of them, fed through the controller library, give the recorded commands exactly (same
  compiled kernel, same float64 inputs; CDR carries float64 losslessly).
- Re-run: the scenario through the ROS graph again, compared with the golden bag by the
  public regression tool (the ``hls_run`` and ``hls_baseline`` fixtures of the hls pytest
  plugin, ``hls regress`` underneath): every metric of ``metrics.json`` within
  ``tests/data/golden/tolerances.yaml`` (the shipped defaults, and an improvement fails too).
- A change that alters the closed loop fails these tests: shown by perturbing a gain.

The plant, the controller and the lockstep protocol are deterministic, and with the stamped
trajectory reference (the reference node's default) two runs of the graph were bit-identical
when checked. The shipped tolerances are the contract for any reference source, including a
Float64 one, whose arrival order between processes can differ
(``src/hls_tools/config/regress_tolerances.yaml`` says how they were chosen).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hls_tools import metrics as m
from hls_tools.bag import read_bag, read_bag_metadata, read_records
from hls_tools.closed_loop import simulate_closed_loop
from hls_tools.regress import compare_metrics, load_tolerances
from hls_tools.report import RunSignals, analyse_bag, signal_metrics
from hls_controller.controller_config import ControllerNodeConfig
from hls_tools.replay import replay_bag
from ballscrew_sim.plant import PlantParameters
from tests.make_golden import GOLDEN_DIR, GOLDEN_OPTIONS, GOLDEN_RUNS, GOLDEN_TOLERANCES

#: The golden bags of the previous release (format 1), kept to test the older-format reader.
GOLDEN_V1_DIR = GOLDEN_DIR.parent / "golden_v1"
#: Topic -> message type of the graph's bags (format 2).
TYPED_TOPICS = {
    "/ballscrew/joint_states": "sensor_msgs/msg/JointState",
    "/ballscrew/true_state": "hls_interfaces/msg/PlantState",
    "/ballscrew/current_command": "hls_interfaces/msg/CurrentCommand",
    "/ballscrew/controller_state": "hls_interfaces/msg/ControllerState",
    "/ballscrew/design_record": "hls_interfaces/msg/DesignRecord",
    "/ballscrew/controller_record": "hls_interfaces/msg/ControllerRecord",
    "/clock": "rosgraph_msgs/msg/Clock",
}

PER_STEP_TOPICS = (
    "/ballscrew/joint_states",
    "/ballscrew/true_state",
    "/clock",
    "/ballscrew/current_command",
    "/ballscrew/controller_state",
)


def golden(name: str, directory: Path = GOLDEN_DIR) -> Path:
    path = directory / name / "bag"
    assert path.is_dir(), f"golden bag {path} missing: run `make golden`"
    return path


def regressions(baseline: dict, candidate: dict) -> list:
    """The failing metrics of ``candidate`` against ``baseline`` (hls regress's verdicts)."""
    tolerances = load_tolerances(GOLDEN_TOLERANCES)
    return [f"{c.name}: {c.reason}" for c in compare_metrics(baseline, candidate, tolerances) if c.failed]


@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_golden_bag_format(name):
    from rosbags.highlevel import AnyReader

    bag = golden(name)
    meta = read_bag_metadata(bag)
    assert meta.storage_id == "mcap" and meta.version == 9
    for topic, msgtype in TYPED_TOPICS.items():
        assert meta.message_types[topic] == msgtype, topic
    # No typestore given: every definition comes from the bag itself, as for outside readers.
    with AnyReader([bag]) as reader:
        assert reader.duration > 0
        for conn in reader.connections:
            if conn.topic in TYPED_TOPICS:
                raw = next(raw for c, _t, raw in reader.messages(connections=[conn]))
                assert reader.deserialize(raw, conn.msgtype).__msgtype__ == conn.msgtype
    steps = json.loads((bag.parent / "run.json").read_text())["steps"]
    assert steps == round(GOLDEN_RUNS[name][2] / 1e-4)
    for topic in PER_STEP_TOPICS:
        assert meta.message_counts[topic] == steps, topic


@pytest.mark.parametrize("directory", [GOLDEN_DIR, GOLDEN_V1_DIR], ids=["typed", "v1"])
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_golden_bag_replays_exactly(name, directory):
    bag = golden(name, directory)
    result = replay_bag(bag)
    assert result.identical, result.max_abs_difference_a
    assert result.replayed_a.size == json.loads((bag.parent / "run.json").read_text())["steps"]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_the_older_format_reads_as_the_typed_one(name):
    """The v1 golden bag and today's, of the same scenario, read into the same signals:
    the reader of the older format gives what the typed messages give."""
    old, new = read_bag(golden(name, GOLDEN_V1_DIR)), read_bag(golden(name))
    assert old.design["weight"]["preset"] == new.design["weight"]["preset"]
    assert old.design["gamma"] == pytest.approx(new.design["gamma"], rel=1e-12)
    assert np.array_equal(old.true_state.position_m, new.true_state.position_m)
    assert np.array_equal(old.current_command.data, new.current_command.data)
    for field in ("reference_m", "command_a", "saturated", "design_revision"):
        assert np.array_equal(old.controller_state[field], new.controller_state[field]), field
    (_, (_, old_gains)), (_, (_, new_gains)) = (
        read_records(golden(name, GOLDEN_V1_DIR), "controller")[-1],
        read_records(golden(name), "controller")[-1],
    )
    assert np.array_equal(old_gains.a, new_gains.a) and old_gains.source == new_gains.source


def _scaled(gains, factor: float):
    return replace(gains, c=gains.c * factor)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_a_perturbed_gain_is_caught(name):
    """1 % more controller output gain: the replay no longer matches, and the closed loop
    it produces (offline, same references) regresses against the golden bag's metrics."""
    bag = golden(name)
    assert not replay_bag(bag, modify_gains=lambda g: _scaled(g, 1.01)).identical
    data = read_bag(bag)
    params, gains = read_records(bag, "controller")[-1][1]
    options = ControllerNodeConfig.from_record(params).options
    state = data.controller_state
    plant = PlantParameters.from_file(None)

    def offline(g) -> dict:
        out = simulate_closed_loop(g, plant, state["reference_m"], state["reference_velocity_m_s"], options)
        run = RunSignals(
            label=name,
            name=name,
            bag=None,
            kind=m.classify_reference(out["t_s"], out["reference_m"]),
            time_s=out["t_s"],
            position_m=out["true_position_m"],
            velocity_m_s=out["true_velocity_m_s"],
            reference_m=out["reference_m"],
            current_time_s=out["t_s"],
            current_a=out["command_a"],
            encoder_position_m=out["position_m"],
        )
        return signal_metrics(run, GOLDEN_OPTIONS)

    expected = signal_metrics(analyse_bag(bag, options=GOLDEN_OPTIONS).run, GOLDEN_OPTIONS)
    assert regressions(expected, offline(gains)) == []  # unperturbed: the same loop
    assert regressions(expected, offline(_scaled(gains, 1.01))) != []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_rerun_through_ros_matches_the_golden_bag(hls_run, hls_baseline, name):
    """The scenario through the graph again, as a user's regression test is written."""
    case, scenario, duration_s = GOLDEN_RUNS[name]
    run = hls_run(case, scenario, duration_s=duration_s)
    assert run.summary["steps"] == round(duration_s / 1e-4)
    hls_baseline.assert_matches(run, GOLDEN_DIR / name, tolerances=GOLDEN_TOLERANCES, options=GOLDEN_OPTIONS)
