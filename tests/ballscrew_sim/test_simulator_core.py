"""Lockstep / real-time bookkeeping of the simulator, without DDS."""
from __future__ import annotations

import math

import pytest

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.simulator import Outcome, SimSettings, SimulatorCore


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def lockstep(params, **settings):
    clock = FakeClock()
    return SimulatorCore(params, SimSettings(**settings), clock=clock), clock


def drive(core, commands):
    """Answer every measurement with the next command; returns the measured steps."""
    measured = []
    if core.begin() == Outcome.MEASURED:
        measured.append(core.measured_step)
    for value in commands:
        outcome = core.on_command(value)
        if outcome == Outcome.MEASURED:
            measured.append(core.measured_step)
        elif outcome == Outcome.FINISHED:
            break
    return measured


def test_exact_counts_with_stop_time(params):
    core, _ = lockstep(params, stop_time_s=0.05)
    measured = drive(core, [0.1] * 1000)
    assert measured == list(range(500))   # measurements k = 0..N-1
    assert core.finished and core.plant.step == 500  # N commands applied
    assert core.on_command(0.1) == Outcome.NOTHING and core.ignored_commands == 1
    assert core.status()[0] == "finished"


def test_lockstep_matches_the_offline_run(params):
    from ballscrew_sim.openloop import simulate_open_loop
    import numpy as np

    current = 0.3 * np.sin(np.arange(300) * 0.05)
    offline = simulate_open_loop(params, current)
    core, _ = lockstep(params)
    core.begin()
    for k, value in enumerate(current):
        assert core.measured_step == k
        assert core.position_m == offline["position_m"][k]
        assert core.velocity_m_s == offline["velocity_m_s"][k]
        core.on_command(float(value))


def test_non_finite_command_still_completes_the_step(params):
    core, _ = lockstep(params)
    core.begin()
    core.on_command(0.4)
    held = core.plant.applied_current_a
    assert core.on_command(math.nan) == Outcome.MEASURED
    assert core.plant.step == 2 and core.rejected_commands == 1
    assert core.plant.applied_current_a == held
    core.on_command(math.inf)
    assert core.rejected_commands == 2 and core.last_command_a == 0.4


def test_start_paused_waits_and_resume_starts(params):
    core, _ = lockstep(params, start_paused=True)
    assert core.begin() == Outcome.NOTHING
    assert core.on_command(0.1) == Outcome.NOTHING  # no measurement is out yet
    assert core.plant.step == 0 and core.ignored_commands == 1
    assert core.set_paused(False) == Outcome.MEASURED and core.measured_step == 0


def test_pause_holds_a_command_and_applies_it_on_resume(params):
    core, _ = lockstep(params)
    core.begin()
    core.on_command(0.2)
    core.set_paused(True)
    assert core.on_command(0.3) == Outcome.NOTHING and core.plant.step == 1
    assert core.set_paused(False) == Outcome.MEASURED
    assert core.plant.step == 2 and core.plant.applied_current_a == 0.3
    # Resuming with nothing held just waits for the command.
    core.set_paused(True)
    assert core.set_paused(False) == Outcome.NOTHING and core.pending


def test_timeout_is_detected_once_per_period_and_not_while_paused(params):
    core, clock = lockstep(params, lockstep_timeout_s=0.5)
    core.begin()
    clock.now = 0.4
    assert not core.check_timeout()
    clock.now = 0.6
    assert core.check_timeout() and core.timeouts == 1
    clock.now = 0.9
    assert not core.check_timeout()
    clock.now = 1.2
    assert core.check_timeout() and core.timeouts == 2
    core.set_paused(True)
    clock.now = 5.0
    assert not core.check_timeout()
    core.set_paused(False)  # the paused time is not a timeout
    assert not core.check_timeout()
    core.on_command(0.0)
    clock.now = 5.4
    assert not core.check_timeout() and core.status()[0] == "waiting for command"


def test_reset_returns_to_step_zero(params):
    core, _ = lockstep(params, stop_time_s=0.001)
    drive(core, [0.4] * 20)
    assert core.finished
    assert core.reset() == Outcome.MEASURED
    assert core.plant.step == 0 and not core.finished and core.measured_step == 0
    assert core.plant.position_m == params.initial_position_m


def test_changing_stop_time_resumes_or_finishes(params):
    core, _ = lockstep(params, stop_time_s=0.001)
    drive(core, [0.1] * 20)
    assert core.finished and core.plant.step == 10
    assert core.update(params, SimSettings(stop_time_s=0.002)) == Outcome.MEASURED
    assert not core.finished and core.measured_step == 10
    drive(core, [0.1] * 20)
    assert core.plant.step == 20
    core.update(params, SimSettings(stop_time_s=0.0))
    assert drive(core, [0.1] * 5)[-1] == 25
    assert core.update(params, SimSettings(stop_time_s=0.001)) == Outcome.FINISHED


def test_parameter_update_keeps_state_but_not_mode_or_period(params):
    core, _ = lockstep(params)
    drive(core, [0.4] * 10)
    position = core.plant.position_m
    core.update(params.replace(coulomb_friction_n=60.0), SimSettings())
    assert core.plant.position_m == position and core.plant.params.coulomb_friction_n == 60.0
    with pytest.raises(PlantParameterError, match="control_period_s"):
        core.update(params.replace(control_period_s=2e-4, substeps=20), SimSettings())
    with pytest.raises(PlantParameterError, match="mode"):
        core.update(params, SimSettings(mode="realtime"))


def test_realtime_counts_missed_and_late_commands(params):
    core = SimulatorCore(params, SimSettings(mode="realtime"))
    assert core.begin() == Outcome.MEASURED
    assert core.on_tick() == Outcome.MEASURED and core.missed_deadlines == 1
    core.on_command(0.4)
    assert core.on_tick() == Outcome.MEASURED and core.missed_deadlines == 1
    assert core.plant.applied_current_a == 0.4
    core.on_command(0.1)
    core.on_command(0.2)
    core.on_tick()
    assert core.late_commands == 1 and core.plant.applied_current_a == 0.2
    core.on_tick()  # no command: the last one is held
    assert core.missed_deadlines == 2 and core.plant.applied_current_a == 0.2
    core.set_paused(True)
    assert core.on_tick() == Outcome.NOTHING
    assert not core.check_timeout()  # timeouts are a lockstep notion


def test_lockstep_applies_one_stamped_command_per_measurement(params):
    """A command carries the stamp of the measurement it answers: a second answer to the same
    measurement (a re-published one, a duplicate) or an answer to another is not applied."""
    core, _ = lockstep(params, stop_time_s=0.01)
    assert core.begin() == Outcome.MEASURED and core.measurement_stamp_ns == 0
    assert core.on_command(0.2, stamp_ns=0) == Outcome.MEASURED
    period_ns = int(round(params.control_period_s * 1e9))
    assert core.plant.step == 1 and core.measurement_stamp_ns == period_ns
    # The same answer again (stamp 0): stale, the loop does not move.
    assert core.on_command(0.2, stamp_ns=0) == Outcome.NOTHING
    assert core.plant.step == 1 and core.stale_commands == 1
    # An answer to a measurement not yet taken: stale too.
    assert core.on_command(0.2, stamp_ns=5 * period_ns) == Outcome.NOTHING
    assert core.stale_commands == 2 and core.status()[1]["stale_commands"] == "2"
    assert core.on_command(0.2, stamp_ns=period_ns) == Outcome.MEASURED
    assert core.plant.step == 2
