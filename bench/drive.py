"""Benchmark: the paper's 10 kHz loop in real time, in one process with its drive.

The controller node with ``drive.plugin: simulated`` (:mod:`hls_controller.drive_loop`) runs
read -> update -> write of ballscrew_sim's plant every 100 us in a SCHED_FIFO thread, as
ros2_control's controller manager runs hardware and controllers; the design node (Case 2,
the paper's weights, 10 kHz) is composed in the same process on the same EventsExecutor.
A reference step of 0.1 mm comes over ``reference`` 0.5 s after the loop starts. Variants,
each ``duration_s`` (60 s; ``--quick`` 10 s):

* **floor**: the same loop (:class:`~hls_controller.realtime_loop.RealtimeLoop`, the same
  drive, runtime and gains) in a process without ROS: what this machine allows, with the
  periods compiled off the interpreter (``drive.compiled``, the node's default) and in
  Python;
* **graph, no recorder**: the composed graph; ``loop_samples`` goes to this benchmark's
  probe in its own process (raw CDR, decoded afterwards);
* **graph + recorder**: the same with the recorder (another process, below the loop's
  priority) writing the bag; the bag's periods are checked against the probe's;
* **graph, Python periods**: the graph without recorder with ``drive.compiled: false``,
  the form before the compiled period (each period needs the interpreter, which the
  executor thread holds for about 0.5 ms per ``loop_samples`` publish).

Figures, from the periods' own timing (``hls_interfaces/LoopSamples``; due time t_k):
missed periods (skipped or answered after t_k+1, of all due), reaction latency
``t_written - t_k`` p50/p99/max, period jitter ``|(t_read,k - t_read,k-1) - Ts|`` p99/max,
and CPU of each process. Targets (issue 15): <= 0.1 % missed, p99 <= 50 us.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from . import Figure, ProcessSampler, percentile, print_figure

__all__ = ["run", "loop_figures"]

COMMAND = "python -m bench drive"
FIFO_PRIORITY = 50
RECORDER_PRIORITY = 40
#: Step of the reference, from the table's start at 50 mm [m].
STEP_M = 1.0e-4
#: The loop's first second is its start-up (gains in, reference step, discovery): reported
#: with the rest, and once more without it.
SETTLE_S = 1.0
MISSED_TARGET = 0.1  # % of periods
LATENCY_TARGET_US = 50.0


# --- the child processes -------------------------------------------------------------------
def _setting_value(text: str):
    """A ``--set`` value: an int, a float (also ``3e-5``, which YAML 1.1 reads as a string),
    else YAML (``true``, ``simulated``, ``[1, 2]``)."""
    import yaml

    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return yaml.safe_load(text)


def _floor(duration_s: float, priority: int, compiled: bool) -> Dict[str, object]:
    """The loop without ROS: returns its periods' columns as lists."""
    import threading

    from ballscrew_sim.drive import simulated_drive
    from hls_common.realtime import freeze_start_up_heap
    from hls_controller.gains import ControllerGains
    from hls_common.realtime import set_realtime_priority
    from hls_controller.realtime_loop import LoopSamples, RealtimeLoop, RuntimeLock
    from hls_controller.runtime import ControllerRuntime
    from hls_design.design import design_from_params

    design = design_from_params({"weight.preset": "case2"})
    gains = ControllerGains.from_design(design, revision=1)
    drive = simulated_drive(control_period_s=gains.sample_time_s)
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=gains.sample_time_s)
    runtime.set_gains(gains)
    n = int(round(duration_s / gains.sample_time_s))
    samples = LoopSamples(n + 1)
    loop = RealtimeLoop(drive, runtime, samples, RuntimeLock(), compiled=compiled)
    stop = threading.Event()
    first = int(round(0.5 / gains.sample_time_s))

    def body() -> None:
        set_realtime_priority(priority, calling_thread_only=True)
        loop.run(stop, max_periods=first)
        runtime.set_reference(runtime.reference_m + STEP_M)  # from the first measured position
        loop.run(stop, max_periods=n - first, first_period=loop.next_period, start_ns=loop.start_ns)

    freeze_start_up_heap()
    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    columns = samples.take()
    return {
        name: values.tolist()
        for name, values in columns.items()
        if name in ("period", "read_latency_ns", "reaction_latency_ns", "true_position_m")
    }


def _graph(
    duration_s: float, priority: int, ready_file: Path, subscribers: int, settings: Sequence[str] = ()
) -> int:
    """The composed graph: design node + controller with the simulated drive, one executor."""
    import rclpy
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    from hls_common.executors import make_executor, stop_node
    from hls_common.qos import DATA_QOS
    from hls_common.realtime import freeze_start_up_heap
    from hls_common.signals import ShutdownSignals
    from hls_controller.controller_node import ControllerNode
    from hls_design.design_node import DesignNode

    rclpy.init()
    signals = ShutdownSignals()
    design = DesignNode(parameter_overrides=[Parameter("weight.preset", value="case2")])
    controller = ControllerNode(
        parameter_overrides=[
            Parameter("drive.plugin", value="simulated"),
            Parameter("autostart", value=False),
            Parameter("realtime_priority", value=priority),
            *(
                Parameter(name, value=_setting_value(value))
                for name, value in (setting.split("=", 1) for setting in settings)
            ),
        ]
    )
    reference = controller.create_publisher(Float64, "reference", DATA_QOS)
    executor = make_executor("events")
    for node in (design, controller):
        executor.add_node(node)
    freeze_start_up_heap()
    started = None
    stepped = False
    controller.trigger_configure()
    try:
        while not signals.received:
            executor.spin_once(timeout_sec=0.05)
            # Activate (the go) once the gains are in and every reader of loop_samples is
            # matched, as hls run activates a wired graph: a reader matched later misses periods.
            if (
                not controller.active
                and controller.runtime.has_gains
                and controller._loop_samples_pub.get_subscription_count() >= subscribers
            ):
                controller.trigger_activate()
            if started is None and controller.active:
                started = time.monotonic()
                ready_file.write_text("active")
            if started is not None and not stepped and time.monotonic() - started > 0.5:
                start_m = controller.runtime.reference_m or 0.05
                reference.publish(Float64(data=start_m + STEP_M))
                stepped = True
            if started is not None and time.monotonic() - started > duration_s:
                break
    finally:
        if controller.active:
            controller.trigger_deactivate()  # stops the loop, publishes its last periods
        for _ in range(10):  # while the publisher lives, so that its readers get them
            executor.spin_once(timeout_sec=0.02)
        for node in (controller, design):
            stop_node(node, executor)  # timers first: none runs for a destroyed node
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


# --- the figures -------------------------------------------------------------------------
def _missed(period, reaction_us, period_s: float) -> tuple:
    """``(due, skipped, late)`` periods between the first and the last one run: skipped are
    the indices missing in ``period``, late those answered after the next was due."""
    due = int(period[-1] - period[0] + 1)
    return due, due - period.size, int((reaction_us > period_s * 1e6).sum())


def loop_figures(
    label: str,
    columns: Dict[str, object],
    period_s: float,
    extra: Optional[Dict[str, object]] = None,
    floor: Optional[Dict[str, float]] = None,
) -> List[Figure]:
    """Figures of one variant from its periods' columns (``period``, ``read_latency_ns``,
    ``reaction_latency_ns``). ``floor``: the floor's p99 [us] and missed [%], as baselines."""
    import numpy as np

    period = np.asarray(columns["period"], dtype=np.int64)
    reaction_us = np.asarray(columns["reaction_latency_ns"], dtype=float) / 1e3
    read_us = np.asarray(columns["read_latency_ns"], dtype=float) / 1e3
    figures: List[Figure] = []
    if period.size < 2:
        return [Figure("drive", f"[{label}] periods run", float(period.size), "", command=COMMAND)]
    settle = period >= period[0] + int(round(SETTLE_S / period_s))
    for tag, sel in (("", np.ones_like(settle)), (f" after the first {SETTLE_S:g} s", settle)):
        k = period[sel]
        due, skipped, late = _missed(k, reaction_us[sel], period_s)
        missed_pct = 100.0 * (skipped + late) / due
        consecutive = np.diff(k) == 1
        jitter = np.abs(np.diff(read_us[sel]))[consecutive]
        p99 = percentile(reaction_us[sel], 99)
        common = {"periods_due": due, "skipped": skipped, "late": late, **(extra or {})}
        figures += [
            Figure(
                "drive",
                f"[{label}] missed periods{tag}",
                missed_pct,
                "%",
                target=f"<= {MISSED_TARGET:g}",
                met=missed_pct <= MISSED_TARGET,
                baseline="floor" if floor else "",
                ratio=missed_pct / floor["missed_pct"] if floor and floor["missed_pct"] else math.nan,
                command=COMMAND,
                extra=common,
            ),
            Figure(
                "drive",
                f"[{label}] reaction latency p50{tag}",
                percentile(reaction_us[sel], 50),
                "us",
                command=COMMAND,
            ),
            Figure(
                "drive",
                f"[{label}] reaction latency p99{tag}",
                p99,
                "us",
                target=f"<= {LATENCY_TARGET_US:g}",
                met=p99 <= LATENCY_TARGET_US,
                baseline="floor p99" if floor else "",
                ratio=p99 / floor["p99_us"] if floor else math.nan,
                command=COMMAND,
            ),
            Figure(
                "drive",
                f"[{label}] reaction latency max{tag}",
                float(reaction_us[sel].max()),
                "us",
                command=COMMAND,
            ),
            Figure(
                "drive", f"[{label}] period jitter p99{tag}", percentile(jitter, 99), "us", command=COMMAND
            ),
            Figure(
                "drive",
                f"[{label}] period jitter max{tag}",
                float(jitter.max()) if jitter.size else math.nan,
                "us",
                command=COMMAND,
            ),
        ]
    return figures


def _summary(columns: Dict[str, object], period_s: float) -> Dict[str, float]:
    import numpy as np

    period = np.asarray(columns["period"], dtype=np.int64)
    reaction = np.asarray(columns["reaction_latency_ns"], dtype=float) / 1e3
    due, skipped, late = _missed(period, reaction, period_s)
    return {"missed_pct": 100.0 * (skipped + late) / due, "p99_us": percentile(reaction, 99)}


def _decode(raw_messages: List[bytes]) -> Dict[str, object]:
    import numpy as np
    from rclpy.serialization import deserialize_message

    from hls_interfaces.msg import LoopSamples

    messages = [deserialize_message(raw, LoopSamples) for raw in raw_messages]
    out = {}
    for name, dtype in (
        ("period", np.uint64),
        ("read_latency_ns", np.uint32),
        ("reaction_latency_ns", np.uint32),
        ("true_position_m", np.float64),
    ):
        out[name] = (
            np.concatenate([np.frombuffer(getattr(m, name), dtype) for m in messages])
            if messages
            else np.zeros(0, dtype)
        )
    out["missed_reported"] = int(messages[-1].missed_periods) if messages else -1
    return out


def _graph_run(work: Path, duration_s: float, recorder: bool, settings: Sequence[str] = ()) -> tuple:
    """One graph variant: (columns, extra figures' values)."""
    import numpy as np
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from hls_bringup.ros2run import resolve_executable
    from hls_interfaces.msg import LoopSamples

    from . import Processes, python_command

    work.mkdir(parents=True, exist_ok=True)
    ready = work / "ready"
    rclpy.init()
    node = rclpy.create_node("drive_bench_probe")
    raw: List[bytes] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(LoopSamples, "/ballscrew/loop_samples", raw.append, qos, raw=True)
    extra: Dict[str, object] = {}
    try:
        with Processes(work / "logs") as procs:
            if recorder:
                procs.start(
                    "recorder",
                    [
                        str(resolve_executable("hls_tools", "recorder")),
                        "--ros-args",
                        "-p",
                        f"bag_path:={work / 'bag'}",
                        "-p",
                        f"realtime_priority:={RECORDER_PRIORITY}",
                        "-p",
                        "topics.include_regex:=/ballscrew/.*",
                    ],
                )
                time.sleep(1.0)
            graph = procs.start(
                "graph",
                python_command(
                    "bench.drive",
                    "graph",
                    "--duration",
                    str(duration_s),
                    "--ready",
                    str(ready),
                    "--subscribers",
                    str(2 if recorder else 1),
                    *(arg for setting in settings for arg in ("--set", setting)),
                ),
            )
            pids = {"graph": graph.pid}
            if recorder:
                pids["recorder"] = procs.procs["recorder"].pid
            sampler = ProcessSampler(pids)
            deadline = time.monotonic() + 60.0
            while not ready.exists():
                procs.check_alive()
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the graph did not activate in 60 s:\n{procs.tail('graph')}")
                rclpy.spin_once(node, timeout_sec=0.1)
            end = time.monotonic() + duration_s + 30.0
            next_sample = 0.0
            while graph.poll() is None and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
                if time.monotonic() >= next_sample:
                    sampler.sample()
                    next_sample = time.monotonic() + 1.0
            if graph.poll() is None:
                raise RuntimeError(f"the graph did not end:\n{procs.tail('graph')}")
            if graph.returncode != 0:
                raise RuntimeError(f"the graph exited {graph.returncode}:\n{procs.tail('graph')}")
            quiet = time.monotonic() + 1.0
            while time.monotonic() < quiet:
                rclpy.spin_once(node, timeout_sec=0.05)
            extra["cpu_graph_pct"] = sampler.cpu_percent("graph")
            if recorder:
                extra["cpu_recorder_pct"] = sampler.cpu_percent("recorder")
                procs.stop(["recorder"])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    columns = _decode(raw)
    extra["missed_reported_by_node"] = columns.pop("missed_reported")
    extra["probe_messages"] = len(raw)
    extra["probe_periods"] = int(columns["period"].size)
    if recorder:
        from hls_tools.bag import read_loop_samples

        in_bag = read_loop_samples(work / "bag")
        extra["bag_messages"] = in_bag.messages
        extra["bag_periods"] = int(in_bag.period.size)
        extra["bag_equals_probe"] = bool(
            np.array_equal(in_bag.period.astype(np.int64), columns["period"].astype(np.int64))
        )
    return columns, extra


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """The floor, the graph without and with the recorder (``duration_s`` each)."""
    duration_s = 10.0 if quick else 60.0
    period_s = 1.0e-4
    print(
        f"drive: 10 kHz in one process, Case 2, SCHED_FIFO {FIFO_PRIORITY}, {duration_s:g} s per variant",
        flush=True,
    )
    figures: List[Figure] = []
    work_root = Path(tempfile.mkdtemp(prefix="hls_bench_drive_"))
    variants = {}
    try:
        floors = {}
        for form, label in (("compiled", "floor (no ROS)"), ("python", "floor, Python periods")):
            out = subprocess.run(
                [sys.executable, "-m", "bench.drive", "floor", "--duration", str(duration_s), "--form", form],
                capture_output=True,
                text=True,
                check=True,
            )
            variants[label] = (json.loads(out.stdout.splitlines()[-1]), {})
            floors[form] = _summary(variants[label][0], period_s)
        baselines = {"floor (no ROS)": None, "floor, Python periods": None}
        for label, recorder, settings, form in (
            ("graph, no recorder", False, (), "compiled"),
            ("graph + recorder", True, (), "compiled"),
            ("graph, Python periods", False, ("drive.compiled=false",), "python"),
        ):
            print(f"  {label} ...", flush=True)
            variants[label] = _graph_run(
                work_root / label.replace(" ", "_").replace(",", ""), duration_s, recorder, settings
            )
            baselines[label] = floors[form]
        for label, (columns, extra) in variants.items():
            for figure in loop_figures(label, columns, period_s, extra, baselines[label]):
                print_figure(figure)
                figures.append(figure)
            for key, value in extra.items():
                figure = Figure(
                    "drive",
                    f"[{label}] {key}",
                    float(value),
                    "%" if key.startswith("cpu") else "",
                    command=COMMAND,
                )
                print_figure(figure)
                figures.append(figure)
        if out_dir is not None:
            import numpy as np

            columns = {k: v[0] for k, v in variants.items()}
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            np.savez_compressed(
                Path(out_dir) / "drive_10khz.npz",
                **{
                    f"{label}:{name}": np.asarray(values)
                    for label, c in columns.items()
                    for name, values in c.items()
                },
            )
            _plot(columns, period_s, Path(out_dir) / "drive_10khz.png")
    finally:
        shutil.rmtree(work_root, ignore_errors=True)
    return figures


def _plot(variants: Dict[str, Dict[str, object]], period_s: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
    for label, columns in variants.items():
        reaction = np.asarray(columns["reaction_latency_ns"], dtype=float) / 1e3
        period = np.asarray(columns["period"], dtype=np.int64)
        if reaction.size == 0:
            continue
        bins = np.logspace(0, np.log10(max(reaction.max(), 200.0)), 80)
        axes[0].hist(
            reaction, bins=bins, histtype="step", label=f"{label} (p99 {percentile(reaction, 99):.0f} us)"
        )
        t = (period - period[0]) * period_s
        second = t.astype(int)
        due = np.bincount(second)
        run_per_s = np.bincount(second, minlength=due.size)
        late = np.bincount(second, weights=reaction > period_s * 1e6, minlength=due.size)
        expected = 1.0 / period_s
        missed = (expected - run_per_s + late)[:-1]  # the last second is partial
        axes[1].plot(np.arange(missed.size), np.maximum(missed, 0) / expected * 100, label=label)
        position = np.asarray(columns.get("true_position_m", []), dtype=float)
        if position.size == period.size and position.size:
            step = (t > 0.4) & (t < 0.6 + 0.1)
            axes[2].plot(t[step], (position[step] - position[step][0]) * 1e6, label=label)
    axes[0].axvline(LATENCY_TARGET_US, color="k", linestyle="--", label="target p99 50 us")
    axes[0].axvline(period_s * 1e6, color="r", linestyle=":", label="period 100 us")
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("reaction latency: due time -> command written [us]")
    axes[0].set_ylabel("periods")
    axes[0].legend(fontsize=7)
    axes[1].axhline(MISSED_TARGET, color="k", linestyle="--", label="target 0.1 %")
    axes[1].set_xlabel("time since the loop's start [s]")
    axes[1].set_ylabel("missed periods [% of the second]")
    axes[1].set_yscale("symlog", linthresh=0.01)
    axes[1].set_ylim(bottom=0.0)
    axes[1].legend(fontsize=7)
    axes[2].set_xlabel("time since the loop's start [s]")
    axes[2].set_ylabel("true position - position at 0.4 s [um]")
    axes[2].set_title("the 0.1 mm step (graph: sent over reference at about 0.5 s)", fontsize=9)
    axes[2].legend(fontsize=7)
    fig.suptitle("10 kHz loop in one process with the simulated drive (Case 2, SCHED_FIFO 50)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"  wrote {path}", flush=True)


def main(argv: Optional[List[str]] = None) -> int:
    """The child roles: ``floor`` (prints its columns as JSON) and ``graph``."""
    parser = argparse.ArgumentParser(prog="python -m bench.drive")
    parser.add_argument("role", choices=("floor", "graph"))
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("--priority", type=int, default=FIFO_PRIORITY)
    parser.add_argument(
        "--form",
        choices=("compiled", "python"),
        default="compiled",
        help="floor: the periods compiled off the interpreter, or in Python",
    )
    parser.add_argument("--ready", type=Path)
    parser.add_argument(
        "--subscribers",
        type=int,
        default=1,
        help="graph: readers of loop_samples to wait for before activating",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="graph: a controller parameter (YAML value), e.g. drive.wake_ahead_s=3e-5",
    )
    args = parser.parse_args(argv)
    if args.role == "floor":
        print(json.dumps(_floor(args.duration, args.priority, args.form == "compiled")))
        return 0
    return _graph(args.duration, args.priority, args.ready, args.subscribers, args.set)


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(main())
