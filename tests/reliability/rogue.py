"""An outside node that publishes current commands on an axis: the intruder of the claim tests.

Run as a process of its own (``python -m tests.reliability.rogue``), as an engineer's stray
node would be::

    python -m tests.reliability.rogue --current 2.0 --rate 1000 --duration 0.5 [--copy-stamps]

It publishes ``hls_interfaces/CurrentCommand`` on ``<namespace>/current_command`` at
``--rate`` Hz for ``--duration`` s of wall time, from the moment a subscriber (the
simulator, and a recorder of the topic with ``--subscribers 2``) is matched; it exits with 2,
publishing nothing, when they are not matched within ``--match-timeout``. The stamp is zero (what ``ros2 topic pub`` sends), or with
``--copy-stamps`` the stamp of the latest ``joint_states`` measurement, so that the stamp
rule alone cannot tell its commands from the controller's: it then answers each
measurement it receives (at most ``--rate`` a second), racing the controller. At the end it prints one JSON
line: the commands published and the times (monotonic and wall) of the first and the last.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import List, Optional


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--namespace", default="/ballscrew")
    parser.add_argument("--name", default="rogue_publisher", help="node name")
    parser.add_argument("--current", type=float, default=2.0, help="command [A]")
    parser.add_argument("--rate", type=float, default=1000.0, help="commands per second")
    parser.add_argument("--duration", type=float, default=0.5, help="wall time [s]")
    parser.add_argument(
        "--copy-stamps", action="store_true", help="stamp each command with the latest joint_states stamp"
    )
    parser.add_argument(
        "--subscribers",
        type=int,
        default=1,
        help="start once this many subscribers are matched (the simulator, a recorder)",
    )
    parser.add_argument("--match-timeout", type=float, default=20.0)
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.qos import qos_profile_sensor_data as LATEST
    from sensor_msgs.msg import JointState

    from hls_common.executors import make_executor
    from hls_common.qos import DATA_QOS
    from hls_interfaces.msg import CurrentCommand

    rclpy.init()
    node = rclpy.create_node(args.name, namespace=args.namespace)
    executor = make_executor("events")  # C++ dispatch: keeps up with 1 kHz measurements
    executor.add_node(node)
    publisher = node.create_publisher(CurrentCommand, "current_command", DATA_QOS)
    message = CurrentCommand(current_a=args.current)
    period = 1.0 / args.rate
    state = {"stamp": None, "published": 0, "due": 0.0, "end": -math.inf}  # no answer before the start

    def answer(measurement: JointState) -> None:
        # Answers the newest measurement with its own stamp, at most at --rate.
        state["stamp"] = measurement.header.stamp
        now = time.monotonic()
        if now >= state["due"] and now < state["end"]:
            message.header.stamp = measurement.header.stamp
            publisher.publish(message)
            state["published"] += 1
            state["due"] = max(state["due"] + period, now)

    if args.copy_stamps:
        node.create_subscription(JointState, "joint_states", answer, LATEST)
    deadline = time.monotonic() + args.match_timeout
    while publisher.get_subscription_count() < args.subscribers and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    while args.copy_stamps and state["stamp"] is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    # Publishing to fewer readers than asked would test a different graph: say so and stop.
    matched = publisher.get_subscription_count()
    if matched < args.subscribers or (args.copy_stamps and state["stamp"] is None):
        print(
            f"rogue: after --match-timeout {args.match_timeout:g} s, {matched} of --subscribers "
            f"{args.subscribers} matched on {publisher.topic_name}"
            + (", and no joint_states received" if args.copy_stamps and state["stamp"] is None else ""),
            file=sys.stderr,
            flush=True,
        )
        return 2
    first = time.monotonic()
    end = state["end"] = first + args.duration
    state["due"] = first
    while True:
        now = time.monotonic()
        if now >= end:
            break
        if args.copy_stamps:
            executor.spin_once(timeout_sec=min(end - now, 0.01))
        elif now >= state["due"]:
            publisher.publish(message)
            state["published"] += 1
            state["due"] += period
        else:
            time.sleep(min(state["due"] - now, end - now))
    published = state["published"]
    last = time.monotonic()
    print(
        json.dumps(
            {
                "published": published,
                "first_s": first,
                "last_s": last,
                "first_wall_s": time.time() - (last - first),
                "last_wall_s": time.time(),
                "node": node.get_fully_qualified_name(),
            }
        ),
        flush=True,
    )
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
