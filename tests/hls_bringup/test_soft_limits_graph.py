"""A destabilising controller through the graph: the table stops before the soft limits.

The controller takes gains of the wrong sign (positive feedback on the position error: the
1 mm step drives the table away from its reference at full current). Through the composed
lockstep graph (``hls run --compose``), with the controller's soft limits, and again with
them off so that only the simulator's own (the drive's) act, the table must stop before the
soft limit in force and never reach the stroke's end (no end-stop hit in the bag). The
fused offline loop, given the same soft limits, reproduces both runs bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: Positive feedback on the position error: u = +4000 A/m x (y - r), saturated at 2 A.
DESTABILISING = {
    "gains_source": "parameters",
    "controller.a": [0.0],
    "controller.b": [0.0, 0.0],
    "controller.c": [0.0],
    "controller.d": [-4000.0, 0.0],
    "controller.n_states": 1,
    "controller.n_inputs": 2,
    "controller.n_outputs": 1,
    "controller.sample_time": 1.0e-4,
}
DURATION_S = 0.6


def _run(tmp_path: Path, name: str, controller: dict):
    from hls_bringup.composed import run_composed

    params = tmp_path / f"{name}.yaml"
    params.write_text(yaml.safe_dump({"/**/hls_controller": {"ros__parameters": controller}}))
    out = tmp_path / name
    summary = run_composed("case2", "step", out, [params], show_progress=False, duration_s=DURATION_S)
    return summary, out / "bag"


def _true_states(bag: Path):
    from tests.reliability.graph import bag_messages

    return [m for _, m in bag_messages(bag, "/ballscrew/true_state")]


def _end_stop_hits(bag: Path) -> int:
    """``limit_hits`` of the simulator's last diagnostics in the bag."""
    from tests.reliability.graph import bag_messages

    statuses = [
        s
        for _, m in bag_messages(bag, "/diagnostics")
        for s in m.status
        if s.name == "/ballscrew/ballscrew_sim: simulator"
    ]
    return int({kv.key: kv.value for kv in statuses[-1].values}["limit_hits"])


def _assert_offline_loop_equals(bag: Path, controller: dict) -> None:
    """The fused loop of the same gains, references and soft limits gives the bag's commands
    and true positions exactly."""
    from ballscrew_sim.plant import PlantParameters
    from ballscrew_sim.simulator import SimSettings, drive_soft_limits
    from hls_controller.controller_config import CONTROLLER_NODE_NAME, ControllerNodeConfig, default_params
    from hls_controller.gains import gains_from_params
    from hls_tools.bag import read_bag
    from hls_tools.closed_loop import simulate_closed_loop

    data = read_bag(bag)
    config = ControllerNodeConfig.from_params({**default_params(CONTROLLER_NODE_NAME), **controller})
    plant = PlantParameters.from_file()
    offline = simulate_closed_loop(
        gains_from_params(controller),
        plant,
        data.controller_state["reference_m"],
        data.controller_state["reference_velocity_m_s"],
        config.options,
        controller_soft_limits=config.soft_limits,
        drive_soft_limits=drive_soft_limits(plant, SimSettings()),
    )
    assert np.array_equal(offline["command_a"], data.current_command.data)
    assert np.array_equal(offline["true_position_m"], data.true_state.position_m)


def test_a_destabilising_design_stops_before_the_soft_limit_not_at_the_end_stop(tmp_path):
    from ballscrew_sim.simulator import SimSettings

    drive_min = SimSettings().soft_limit_min_m  # the simulator's (the drive's) limit
    summary, bag = _run(tmp_path, "controller_limits", DESTABILISING)
    states = _true_states(bag)
    positions = np.array([m.position_m for m in states])
    assert summary["steps"] == round(DURATION_S / 1e-4)
    # The table ran away from its reference, to the controller's lower soft limit (2 mm)...
    assert positions.min() < 0.0025, positions.min()
    assert positions.min() >= 0.002 - 1e-6
    assert states[-1].soft_limit_cuts == 0  # the controller's cut acted, not the drive's
    assert not any(m.soft_limited for m in states)
    assert _end_stop_hits(bag) == 0
    _assert_offline_loop_equals(bag, DESTABILISING)

    summary, bag = _run(tmp_path, "drive_limits_only", {**DESTABILISING, "soft_limits.enabled": False})
    states = _true_states(bag)
    positions = np.array([m.position_m for m in states])
    # ... and with the controller's off, to the drive's (1 mm), never to the stroke's end.
    assert drive_min <= positions.min() < drive_min + 0.0005, positions.min()
    assert states[-1].soft_limit_cuts > 0 and any(m.soft_limited for m in states)
    assert _end_stop_hits(bag) == 0
    _assert_offline_loop_equals(bag, {**DESTABILISING, "soft_limits.enabled": False})
