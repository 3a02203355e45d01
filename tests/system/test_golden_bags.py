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
- Re-run: the scenario through the ROS graph again; its metrics agree with the golden
  bag's within the tolerances below.
- A change that alters the closed loop fails these tests: shown by perturbing a gain.

Re-run tolerances: the plant, the controller and the lockstep protocol are deterministic,
and with the stamped trajectory reference (the reference node's default) two runs of the
graph were bit-identical when checked. The tolerances are the contract for any reference
source, including a Float64 one, whose arrival order between processes can differ. A step that arrives a few periods later shifts the
response in time but not its shape, so shape metrics get tight bounds: overshoot within
0.05 percentage points (half a count of a 1 mm step), errors within 0.3 µm (3 counts),
IAE and peak current within 3 %. A ramp reference that lags by a varying few periods adds
up to v·ΔT = 0.1 mm/s x 1 ms = 0.1 µm of error; p2p error and IAE get 10 % + 0.3 µm, the
count of stick-slip events ±1.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hls_tools import metrics as m
from hls_tools.bag import read_bag, read_bag_metadata, read_records
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.controller_config import ControllerNodeConfig
from hls_tools.replay import replay_bag
from hls_bringup.runner import run_scenario
from ballscrew_sim.plant import PlantParameters
from tests.make_golden import GOLDEN_DIR, GOLDEN_RUNS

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
    "/clock": "rosgraph_msgs/msg/Clock"}

PER_STEP_TOPICS = ("/ballscrew/joint_states", "/ballscrew/true_state", "/clock",
                   "/ballscrew/current_command", "/ballscrew/controller_state")
TOLERANCES = {  # metric -> (relative, absolute)
    "overshoot_pct": (0.0, 0.05), "steady_state_error_m": (0.0, 3e-7),
    "final_error_m": (0.0, 3e-7), "iae": (0.03, 0.0), "peak_current_a": (0.03, 0.0),
    "tracking_error_p2p_m": (0.10, 3e-7), "stick_slip_events": (0.0, 1.0),
}


def golden(name: str, directory: Path = GOLDEN_DIR) -> Path:
    path = directory / name / "bag"
    assert path.is_dir(), f"golden bag {path} missing: run `make golden`"
    return path


def key_metrics(t, y, v, r, i, kind: str) -> dict:
    """The metrics a regression compares, from arrays (bag or offline run alike)."""
    out = {"iae": m.iae(t, r - y), "peak_current_a": float(np.max(np.abs(i))),
           "final_error_m": float(r[-1] - y[-1])}
    if kind == "step":
        step = m.step_metrics(t, y, r)
        out.update(overshoot_pct=step.overshoot_pct, steady_state_error_m=step.steady_state_error_m)
    else:
        tracking = m.tracking_metrics(t, y, r, transient_s=0.1)
        out["tracking_error_p2p_m"] = tracking.tracking_error_p2p_m
        out["stick_slip_events"] = float(len(m.stick_slip_events(t, v, r, min_lag_m=1e-6)))
    return out


def bag_metrics(bag: Path, kind: str) -> dict:
    data = read_bag(bag)
    state = data.controller_state
    return key_metrics(data.true_state.stamp_s, data.true_state.position_m,
                       data.true_state.velocity_m_s, state["reference_m"], state["command_a"], kind)


def violations(actual: dict, expected: dict) -> list:
    bad = []
    for name, want in expected.items():
        rel, abs_ = TOLERANCES[name]
        got = actual[name]
        if not (math.isfinite(got) and abs(got - want) <= abs_ + rel * abs(want)):
            bad.append(f"{name}: {got!r} vs golden {want!r} (tolerance {rel:.0%} + {abs_:g})")
    return bad


def kind_of(name: str) -> str:
    return GOLDEN_RUNS[name][1]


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
        read_records(golden(name), "controller")[-1])
    assert np.array_equal(old_gains.a, new_gains.a) and old_gains.source == new_gains.source


def _scaled(gains, factor: float):
    return replace(gains, c=gains.c * factor)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_a_perturbed_gain_is_caught(name):
    """1 % more controller output gain: the replay no longer matches, and the closed loop
    it produces (offline, same references) leaves the re-run tolerances."""
    bag = golden(name)
    assert not replay_bag(bag, modify_gains=lambda g: _scaled(g, 1.01)).identical
    data = read_bag(bag)
    params, gains = read_records(bag, "controller")[-1][1]
    options = ControllerNodeConfig.from_record(params).options
    state = data.controller_state
    plant = PlantParameters.from_file(None)

    def offline(g) -> dict:
        out = simulate_closed_loop(g, plant, state["reference_m"], state["reference_velocity_m_s"], options)
        return key_metrics(out["t_s"], out["true_position_m"], out["true_velocity_m_s"],
                           out["reference_m"], out["command_a"], kind_of(name))

    expected = bag_metrics(bag, kind_of(name))
    assert violations(offline(gains), expected) == []  # unperturbed: the same loop
    assert violations(offline(_scaled(gains, 1.01)), expected) != []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN_RUNS))
def test_rerun_through_ros_matches_the_golden_metrics(tmp_path, name):
    case, scenario, duration_s = GOLDEN_RUNS[name]
    summary = run_scenario(case, scenario, tmp_path / name, duration_s=duration_s,
                           show_progress=False)
    assert summary["steps"] == round(duration_s / 1e-4)
    expected = bag_metrics(golden(name), kind_of(name))
    actual = bag_metrics(tmp_path / name / "bag", kind_of(name))
    assert violations(actual, expected) == []
