"""Fault-injecting relay: subscribe a topic, republish it later, or not at all.

Run as a process (``python relay_node.py --help``). Each message is dropped with
probability ``--drop``, or republished after ``--delay-ms`` plus a uniform jitter in
``[0, --jitter-ms]``; from ``--blackout-at-s`` (after the first message) for
``--blackout-s`` every message is dropped. Order is kept (a message never overtakes an
earlier one), as a network delay would. On SIGINT/SIGTERM the counts are written to
``--counts`` as JSON.
"""

from __future__ import annotations

import argparse
import heapq
import json
import random
import signal
import threading
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--input", required=True)
    parser.add_argument("--output", required=True)
    parser.add_argument("--type", choices=("joint_state", "float64"), default="joint_state")
    parser.add_argument("--delay-ms", type=float, default=0.0)
    parser.add_argument("--jitter-ms", type=float, default=0.0)
    parser.add_argument("--drop", type=float, default=0.0)
    parser.add_argument("--blackout-at-s", type=float, default=-1.0)
    parser.add_argument("--blackout-s", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--counts", required=True)
    args = parser.parse_args()

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    if args.type == "joint_state":
        from sensor_msgs.msg import JointState as Message
    else:
        from std_msgs.msg import Float64 as Message
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    # The relay stands in for the link, so it takes samples as the loop's own best-effort
    # subscription would: a sample the network lost stays lost, not repaired late.
    link_qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fault_relay")
    publisher = node.create_publisher(Message, args.output, qos)
    rng = random.Random(args.seed)
    counts = {"received": 0, "forwarded": 0, "dropped_random": 0, "dropped_blackout": 0, "max_delay_s": 0.0}
    queue: list = []
    wake = threading.Condition()
    first = []
    stop = threading.Event()
    last_due = [0.0]

    def on_message(msg) -> None:
        now = time.monotonic()
        counts["received"] += 1
        if not first:
            first.append(now)
        since = now - first[0]
        if args.blackout_at_s >= 0 and args.blackout_at_s <= since < args.blackout_at_s + args.blackout_s:
            counts["dropped_blackout"] += 1
            return
        if rng.random() < args.drop:
            counts["dropped_random"] += 1
            return
        due = max(now + (args.delay_ms + rng.uniform(0.0, args.jitter_ms)) * 1e-3, last_due[0])
        last_due[0] = due
        with wake:
            heapq.heappush(queue, (due, counts["received"], msg, now))
            wake.notify()

    def forward() -> None:
        while not stop.is_set():
            with wake:
                while not queue and not stop.is_set():
                    wake.wait(0.05)
                if stop.is_set():
                    return
                due, _, msg, received = queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    wake.wait(wait)
                    continue
                heapq.heappop(queue)
            publisher.publish(msg)
            counts["forwarded"] += 1
            counts["max_delay_s"] = max(counts["max_delay_s"], time.monotonic() - received)

    node.create_subscription(Message, args.input, on_message, link_qos)
    worker = threading.Thread(target=forward, daemon=True)
    worker.start()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    worker.join(1.0)
    with open(args.counts, "w") as out:
        json.dump(counts, out)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
