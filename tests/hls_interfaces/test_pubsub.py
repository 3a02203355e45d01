"""CurrentCommand between two processes over DDS: a node process publishes, this one receives."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ros_harness import NodeProcesses

# SIGINT is recorded and ends the loop, and the context is shut down after it, as in the
# project's nodes (hls_common.signals): rclpy's own handler shut the context down under a
# running spin_once, which then failed (RCLError: context is not valid, exit 1) in a loaded
# full-suite run, and a KeyboardInterrupt raised inside one of rclpy's finalisers is lost
# (the publisher then ran on until it was killed).
PUBLISHER = """
import sys
import rclpy
from builtin_interfaces.msg import Time
from rclpy.signals import SignalHandlerOptions
from hls_common.signals import ShutdownSignals
from hls_interfaces.msg import CurrentCommand

rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("hls_interfaces_test_publisher")
publisher = node.create_publisher(CurrentCommand, sys.argv[1], 10)
count = 0

def tick():
    global count
    count += 1
    msg = CurrentCommand(current_a=0.5 * count)
    msg.header.stamp = Time(sec=count, nanosec=250)
    msg.header.frame_id = "ballscrew"
    publisher.publish(msg)

node.create_timer(0.02, tick)
print("publishing", flush=True)
try:
    with ShutdownSignals() as signals:
        while rclpy.ok() and not signals.received:
            rclpy.spin_once(node, timeout_sec=0.1)
finally:
    node.destroy_node()
    rclpy.shutdown()
"""


@pytest.mark.ros
def test_current_command_from_another_process(tmp_path: Path, rclpy_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hls_interfaces.msg import CurrentCommand

    topic = "/hls_interfaces_test/current_command"
    # The child gets the test's DDS domain but none of the library or ament paths: a node
    # process needs nothing but the venv's python.
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("LD_LIBRARY_PATH", "AMENT_PREFIX_PATH", "PYTHONPATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")
    }
    log = open(tmp_path / "publisher.log", "wb")
    child = subprocess.Popen(
        [sys.executable, "-c", PUBLISHER, topic],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )
    try:
        node = rclpy.create_node("hls_interfaces_test_subscriber", context=rclpy_context)
        received = []
        node.create_subscription(CurrentCommand, topic, received.append, 10)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while len(received) < 5 and time.monotonic() < deadline and child.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        output = (tmp_path / "publisher.log").read_text(errors="replace")
        assert child.poll() is None, f"publisher exited ({child.returncode}):\n{output}"
        assert len(received) >= 5, f"received {len(received)} messages in 20 s:\n{output}"
        for msg in received:
            assert isinstance(msg, CurrentCommand)
            count = msg.header.stamp.sec
            assert count >= 1 and msg.current_a == 0.5 * count
            assert msg.header.stamp.nanosec == 250 and msg.header.frame_id == "ballscrew"
        counts = [m.header.stamp.sec for m in received]
        assert counts == sorted(counts) and len(set(counts)) == len(counts)
    finally:
        returncode = NodeProcesses.stop(child)
        log.close()
    # SIGINT: a clean exit, not a crash on the way out.
    assert returncode == 0, (tmp_path / "publisher.log").read_text(errors="replace")
