"""Benchmark 2: the graph in real time at 1 kHz, as separate processes.

Design re-tuned for T = 1 ms (``q_sqrt = [1000, 12.5]``, a quarter of the default: the
crossover falls from 2194 to about 563 rad/s, below 0.2·π/T = 628 rad/s, and
``design_from_params`` accepts it); simulator ``mode: realtime``, ``control_period_s: 1e-3``,
``substeps: 11`` (≥ T·Fv/M = 10.2); every node on wall time. The benchmark process holds a
probe node that subscribes to ``/ballscrew/joint_states`` and ``/ballscrew/current_command``
and uses the DDS sample timestamps, not its own callback times:

* reaction latency: receipt of each command (``received_timestamp`` at the probe, the same
  DDS delivery as the simulator's) minus the ``source_timestamp`` of the latest measurement
  published before it;
* period jitter: intervals between measurement ``source_timestamp`` values minus 1 ms;
* missed periods: the simulator's own counters (``missed_deadlines``: a tick without a
  command, ``late_commands``) from its ``/diagnostics``, and intervals > 1.5 ms;
* CPU use and resident memory of each node process from ``/proc``, sampled every second;
  the RSS slope is a least-squares fit after the first 20 % of the run.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

from . import Figure, ProcessSampler, percentile, print_figure

__all__ = ["run", "REALTIME_OVERRIDES"]

COMMAND = "python -m bench realtime"
PERIOD_S = 1.0e-3
Q_SQRT_1KHZ = [1000.0, 12.5]
#: ``realtime_priority`` of the simulator and the controller in the SCHED_FIFO variant (the
#: controller manager of ros2_control uses 50 for its loop too).
FIFO_PRIORITY = 50

#: Overrides of the case2/step graph for real time at 1 kHz.
REALTIME_OVERRIDES: Dict[str, Dict[str, object]] = {
    "design_node": {"use_sim_time": False, "sample_time": PERIOD_S, "q_sqrt": Q_SQRT_1KHZ},
    "ballscrew_sim": {"mode": "realtime", "control_period_s": PERIOD_S, "substeps": 11},
    "hls_controller": {"use_sim_time": False, "control_period_s": PERIOD_S},
    "reference_node": {"use_sim_time": False},
    "recorder": {"use_sim_time": False},
}


class _Probe:
    """Collects sample timestamps of measurements and commands, and the sim's diagnostics."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from hls_interfaces.msg import CurrentCommand
        from sensor_msgs.msg import JointState

        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        # Raw (no deserialisation) and deep: the probe shares the cores with the graph and
        # must not lose samples when it is scheduled late; the timestamps are the DDS
        # ones, so a late callback does not change them.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000, reliability=ReliabilityPolicy.RELIABLE)
        self.measurement_source_ns: List[int] = []
        self.command_received_ns: List[int] = []
        self.sim_values: Dict[str, str] = {}
        node.create_subscription(JointState, "/ballscrew/joint_states", self._on_measurement, qos, raw=True)
        node.create_subscription(
            CurrentCommand, "/ballscrew/current_command", self._on_command, qos, raw=True
        )
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)

    def _on_measurement(self, _msg, info) -> None:
        self.measurement_source_ns.append(info["source_timestamp"])

    def _on_command(self, _msg, info) -> None:
        self.command_received_ns.append(info["received_timestamp"])

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if "ballscrew_sim" in status.name:
                self.sim_values = {kv.key: kv.value for kv in status.values}


def _latencies_us(measured_ns: List[int], commands_ns: List[int]) -> List[float]:
    """Command k minus measurement k when every measurement got one command (reliable
    delivery, one update per measurement); else each command minus the latest measurement
    published before it (a lower bound: a lagging controller looks faster than it is)."""
    import numpy as np

    measured = np.asarray(measured_ns, dtype=np.int64)
    commands = np.asarray(commands_ns, dtype=np.int64)
    if measured.size:
        # After the simulator's last measurement the controller's watchdog commands 0 A
        # (50 ms later): that command answers no measurement and is not a reaction.
        commands = commands[commands <= measured.max() + int(10 * PERIOD_S * 1e9)]
    if measured.size == commands.size:
        return ((commands - measured) / 1e3).tolist()
    measured = np.sort(measured)
    index = np.searchsorted(measured, commands, side="right") - 1
    valid = index >= 0
    return ((commands[valid] - measured[index[valid]]) / 1e3).tolist()


def _one_run(
    work: Path, duration_s: float, recorder: bool, out_dir: Optional[Path], priority: int = 0
) -> List[Figure]:
    import numpy as np
    import rclpy

    from hls_bringup.graph import Scenario, graph_description
    from hls_bringup.supervisor import GraphSupervisor

    from . import Processes
    from .graphrun import graph_without, start_graph, stop_graph, wait_graph_ready

    graph = graph_description("case2", "step", bag_path=work / "bag" if recorder else None)
    # What this run needs, like hls run's own run parameters: they win over everything.
    for name, params in REALTIME_OVERRIDES.items():
        if any(spec.name == name for spec in graph.nodes):
            graph.node(name).run_parameters.update(params)
    graph.node("ballscrew_sim").run_parameters["stop_time_s"] = duration_s
    graph = Scenario(graph.case, graph.scenario, duration_s, graph.nodes)
    for name in ("ballscrew_sim", "hls_controller"):
        graph.node(name).run_parameters["realtime_priority"] = priority
    if recorder:  # below the loop, above everything else
        graph.node("recorder").run_parameters["realtime_priority"] = max(0, priority - 10)
    if not recorder:
        graph = graph_without(graph, ["recorder"])
    label = ("+ recorder" if recorder else "no recorder") + (f", FIFO {priority}" if priority else "")
    tag = ("rec" if recorder else "norec") + (f"_fifo{priority}" if priority else "")
    env = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS", "HLS_EXECUTOR": "events"}
    procs = Processes(work / "logs")
    rclpy.init()
    sampler = None
    try:
        start_graph(graph, procs, work / "params", env)
        supervisor = GraphSupervisor(recorder=recorder)
        probe = _Probe(supervisor)
        wait_graph_ready(supervisor, procs, 60.0)
        import os

        sampler = ProcessSampler({**{n: p.pid for n, p in procs.procs.items()}, "bench probe": os.getpid()})
        next_sample = time.monotonic()
        supervisor.resume()
        t_go = time.monotonic()

        def alive() -> None:
            nonlocal next_sample
            procs.check_alive()
            if time.monotonic() >= next_sample:
                sampler.sample()
                next_sample += 1.0

        # The probe shares the two cores with the graph: one persistent executor instead of
        # the supervisor's rclpy.spin_once(node), which builds an executor per call. Not the
        # EventsExecutor: it fails on callbacks that take the message info.
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
        executor.add_node(supervisor)
        deadline = t_go + duration_s + 30.0
        while probe.sim_values.get("finished") != "true":
            executor.spin_once(timeout_sec=0.1)
            alive()
            if time.monotonic() > deadline:
                raise RuntimeError(f"the real-time run did not finish in {duration_s + 30:.0f} s")
        sampler.sample()
        wall_s = time.monotonic() - t_go
        end = time.monotonic() + 0.3  # the last diagnostics and commands
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        supervisor.destroy_node()
    finally:
        stop_graph(procs)
        rclpy.shutdown()

    latencies = _latencies_us(probe.measurement_source_ns, probe.command_received_ns)
    measured = np.asarray(probe.measurement_source_ns, dtype=np.int64)
    commands = np.sort(np.asarray(probe.command_received_ns, dtype=np.int64))
    # Period k is answered when a command arrives before measurement k+1 is published.
    answered = np.searchsorted(commands, measured[1:]) > np.searchsorted(commands, measured[:-1])
    after_warmup = (measured[:-1] - measured[0]) >= 1e9
    steady = _latencies_us(
        measured[measured - measured[0] >= 1e9].tolist(), commands[commands - measured[0] >= 1e9].tolist()
    )
    periods_us = np.diff(np.asarray(probe.measurement_source_ns, dtype=np.int64)) / 1e3
    jitter = np.abs(periods_us - PERIOD_S * 1e6)
    values = probe.sim_values
    missed = int(values.get("missed_deadlines", -1))
    late = int(values.get("late_commands", -1))
    overruns = int(np.sum(periods_us > 1.5 * PERIOD_S * 1e6))
    figures = [
        Figure(
            "realtime",
            f"[{label}] measurements published",
            len(probe.measurement_source_ns),
            "",
            extra={
                "commands": len(probe.command_received_ns),
                "wall_s": wall_s,
                "sim_steps": values.get("step_count"),
            },
        ),
        Figure(
            "realtime", f"[{label}] reaction latency p50", percentile(latencies, 50), "us", command=COMMAND
        ),
        Figure(
            "realtime",
            f"[{label}] reaction latency p99",
            percentile(latencies, 99),
            "us",
            target="<= 500",
            met=percentile(latencies, 99) <= 500,
            command=COMMAND,
        ),
        Figure(
            "realtime", f"[{label}] reaction latency max", max(latencies) if latencies else math.nan, "us"
        ),
        Figure("realtime", f"[{label}] period jitter |T_k - 1 ms| p99", percentile(jitter, 99), "us"),
        Figure(
            "realtime",
            f"[{label}] period jitter max",
            float(jitter.max()) if jitter.size else math.nan,
            "us",
            extra={"std_us": float(np.std(periods_us)) if periods_us.size else math.nan},
        ),
        Figure(
            "realtime",
            f"[{label}] missed periods (sim missed_deadlines)",
            missed,
            "",
            target="== 0",
            met=missed == 0,
            extra={
                "late_commands": late,
                "timeouts": values.get("timeouts"),
                "intervals_over_1.5ms": overruns,
            },
        ),
        Figure("realtime", f"[{label}] late commands (sim late_commands)", late, ""),
        Figure("realtime", f"[{label}] unanswered periods (probe), all", int(np.sum(~answered)), ""),
        Figure(
            "realtime",
            f"[{label}] unanswered periods (probe), after the first 1 s",
            int(np.sum(~answered & after_warmup)),
            "",
            target="== 0",
            met=int(np.sum(~answered & after_warmup)) == 0,
        ),
        Figure(
            "realtime",
            f"[{label}] reaction latency p99 after the first 1 s",
            percentile(steady, 99),
            "us",
            target="<= 500",
            met=percentile(steady, 99) <= 500,
        ),
        Figure("realtime", f"[{label}] periods longer than 1.5 ms", overruns, ""),
    ]
    for name in sampler.samples:
        figures.append(Figure("realtime", f"[{label}] CPU {name}", sampler.cpu_percent(name), "%"))
        rss = sampler.samples[name][-1][2] / 1024 if sampler.samples[name] else math.nan
        slope = sampler.rss_slope_kib_per_min(name, skip_s=0.2 * duration_s)
        figures.append(
            Figure("realtime", f"[{label}] RSS {name}", rss, "MiB", extra={"slope_kib_per_min": slope})
        )
        figures.append(Figure("realtime", f"[{label}] RSS slope {name}", slope, "KiB/min"))
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        np.savez(
            Path(out_dir) / f"realtime_{tag}.npz",
            measurement_source_ns=np.asarray(probe.measurement_source_ns),
            command_received_ns=np.asarray(probe.command_received_ns),
        )
        _plot(latencies, periods_us, sampler, Path(out_dir) / f"realtime_{tag}.png", label)
    return figures


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run benchmark 2 (60 s per graph; ``quick``: 10 s, without the recorder only).

    Variants: without and with the recorder under normal scheduling, then with the
    recorder and the simulator and controller at ``realtime_priority`` 50 (SCHED_FIFO), the
    recorder at 40.
    """
    duration_s = 10.0 if quick else 60.0
    variants = [(False, 0)] if quick else [(False, 0), (True, 0), (True, FIFO_PRIORITY)]
    print(f"realtime: 1 kHz, {duration_s:g} s per run, design q_sqrt {Q_SQRT_1KHZ}, 11 sub-steps")
    figures: List[Figure] = []
    work_root = Path(tempfile.mkdtemp(prefix="hls_bench_realtime_"))
    try:
        for recorder, priority in variants:
            for figure in _one_run(
                work_root / f"{'rec' if recorder else 'norec'}{priority}",
                duration_s,
                recorder,
                out_dir,
                priority,
            ):
                print_figure(figure)
                figures.append(figure)
    finally:
        shutil.rmtree(work_root, ignore_errors=True)
    return figures


def _plot(latencies: List[float], periods_us, sampler: ProcessSampler, path: Path, label: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    ax = axes[0]
    if latencies:
        ax.hist(
            latencies, bins=np.logspace(np.log10(max(min(latencies), 1.0)), np.log10(max(latencies) + 1), 60)
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axvline(percentile(latencies, 99), color="r", label="p99")
        ax.axvline(500, color="k", linestyle="--", label="target 500 us")
        ax.legend()
    ax.set_xlabel("measurement published -> command received [us]")
    ax.set_title(f"reaction latency ({label})")
    ax = axes[1]
    ax.plot(np.arange(len(periods_us)) * 1e-3, periods_us, ",")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("measurement interval [us]")
    ax.set_title("control period (1000 us nominal)")
    ax = axes[2]
    for name, rows in sampler.samples.items():
        if rows:
            t0 = rows[0][0]
            ax.plot([r[0] - t0 for r in rows], [r[2] / 1024 for r in rows], label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("RSS [MiB]")
    ax.set_title("resident memory")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"  wrote {path}")
