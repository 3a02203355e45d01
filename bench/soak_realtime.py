"""Real-time soak of the closed loop: simulator + controller + reference node at 1 kHz.

Usage::

    .venv/bin/python bench/soak_realtime.py --minutes 10 [--realtime-priority 50]
        [--domain-id 77] [--json out.json]

Starts the three nodes as processes (own DDS domain, loopback only), lets them run, and
reports per process the RSS growth after the warm-up, the simulator's missed periods and
late commands, and the loop latency seen by a monitor node: the time from the receipt of
measurement k to the receipt of the controller row answering it [s]. Processes are
stopped by pid at the end, also on Ctrl-C. Not imported by ``bench/__main__.py``.

The paper's weights cross over too fast for 1 ms (``hls design`` refuses them); the soak
uses ``q_sqrt = [1000, 12.5]`` at ``sample_time = 1e-3`` (crossover about 560 rad/s, below
0.2 x Nyquist = 628 rad/s) and 11 plant sub-steps (h = 91 us <= M/Fv = 98 us).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

import yaml

PERIOD_S = 1.0e-3
SUBSTEPS = 11
Q_SQRT = [1000.0, 12.5]
WARMUP_S = 20.0
BIN = Path(sys.executable).parent


def _params_file(directory: Path, node: str, tree: dict) -> Path:
    path = directory / f"{node}.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": tree}}))
    return path


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def _start(directory: Path, executable: str, params: Path, env: dict) -> subprocess.Popen:
    log = open(directory / f"{executable}.log", "wb")
    return subprocess.Popen(
        [str(BIN / executable), "--ros-args", "--params-file", str(params)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


class Monitor:
    """Measurement-to-row latency and the latest diagnostics of each node."""

    def __init__(self, context) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from hls_interfaces.msg import ControllerState

        from hls_common.qos import DATA_QOS

        self.node = rclpy.create_node("soak_monitor", context=context)
        self.sent: Dict[int, float] = {}
        self.latencies: List[float] = []
        self.status: Dict[str, Dict[str, str]] = {}
        self.levels: Dict[str, int] = {}
        self.errors: List[str] = []
        self.node.create_subscription(JointState, "/ballscrew/joint_states", self._on_measurement, DATA_QOS)
        self.node.create_subscription(ControllerState, "/ballscrew/controller_state", self._on_row, DATA_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)

    def _on_measurement(self, msg) -> None:
        step = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / PERIOD_S)
        self.sent[step] = time.monotonic()

    def _on_row(self, msg) -> None:
        step = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / PERIOD_S)
        sent = self.sent.pop(step, None)
        if sent is not None:
            self.latencies.append(time.monotonic() - sent)
        if len(self.sent) > 10000:  # rows never seen for these: forget them
            for key in sorted(self.sent)[:5000]:
                del self.sent[key]

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            name = status.name.split(":")[0]
            self.status[name] = {kv.key: kv.value for kv in status.values}
            level = (
                int.from_bytes(status.level, "little")
                if isinstance(status.level, bytes)
                else int(status.level)
            )
            self.levels[name] = level
            if level >= 2:
                self.errors.append(f"{name}: {status.message}")


def _percentile(values: List[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="soak length [min] (default 10)")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", 77)))
    parser.add_argument("--json", type=Path, help="write the summary here")
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        metavar="N",
        help="realtime_priority of the simulator and the controller (SCHED_FIFO "
        "1..99; default 0: normal scheduling)",
    )
    args = parser.parse_args(argv)
    if args.minutes <= 0:
        parser.error("--minutes must be > 0")

    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(args.domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "PYTHONUNBUFFERED": "1",
    }
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    from hls_design import design_from_params

    directory = Path(tempfile.mkdtemp(prefix="hls_soak_"))
    result = design_from_params({"sample_time": PERIOD_S, "q_sqrt": Q_SQRT})
    design_file = directory / "design.json"
    design_file.write_text(result.to_json())
    params = {
        "sim_node": _params_file(
            directory,
            "ballscrew_sim",
            {
                "mode": "realtime",
                "control_period_s": PERIOD_S,
                "substeps": SUBSTEPS,
                "start_paused": False,
                "diagnostics_period_s": 1.0,
                "realtime_priority": args.realtime_priority,
            },
        ),
        "controller_node": _params_file(
            directory,
            "hls_controller",
            {
                "gains_source": "design_json",
                "design_json_path": str(design_file),
                "watchdog_timeout_s": 0.05,
                "diagnostics_period_s": 1.0,
                "control_period_s": PERIOD_S,
                "realtime_priority": args.realtime_priority,
            },
        ),
        "reference_node": _params_file(
            directory,
            "reference_node",
            {"profile": "sine", "amplitude_m": 1.0e-3, "frequency_rad_s": 6.0, "publish_period_s": 0.01},
        ),
    }
    print(
        f"soak: {args.minutes:g} min at {1 / PERIOD_S:g} Hz, domain {args.domain_id}, "
        f"realtime_priority {args.realtime_priority}, "
        f"crossover {result.continuous_margins.crossover_rad_s:.0f} rad/s, logs in {directory}",
        flush=True,
    )

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    monitor = Monitor(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor.node)
    procs = {}
    summary: Dict[str, object] = {}
    try:
        for name in ("controller_node", "reference_node", "sim_node"):
            procs[name] = _start(directory, name, params[name], env)
        started = time.monotonic()
        end = started + WARMUP_S + args.minutes * 60.0
        rss_start: Dict[str, int] = {}
        baseline: Dict[str, str] = {}
        next_print = started + 60.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if not rss_start and now - started >= WARMUP_S:
                rss_start = {n: _rss_kib(p.pid) for n, p in procs.items()}
                baseline = dict(monitor.status.get("ballscrew_sim", {}))
                monitor.latencies.clear()
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                raise RuntimeError(f"process(es) ended during the soak: {dead}")
            if now >= next_print:
                sim = monitor.status.get("ballscrew_sim", {})
                print(
                    f"  {(now - started) / 60:.1f} min: step {sim.get('step_count')}, missed "
                    f"{sim.get('missed_deadlines')}, late {sim.get('late_commands')}, max "
                    f"latency so far {max(monitor.latencies, default=math.nan) * 1e3:.2f} ms",
                    flush=True,
                )
                next_print += 60.0
        rss_end = {n: _rss_kib(p.pid) for n, p in procs.items()}
        sim = monitor.status.get("ballscrew_sim", {})
        steps = int(sim.get("step_count", 0)) - int(baseline.get("step_count", 0))
        missed = int(sim.get("missed_deadlines", 0)) - int(baseline.get("missed_deadlines", 0))
        late = int(sim.get("late_commands", 0)) - int(baseline.get("late_commands", 0))
        latencies = monitor.latencies
        summary = {
            "minutes": args.minutes,
            "period_s": PERIOD_S,
            "steps": steps,
            "expected_steps": int(args.minutes * 60 / PERIOD_S),
            "missed_periods": missed,
            "late_commands": late,
            "missed_fraction": missed / steps if steps else math.nan,
            "latency_samples": len(latencies),
            "latency_median_s": _percentile(latencies, 0.5),
            "latency_p999_s": _percentile(latencies, 0.999),
            "latency_max_s": max(latencies, default=math.nan),
            "rss_start_kib": rss_start,
            "rss_end_kib": rss_end,
            "rss_growth_kib": {n: rss_end[n] - rss_start.get(n, rss_end[n]) for n in rss_end},
            "controller": {
                k: monitor.status.get("hls_controller", {}).get(k)
                for k in (
                    "updates",
                    "measurement_faults",
                    "saturated_updates",
                    "compute_time_max_s",
                    "watchdog",
                )
            },
            "error_diagnostics": sorted(set(monitor.errors))[:10],
            "error_diagnostic_count": len(monitor.errors),
        }
    finally:
        for proc in reversed(list(procs.values())):
            _stop(proc)
        executor.shutdown()
        monitor.node.destroy_node()
        rclpy.try_shutdown(context=context)
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
