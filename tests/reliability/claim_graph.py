"""The outside-node experiment: a graph with a recorder, a rogue publisher, the bag judged.

Used by ``test_command_claim.py``; also a script, to measure the excursion by hand::

    .venv/bin/python -m tests.reliability.claim_graph realtime|lockstep [--copy-stamps]

The table's true position comes from the bag (``true_state``, every sample), not from a
probe: a Python probe in the test process misses samples at 1 kHz on a loaded machine.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hls_common.ament import package_config

#: The rogue of the issue: 2 A at 1 kHz for 0.5 s.
ROGUE_CURRENT_A = 2.0
ROGUE_RATE_HZ = 1000.0
ROGUE_DURATION_S = 0.5
#: Spin this long after the rogue's last command, for the controller to pull the table back [s].
AFTER_S = 0.5
REPO = Path(__file__).resolve().parents[2]


@dataclass
class DiagnosticsProbe:
    """Every diagnostic status, with receipt times on the monotonic clock."""

    node: Any
    executor: Any
    statuses: List[Tuple[float, Any]] = field(default_factory=list)

    @classmethod
    def create(cls, context) -> "DiagnosticsProbe":
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        node = rclpy.create_node("claim_probe", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        probe = cls(node, executor)
        node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: probe.statuses.extend((time.monotonic(), s) for s in m.status),
            100,
        )
        return probe

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def values(self, prefix: str, since: float = -math.inf) -> List[Dict[str, Any]]:
        """Each status of a name starting with ``prefix``: level, message and key/values."""
        return [
            {"level": status_level(s), "message": s.message, **{kv.key: kv.value for kv in s.values}}
            for t, s in self.statuses
            if t >= since and s.name.startswith(prefix)
        ]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def status_level(status) -> int:
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def start_process_graph(node_processes, mode: str, bag: Path, extra: Sequence[str] = ()) -> None:
    """Design node, simulator and controller as ``ros2 run`` starts them (``realtime``: the
    1 kHz recipe, ``realtime_1khz.yaml``; ``lockstep``: the package defaults), and a
    recorder into ``bag``."""
    args: List[str] = ["--ros-args"]
    if mode == "realtime":
        args += ["--params-file", str(package_config("hls_bringup", "realtime_1khz.yaml"))]
    args += list(extra)
    # The table's true state and the diagnostics only: a recorder of every 1 kHz topic falls
    # behind on a loaded two-core machine and loses samples from the publishers' history.
    node_processes.start(
        "recorder",
        [
            "--ros-args",
            "-p",
            f"bag_path:={bag}",
            "-p",
            "discovery_period_s:=0.1",
            "-p",
            "topics.include_regex:=/ballscrew/true_state|/diagnostics",
        ],
    )
    for executable in ("design_node", "sim_node", "controller_node"):
        node_processes.start(executable, args)


def wait_loop_running(probe: DiagnosticsProbe, node_processes, timeout: float = 120.0) -> None:
    """Until the controller has gains and has updated."""

    def ready() -> bool:
        for proc in node_processes.procs:
            assert proc.poll() is None, node_processes.log_text(proc)
        return any(
            v.get("has_gains") == "true" and int(v.get("updates", "0")) > 100
            for v in probe.values("/ballscrew/hls_controller")
        )

    assert probe.spin_until(ready, timeout), "the loop did not start"


def run_rogue(
    probe: DiagnosticsProbe,
    copy_stamps: bool = False,
    name: str = "rogue_publisher",
    namespace: str = "/ballscrew",
    current_a: float = ROGUE_CURRENT_A,
    subscribers: int = 1,
) -> Dict[str, Any]:
    """Run the rogue to its end (the probe spinning), then ``AFTER_S`` more; its report.

    It starts once ``subscribers`` readers of ``current_command`` are matched: in the graph of
    :func:`start_process_graph` that is the simulator alone (its recorder does not take the
    topic)."""
    command = [
        sys.executable,
        "-m",
        "tests.reliability.rogue",
        "--current",
        repr(current_a),
        "--rate",
        repr(ROGUE_RATE_HZ),
        "--duration",
        repr(ROGUE_DURATION_S),
        "--name",
        name,
        "--namespace",
        namespace,
        "--subscribers",
        str(subscribers),
    ]
    if copy_stamps:
        command.append("--copy-stamps")
    rogue = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=REPO, text=True)
    try:
        while rogue.poll() is None:
            probe.executor.spin_once(timeout_sec=0.01)
        output = rogue.stdout.read()
    finally:
        if rogue.poll() is None:
            rogue.kill()
            rogue.wait(5)
    assert rogue.returncode == 0, output
    probe.spin_for(AFTER_S)
    return json.loads(output.strip().splitlines()[-1])


def excursion(bag: Path, namespace: str = "/ballscrew") -> Dict[str, float]:
    """The largest distance of the true position from its first sample [m], over the whole
    run: the controller holds the position it first measured and nothing else moves the
    table, so any motion is the rogue's (no clocks to align with the rogue's report)."""
    from tests.reliability.graph import bag_messages

    positions = [m.position_m for _, m in bag_messages(bag, f"{namespace}/true_state")]
    assert positions, "no true_state in the bag"
    x0 = positions[0]
    return {
        "x0_m": x0,
        "excursion_m": max(abs(x - x0) for x in positions),
        "samples": len(positions),
        "final_m": positions[-1],
    }


def main(argv: Optional[List[str]] = None) -> int:
    """Measure the excursion of one mode by hand (prints one JSON line)."""
    import argparse
    import tempfile

    import rclpy

    from tests.ros_harness import NodeProcesses

    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("realtime", "lockstep"))
    parser.add_argument("--copy-stamps", action="store_true")
    args = parser.parse_args(argv)
    context = rclpy.Context()
    rclpy.init(context=context)
    with tempfile.TemporaryDirectory() as tmp:
        procs = NodeProcesses(Path(tmp))
        probe = DiagnosticsProbe.create(context)
        bag = Path(tmp) / "bag"
        try:
            start_process_graph(procs, args.mode, bag)
            wait_loop_running(probe, procs)
            probe.spin_for(1.0)
            start = time.monotonic()
            report = run_rogue(probe, copy_stamps=args.copy_stamps)
            errors = [
                v["message"] for v in probe.values("/ballscrew/ballscrew_sim", start) if v["level"] >= 2
            ]
        finally:
            probe.close()
            procs.stop_all()
            rclpy.shutdown(context=context)
        moved = excursion(bag)
        print(
            json.dumps(
                {
                    "mode": args.mode,
                    "copy_stamps": args.copy_stamps,
                    **moved,
                    "published": report["published"],
                    "sim_errors": errors[:3],
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
