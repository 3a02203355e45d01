"""The generated messages: installed into the venv by ``make venv``, with the agreed fields,
through rclpy's serialization and back, and loadable with no environment of the caller's."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hls_interfaces import expected

ROOT = Path(__file__).resolve().parents[2]


def _message_class(name: str):
    import hls_interfaces.msg

    return getattr(hls_interfaces.msg, name)


def test_the_package_imported_is_the_one_installed_into_the_venv():
    import hls_interfaces.msg

    site = Path(
        sys.prefix, "lib", f"python{sys.version_info.major}.{sys.version_info.minor}", "site-packages"
    )
    assert Path(hls_interfaces.msg.__file__).parent == site / "hls_interfaces" / "msg"
    share = Path(sys.prefix, "share", "hls_interfaces")
    assert (Path(sys.prefix) / "share/ament_index/resource_index/packages/hls_interfaces").is_file()
    assert sorted(p.name for p in (share / "msg").glob("*.msg")) == sorted(
        f"{name}.msg" for name in expected.MESSAGES
    )


@pytest.mark.parametrize("name", sorted(expected.MESSAGES))
def test_fields_are_the_agreed_ones(name):
    cls = _message_class(name)
    assert list(cls.get_fields_and_field_types().items()) == expected.fields(name)
    for constant, value in expected.CONSTANTS.get(name, {}).items():
        assert getattr(cls, constant) == value
    # The .msg source is the definition rosidl generated from: every agreed field is in it.
    text = (ROOT / "src" / "hls_interfaces" / "msg" / f"{name}.msg").read_text()
    for field, _ in expected.fields(name):
        assert f" {field}" in text


@pytest.mark.parametrize("action", sorted(expected.ACTIONS))
def test_action_fields_constants_and_goal_defaults_are_the_agreed_ones(action):
    import hls_interfaces.action

    cls = getattr(hls_interfaces.action, action)
    share = Path(sys.prefix, "share", "hls_interfaces", "action")
    assert (share / f"{action}.action").is_file() and (share / f"{action}.idl").is_file()
    for part in ("Goal", "Result", "Feedback"):
        part_cls = getattr(cls, part)
        assert list(part_cls.get_fields_and_field_types().items()) == expected.action_fields(action, part), (
            part
        )
        for constant, value in expected.ACTION_CONSTANTS[action].get(part, {}).items():
            assert getattr(part_cls, constant) == value, f"{part}.{constant}"
    goal = cls.Goal()
    assert {name: getattr(goal, name) for name in expected.GOAL_DEFAULTS[action]} == expected.GOAL_DEFAULTS[
        action
    ]


def _state_space(offset: float):
    from hls_interfaces.msg import StateSpace

    return StateSpace(
        n_states=2,
        n_inputs=1,
        n_outputs=1,
        a=[offset, 1.0, -2.0, -3.0],
        b=[0.0, 1.0],
        c=[1.0, 0.0],
        d=[0.0],
        sample_time_s=1e-4,
        input_names=["position_error_m"],
        output_names=["current_a"],
    )


def _parameters():
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

    return [
        Parameter(
            name="weight.preset",
            value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="case2"),
        ),
        Parameter(
            name="reduced_order", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=4)
        ),
        Parameter(
            name="weight.numerator",
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[1.0, 2.5]),
        ),
    ]


def filled(name: str):
    """An instance of message ``name`` with every field away from its default."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    header = Header(stamp=Time(sec=12, nanosec=345_000_000), frame_id="table")
    msg = _message_class(name)()
    for index, (field, kind) in enumerate(expected.fields(name), start=1):
        value = {
            "double": index + 0.25,
            "boolean": True,
            "uint32": index,
            "uint16": 0x2310 + index,
            "int64": -index,
            "uint64": 2**40 + index,
            "string": f"value-{index}",
            "std_msgs/Header": header,
            "hls_interfaces/StateSpace": _state_space(index),
            "sequence<double>": [index, 0.5 * index, -1e-9],
            "sequence<uint64>": [index, 2**63 + index],
            "sequence<uint32>": [index, 2**31 + index],
            "sequence<int64>": [-index, 2**40],
            "sequence<string>": [f"s{index}", "t"],
            "sequence<rcl_interfaces/Parameter>": _parameters(),
        }[kind]
        setattr(msg, field, value)
    return msg


@pytest.mark.parametrize("name", sorted(expected.MESSAGES))
def test_round_trip_through_rclpy_serialization(name):
    from rclpy.serialization import deserialize_message, serialize_message

    original = filled(name)
    data = serialize_message(original)
    back = deserialize_message(data, type(original))
    assert back == original
    assert back != _message_class(name)()  # the comparison sees the fields
    # Not the bytes: rmw_fastrtps leaves CDR alignment padding uninitialised (the wheels' own
    # sensor_msgs/JointState does the same), so two serializations may differ there.
    assert deserialize_message(serialize_message(back), type(original)) == original
    assert len(serialize_message(back)) == len(data)


def test_an_unbounded_gain_margin_survives_serialization():
    from rclpy.serialization import deserialize_message, serialize_message

    from hls_interfaces.msg import DesignRecord

    record = DesignRecord(
        schema_version=DesignRecord.SCHEMA_VERSION, gain_margin_db=math.inf, discrete_gain_margin_db=math.inf
    )
    back = deserialize_message(serialize_message(record), DesignRecord)
    assert back.gain_margin_db == math.inf and back.discrete_gain_margin_db == math.inf
    assert back.schema_version == 1


def test_a_fresh_venv_python_imports_and_serializes_with_no_environment_of_ours():
    """What a node process gets: the venv's python with none of the library or ament paths
    that this test process has (the wheels' bootstrapper adds its own)."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k
        not in (
            "LD_LIBRARY_PATH",
            "AMENT_PREFIX_PATH",
            "PYTHONPATH",
            "CMAKE_PREFIX_PATH",
            "_ROS_WHEELS_BOOTSTRAP_COMPLETE",
        )
    }
    code = (
        "import json\n"
        "from rclpy.serialization import deserialize_message, serialize_message\n"
        "from hls_interfaces.msg import CurrentCommand, DesignRecord\n"
        "c = deserialize_message(serialize_message(CurrentCommand(current_a=2.5)), CurrentCommand)\n"
        "d = DesignRecord(revision=7)\n"
        "print(json.dumps({'current_a': c.current_a,"
        " 'revision': deserialize_message(serialize_message(d), DesignRecord).revision}))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd="/", capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.strip().splitlines()[-1]) == {"current_a": 2.5, "revision": 7}
