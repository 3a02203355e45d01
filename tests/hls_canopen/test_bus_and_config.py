"""What a cycle costs the bus, and the drive's parameters: every refusal names its parameter."""

from __future__ import annotations

import pytest

from hls_canopen import bus_load
from hls_canopen.config import load_config
from hls_common.can_bus import CanBusConfig, loopback_problem
from hls_common.errors import ParameterError

#: SYNC, RPDO (controlword, target torque), TPDO1 (statusword, position), TPDO2 (velocity).
CYCLE = [4, 6, 4]


def test_a_frame_is_47_plus_8_bits_a_byte_with_its_worst_case_stuffing():
    assert bus_load.frame_bits(0) == 47 + 8  # SYNC
    assert bus_load.frame_bits(8) == 47 + 64 + 24  # (34 + 64 - 1) // 4 = 24 stuff bits
    with pytest.raises(ValueError):
        bus_load.frame_bits(9)


def test_one_axis_takes_about_a_third_of_1_mbit_s_at_1_khz_and_10_khz_does_not_fit():
    assert bus_load.cycle_bits(CYCLE) == 55 + 95 + 115 + 95
    assert bus_load.bus_load(CYCLE, 1e-3, 1_000_000) == pytest.approx(0.36)
    assert bus_load.bus_load(CYCLE, 1e-4, 1_000_000) > 1.0
    assert bus_load.shortest_period_s(CYCLE, 1_000_000, 0.6) == pytest.approx(0.6e-3)
    # With the SYNC's counter and its echo ending each TPDO: 65 + 95 + 125 + 105 bits.
    assert bus_load.cycle_bits([4, 7, 5], sync_bytes=1) == 390


def test_the_defaults_load_once_an_eds_is_given_and_scale_counts_through_the_screw(tmp_path):
    from hls_common.params_file import dump_params_file

    path = dump_params_file(
        {"/**/canopen_cia402": {"eds_path": "package://ballscrew_sim/config/cia402_drive.eds"}},
        tmp_path / "p.yaml",
    )
    config = load_config(path)
    assert config.increment_m == pytest.approx(2 * 3.141592653589793 * 6.37e-4 / 40000)
    assert config.eds_path.name == "cia402_drive.eds"
    with pytest.raises(ParameterError, match="^eds_path: give the drive's EDS"):
        load_config()


def test_the_drive_is_scaled_by_the_axis_file_unless_its_section_says_otherwise(tmp_path):
    from hls_common.params_file import dump_params_file

    axis = tmp_path / "axis.yaml"
    axis.write_text(
        "axis:\n  plant:\n    torque_constant_n_m_per_a: 0.5\n    screw_constant_m_per_rad: 1.0e-3\n"
    )
    eds = "package://ballscrew_sim/config/cia402_drive.eds"
    config = load_config(
        dump_params_file(
            {"/**/canopen_cia402": {"eds_path": eds, "axis_file": str(axis)}}, tmp_path / "p.yaml"
        )
    )
    assert config.torque_constant_n_m_per_a == 0.5
    assert config.increment_m == pytest.approx(2 * 3.141592653589793 * 1.0e-3 / 40000)
    config = load_config(
        dump_params_file(
            {
                "/**/canopen_cia402": {
                    "eds_path": eds,
                    "axis_file": str(axis),
                    "motor.torque_constant_n_m_per_a": 0.2,
                }
            },
            tmp_path / "q.yaml",
        )
    )
    assert config.torque_constant_n_m_per_a == 0.2 and config.increment_m == pytest.approx(
        2 * 3.141592653589793 * 1.0e-3 / 40000
    )


def test_the_interpolation_period_is_written_with_the_largest_index():
    from hls_canopen.drive import _interpolation_period

    assert _interpolation_period(1.0e-3) == (1, -3)
    assert _interpolation_period(2.0e-3) == (2, -3)
    assert _interpolation_period(2.5e-4) == (25, -5)
    assert _interpolation_period(1.0e-7) is None


@pytest.mark.parametrize(
    "name, value, match",
    [
        ("node_id", 0, "^node_id: must be an integer from 1 to 127"),
        ("master_node_id", 2, "^master_node_id: must differ from node_id"),
        ("bus.interface", "can9", "^bus.interface: must be one of virtual|remote|socketcan"),
        ("bus.channel", "ws://10.0.0.5:54701/", "^bus.channel: 10.0.0.5 is not on the loopback range"),
        ("bus.bitrate_bit_s", 2_000_000, "^bus.bitrate_bit_s: must be an integer from 10000"),
        ("bus.max_load", 0.0, "^bus.max_load: must be > 0"),
        ("motor.rated_current_a", -1.0, "^motor.rated_current_a: must be > 0"),
        ("position.software_limit_max_m", 0.0, "^position.software_limit_max_m: must be above"),
        ("heartbeat.drive_timeout_s", 0.01, "^heartbeat.drive_timeout_s: must be longer"),
        ("reactions.quick_stop", 9, "^reactions.quick_stop: must be an integer from 0 to 8"),
        ("cycle.tpdo_deadline_fraction", 1.5, r"^cycle.tpdo_deadline_fraction: must be in \[0, 1\]"),
        ("eds_path", "package://no_such_package/x.eds", "^eds_path: package://no_such_package"),
        ("eds_path", "/nonexistent.eds", "^eds_path: /nonexistent.eds is not a file"),
    ],
)
def test_each_bad_value_is_refused_naming_its_parameter(tmp_path, name, value, match):
    from hls_common.params_file import dump_params_file

    values = {"eds_path": "package://ballscrew_sim/config/cia402_drive.eds", name: value}
    path = dump_params_file({"/**/canopen_cia402": values}, tmp_path / "p.yaml")
    with pytest.raises(ParameterError, match=match):
        load_config(path)


def test_an_unknown_name_is_refused_with_the_closest_one(tmp_path):
    from hls_common.params_file import dump_params_file

    path = dump_params_file({"/**/canopen_cia402": {"node_idd": 3}}, tmp_path / "p.yaml")
    with pytest.raises(ParameterError, match="did you mean 'node_id'"):
        load_config(path)


def test_no_bus_leaves_the_loopback_range():
    assert loopback_problem("127.0.0.1") is None and loopback_problem("::1") is None
    assert loopback_problem("localhost") is None
    assert "loopback" in loopback_problem("192.168.1.4")
    with pytest.raises(ParameterError, match="^bus.channel: a remote bus is a bridge URL"):
        CanBusConfig("remote", "127.0.0.1:54701", 1_000_000)
    from hls_common.can_bus import serve_bus

    with pytest.raises(ParameterError, match="^bus.serve_host: 0.0.0.0 is not on the loopback"):
        serve_bus(CanBusConfig("virtual", "x", 1_000_000), "0.0.0.0", 54799)
