"""The simulated CiA 402 drive by itself: its state machine, its refusals, its executable."""

from __future__ import annotations

import subprocess

import pytest

from ballscrew_sim.cia402_drive import load_config, parse_ros_arguments
from hls_common.errors import ParameterError


@pytest.fixture
def slave():
    import can
    import canopen

    from ballscrew_sim.cia402_slave import Cia402Slave
    from ballscrew_sim.plant import PlantParameters

    network = canopen.Network(can.Bus(interface="virtual", channel="test_cia402_slave"))
    network.connect()
    log = []
    drive = Cia402Slave(network, 2, PlantParameters(), log=log.append)
    drive.start()
    drive.log = log
    yield drive
    drive.close()
    network.disconnect()


def test_the_state_machine_follows_cia_402s_controlwords(slave):
    assert slave.state == "switch_on_disabled" and slave.statusword & 0x4F == 0x40
    for controlword, state, bits in (
        (0x06, "ready_to_switch_on", 0x21),
        (0x07, "switched_on", 0x23),
        (0x0F, "operation_enabled", 0x27),
        (0x07, "switched_on", 0x23),
        (0x0F, "operation_enabled", 0x27),
    ):
        slave._command(controlword)
        assert slave.state == state and slave.statusword & 0x6F == bits
    slave._command(0x02)  # quick stop; 0x605A = 2: then switch on disabled
    assert slave.state == "switch_on_disabled" and any("quick_stop_active" in line for line in slave.log)
    slave._values[(0x605A, 0)] = 6  # options 5-8 stay in quick stop active
    for controlword in (0x06, 0x07, 0x0F, 0x02):
        slave._command(controlword)
    assert slave.state == "quick_stop_active" and slave.statusword & 0x6F == 0x07
    slave._command(0x0F)
    assert slave.state == "operation_enabled"
    slave.inject("overcurrent")
    assert slave.state == "fault" and slave.error_code == 0x2310 and slave.applied_current_a == 0.0
    slave._command(0x0F)
    slave._command(0x80)  # no rising edge: 0x0F had bit 7 low, 0x80 high
    assert slave.state == "switch_on_disabled" and slave.error_code == 0
    slave.inject("overcurrent")
    slave._command(0x80)  # bit 7 still high from the reset: no edge
    assert slave.state == "fault"
    slave._command(0x00)
    slave._command(0x80)
    assert slave.state == "switch_on_disabled"


@pytest.mark.parametrize(
    "index, subindex, value",
    [
        (0x6060, 0, 8),  # only CST (10)
        (0x605A, 0, 9),
        (0x605E, 0, 5),
        (0x6007, 0, 4),
        (0x60C2, 1, 0),  # no period
        (0x2F00, 1, 99),  # no such injection
    ],
)
def test_values_it_cannot_take_are_refused_with_an_sdo_abort(slave, index, subindex, value):
    from canopen.sdo import SdoAbortedError

    od = slave.node.object_dictionary[index]
    od = od if hasattr(od, "data_type") else od[subindex]
    with pytest.raises(SdoAbortedError) as caught:
        slave.node.set_data(index, subindex, od.encode_raw(value), check_writable=True)
    assert caught.value.code == 0x06090030


def test_its_command_line_and_parameters_name_what_is_wrong(tmp_path):
    files, overrides, remaps = parse_ros_arguments(
        ["--ros-args", "--params-file", "a.yaml", "-p", "node_id:=5", "-r", "__node:=drive"]
    )
    assert files == ["a.yaml"] and overrides == {"node_id": 5} and remaps == {"__node": "drive"}
    with pytest.raises(ParameterError, match="^--bogus: unknown"):
        parse_ros_arguments(["--ros-args", "--bogus", "x"])
    assert load_config().node_id == 2
    with pytest.raises(ParameterError, match="^node_id: must be an integer from 1 to 127"):
        load_config(overrides={"node_id": 0})
    with pytest.raises(ParameterError, match="did you mean 'node_id'"):
        load_config(overrides={"node_idd": 3})
    with pytest.raises(ParameterError, match="^bus.serve_port"):
        load_config(overrides={"bus.serve_port": 70000})
    from hls_common.params_file import dump_params_file

    plant = dump_params_file({"/**/ballscrew_sim": {"plant.mass_kg": -1.0}}, tmp_path / "p.yaml")
    with pytest.raises(ParameterError, match="plant.mass_kg"):
        load_config([str(plant)])
    # The plant is the axis file's, as the simulator node reads it (the default axis unless
    # the simulator's section names one).
    from hls_common.axis import load_axis

    assert load_config().plant.mass_kg == load_axis()["plant.mass_kg"]
    axis = load_axis().replace({"plant.mass_kg": 0.7}).write(tmp_path / "axis.yaml")
    named = dump_params_file({"/**/ballscrew_sim": {"axis_file": str(axis)}}, tmp_path / "a.yaml")
    assert load_config([str(named)]).plant.mass_kg == 0.7


@pytest.mark.slow
def test_the_executable_answers_help_and_refuses_a_bad_parameter():
    from hls_bringup.ros2run import resolve_executable

    exe = str(resolve_executable("ballscrew_sim", "cia402_drive"))
    done = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "usage: cia402_drive" in done.stdout
    done = subprocess.run(
        [exe, "--ros-args", "-p", "bus.serve_host:=10.1.2.3"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1
    assert "bus.serve_host: 10.1.2.3 is not on the loopback range" in done.stderr
    assert "Traceback" not in done.stderr
