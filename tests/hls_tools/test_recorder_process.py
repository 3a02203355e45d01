"""The recorder as a process (``recorder`` console script) against a publisher in this process."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path
from typing import Dict

import pytest

from tests.ros_harness import wait_until

pytestmark = pytest.mark.ros

N = 300  # messages per data topic
DESIGN = {"weight": {"preset": "case2"}, "gamma": 2.7, "design_revision": 3}


def _reliable(depth: int = 1000, latched: bool = False):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class DiagnosticsWatcher:
    """Keeps the latest recorder status from /diagnostics."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.values: Dict[str, str] = {}
        self.stamp_s = -1.0
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 10)

    def _on(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith("recorder"):
                self.values = {kv.key: kv.value for kv in status.values}
                self.stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def count(self, topic: str) -> int:
        return int(self.values.get(f"count {topic}", -1))


def _spin_until(executor, predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if predicate():
            return True
    return predicate()


def _bag_counts(bag: Path) -> Dict[str, int]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return {topic: info.msgcount for topic, info in reader.topics.items()}


def _publish_and_stop(node_processes, rclpy_context, tmp_path: Path, sig: int):
    """The common scenario: a latched design before the recorder starts, four data topics
    (one of a type rosbags does not know, one excluded), N messages each, then ``sig``."""
    import rclpy
    from nav_msgs.msg import Goals
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    node = rclpy.create_node("test_publisher", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    design = node.create_publisher(String, "/ballscrew/design_record", _reliable(1, latched=True))
    design.publish(String(data=json.dumps(DESIGN)))

    bag = tmp_path / "bag"
    recorder = node_processes.start(
        "recorder",
        [
            "--ros-args",
            "-p",
            f"bag_path:={bag}",
            "-p",
            "topics.exclude_regex:=/test/excluded.*",
            "-p",
            "discovery_period_s:=0.1",
        ],
    )
    publishers = {
        "/ballscrew/joint_states": node.create_publisher(JointState, "/ballscrew/joint_states", _reliable()),
        "/ballscrew/current_command": node.create_publisher(
            Float64, "/ballscrew/current_command", _reliable()
        ),
        "/test/untold/anything": node.create_publisher(Float64, "/test/untold/anything", _reliable()),
        "/test/goals": node.create_publisher(Goals, "/test/goals", _reliable()),
    }
    excluded = node.create_publisher(Float64, "/test/excluded_topic", _reliable())
    assert wait_until(
        lambda: (
            all(p.get_subscription_count() >= 1 for p in publishers.values())
            and design.get_subscription_count() >= 1
        ),
        timeout=30,
    ), "recorder did not subscribe:\n" + node_processes.log_text(recorder)
    for k in range(N):
        msg = JointState(name=["ballscrew"], position=[k * 1e-6], velocity=[0.0], effort=[float(k)])
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, k * 1000
        publishers["/ballscrew/joint_states"].publish(msg)
        publishers["/ballscrew/current_command"].publish(Float64(data=float(k)))
        publishers["/test/untold/anything"].publish(Float64(data=-float(k)))
        publishers["/test/goals"].publish(Goals())
        excluded.publish(Float64(data=1.0))
    for publisher in publishers.values():
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    code = node_processes.stop(recorder, sig, timeout=30)
    log = node_processes.log_text(recorder)
    node.destroy_node()
    return bag, code, log


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_closes_a_complete_bag(node_processes, rclpy_context, tmp_path, sig):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag, code, log = _publish_and_stop(node_processes, rclpy_context, tmp_path, sig)
    assert code == 0, log
    metadata = (bag / "metadata.yaml").read_text()
    import yaml

    info = yaml.safe_load(metadata)["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    assert info["version"] == 9
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag]) as reader:
        topics = reader.topics
        counts = {t: i.msgcount for t, i in topics.items()}
        for topic in (
            "/ballscrew/joint_states",
            "/ballscrew/current_command",
            "/test/untold/anything",
            "/test/goals",
        ):
            assert counts[topic] == N, (topic, counts)
        assert counts["/ballscrew/design_record"] == 1
        assert "/test/excluded_topic" not in counts
        assert topics["/ballscrew/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        assert topics["/ballscrew/current_command"].msgtype == "std_msgs/msg/Float64"
        assert topics["/test/goals"].msgtype == "nav_msgs/msg/Goals"
        for topic in ("/ballscrew/joint_states", "/ballscrew/design_record"):
            # Jazzy types: the definition in the bag hashes to the Jazzy typestore's hash.
            assert topics[topic].connections[0].digest == jazzy.hash_rihs01(topics[topic].msgtype)
        values, designs, goals = [], [], 0
        wanted = [
            c
            for c in reader.connections
            if c.topic in ("/ballscrew/current_command", "/ballscrew/design_record", "/test/goals")
        ]
        for conn, _stamp, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/ballscrew/current_command":
                values.append(msg.data)
            elif conn.topic == "/ballscrew/design_record":
                designs.append(json.loads(msg.data))
            else:
                goals += 1
        assert values == [float(k) for k in range(N)]  # in order, none lost, none doubled
        assert designs == [DESIGN]
        assert goals == N
    custom = info["custom_data"]
    # The design is in the bag as a message; the metadata does not copy it.
    assert "hls.design" not in custom
    recorder_info = json.loads(custom["hls.recorder"])
    assert recorder_info["topics"]["/ballscrew/design_record"]["durability"] == "transient_local"
    assert recorder_info["topics"]["/test/goals"]["definition"] == "share"
    assert "recording /test/untold/anything" in log


def test_sigkill_leaves_flushed_chunks_that_recover_bag_restores(node_processes, rclpy_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import Float64

    from hls_tools.bag import BagError, read_bag_metadata, recover_bag

    node = rclpy.create_node("test_publisher", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    watcher = DiagnosticsWatcher(node)
    bag = tmp_path / "killed"
    recorder = node_processes.start(
        "recorder",
        [
            "--ros-args",
            "-p",
            f"bag_path:={bag}",
            "-p",
            "flush_period_s:=0.1",
            "-p",
            "diagnostics_period_s:=0.2",
            "-p",
            "topics.include_regex:=/test/.*|/diagnostics",
        ],
    )
    publisher = node.create_publisher(Float64, "/test/data", _reliable())
    assert wait_until(lambda: publisher.get_subscription_count() >= 1, timeout=30), node_processes.log_text(
        recorder
    )
    for k in range(N):
        publisher.publish(Float64(data=float(k)))
    assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    # The recorder says it has written all N; one more flush period puts them in a chunk.
    assert _spin_until(executor, lambda: watcher.count("/test/data") == N, timeout=20), watcher.values
    flushed_before = int(watcher.values["chunks_written"])
    assert _spin_until(executor, lambda: int(watcher.values["chunks_written"]) > flushed_before, 10)
    node_processes.stop(recorder, signal.SIGKILL)
    assert recorder.returncode == -signal.SIGKILL
    node.destroy_node()

    assert not (bag / "metadata.yaml").exists()  # rosbag2 metadata is written on close only
    with pytest.raises(BagError, match="recover_bag"):
        read_bag_metadata(bag)
    with pytest.raises(Exception):
        with AnyReader([bag]):
            pass
    report = recover_bag(bag)
    assert not report.was_complete and report.chunks >= 1
    assert report.message_counts["/test/data"] == N
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/test/data"]
        values = [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages(conns)]
    assert values == [float(k) for k in range(N)]
    assert (bag / f"{bag.name}.mcap.killed").exists()
    assert recover_bag(bag).was_complete  # a second call changes nothing


def test_use_sim_time_stamps_follow_clock(node_processes, rclpy_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from hls_tools.bag import read_bag

    node = rclpy.create_node("test_clock", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    watcher = DiagnosticsWatcher(node)
    clock = node.create_publisher(Clock, "/clock", _reliable(10))
    data = node.create_publisher(Float64, "/test/data", _reliable())
    bag = tmp_path / "sim"
    recorder = node_processes.start(
        "recorder",
        [
            "--ros-args",
            "-p",
            "use_sim_time:=true",
            "-p",
            f"bag_path:={bag}",
            "-p",
            "diagnostics_period_s:=0.1",
        ],
    )
    assert wait_until(
        lambda: data.get_subscription_count() >= 1 and clock.get_subscription_count() >= 2, timeout=30
    ), node_processes.log_text(recorder)

    def set_clock(seconds: float) -> None:
        msg = Clock()
        msg.clock.sec = int(seconds)
        # The recorder's diagnostics are stamped with its node clock: wait until it follows.
        assert _spin_until(
            executor, lambda: (clock.publish(msg), watcher.stamp_s == seconds)[1], timeout=20
        ), watcher.stamp_s

    K = 50
    set_clock(100.0)
    for k in range(K):
        data.publish(Float64(data=float(k)))
    assert data.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    assert _spin_until(executor, lambda: watcher.count("/test/data") == K, timeout=20)
    set_clock(200.0)
    for k in range(K):
        data.publish(Float64(data=float(K + k)))
    assert data.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    assert node_processes.stop(recorder, signal.SIGINT, timeout=30) == 0, node_processes.log_text(recorder)
    node.destroy_node()

    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/test/data"]
        stamps = [(reader.deserialize(raw, c.msgtype).data, t) for c, t, raw in reader.messages(conns)]
    assert len(stamps) == 2 * K
    assert all(t == 100_000_000_000 for value, t in stamps if value < K), stamps[:3]
    assert all(t == 200_000_000_000 for value, t in stamps if value >= K), stamps[-3:]
    clock_series = read_bag(bag).clock
    assert clock_series is not None and set(clock_series.data) <= {100.0, 200.0}


def test_existing_bag_and_bad_parameter_exit_2_naming_the_parameter(node_processes, tmp_path):
    existing = tmp_path / "exists"
    existing.mkdir()
    proc = node_processes.start(
        "recorder", ["--ros-args", "-p", f"bag_path:={existing}"], log_name="existing"
    )
    assert proc.wait(30) == 2
    assert "bag_path" in node_processes.log_text(proc) and "exists already" in node_processes.log_text(proc)
    assert list(existing.iterdir()) == []

    proc = node_processes.start(
        "recorder",
        ["--ros-args", "-p", f"bag_path:={tmp_path / 'new'}", "-p", "discovery_period_s:=-1.0"],
        log_name="bad",
    )
    assert proc.wait(30) == 2
    assert "discovery_period_s" in node_processes.log_text(proc)
    assert not (tmp_path / "new").exists()
