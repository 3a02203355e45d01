"""Inside a namespace: wait until the graph around the simulator is discovered, then
resume the paused simulator (``/ballscrew_sim/pause`` false). Exit status 0 on success."""

from __future__ import annotations

import sys
import time

import rclpy
from std_srvs.srv import SetBool


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("resume_when_matched")
    client = node.create_client(SetBool, "/ballscrew/ballscrew_sim/pause")
    deadline = time.monotonic() + float(sys.argv[1] if len(sys.argv) > 1 else 30.0)
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            if (
                node.count_publishers("/ballscrew/current_command") >= 1
                and node.count_subscribers("/ballscrew/joint_states") >= 2
                and client.service_is_ready()
            ):
                break
        else:
            print("graph not discovered", flush=True)
            return 1
        end = time.monotonic() + 1.0  # endpoint matching lags the graph by a little
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        future = client.call_async(SetBool.Request(data=False))
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        ok = future.done() and future.result().success
        print("resumed" if ok else "pause service failed", flush=True)
        return 0 if ok else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
