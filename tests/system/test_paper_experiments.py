"""§4 of the paper through the ROS graph: design node, lockstep simulator, controller,
reference and recorder composed in one process (``hls run --compose``: the same nodes, topics,
QoS, parameters and bags through the RMW, as ``hls demo`` runs them), judged from the bags.
The same runs as separate processes (``hls run``) are held to the golden bags' metrics in
tests/system/test_golden_bags.py.

Runs (documented friction defaults: Fs 100 N, Fc 80 N, ωs 1 mm/s):
- step: 1 mm from mid-stroke, 1 s of sim time;
- ramp: 0.1 mm/s from mid-stroke, 3 s of sim time. At 0.1 mm/s the viscous force is 0.5 N
  against 80-100 N of Coulomb/static friction, so friction dominates.
for Case 1 (Ŵ = 10/s), Case 2 (W = (5s+10)/(0.01s+1)/s) and the PID baseline.

Thresholds and why:
- Case 2 step overshoot <= 0.5 % and error < 1 % of the step 0.5 s after it: the issue's.
- Case 1 overshoot >= 10 x Case 2's, with Case 2's floored at one encoder count (0.1 µm =
  0.01 % of the step): below one count an overshoot cannot be seen by the controller, so a
  ratio to an exact zero would be meaningless.
- Breakaway pulse: within 20 ms of the step the current exceeds Fs/(Kt/R), the current that
  breaks static friction, and 1.5 x the current that holds the table at the end.
- Ramp: Case 1 stick-slip = at least 3 stops with a breakaway, each outrun by the reference
  by >= 1 µm (the report's definition); Case 2's peak-to-peak tracking error after the 1 s
  transient <= 1/10 of Case 1's (the issue's).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hls_tools import report
from hls_tools.bag import read_bag, read_bag_metadata, read_records
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.controller_config import ControllerNodeConfig
from hls_tools.replay import replay_bag
from hls_bringup.composed import run_composed
from ballscrew_sim.plant import PlantParameters

# Six graph runs take 60-120 s here, once 274 s in a loaded full-suite run of the process
# graph: more than the suite-wide 300 s that pytest-timeout gives a test with its fixture.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(900)]

RUNS = [(case, scenario) for scenario in ("step", "ramp") for case in ("case1", "case2", "pid")]
PER_STEP_TOPICS = (
    "/ballscrew/joint_states",
    "/ballscrew/true_state",
    "/clock",
    "/ballscrew/current_command",
    "/ballscrew/controller_state",
)
STEP_M = 1.0e-3
ENCODER_COUNT_M = 1.0e-7


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every run through the ROS graph, then `hls report` over all bags."""
    root = tmp_path_factory.mktemp("paper")
    summaries = {}
    for case, scenario in RUNS:
        summaries[(case, scenario)] = run_composed(
            case, scenario, root / f"{case}_{scenario}", show_progress=False
        )
    bags = [root / f"{c}_{s}" / "bag" for c, s in RUNS]
    assert report.main([*map(str, bags), "--out", str(root / "report")]) == 0
    metrics = {
        (c, s): json.loads((root / "report" / f"{c}_{s}" / "metrics.json").read_text()) for c, s in RUNS
    }
    (root / "summary.json").write_text(
        json.dumps(
            {
                f"{c}/{s}": {
                    k: metrics[(c, s)].get(k)
                    for k in (
                        "overshoot_pct",
                        "steady_state_error_m",
                        "residual_error_counts",
                        "time_within_tolerance_s",
                        "stick_slip_events",
                        "tracking_error_p2p_m",
                        "dominant_frequency_rad_s",
                        "peak_current_a",
                    )
                }
                for c, s in RUNS
            },
            indent=1,
        )
    )
    print((root / "summary.json").read_text())
    return {
        "root": root,
        "summaries": summaries,
        "metrics": metrics,
        "bags": {(c, s): root / f"{c}_{s}" / "bag" for c, s in RUNS},
    }


def test_every_step_is_in_every_bag(runs):
    for key, bag in runs["bags"].items():
        steps = runs["summaries"][key]["steps"]
        counts = read_bag_metadata(bag).message_counts
        assert steps == round(runs["summaries"][key]["duration_s"] / 1e-4)
        for topic in PER_STEP_TOPICS:
            assert counts[topic] == steps, (key, topic, counts[topic], steps)


def test_case2_step_reaches_the_reference_without_overshoot(runs):
    data = read_bag(runs["bags"][("case2", "step")])
    m2 = runs["metrics"][("case2", "step")]
    assert m2["overshoot_pct"] <= 0.5
    t, y = data.true_state.stamp_s, data.true_state.position_m
    t_step = m2["step"]["step_start_s"]
    target = m2["step"]["final_reference_m"]
    k = np.searchsorted(t, t_step + 0.5)
    assert abs(target - y[k]) < 0.01 * STEP_M
    # Reported, for the note: residual in counts and the time to come within ±1 µm.
    assert isinstance(m2["residual_error_counts"], int)
    assert m2["time_within_tolerance_s"] is not None and m2["time_within_tolerance_s"] < 1.0


def test_case1_step_overshoots_ten_times_more(runs):
    o1 = runs["metrics"][("case1", "step")]["overshoot_pct"]
    o2 = runs["metrics"][("case2", "step")]["overshoot_pct"]
    floor_pct = 100.0 * ENCODER_COUNT_M / STEP_M
    assert o1 >= 10.0 * max(o2, floor_pct), (o1, o2)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_breakaway_current_pulse_at_the_start(runs, case):
    data = read_bag(runs["bags"][(case, "step")])
    params = PlantParameters.from_file(None)
    breakaway_a = params.static_friction_n / params.force_per_ampere_n_per_a
    state = data.controller_state
    t, i = state["stamp_s"], state["command_a"]
    t_step = runs["metrics"][(case, "step")]["step"]["step_start_s"]
    pulse = np.max(np.abs(i[(t >= t_step) & (t < t_step + 0.02)]))
    holding = np.mean(np.abs(i[t >= t[-1] - 0.2]))
    assert pulse > breakaway_a
    assert pulse > 1.5 * holding


def test_case1_ramp_stick_slips_and_case2_follows(runs):
    m1 = runs["metrics"][("case1", "ramp")]
    m2 = runs["metrics"][("case2", "ramp")]
    assert m1["stick_slip_events"] >= 3
    assert m2["tracking_error_p2p_m"] <= m1["tracking_error_p2p_m"] / 10.0, (
        m1["tracking_error_p2p_m"],
        m2["tracking_error_p2p_m"],
    )
    # The stick-slip frequency is reported; the paper saw "near 10 rad/s" on its rig.
    assert 1.0 < m1["dominant_frequency_rad_s"] < 100.0


def test_pid_baseline_is_reported_next_to_the_cases(runs):
    for scenario, key in (("step", "overshoot_pct"), ("ramp", "tracking_error_p2p_m")):
        m = runs["metrics"][("pid", scenario)]
        assert m["label"] == "PID"
        assert m[key] is not None and np.isfinite(m[key])


def test_bags_replay_exactly_through_the_controller_library(runs):
    for key, bag in runs["bags"].items():
        result = replay_bag(bag)
        assert result.identical, (key, result.max_abs_difference_a)


@pytest.mark.parametrize("key", [("case2", "step"), ("case1", "ramp")])
def test_ros_lockstep_run_equals_the_offline_fast_path(runs, key):
    """Same gains, plant and per-step reference: the fused njit loop reproduces the ROS run
    bit for bit (true position and command at every step)."""
    bag = runs["bags"][key]
    data = read_bag(bag)
    params, gains = read_records(bag, "controller")[-1][1]
    config = ControllerNodeConfig.from_params(params)
    state = data.controller_state
    offline = simulate_closed_loop(
        gains,
        PlantParameters.from_file(None),
        state["reference_m"],
        state["reference_velocity_m_s"],
        config.options,
    )
    assert np.array_equal(offline["command_a"], state["command_a"])
    assert np.array_equal(offline["true_position_m"], data.true_state.position_m)
