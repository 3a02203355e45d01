"""The safety envelope stops a run that would leave the window: 0 A, the drive disabled, the
run stopped with a message, and what was measured saved."""

from __future__ import annotations

import io

import numpy as np
import pytest

from ballscrew_sim.drive import simulated_drive
from hls_commission.commission import commission
from hls_commission.envelope import EnvelopeBreach, SafetyEnvelope
from hls_commission.holding import HoldingLoop
from hls_commission.plans import PlanBuilder
from hls_commission.runner import MAX_MISSING_MEASUREMENTS, StageRunner
from hls_commission.settings import Settings
from hls_common.axis import load_axis


class MirroredEncoder:
    """A drive whose encoder counts the other way from where it started (a wiring or sign
    error on commissioning day): the holding loop then pushes the table away."""

    def __init__(self, drive) -> None:
        self.drive = drive
        self.joint_name = drive.joint_name
        self.control_period_s = drive.control_period_s
        self.centre = None

    def read(self, period):
        position, velocity = self.drive.read(period)
        if self.centre is None:
            self.centre = position
        return 2.0 * self.centre - position, -velocity

    def __getattr__(self, name):
        return getattr(self.drive, name)


def test_a_runaway_is_stopped_at_the_window_and_what_was_measured_is_kept(tmp_path):
    drive = MirroredEncoder(simulated_drive(control_period_s=1e-4))
    axis = load_axis()
    result = commission(
        axis, Settings.from_flat({"clock": "drive"}), tmp_path, drive=drive, stream=io.StringIO()
    )
    assert result.status == "breach" and result.exit_code == 2
    assert "envelope" in result.message and "drive disabled" in result.message
    assert not drive.status().enabled  # 0 A and disabled
    true_position, _ = drive.true_state()
    envelope = SafetyEnvelope.from_axis(axis)
    # The truth stayed in the window: the measurement mirrors it about the start, mid-window.
    assert envelope.travel_min_m - 1e-3 <= true_position <= envelope.travel_max_m + 1e-3
    saved = np.load(tmp_path / "measurements.npz")
    positions = np.concatenate([saved[k] for k in saved.files if k.endswith("_position_m")])
    assert np.count_nonzero(np.isfinite(positions)) > 10
    assert "breach" in (tmp_path / "report.md").read_text()
    assert not (tmp_path / "design.yaml").exists()


def test_a_plan_that_would_leave_the_window_does_not_start():
    axis = load_axis()
    drive = simulated_drive(control_period_s=1e-4)
    envelope = SafetyEnvelope.from_axis(axis)
    runner = StageRunner(drive, envelope, HoldingLoop.for_axis(axis, 100.0, 3.0, 1e-4), "drive")
    start = runner.measure_position()
    builder = PlanBuilder("too far", start, 1e-4)
    builder.move_to(envelope.travel_max_m + 1e-3, 0.05)
    with pytest.raises(EnvelopeBreach, match="too far: the planned reference spans") as info:
        runner.run(builder.build(), 1e-3)
    assert info.value.period == -1 and runner.records == []  # nothing ran


def test_speed_and_current_limits_stop_the_stage():
    axis = load_axis().replace({"envelope.velocity_m_s": 0.01})
    drive = simulated_drive(control_period_s=1e-4)
    envelope = SafetyEnvelope.from_axis(axis)
    runner = StageRunner(drive, envelope, HoldingLoop.for_axis(axis, 100.0, 3.0, 1e-4), "drive")
    start = runner.measure_position()
    builder = PlanBuilder("fast", start, 1e-4)
    builder.move_to(start + 5e-3, 0.02)
    with pytest.raises(EnvelopeBreach, match="speed .* envelope.velocity_m_s"):
        runner.run(builder.build(), 1e-3)
    assert not drive.status().enabled
    assert runner.records[-1].ended_by and not runner.records[-1].completed


class InterruptedDrive(MirroredEncoder):
    """The simulated drive, with Ctrl-C pressed at a given period."""

    def __init__(self, drive, at_period: int) -> None:
        super().__init__(drive)
        self.at_period = at_period

    def read(self, period):
        if period == self.at_period:
            raise KeyboardInterrupt
        return self.drive.read(period)


def test_ctrl_c_leaves_the_drive_disabled_and_keeps_what_was_measured(tmp_path):
    drive = InterruptedDrive(simulated_drive(control_period_s=1e-4), at_period=20_000)
    result = commission(
        load_axis(), Settings.from_flat({"clock": "drive"}), tmp_path, drive=drive, stream=io.StringIO()
    )
    assert result.status == "interrupted" and result.exit_code == 130
    assert not drive.status().enabled
    saved = np.load(tmp_path / "measurements.npz")
    periods = np.concatenate([saved[k] for k in saved.files if k.endswith("_period")])
    assert np.nanmax(periods) == 19_999  # every period up to the interrupt
    assert "interrupted" in (tmp_path / "report.md").read_text()


def test_the_command_refuses_a_bad_file_naming_the_setting(tmp_path, capsys):
    from hls_commission.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text("axis:\n  plant: {mass_kg: 0.5}\ncommission:\n  frf: {periodz: 4}\n")
    assert main(["--params", str(path), "--out", str(tmp_path / "out")]) == 1
    error = capsys.readouterr().err
    assert "commission.frf.periodz" in error and "did you mean" in error
    path.write_text("axis:\n  plant: {mass_kg: -0.5}\n")
    assert main(["--params", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "axis.plant.mass_kg: must be > 0" in capsys.readouterr().err
    path.write_text("axis:\n  plant: {mass_kg: 0.5}\ncommission:\n  realtime: {priority: 120}\n")
    assert main(["--params", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "commission.realtime.priority: must be 0" in capsys.readouterr().err


class LateMeasurements(MirroredEncoder):
    """The simulated drive without a measurement (NaN, as a CANopen drive reports a late
    TPDO) in the given periods."""

    def __init__(self, drive, missing) -> None:
        super().__init__(drive)
        self.missing = set(missing)
        self.written = []

    def read(self, period):
        position, velocity = self.drive.read(period)
        if period in self.missing:
            return float("nan"), float("nan")
        return position, velocity

    def write(self, current_a):
        self.written.append(current_a)
        self.drive.write(current_a)


def late_runner(missing=()):
    """``(axis, runner, margin)``: a stage runner of the default axis on the simulated drive
    (the drive's own clock), without a measurement in the periods ``missing``, and the
    envelope margin its plans keep."""
    axis = load_axis()
    period_s = axis["drive.control_period_s"]
    envelope = SafetyEnvelope.from_axis(axis)
    holding = HoldingLoop.for_axis(axis, 100.0, 3.0, period_s)
    drive = LateMeasurements(simulated_drive(control_period_s=period_s), missing)
    return (
        axis,
        StageRunner(drive, envelope, holding, "drive"),
        2.0 * holding.lag_m(envelope.current_a) + 1e-3,
    )


def test_a_period_without_a_measurement_holds_the_command_and_is_counted():
    axis = load_axis()
    late = LateMeasurements(simulated_drive(control_period_s=1e-4), missing=(0, 300, 301, 302))
    runner = StageRunner(
        late, SafetyEnvelope.from_axis(axis), HoldingLoop.for_axis(axis, 100.0, 3.0, 1e-4), "drive"
    )
    start = runner.measure_position()  # period 0 had none: period 1 measured it
    assert runner.next_period == 2 and np.isfinite(start)
    builder = PlanBuilder("move", start, 1e-4)
    builder.move_to(start + 1e-4, 5e-3)
    builder.dwell(0.05)
    record = runner.run(builder.build(), 1e-3)
    assert record.completed and record.missing_measurements == 3
    rows = np.flatnonzero(np.isin(record.columns["period"], (300, 301, 302)))
    assert np.all(np.isnan(record.columns["position_m"][rows]))
    held = record.columns["command_a"]
    assert held[rows[0]] == held[rows[0] - 1] and held[rows[-1]] == held[rows[0] - 1]
    assert held[rows[0] - 1] != 0.0  # a command was held, not 0 A


def test_too_many_periods_without_a_measurement_stop_the_stage():
    axis = load_axis()
    late = LateMeasurements(simulated_drive(control_period_s=1e-4), missing=range(200, 400))
    runner = StageRunner(
        late, SafetyEnvelope.from_axis(axis), HoldingLoop.for_axis(axis, 100.0, 3.0, 1e-4), "drive"
    )
    start = runner.measure_position()
    builder = PlanBuilder("move", start, 1e-4)
    builder.dwell(0.05)
    with pytest.raises(EnvelopeBreach, match="not finite"):
        runner.run(builder.build(), 1e-3)
    assert runner.records[-1].missing_measurements == MAX_MISSING_MEASUREMENTS
    assert not late.status().enabled
