"""Bring-up of the canopen_cia402 drive against the simulated CiA 402 drive (virtual bus).

Every refusal names the object (or the parameter) it stopped at; a drive that fits ends
*Switch on disabled* with every object written as the YAML says.
"""

from __future__ import annotations

import math
import re
import time

import pytest

from ballscrew_sim.cia402_slave import Cia402Slave
from hls_common.drive_interface import DriveError

pytestmark = [pytest.mark.slow]


def test_a_fitting_drive_is_configured_from_the_yaml_and_enables_and_disables(rig):
    drive = rig.master()
    slave = rig.slave
    assert drive.status().state == "switch_on_disabled" and not drive.status().faulted
    raw = slave._raw
    assert raw(0x6060) == 10 and raw(0x60C2, 1) * 10.0 ** raw(0x60C2, 2) == pytest.approx(1e-3)
    assert raw(0x1006) == 1000 and raw(0x1017) == 20 and raw(0x1016, 1) == (127 << 16) | 100
    assert (raw(0x6007), raw(0x605A), raw(0x605E)) == (1, 2, 2)
    assert (raw(0x6075), raw(0x6076), raw(0x6072)) == (650, 221, 3077)
    increment = 2 * math.pi * 6.37e-4 / 40000
    assert raw(0x607D, 1) == math.ceil(0.001 / increment)
    assert raw(0x607D, 2) == math.floor(0.099 / increment)
    assert raw(0x1600) == 2 and raw(0x1600, 1) == 0x60400010 and raw(0x1600, 2) == 0x60710010
    assert raw(0x1A00) == 3 and raw(0x1A00, 1) == 0x60410010 and raw(0x1A00, 2) == 0x60640020
    assert raw(0x1A01) == 2 and raw(0x1A01, 1) == 0x606C0020
    assert raw(0x1A00, 3) == raw(0x1A01, 2) == 0x2F010008  # the SYNC counter's echo, last
    assert raw(0x1019) == 240
    assert raw(0x1401, 1) & 0x80000000  # the unused RPDO is disabled
    assert slave.node.nmt.state == "OPERATIONAL"
    drive.enable()
    assert slave.state == drive.status().state == "operation_enabled"
    drive.disable()
    assert slave.state == drive.status().state == "switch_on_disabled"


def test_10_khz_is_refused_naming_control_period_s_with_the_bus_load(rig):
    with pytest.raises(
        DriveError,
        match=r"^control_period_s: 0.0001 s is too short for the "
        r"CANopen bus: .* 390 bits\) .* takes 3\d\d % of 1 Mbit/s",
    ):
        rig.master(period_s=1e-4)
    with pytest.raises(
        DriveError,
        match=r"^control_period_s: 0.001 s .* takes 198 % of 0.2 Mbit/s, "
        r"above bus.max_load 60 % \(periods from 3.25 ms fit\)",
    ):
        rig.master(**{"bus.bitrate_bit_s": 200_000})


class _Profile401(Cia402Slave):
    def _on_read(self, index, subindex, od):
        return 0x00020191 if index == 0x1000 else super()._on_read(index, subindex, od)


class _NoCst(Cia402Slave):
    def _on_read(self, index, subindex, od):
        return 0x00000080 if index == 0x6502 else super()._on_read(index, subindex, od)


def _refusing(index: int):
    from canopen.sdo import SdoAbortedError

    class Refusing(Cia402Slave):
        def _check_write(self, i, subindex, value):
            if i == index:
                raise SdoAbortedError(0x06090030)
            super()._check_write(i, subindex, value)

    return Refusing


class _KeepsOldHeartbeat(Cia402Slave):
    def _on_read(self, index, subindex, od):
        return 100 if index == 0x1017 else super()._on_read(index, subindex, od)


class _NeverSwitchesOn(Cia402Slave):
    def _command(self, controlword):
        if self.state == "switch_on_disabled":
            return
        super()._command(controlword)


@pytest.mark.parametrize(
    "slave_class, match",
    [
        (_Profile401, r"^0x1000 device type: 0x00020191 is not a CiA 402 drive"),
        (_NoCst, r"^0x6502 supported drive modes: 0x00000080 lacks cyclic synchronous torque"),
        (_refusing(0x6060), r"^0x6060 modes of operation: the drive refused 10"),
        (_refusing(0x60C2), r"^0x60C2:01 interpolation time period: the drive refused 1"),
        (_refusing(0x1016), r"^0x1016:01 consumer heartbeat time: the drive refused"),
        (_refusing(0x6007), r"^0x6007 abort connection option code: the drive refused 1"),
        (_refusing(0x605A), r"^0x605A quick stop option code: the drive refused 2"),
        (_refusing(0x6072), r"^0x6072 max torque: the drive refused 3077"),
        (_refusing(0x6075), r"^0x6075 motor rated current: the drive refused 650"),
        (_refusing(0x607D), r"^0x607D:01 software position limit: the drive refused"),
        (_refusing(0x1A00), r"^TPDO1 \(0x1A00 TPDO1 mapping parameter\): the drive refused the mapping"),
        (_refusing(0x6071), r"^0x6071 target torque: the drive refused 0"),
        (_KeepsOldHeartbeat, r"^0x1017 producer heartbeat time: wrote 20, the drive kept 100"),
    ],
)
def test_each_refusal_of_the_drive_names_the_object(rig_factory, slave_class, match):
    rig = rig_factory(slave_class=slave_class)
    with pytest.raises(DriveError, match=match):
        rig.master()


def test_a_drive_stuck_short_of_operation_enabled_is_named_by_its_state(rig_factory):
    rig = rig_factory(slave_class=_NeverSwitchesOn)
    drive = rig.master(**{"timeouts.state_s": 0.2})
    with pytest.raises(
        DriveError,
        match=r"^enable: the drive stayed in switch_on_disabled for "
        r"more than timeouts.state_s 0.2 s \(controlword 0x0006",
    ):
        drive.enable()


def test_a_missing_drive_an_encoder_of_another_resolution_and_a_short_eds_are_named(rig, tmp_path):
    with pytest.raises(DriveError, match=r"^node_id: no boot-up from node 5 within 0.3 s"):
        rig.master(node_id=5, **{"timeouts.boot_s": 0.3})
    with pytest.raises(
        DriveError,
        match=r"^position.increments_per_revolution: 4096, but the "
        r"drive's 0x608F .* 40000 increments per 1 revolutions",
    ):
        rig.master(**{"position.increments_per_revolution": 4096})
    from hls_common.ament import package_config

    text = package_config("ballscrew_sim", "cia402_drive.eds").read_text()
    text = re.sub(r"\[60C2\].*?(?=\n\[(?!60C2))", "", text, flags=re.S)
    text = re.sub(r"\[60C2sub[0-9A-F]+\].*?(?=\n\[)", "", text, flags=re.S)
    text = re.sub(r"(\d+)=0x60C2\n", "", text)
    short = tmp_path / "short.eds"
    short.write_text(text)
    with pytest.raises(
        DriveError,
        match=r"^eds_path: .*short.eds has no 0x60C2 interpolation "
        "time period",
    ):
        rig.master(eds_path=str(short))


def test_a_drive_still_starting_ignores_the_master_and_comes_up_when_powered(tmp_path):
    """A master on a served bus may reset the node, start it and send SYNCs while the drive's
    process still builds its plant: before power-on (``start()``) the drive answers none of
    it, and its callbacks do not fail (they ran before the plant existed)."""
    import can
    import canopen

    from ballscrew_sim.plant import PlantParameters

    network = canopen.Network(can.Bus(interface="virtual", channel="hls_canopen_starting"))
    network.connect()
    master = can.Bus(interface="virtual", channel="hls_canopen_starting", receive_own_messages=False)
    try:
        logged = []
        slave = Cia402Slave(network, 2, PlantParameters(substeps=11), log=logged.append)
        for frame in (bytes([0x81, 2]), bytes([0x01, 2])):
            master.send(can.Message(arbitration_id=0x000, data=frame, is_extended_id=False))
        master.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
        time.sleep(0.2)
        assert slave.failures == 0 and slave.sync_count == 0 and slave.tpdos_sent == 0, logged
        slave.start()
        assert slave.state == "switch_on_disabled" and slave.failures == 0, logged
        slave.close()
    finally:
        master.shutdown()
        network.disconnect()
