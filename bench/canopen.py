"""Benchmark: the 1 kHz loop through a CiA 402 drive on CANopen, in real time.

The loop of the controller's drive plugin (:class:`~hls_controller.realtime_loop.RealtimeLoop`
with the ``canopen_cia402`` drive, the 1 kHz design of ``realtime_1khz.yaml``, a 1 mm step
after 0.5 s), without ROS, ``duration_s`` (60 s; ``--quick`` 10 s) in each of two variants:

* **bridge**: the simulated CiA 402 drive (``cia402_drive``) in a process of its own, which
  serves its bus over python-can-remote's WebSocket bridge on 127.0.0.1; this process is the
  master, a client of the bridge (what ``hls run --drive canopen`` runs);
* **floor**: master and simulated drive in this one process on python-can's ``virtual`` bus:
  no sockets and no second process, what the CANopen stack and the drive cost alone.

Both under SCHED_FIFO (the master's threads at 50 and 49, the drive's at 50), with Python's
thread switch interval at 0.1 ms in both processes, heartbeat and SYNC timeouts of 0.5 s and
2 s for each state of the enable (a stall shows as missed periods; a fault still ends the
run, and the figures are of the periods before it, with the fault). Figures: missed
periods (skipped, or written after the next was due, of all due; goal <= 0.1 %), the TPDO
latency (SYNC sent to the last TPDO received) p50/p99 as fractions of the period, the periods
without a TPDO before its deadline, and the bus load (the frames the master sent and received,
worst-case bits, against 1 Mbit/s) beside the computed one.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

from . import Figure, percentile, print_figure

__all__ = ["run"]

COMMAND = "python -m bench canopen"
#: SCHED_FIFO of the loop (the master's other threads one below) and of the drive, as
#: canopen_1khz.yaml runs them.
FIFO_PRIORITY = 50
PERIOD_S = 1.0e-3
STEP_M = 1.0e-3
MISSED_TARGET = 0.1  # %
PORT = 54731  # the bridge's port here (hls run uses 54701)
#: Python's thread switch interval in the master (canopen_1khz.yaml's
#: drive.gil_switch_interval_s): the loop, the CANopen receive thread and the heartbeat's
#: hand the interpreter on several times a period.
SWITCH_INTERVAL_S = 1.0e-4


def _params_file(work: Path, interface: str, channel: str) -> Path:
    from hls_common.params_file import dump_params_file

    # Heartbeat timeouts of 0.5 s: a stall of the shared machine shows as missed periods
    # rather than as a fault that ends the run (the fault tests check the 0.1 s defaults).
    return dump_params_file(
        {
            "/**/canopen_cia402": {
                "eds_path": "package://ballscrew_sim/config/cia402_drive.eds",
                "bus.interface": interface,
                "bus.channel": channel,
                "heartbeat.drive_timeout_s": 0.5,
                "heartbeat.master_timeout_s": 0.5,
                "timeouts.state_s": 2.0,
            }
        },
        work / "canopen.yaml",
    )


def _loop(duration_s: float, params: Path, slave_channel: Optional[str]) -> Dict[str, object]:
    """The loop for ``duration_s``, master here; with ``slave_channel`` the simulated drive
    runs in this process on that virtual bus (the floor). Returns the periods' columns and
    the drive's counters."""
    import canopen
    import can

    from hls_common.realtime import set_realtime_priority
    from hls_canopen.drive import canopen_cia402
    from hls_controller.gains import ControllerGains
    from hls_controller.realtime_loop import LoopSamples, RealtimeLoop, RuntimeLock
    from hls_controller.runtime import ControllerRuntime
    from hls_design.design import design_from_params

    set_realtime_priority(FIFO_PRIORITY - 1)
    sys.setswitchinterval(SWITCH_INTERVAL_S)  # what drive.gil_switch_interval_s sets in the node
    slave = network = None
    if slave_channel is not None:
        from ballscrew_sim.cia402_slave import Cia402Slave
        from ballscrew_sim.plant import PlantParameters

        network = canopen.Network(can.Bus(interface="virtual", channel=slave_channel))
        network.connect()
        slave = Cia402Slave(
            network, 2, PlantParameters(substeps=11), sync_timeout_s=0.5, log=lambda text: None
        )
        slave.start()
    design = design_from_params({"sample_time": PERIOD_S, "q_sqrt": [1000.0, 12.5]})
    gains = ControllerGains.from_design(design, revision=1)
    drive = canopen_cia402(control_period_s=PERIOD_S, params_file=str(params))
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=PERIOD_S)
    runtime.set_gains(gains)
    n = int(round(duration_s / PERIOD_S))
    samples = LoopSamples(n + 10)
    loop = RealtimeLoop(drive, runtime, samples, RuntimeLock())
    stop = threading.Event()
    first = int(round(0.5 / PERIOD_S))
    failure: List[BaseException] = []

    def body() -> None:
        set_realtime_priority(FIFO_PRIORITY, calling_thread_only=True)
        try:
            loop.run(stop, max_periods=first)
            runtime.set_reference(runtime.reference_m + STEP_M)
            loop.run(stop, max_periods=n - first, first_period=loop.next_period, start_ns=loop.start_ns)
        except BaseException as exc:  # noqa: BLE001 - reported with the figures
            failure.append(exc)

    from hls_common.realtime import freeze_start_up_heap

    freeze_start_up_heap()  # what the nodes do: no full collection walks the start-up heap
    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    status = drive.status()
    drive.disable()
    drive.close()
    if slave is not None:
        slave.close()
        network.disconnect()
    columns = samples.take()
    if failure and columns["period"].size < 2:
        raise RuntimeError(f"the loop failed: {failure[0]}")
    return {
        "period": columns["period"].tolist(),
        "reaction_latency_ns": columns["reaction_latency_ns"].tolist(),
        "position_m": columns["position_m"].tolist(),
        "latency_s": drive.latencies_s(),
        "counters": dict(status.counters),
        "state": status.state,
        "fault": str(failure[0]) if failure else "",
    }


def _child(args) -> int:
    result = _loop(args.duration, Path(args.params), args.slave_channel)
    Path(args.result).write_text(json.dumps(result))
    return 0


def _variant(label: str, duration_s: float, work: Path) -> Dict[str, object]:
    """One variant in a child process (its own scheduling and interpreter)."""
    from bench import Processes, python_command
    from hls_bringup.ros2run import resolve_executable

    work.mkdir(parents=True, exist_ok=True)
    result = work / f"{label}.json"
    with Processes(work / "logs") as procs:
        if label == "bridge":
            params = _params_file(work, "remote", f"ws://127.0.0.1:{PORT}/")
            procs.start(
                "cia402_drive",
                [
                    str(resolve_executable("ballscrew_sim", "cia402_drive")),
                    "--ros-args",
                    "-p",
                    f"bus.serve_port:={PORT}",
                    "-p",
                    "bus.channel:=bench_canopen",
                    "-p",
                    f"realtime_priority:={FIFO_PRIORITY}",
                    "-p",
                    "status_period_s:=0.0",
                    "-p",
                    "sync_timeout_s:=0.5",
                ],
            )
            deadline = time.monotonic() + 60.0  # until the drive is on its bus
            while "node 2 on the virtual bus" not in (work / "logs" / "cia402_drive.log").read_text():
                procs.check_alive()
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the drive did not start:\n{procs.tail('cia402_drive')}")
                time.sleep(0.2)
            extra = []
        else:
            params = _params_file(work, "virtual", "bench_floor")
            extra = ["--slave-channel", "bench_floor"]
        master = procs.start(
            "master",
            python_command(
                "bench.canopen",
                "loop",
                "--duration",
                str(duration_s),
                "--params",
                str(params),
                "--result",
                str(result),
                *extra,
            ),
        )
        deadline = time.monotonic() + duration_s + 60.0
        while master.poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"{label}: the loop did not end:\n{procs.tail('master')}")
            time.sleep(0.2)
        if master.returncode != 0:
            raise RuntimeError(f"{label}: exit {master.returncode}:\n{procs.tail('master')}")
    return json.loads(result.read_text())


def _figures(label: str, data: Dict[str, object], floor: Optional[Dict[str, float]]) -> List[Figure]:
    import numpy as np

    period = np.asarray(data["period"], dtype=np.int64)
    reaction_us = np.asarray(data["reaction_latency_ns"], dtype=float) / 1e3
    due = int(period[-1] - period[0] + 1)
    skipped, late = due - period.size, int((reaction_us > PERIOD_S * 1e6).sum())
    missed_pct = 100.0 * (skipped + late) / due
    latency = np.asarray(data["latency_s"], dtype=float)
    p50, p99 = percentile(latency, 50) / PERIOD_S, percentile(latency, 99) / PERIOD_S
    counters = data["counters"]
    tpdo_late_pct = 100.0 * counters.get("tpdo_late", 0.0) / max(counters.get("cycles", 1.0), 1.0)
    position = np.asarray(data["position_m"], dtype=float)
    tail = position[int(0.9 * position.size) :]
    tail = tail[np.isfinite(tail)]
    extra = {
        "periods_due": due,
        "skipped": skipped,
        "late": late,
        "tpdo_late": counters.get("tpdo_late"),
        "tpdo_stale": counters.get("tpdo_stale"),
        "cycles": counters.get("cycles"),
        "state_at_end": data["state"],
        "fault": data.get("fault", ""),
        "seconds_run": due * PERIOD_S,
        "last_10pct_position_spread_m": float(tail.max() - tail.min()) if tail.size else math.nan,
    }

    def ratio(key: str, value: float) -> float:
        return value / floor[key] if floor and floor.get(key) else math.nan

    base = "floor" if floor else ""
    return [
        Figure(
            "canopen",
            f"[{label}] missed periods",
            missed_pct,
            "%",
            target=f"<= {MISSED_TARGET:g}",
            met=missed_pct <= MISSED_TARGET,
            baseline=base,
            ratio=ratio("missed", missed_pct),
            command=COMMAND,
            extra=extra,
        ),
        Figure(
            "canopen",
            f"[{label}] TPDO latency p50 / period",
            p50,
            "",
            baseline=base,
            ratio=ratio("p50", p50),
            command=COMMAND,
            extra={"p50_us": p50 * PERIOD_S * 1e6},
        ),
        Figure(
            "canopen",
            f"[{label}] TPDO latency p99 / period",
            p99,
            "",
            baseline=base,
            ratio=ratio("p99", p99),
            command=COMMAND,
            extra={"p99_us": p99 * PERIOD_S * 1e6},
        ),
        Figure(
            "canopen", f"[{label}] periods without TPDOs by the deadline", tpdo_late_pct, "%", command=COMMAND
        ),
        Figure(
            "canopen",
            f"[{label}] bus load (measured)",
            100.0 * counters.get("bus_load_measured", math.nan),
            "%",
            baseline="computed",
            ratio=counters.get("bus_load_measured", math.nan) / counters.get("bus_load_computed", math.nan),
            command=COMMAND,
            extra={"computed_pct": 100.0 * counters.get("bus_load_computed", math.nan)},
        ),
    ]


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """The floor, then the bridge (``duration_s`` each)."""
    duration_s = 10.0 if quick else 60.0
    figures: List[Figure] = []
    with tempfile.TemporaryDirectory(prefix="bench_canopen_") as tmp:
        work = Path(tmp)
        print(
            f"  floor: master and simulated drive in one process, virtual bus, {duration_s:g} s", flush=True
        )
        floor_data = _variant("floor", duration_s, work / "floor")
        floor_figures = _figures("virtual bus, one process (floor)", floor_data, None)
        floor = {
            "missed": floor_figures[0].value,
            "p50": floor_figures[1].value,
            "p99": floor_figures[2].value,
        }
        print(
            f"  bridge: simulated drive in its own process, python-can-remote on 127.0.0.1, {duration_s:g} s",
            flush=True,
        )
        bridge_data = _variant("bridge", duration_s, work / "bridge")
        figures = _figures("bridge between processes", bridge_data, floor) + floor_figures
    for figure in figures:
        print_figure(figure)
    return figures


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.canopen")
    sub = parser.add_subparsers(dest="command", required=True)
    child = sub.add_parser("loop", help="(internal) one variant's loop")
    child.add_argument("--duration", type=float, required=True)
    child.add_argument("--params", required=True)
    child.add_argument("--result", required=True)
    child.add_argument("--slave-channel", default=None)
    args = parser.parse_args(argv)
    return _child(args)


if __name__ == "__main__":
    sys.exit(main())
