"""Sustained rate of the recorder process: ``python -m tests.hls_tools.throughput``.

Not a test (pytest does not collect it): it starts the ``recorder`` console script and a
publisher process that publishes std_msgs/Float64 on several topics at a fixed rate per
topic (reliable, KEEP_LAST 1000, like the graph's data topics), stops the recorder with
SIGINT and counts what reached the bag. It prints one line per rate and the highest rate
with no message lost. Uses its own DDS domain (``--domain``, default 44) on loopback.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
EXTRA: list = []  # more recorder parameters (--recorder-param)


def publish(topics: int, rate_hz: float, count: int) -> None:
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node("throughput_publisher")
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(Float64, f"/load/t{i}", qos) for i in range(topics)]
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    msg = Float64()
    start = time.perf_counter()
    for k in range(count):
        msg.data = float(k)
        for p in pubs:
            p.publish(msg)
        target = start + (k + 1) / rate_hz
        while time.perf_counter() < target:
            pass
    elapsed = time.perf_counter() - start
    for p in pubs:
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    print(f"{count / elapsed:.0f}", flush=True)
    node.destroy_node()
    rclpy.shutdown()


def measure(topics: int, rate_hz: float, duration_s: float, workdir: Path) -> tuple:
    from rosbags.highlevel import AnyReader

    bag = workdir / f"bag_{topics}_{int(rate_hz)}"
    count = int(rate_hz * duration_s)
    recorder = subprocess.Popen(
        [
            str(BIN / "recorder"),
            "--ros-args",
            "-p",
            f"bag_path:={bag}",
            "-p",
            "topics.include_regex:=/load/.*",
            *EXTRA,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "tests.hls_tools.throughput",
                "--publish",
                "--topics",
                str(topics),
                "--rate",
                str(rate_hz),
                "--count",
                str(count),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        )
        achieved = float(out.stdout.strip().splitlines()[-1])
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(60)
    with AnyReader([bag]) as reader:
        received = sum(i.msgcount for t, i in reader.topics.items() if t.startswith("/load/"))
    return achieved, received, count * topics


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--topics", type=int, default=6)
    parser.add_argument("--rates", type=float, nargs="+", default=[2000, 4000, 6000, 8000, 10000])
    parser.add_argument("--duration", type=float, default=1.5, help="publishing time per rate [s]")
    parser.add_argument("--domain", default="44")
    parser.add_argument(
        "--recorder-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="extra recorder parameter, e.g. queue_depth:=10000",
    )
    parser.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        publish(args.topics, args.rate, args.count)
        return 0
    for item in args.recorder_param:
        EXTRA.extend(["-p", item])
    os.environ["ROS_DOMAIN_ID"] = args.domain
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    best = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            achieved, received, sent = measure(args.topics, rate, args.duration, Path(tmp))
            lost = sent - received
            print(
                f"{args.topics} topics x {rate:.0f} msg/s (achieved {achieved:.0f}/s per topic, "
                f"{args.topics * achieved:.0f}/s total): {received}/{sent} recorded, {lost} lost",
                flush=True,
            )
            if lost == 0:
                best = max(best, args.topics * achieved)
    print(f"highest loss-free total rate: {best:.0f} msg/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
