"""Recorder configuration (no DDS) and the node composed in-process."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml

from hls_tools import recorder_node as rn
from hls_common.errors import ParameterFileError
from hls_tools.recorder_node import RecorderConfigError, recorder_config


def test_defaults_come_from_config_recorder_yaml():
    path = rn.default_params_path()
    assert path.name == "recorder.yaml" and path.parent.name == "config"
    document = yaml.safe_load(path.read_text())
    section = document["recorder"]["ros__parameters"]
    params = rn.default_params()
    assert set(params) == set(rn.PARAMETER_FIELDS)
    assert params["queue_depth"] == section["queue_depth"] == 10000
    assert params["topics.include_regex"] == section["topics"]["include_regex"]
    config = recorder_config(params)
    assert config.storage == "mcap" and config.executor in rn.EXECUTORS


@pytest.mark.parametrize(
    "name, bad",
    [
        ("bag_path", 3),
        ("storage", "sqlite3"),
        ("storage", 1),
        ("topics.include_regex", "(unclosed"),
        ("topics.exclude_regex", "[z-a]"),
        ("discovery_period_s", 0.0),
        ("discovery_period_s", float("nan")),
        ("discovery_period_s", "1"),
        ("queue_depth", 0),
        ("queue_depth", 10.5),
        ("queue_depth", True),
        ("chunk_size_bytes", 100),
        ("chunk_size_bytes", 2**30),
        ("realtime_priority", 100),
        ("realtime_priority", -1),
        ("realtime_priority", 1.5),
        ("flush_period_s", -1.0),
        ("flush_period_s", float("inf")),
        ("diagnostics_period_s", None),
        ("executor", "multi"),
        ("drain.idle_s", 0),
        ("drain.timeout_s", -5.0),
    ],
)
def test_invalid_parameter_is_named(name, bad):
    params = {**rn.default_params(), name: bad}
    with pytest.raises(RecorderConfigError) as info:
        recorder_config(params)
    assert str(info.value).startswith(f"{name}:")
    assert info.value.name == name


def test_unknown_and_missing_parameters_are_named():
    with pytest.raises(RecorderConfigError, match="^topics.includ: unknown"):
        recorder_config({**rn.default_params(), "topics.includ": ".*"})
    params = rn.default_params()
    del params["flush_period_s"]
    with pytest.raises(RecorderConfigError, match="^flush_period_s: missing"):
        recorder_config(params)


def test_params_file_errors(tmp_path):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("recorder: {ros__parameters: [unclosed\n")
    with pytest.raises(ParameterFileError, match="not valid YAML"):
        rn.load_params_file(bad_yaml)
    other = tmp_path / "other.yaml"
    other.write_text("design_node: {ros__parameters: {a: 1}}\n")
    with pytest.raises(ParameterFileError, match="no section for node '/recorder'"):
        rn.load_params_file(other)
    with pytest.raises(ParameterFileError, match="cannot read"):
        rn.load_params_file(tmp_path / "missing.yaml")


def test_topic_filter_full_match():
    accept = rn.TopicFilter(r"/ballscrew/.*|/clock", r".*/debug")
    assert accept.matches("/ballscrew/joint_states")
    assert accept.matches("/clock")
    assert not accept.matches("/clockwork")  # full match, not search
    assert not accept.matches("/ballscrew/debug")
    assert rn.TopicFilter(".*").matches("/anything/at/all")


def test_recording_qos_matches_the_publishers():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    def profile(reliability, durability):
        return QoSProfile(depth=1, reliability=reliability, durability=durability)

    R, B = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    T, V = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
    qos = rn.recording_qos([profile(R, T)], 1000)
    assert (qos.reliability, qos.durability, qos.depth) == (R, T, 1000)
    qos = rn.recording_qos([profile(R, T), profile(R, V)], 50)
    assert (qos.reliability, qos.durability, qos.depth) == (R, V, 50)
    qos = rn.recording_qos([profile(B, V), profile(R, V)], 1000)
    assert qos.reliability == B
    with pytest.raises(ValueError):
        rn.recording_qos([], 10)


def test_resolve_bag_path():
    import datetime as dt

    assert rn.resolve_bag_path("/tmp/x") == Path("/tmp/x")
    default = rn.resolve_bag_path("", now=dt.datetime(2024, 5, 6, 7, 8, 9))
    assert default == Path.cwd() / "rosbag2_2024_05_06-07_08_09"


@pytest.mark.ros
def test_composed_in_process_records_and_keeps_its_config_on_bad_changes(rclpy_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from hls_tools.bag import read_bag_metadata

    bag = tmp_path / "inproc"
    recorder = rn.RecorderNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("bag_path", value=str(bag)),
            Parameter("topics.include_regex", value="/test/.*"),
            Parameter("discovery_period_s", value=0.05),
        ],
    )
    publisher_node = rclpy.create_node("test_pub", context=rclpy_context)
    publisher = publisher_node.create_publisher(
        Float64, "/test/a", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)
    executor.add_node(publisher_node)
    deadline = time.monotonic() + 20
    while "/test/a" not in recorder.recorded_topics and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert recorder.recorded_topics["/test/a"]["type"] == "std_msgs/msg/Float64"
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)

    before = recorder.config
    for name, value in (
        ("topics.include_regex", "(bad"),
        ("bag_path", str(tmp_path / "other")),
        ("flush_period_s", -1.0),
        ("queue_depth", 10),
    ):
        result = recorder.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and name in result.reason
    assert recorder.config == before
    result = recorder.set_parameters([Parameter("flush_period_s", value=0.25)])[0]
    assert result.successful and recorder.config.flush_period_s == 0.25

    for k in range(200):
        publisher.publish(Float64(data=float(k)))
    recorder.finish(executor)  # drains what is queued, then closes
    assert read_bag_metadata(bag).message_counts["/test/a"] == 200
    assert recorder.close() == bag  # idempotent
    executor.remove_node(recorder)
    recorder.destroy_node()
    publisher_node.destroy_node()
