"""Each injected fault: 0 A within the stated periods, a latched fault with its code, no
automatic reset, and a clean reset and re-enable on request (virtual bus, real time).

The loop runs at :data:`PERIOD_S`, 4 ms: what is tested is the reaction, counted in periods,
and master and drive share one Python process here, where a SYNC's round trip takes several
thread wake-ups, on a small VM most of the 0.8 ms deadline of a 1 kHz loop, so that at 1 kHz
the deadline is left to chance. Timing at 1 kHz is ``bench canopen``'s.

The simulated drive applies 0.1 A (or 0.3 A, which moves the table) until the fault; its
record of each SYNC (``history``) says what current it applied over each period.
"""

from __future__ import annotations

import math
import re
import time

import pytest

from hls_common.drive_interface import DriveError

from .conftest import Cycler

pytestmark = [pytest.mark.slow, pytest.mark.serial]

PERIOD_S = 4.0e-3
#: heartbeat.drive_timeout_s (the default), in periods.
HEARTBEAT_TIMEOUT_PERIODS = round(0.1 / PERIOD_S)
#: ``cycle.late_tpdo_limit`` of the tests of other faults: a host stall of tens of
#: milliseconds is a run of late TPDOs, which would latch 0x8250 before the fault a test
#: injects (the tests of late and dropped TPDOs set their own limits).
OTHER_FAULTS_LATE_TPDO_LIMIT = 1000


def _running(rig, current_a=0.1, periods=50, **overrides):
    overrides.setdefault("cycle.late_tpdo_limit", OTHER_FAULTS_LATE_TPDO_LIMIT)
    drive = rig.master(period_s=PERIOD_S, **overrides)
    drive.enable()
    cycler = Cycler(drive, period_s=PERIOD_S, current_a=current_a)
    cycler.run(periods)
    deadline = time.monotonic() + 2 * PERIOD_S  # the last RPDO on its way
    while abs(rig.slave.applied_current_a - current_a) > 1e-3 and time.monotonic() < deadline:
        time.sleep(1e-4)
    assert rig.slave.applied_current_a == pytest.approx(current_a, abs=1e-3)
    return drive, cycler


def _fault_at(cycler, inject, at_period: int, most: int = 400) -> DriveError:
    """Run until the drive raises; ``inject()`` at period ``at_period`` (relative)."""
    start = cycler.k
    with pytest.raises(DriveError) as caught:
        cycler.run(most, on_period=lambda k: inject() if k == start + at_period else None)
    cycler.fault_period = cycler.k - start - at_period  # periods from the injection to the raise
    return caught.value


def _history(rig):
    return rig.slave.history


def _zero_within(rig, sync_at_injection: int, periods: int) -> None:
    """The drive applies 0 A within two periods of the master's raise (the quick stop on its
    way), and applied 0 A over every period from ``periods`` after the injection on."""
    deadline = time.monotonic() + 2 * PERIOD_S
    while rig.slave.applied_current_a != 0.0 and time.monotonic() < deadline:
        time.sleep(1e-4)
    assert rig.slave.applied_current_a == 0.0
    after = [
        (sync, current) for sync, _, _, current, _ in _history(rig) if sync > sync_at_injection + periods
    ]
    assert all(current == 0.0 for _, current in after), after[:5]


def _stays_latched_then_resets(rig, drive, cycler, code: int) -> None:
    time.sleep(0.2)  # nobody resets it
    assert drive.status().faulted and drive.status().error_code == code
    with pytest.raises(DriveError) as again:
        cycler.run(1)
    assert again.value.error_code == code
    assert rig.slave.state != "operation_enabled" and rig.slave.applied_current_a == 0.0
    drive.fault_reset()
    status = drive.status()
    assert status.state == "switch_on_disabled" and not status.faulted and status.error_code == 0
    drive.enable()
    cycler.run(50)
    assert rig.slave.state == "operation_enabled"
    assert rig.slave.applied_current_a == pytest.approx(cycler.current_a, abs=1e-3)


def test_an_overcurrent_emcy_gives_0_a_at_once_and_latches_0x2310(rig):
    drive, cycler = _running(rig)
    mark = {}

    def inject():
        mark["sync"] = rig.slave.sync_count
        rig.slave.inject("overcurrent")

    error = _fault_at(cycler, inject, 5)
    assert error.error_code == 0x2310 and "0x2310 (overcurrent)" in str(error)
    assert cycler.fault_period <= 2, cycler.fault_period
    _zero_within(rig, mark["sync"], 0)
    assert rig.slave.state == "fault" and rig.slave.error_code == 0x2310
    _stays_latched_then_resets(rig, drive, cycler, 0x2310)
    assert rig.slave.error_code == 0


def test_dropped_tpdos_are_counted_and_past_the_limit_latch_0x8250(rig):
    drive, cycler = _running(rig, **{"cycle.late_tpdo_limit": 3})
    late = drive.status().counters["tpdo_late"]
    cycler.run(10, on_period=lambda k: rig.slave.inject("drop_tpdo", 2) if k == 55 else None)
    assert drive.status().counters["tpdo_late"] - late >= 2 and not drive.status().faulted
    assert sum(1 for _, position in cycler.measurements[-10:] if math.isnan(position)) >= 2
    mark = {}

    def inject():
        mark["sync"] = rig.slave.sync_count
        rig.slave.inject("drop_tpdo", 20)

    error = _fault_at(cycler, inject, 3)
    assert error.error_code == 0x8250 and "cycle.late_tpdo_limit 3" in str(error)
    assert cycler.fault_period <= 3 + 1, cycler.fault_period  # the 4th period without
    _zero_within(rig, mark["sync"], 3 + 2)  # the quick stop arrives
    time.sleep(0.03)  # the last dropped SYNC answers pass
    _stays_latched_then_resets(rig, drive, cycler, 0x8250)


def test_a_late_tpdo_is_never_used(rig):
    """The table moves (0.3 A), so that every SYNC's answer differs: every measurement the
    master returned is the drive's answer to that period's own SYNC, or NaN."""
    drive, cycler = _running(rig, current_a=0.3, periods=20)  # injected runs of up to 3 late
    slave = rig.slave

    def inject(k):
        if k == 30:
            slave.inject("late_tpdo", 1, 0.9 * PERIOD_S)  # after the deadline, before the next SYNC
        elif k == 40:
            slave.inject("late_tpdo", 1, 1.5 * PERIOD_S)  # after the next period's own answer
        elif k == 50:
            slave.inject("late_tpdo", 3, 0.95 * PERIOD_S)

    cycler.run(60, on_period=inject)
    answers = {sync: position for sync, position, _, _, _ in _history(rig)}
    increment = drive.config.increment_m
    late = used = 0
    for period, position, sync in cycler.syncs:
        if math.isnan(position):
            late += 1
        else:
            used += 1
            assert position == pytest.approx(answers[sync] * increment, abs=increment / 10), period
    assert late >= 5 and used >= 60
    assert drive.status().counters["tpdo_stale"] >= 5 * 2  # the late ones came, and were dropped
    assert not drive.status().faulted


def test_the_drives_heartbeat_lost_latches_0x8130_and_the_reset_configures_it_again(rig):
    drive, cycler = _running(rig)
    mark = {}

    def inject():
        mark["sync"] = rig.slave.sync_count
        rig.slave.inject("stop_heartbeat")

    error = _fault_at(cycler, inject, 2)
    assert error.error_code == 0x8130 and "no heartbeat from node 2" in str(error)
    # heartbeat.drive_timeout_s 0.1 s after the last heartbeat (<= 20 ms before)
    assert cycler.fault_period <= HEARTBEAT_TIMEOUT_PERIODS + 5, cycler.fault_period
    _zero_within(rig, mark["sync"] + HEARTBEAT_TIMEOUT_PERIODS + 5, 2)
    _stays_latched_then_resets(rig, drive, cycler, 0x8130)


def test_an_unexpected_boot_up_mid_run_is_a_fault(rig):
    drive, cycler = _running(rig)
    mark = {}

    def inject():
        mark["sync"] = rig.slave.sync_count
        rig.slave.inject("boot_up")

    error = _fault_at(cycler, inject, 5)
    assert error.error_code == 0x8100 and "unexpected boot-up of node 2" in str(error)
    assert cycler.fault_period <= 2, cycler.fault_period
    assert rig.slave.state == "switch_on_disabled" and rig.slave.applied_current_a == 0.0
    _stays_latched_then_resets(rig, drive, cycler, 0x8100)


def test_bus_off_latches_0x8140(rig):
    drive, cycler = _running(rig)
    error = _fault_at(cycler, lambda: rig.slave.inject("bus_off"), 5)
    assert error.error_code == 0x8140 and "bus-off" in str(error)
    assert cycler.fault_period <= 2, cycler.fault_period
    assert rig.slave.applied_current_a == 0.0
    _stays_latched_then_resets(rig, drive, cycler, 0x8140)  # back on the bus after 50 ms


@pytest.mark.parametrize("option, state", [(1, "fault"), (3, "switch_on_disabled")])
def test_the_masters_heartbeat_lost_stops_the_drive_by_itself(rig, option, state):
    drive, cycler = _running(rig, **{"reactions.abort_connection": option})
    drive.stop_master_heartbeat()
    stopped = time.monotonic()
    with pytest.raises(DriveError) as caught:
        cycler.run(400)
    # heartbeat.master_timeout_s 0.1 s after the last heartbeat, which came <= 20 ms before
    assert time.monotonic() - stopped < 0.1 + 0.05
    assert rig.slave.state == state and rig.slave.applied_current_a == 0.0
    assert caught.value.error_code == 0x8130
    assert any("master heartbeat lost" in line for line in rig.log)


def test_sync_lost_stops_the_drive_by_itself(rig_factory):
    rig = rig_factory(sync_timeout_s=0.05)
    drive, cycler = _running(rig)
    time.sleep(0.05 + 0.03)  # the master stalls: no SYNC
    assert rig.slave.state == "fault" and rig.slave.error_code == 0x8100
    assert rig.slave.applied_current_a == 0.0
    with pytest.raises(DriveError) as caught:
        cycler.run(3)
    assert caught.value.error_code == 0x8100


def test_leaving_the_software_position_limit_latches_0x8612(rig):
    drive, cycler = _running(rig, current_a=0.3, periods=1, **{"position.software_limit_max_m": 0.0505})
    with pytest.raises(DriveError) as caught:
        cycler.run(400)
    assert caught.value.error_code == 0x8612
    assert rig.slave.state == "fault" and rig.slave.applied_current_a == 0.0
    position = rig.slave.plant.position_m
    assert 0.0505 < position < 0.0505 + 0.001  # stopped by friction within a millimetre


def test_a_second_master_is_refused_and_an_intruding_one_latches_a_collision(rig):
    """Another master on the bus: started second, it is refused before it resets the drive
    under the first; sending the drive's RPDO while the first runs, the first latches 0x8150
    and the drive takes no PDO from anyone until the reset."""
    import can

    from ballscrew_sim.cia402_slave import _NMT_OPERATIONAL
    from hls_canopen.drive import DriveError

    # The second master's start-up holds this process's interpreter for a while, which the
    # first one's TPDO deadline would count (in a process of its own it does not).
    drive = rig.master(period_s=PERIOD_S, **{"cycle.late_tpdo_limit": 100_000})
    drive.enable()
    cycler = Cycler(drive, period_s=PERIOD_S)
    cycler.run(50)
    # The same configuration again, as a second controller started by mistake would (in a
    # thread: the first goes on cycling meanwhile, as it would in its own process).
    import threading

    second: list = []

    def start_second() -> None:
        try:
            second.append(rig.master(period_s=PERIOD_S))
        except DriveError as exc:
            second.append(exc)

    thread = threading.Thread(target=start_second)
    thread.start()
    cycler.run(150)
    thread.join()
    assert isinstance(second[0], DriveError), second
    assert re.search(r"node_id: another CANopen master drives node 2 .*(0x202|0x77F)", str(second[0])), (
        second[0]
    )
    # Not reset, nor sent to pre-operational as the refused master closed: the first keeps
    # control, and the drive keeps answering its SYNCs.
    assert rig.slave.state == "operation_enabled" and rig.slave._nmt_state == _NMT_OPERATIONAL
    cycler.run(50)
    assert not drive.status().faulted and drive.status().counters["foreign_frames"] == 0

    # An intruder sends the drive's RPDO (enable operation, 2 A) on the bus.
    intruder = can.Bus(interface="virtual", channel=rig.channel)
    try:
        intruder.send(can.Message(arbitration_id=0x202, data=[0x0F, 0, 0xE8, 0x03], is_extended_id=False))
        with pytest.raises(
            DriveError,
            match=r"0x8150 \(CAN-ID collision.*another master on "
            r"the bus: RPDO1 0x202",
        ) as raised:
            cycler.run(20)
        assert raised.value.error_code == 0x8150
        assert drive.status().counters["foreign_frames"] >= 1
        time.sleep(0.01)
        # The drive is quick-stopped at 0 A and, pre-operational, ignores the intruder's PDOs.
        assert rig.slave.state != "operation_enabled" and rig.slave.applied_current_a == 0.0
        for _ in range(5):
            intruder.send(can.Message(arbitration_id=0x202, data=[0x0F, 0, 0xE8, 0x03], is_extended_id=False))
        time.sleep(0.01)
        assert rig.slave.applied_current_a == 0.0
    finally:
        intruder.shutdown()
    # Once it is gone the reset configures the drive again, and the loop goes on.
    drive.fault_reset()
    drive.enable()
    cycler.run(50)
    assert rig.slave.state == "operation_enabled"
