"""The in-process loop's core without ROS: the ring of periods, the period scheduling (skips,
late periods, latencies) on a fake clock, the drive plugin lookup and the simulated drive,
and one closed loop in real time."""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import numpy as np
import pytest

from hls_controller.drive import Drive, DriveError, DriveStatus, drive_plugins, load_drive
from hls_controller.realtime_loop import SAMPLE_FIELDS, LoopSamples, RealtimeLoop
from hls_controller.runtime import ControllerRuntime
from tests.hls_controller.helpers import R0_M, SAMPLE_TIME_S, gains

PERIOD_NS = int(SAMPLE_TIME_S * 1e9)


# --- the ring -------------------------------------------------------------------------------
def _append(samples: LoopSamples, k: int) -> None:
    slot = samples.written % samples.capacity
    samples.columns["period"][slot] = k
    samples.written += 1


def test_the_ring_hands_over_every_period_once_in_order_across_its_end():
    samples = LoopSamples(4)
    for k in range(3):
        _append(samples, k)
    assert samples.take()["period"].tolist() == [0, 1, 2]
    assert samples.take()["period"].tolist() == []
    for k in range(3, 7):  # wraps around the end of the 4 slots
        _append(samples, k)
    views = samples.take_views()["period"]  # the publisher's copy-free take: two parts
    assert [part.tolist() for part in views] == [[3], [4, 5, 6]]
    samples.taken -= 4  # take the same periods again, as copies
    taken = samples.take()
    assert taken["period"].tolist() == [3, 4, 5, 6]
    assert set(taken) == set(SAMPLE_FIELDS) and samples.overwritten == 0


def test_a_reader_further_behind_than_the_ring_loses_the_oldest_and_it_is_counted():
    samples = LoopSamples(4)
    for k in range(10):
        _append(samples, k)
    assert samples.take()["period"].tolist() == [6, 7, 8, 9]
    assert samples.overwritten == 6


def test_the_ring_refuses_no_capacity():
    with pytest.raises(ValueError, match="capacity"):
        LoopSamples(0)


# --- the scheduling, on a fake clock --------------------------------------------------------
class FakeDrive:
    """A drive whose read and write take a scripted time on the fake clock."""

    joint_name = "ballscrew"
    control_period_s = SAMPLE_TIME_S

    def __init__(self, clock: "FakeClock", work_ns=lambda k: 10_000) -> None:
        self.clock = clock
        self.work_ns = work_ns
        self.reads, self.writes, self.held = [], [], 0

    def read(self, period):
        self.reads.append(period)
        self.clock.now += self.work_ns(period)
        return R0_M, 0.0

    def write(self, current_a):
        self.writes.append(current_a)

    def hold(self):
        self.held += 1

    def true_state(self):
        return R0_M, 0.0

    def enable(self):
        self.enabled = True

    def disable(self):
        self.enabled = False

    def fault_reset(self):
        pass

    def status(self):
        return DriveStatus("operation_enabled" if getattr(self, "enabled", False) else "switch_on_disabled")


class FakeClock:
    def __init__(self) -> None:
        self.now = 1_000_000_000

    def __call__(self) -> int:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += int(round(seconds * 1e9))


def _loop(drive, clock, **kwargs):
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SAMPLE_TIME_S)
    runtime.set_gains(gains())
    samples = LoopSamples(100)
    loop = RealtimeLoop(
        drive, runtime, samples, threading.Lock(), clock_ns=clock, sleep_s=clock.sleep, **kwargs
    )
    return loop, samples, runtime


def test_periods_run_at_their_due_times_and_their_latencies_are_recorded():
    clock = FakeClock()
    drive = FakeDrive(clock)
    loop, samples, runtime = _loop(drive, clock)
    loop.run(threading.Event(), max_periods=5)
    taken = samples.take()
    assert taken["period"].tolist() == [0, 1, 2, 3, 4] == drive.reads
    assert taken["read_latency_ns"].tolist() == [0] * 5  # the fake sleep wakes exactly on time
    assert taken["reaction_latency_ns"].tolist() == [10_000] * 5
    assert len(drive.writes) == 5 and runtime.counters.updates == 5
    assert loop.timing.missed_periods == 0 and loop.next_period == 5
    # The controller ran against the stamps k Ts and its commands are what was written.
    assert taken["command_a"].tolist() == drive.writes
    assert np.all(taken["design_revision"] == 1)


def test_a_period_answered_after_the_next_was_due_is_late_and_a_stall_skips_periods():
    clock = FakeClock()
    # Period 2 takes 1.5 periods (late: written after period 3 was due); period 5 stalls for
    # 3.5 periods, so that periods 6, 7 and 8 are due before the loop is back.
    work = {2: int(1.5 * PERIOD_NS), 5: int(3.5 * PERIOD_NS)}
    drive = FakeDrive(clock, lambda k: work.get(k, 10_000))
    loop, samples, _ = _loop(drive, clock)
    loop.run(threading.Event(), max_periods=8)
    periods = samples.take()["period"].tolist()
    # After the late period 2, period 3 is still run (late by half a period); after the stall
    # the loop goes on with the newest period due (8), skipping 6 and 7... and 9 is next.
    assert periods == [0, 1, 2, 3, 4, 5, 8, 9]
    assert loop.timing.late_periods == 2  # periods 2 and 5 were written after the next was due
    assert loop.timing.skipped_periods == 2  # periods 6 and 7 never ran
    assert loop.timing.missed_periods == 4


def test_wake_ahead_spins_the_last_part_of_the_wait():
    clock = FakeClock()
    sleeps = []

    def sleep(seconds):
        sleeps.append(seconds)
        clock.sleep(seconds)

    drive = FakeDrive(clock)
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SAMPLE_TIME_S)
    spins = {"n": 0}

    def spinning_clock():
        spins["n"] += 1
        clock.now += 1_000  # each clock read in the spin takes 1 us
        return clock.now

    loop = RealtimeLoop(
        drive,
        runtime,
        LoopSamples(10),
        threading.Lock(),
        wake_ahead_s=30e-6,
        clock_ns=spinning_clock,
        sleep_s=sleep,
    )
    loop.run(threading.Event(), max_periods=1)
    # The wait of one period (100 us, less the clock reads) is slept to 30 us before the due
    # time and spun from there.
    assert len(sleeps) == 1 and sleeps[0] == pytest.approx(69e-6, abs=2e-6)
    assert spins["n"] > 25
    with pytest.raises(ValueError, match="wake_ahead_s"):
        RealtimeLoop(drive, runtime, LoopSamples(10), threading.Lock(), wake_ahead_s=-1.0)


def test_a_stop_ends_the_loop_between_periods():
    clock = FakeClock()
    stop = threading.Event()
    drive = FakeDrive(clock, lambda k: stop.set() or 10_000 if k == 3 else 10_000)
    loop, samples, _ = _loop(drive, clock)
    loop.run(stop)
    assert samples.take()["period"].tolist() == [0, 1, 2, 3]


# --- the plugin and the simulated drive -----------------------------------------------------
def test_the_simulated_drive_is_found_by_its_plugin_name_without_an_import_of_the_simulator():
    assert drive_plugins()["simulated"] == "ballscrew_sim.drive:simulated_drive"
    drive = load_drive("simulated", control_period_s=SAMPLE_TIME_S)
    assert isinstance(drive, Drive) and drive.control_period_s == SAMPLE_TIME_S
    assert drive.joint_name == "ballscrew"


def test_unknown_plugins_and_refused_parameters_name_the_parameter(tmp_path: Path):
    with pytest.raises(DriveError, match=r"drive.plugin: no drive 'servo9' is installed .*simulated"):
        load_drive("servo9", control_period_s=SAMPLE_TIME_S)
    # A file's own 10 sub-steps of its 10 ms period are longer than the mechanical time
    # constant (at a period other than the file's the plugin raises substeps itself).
    coarse = tmp_path / "coarse.yaml"
    coarse.write_text(
        "/**/ballscrew_sim:\n  ros__parameters:\n    control_period_s: 1.0e-2\n    substeps: 10\n"
    )
    with pytest.raises(DriveError, match=r"drive.params_file: the 'simulated' drive refused .*substeps"):
        load_drive("simulated", control_period_s=1e-2, params_file=str(coarse))
    bad = tmp_path / "plant.yaml"
    bad.write_text("/**/ballscrew_sim:\n  ros__parameters:\n    plant:\n      mass: 1.0\n")
    with pytest.raises(DriveError, match=r"drive.params_file: .*plant.mass"):
        load_drive("simulated", control_period_s=SAMPLE_TIME_S, params_file=str(bad))


def test_the_simulated_drive_holds_the_current_through_skipped_periods():
    from ballscrew_sim.plant import BallscrewPlant

    drive = load_drive("simulated", control_period_s=SAMPLE_TIME_S)
    reference = BallscrewPlant(drive.plant.params)
    drive.enable()
    drive.read(0)
    drive.write(1.5)
    drive.read(4)  # periods 1..3 skipped: 1.5 A held, as an amplifier holds its set point
    for _ in range(4):
        reference.advance(1.5)
    assert drive.plant.step == reference.step == 4
    assert drive.true_state() == (reference.position_m, reference.velocity_m_s)
    drive.hold()
    drive.read(6)
    for _ in range(2):
        reference.advance(0.0)
    assert drive.true_state() == (reference.position_m, reference.velocity_m_s)


def test_the_simulated_drive_applies_nothing_unless_enabled_and_latches_a_fault():
    from ballscrew_sim.plant import BallscrewPlant

    drive = load_drive("simulated", control_period_s=SAMPLE_TIME_S)
    reference = BallscrewPlant(drive.plant.params)
    assert drive.status() == DriveStatus("switch_on_disabled")
    io = drive.compiled_io()
    state_p = io.state.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    for write in (drive.write, lambda current: io.write.ctypes(state_p, current)):
        drive.read(drive.plant.step)
        write(1.5)  # disabled: 0 A, in both forms of the period
        reference.advance(0.0)
        assert drive.true_state() == (reference.position_m, reference.velocity_m_s)
    drive.enable()
    assert drive.status().enabled
    drive.read(drive.plant.step)
    drive.write(1.5)
    reference.advance(1.5)
    assert drive.plant.applied_current_a == 1.5

    drive.inject_fault(0x2310, "overcurrent")
    status = drive.status()
    assert status.faulted and status.error_code == 0x2310 and drive.plant.step == reference.step
    with pytest.raises(DriveError, match="0x2310 latched") as raised:
        drive.read(drive.plant.step)
    assert raised.value.error_code == 0x2310
    with pytest.raises(DriveError):
        drive.enable()  # no automatic way out of a fault
    drive.fault_reset()
    assert drive.status() == DriveStatus("switch_on_disabled")  # reset does not enable
    drive.enable()
    drive.read(drive.plant.step + 2)  # the two periods since the fault at 0 A
    reference.advance(0.0)
    reference.advance(0.0)
    assert drive.true_state() == (reference.position_m, reference.velocity_m_s)


def test_drive_status_refuses_a_state_cia_402_does_not_have():
    with pytest.raises(ValueError, match="operation_enabled"):
        DriveStatus("running")


@pytest.mark.serial
@pytest.mark.slow
def test_the_loop_in_real_time_equals_the_same_loop_stepped_offline():
    """0.3 s of the 10 kHz Case 2 loop on the wall clock with a 0.1 mm step: every period
    equals the plant and the runtime stepped by a plain loop, bit for bit, also when a loaded
    machine made the loop skip periods (the drive holds the current through them)."""
    from ballscrew_sim.plant import BallscrewPlant

    def runtime():
        core = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SAMPLE_TIME_S)
        core.set_gains(gains())
        assert core.set_reference(R0_M + 1e-4) is None
        return core

    drive = load_drive("simulated", control_period_s=SAMPLE_TIME_S)
    samples = LoopSamples(5000)
    loop = RealtimeLoop(drive, runtime(), samples, threading.Lock())
    loop.run(threading.Event(), max_periods=3000)
    taken = samples.take()
    periods = taken["period"].astype(np.int64)
    assert periods.size == 3000 and periods[0] == 0 and np.all(np.diff(periods) >= 1)
    assert loop.timing.skipped_periods == int(periods[-1] + 1 - periods.size)
    assert np.all(taken["reaction_latency_ns"] >= taken["read_latency_ns"])
    assert drive.plant.step == periods[-1] + 1  # sim time kept the wall clock's

    # The same periods stepped offline: through a skipped period the drive holds the current.
    plant, offline = BallscrewPlant(drive.plant.params), runtime()
    expected = np.empty((periods.size, 3))
    held = 0.0
    for i, k in enumerate(periods):
        while plant.step < k:
            plant.advance(held)
        position, velocity = plant.measure()
        true_position = plant.position_m  # at the measurement, before the period's advance
        held = offline.step(k * SAMPLE_TIME_S, position, velocity)
        plant.advance(held)
        expected[i] = position, held, true_position
    np.testing.assert_array_equal(taken["position_m"], expected[:, 0])
    np.testing.assert_array_equal(taken["command_a"], expected[:, 1])
    np.testing.assert_array_equal(taken["true_position_m"], expected[:, 2])
    # And the table moved to the step (within the stick-slip of the friction).
    assert abs(taken["true_position_m"][-1] - (R0_M + 1e-4)) < 10e-6


_FIRST_CALLS = r"""
import threading
import numba
from hls_controller import compiled_loop, kernel, trajectory
from hls_controller.trajectory import ReferenceTrajectory
from tests.hls_controller.test_realtime_loop import FakeClock, FakeDrive, _loop
from tests.hls_controller.helpers import R0_M

def loaded():
    found = {}
    for module in (compiled_loop, kernel, trajectory):
        for name, value in vars(module).items():
            if isinstance(value, numba.core.registry.CPUDispatcher):
                found[f"{module.__name__}.{name}"] = len(value.signatures)
    return found

clock = FakeClock()
loop, samples, runtime = _loop(FakeDrive(clock), clock)   # the runtime and the loop load theirs
before = loaded()
loop.run(threading.Event(), max_periods=3)
runtime.set_trajectory(ReferenceTrajectory.from_points(
    ["ballscrew"], 0.0, [0.0, 0.1], [[R0_M], [R0_M + 1e-4]], [[0.0], [0.0]], 0.0, 0.1))
loop.run(threading.Event(), max_periods=3, first_period=loop.next_period, start_ns=loop.start_ns)
after = loaded()
print({name: (before.get(name, 0), count) for name, count in after.items()
       if count != before.get(name, 0)})
"""


def test_a_python_period_compiles_nothing_the_runtime_and_the_loop_did_not_load_before():
    # A first call of a numba kernel inside a period holds the interpreter for milliseconds
    # (seconds on a cold cache), which starves a CANopen drive's heartbeat thread: every
    # kernel a period calls, for a reference and for a trajectory that arrives later, must
    # be loaded before. A fresh process, so that no other test loaded them first.
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", _FIRST_CALLS], cwd=root, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "{}", done.stdout
