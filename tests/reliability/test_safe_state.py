"""Safe states that the fault tests first found missing: 0 A when the real-time controller
goes silent, and zero-state gains of the wrong size refused."""

from __future__ import annotations

import pytest


@pytest.mark.serial
def test_realtime_simulator_applies_zero_current_after_command_timeout():
    """When the controller dies in real time, a held last command keeps driving the table
    (before this safeguard the fault tests measured 0.17 A held and 128 um of drift in 0.4 s).
    With ``command_timeout_s`` the simulator applies 0 A after that long without a command."""
    from ballscrew_sim.plant import PlantParameters
    from ballscrew_sim.simulator import SimSettings, SimulatorCore

    now = [0.0]
    core = SimulatorCore(
        PlantParameters(control_period_s=2e-3, substeps=21),
        SimSettings(mode="realtime", command_timeout_s=0.02),
        clock=lambda: now[0],
    )
    core.begin()
    core.on_command(1.0)
    for _ in range(5):  # 10 ms: within the timeout, the last command holds
        now[0] += 2e-3
        core.on_tick()
    assert core.plant.applied_current_a == 1.0
    for _ in range(20):  # 40 ms more without a command
        now[0] += 2e-3
        core.on_tick()
    assert core.plant.applied_current_a == 0.0
    assert core.command_timeouts == 1
    assert core.status()[1]["command_timeouts"] == "1"
    core.on_command(0.3)  # a command ends the timeout
    now[0] += 2e-3
    core.on_tick()
    now[0] += 2e-3
    core.on_tick()
    assert core.plant.applied_current_a == 0.3


def test_zero_state_gains_with_leftover_matrix_entries_are_refused():
    """With controller.n_states = 0,
    leftover a/b/c entries mean a parameter set of the wrong size: refused, by name."""
    from hls_controller.errors import ControllerError
    from hls_controller.gains import ControllerGains

    for name, a, b, c in (
        ("controller.a", [1.0], [], []),
        ("controller.b", [], [1.0, 2.0], []),
        ("controller.c", [], [], [3.0]),
    ):
        with pytest.raises(ControllerError, match=name.replace(".", r"\.")):
            ControllerGains.from_flat(
                a, b, c, [1.0, 0.1], n_states=0, n_inputs=2, n_outputs=1, sample_time_s=1e-3
            )
