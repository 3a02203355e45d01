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
    assert measured == list(range(500))  # measurements k = 0..N-1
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
    # An answer to a measurement not yet taken: refused as a future stamp.
    assert core.on_command(0.2, stamp_ns=5 * period_ns) == Outcome.NOTHING
    assert core.future_commands == 1 and core.status()[1]["future_commands"] == "1"
    # Between two of the simulator's stamps: foreign.
    assert core.on_command(0.2, stamp_ns=period_ns // 2) == Outcome.NOTHING
    assert core.foreign_commands == 1 and core.stale_commands == 1
    assert core.on_command(0.2, stamp_ns=period_ns) == Outcome.MEASURED
    assert core.plant.step == 2


def test_realtime_applies_only_answers_to_its_recent_measurements(params):
    """The lockstep stamp rule holds in real time too: a command must answer one of the last
    command_window measurements, taken within command_timeout_s, newer than the last applied."""
    clock = FakeClock()
    core = SimulatorCore(
        params, SimSettings(mode="realtime", command_window=3, command_timeout_s=0.05), clock=clock
    )
    period_ns = int(round(params.control_period_s * 1e9))
    core.begin()
    for _ in range(5):  # measurements 0..5 out, the newest is 5
        clock.now += params.control_period_s
        core.on_tick()
    assert core.measurement_stamp_ns == 5 * period_ns
    core.on_command(0.3, stamp_ns=4 * period_ns)  # one period late: applied
    assert core.last_command_a == 0.3 and core.commands_received == 1
    core.on_command(0.9, stamp_ns=4 * period_ns)  # the same measurement again: stale
    core.on_command(0.9, stamp_ns=2 * period_ns)  # out of the window: stale
    core.on_command(0.9, stamp_ns=9 * period_ns)  # not measured yet: future
    core.on_command(0.9, stamp_ns=0)  # `ros2 topic pub`'s zero stamp: stale
    core.on_command(0.9, stamp_ns=1_700_000_000 * 10**9)  # wall-clock stamped: future
    core.on_command(0.9, stamp_ns=5 * period_ns + 1)  # another time base: future
    core.on_command(0.9, stamp_ns=5 * period_ns - 1)  # between two stamps: foreign
    assert (core.stale_commands, core.future_commands, core.foreign_commands) == (3, 3, 1)
    assert core.last_command_a == 0.3
    clock.now += 0.06  # measurement 5 is now too old
    core.on_command(0.9, stamp_ns=5 * period_ns)
    assert core.stale_commands == 4 and core.last_command_a == 0.3


def test_a_claim_fault_applies_zero_current_in_both_modes(params):
    core, _ = lockstep(params)
    core.begin()
    period_ns = int(round(params.control_period_s * 1e9))
    assert core.on_command(2.0, stamp_ns=0, claimed=False) == Outcome.MEASURED  # the loop goes on
    assert core.plant.applied_current_a == 0.0 and core.claim_refused_commands == 1
    assert core.on_command(0.5, stamp_ns=period_ns) == Outcome.MEASURED
    assert core.plant.applied_current_a == 0.5
    clock = FakeClock()
    rt = SimulatorCore(params, SimSettings(mode="realtime"), clock=clock)
    rt.begin()
    rt.on_command(0.5, stamp_ns=0)
    rt.set_claim_fault(True)  # an intruder appears: the last command is dropped
    clock.now += params.control_period_s
    rt.on_tick()
    assert rt.plant.applied_current_a == 0.0
    rt.on_command(2.0, stamp_ns=rt.measurement_stamp_ns)  # a copied stamp: refused all the same
    clock.now += params.control_period_s
    rt.on_tick()
    assert rt.plant.applied_current_a == 0.0 and rt.claim_refused_commands == 1
    rt.set_claim_fault(False)
    rt.on_command(0.4, stamp_ns=rt.measurement_stamp_ns)
    clock.now += params.control_period_s
    rt.on_tick()
    assert rt.plant.applied_current_a == 0.4
    report = SimulatorCore(params, SimSettings(on_intruder="report_only"))
    report.begin()
    report.on_command(0.7, stamp_ns=0, claimed=False)
    assert report.plant.applied_current_a == 0.7 and report.claim_refused_commands == 1


@pytest.mark.parametrize("period_s, substeps", [(1e-4, 10), (1e-3, 11)])
def test_full_current_outward_stops_before_the_soft_limit(params, period_s, substeps):
    """2 A outward every period, as a runaway controller or a rogue would command: the
    simulator's own soft limits stop the table before the upper one; it never reaches the
    end of the stroke."""
    params = params.replace(control_period_s=period_s, substeps=substeps)
    core, _ = lockstep(params, soft_limit_max_m=0.06)
    peak = 0.0
    core.begin()
    for _ in range(int(0.5 / period_s)):
        core.on_command(2.0, stamp_ns=core.measurement_stamp_ns)
        peak = max(peak, core.plant.position_m)
    assert 0.059 < peak <= 0.06 and core.plant.limit_hits == 0
    assert core.soft_limit_cuts > 0 and core.soft_limited
    with pytest.raises(PlantParameterError, match="soft_limits.min_m"):
        SimulatorCore(params, SimSettings(soft_limit_max_m=0.2))
