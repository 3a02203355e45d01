"""Stopping the graph, again and again: hangs, non-zero exits, FATAL and traceback lines.

``python -m bench shutdown [--runs N]`` starts the graph and stops it while it runs, node by
node with SIGINT (downstream first: reference, controller, simulator, design node, then
the recorder, which drains and closes its bag), ``N`` times in lockstep (the ``hls run``
graph of case2/step) and ``N // 2.5`` times in real time (the 1 kHz recipe,
``config/realtime_1khz.yaml``). Each node gets ``STOP_TIMEOUT_S`` to exit after its
SIGINT; one that does not is a hang (then killed). Its log is searched for FATAL lines
and Python tracebacks (an exception that escaped a callback, e.g. a publish on a context
that is already shut down). ERROR lines are counted apart: a controller whose
measurements stop logs its watchdog ERROR by design.

Goal (issue 12): every count 0.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Dict, List

from . import Figure, Processes, print_figure

__all__ = ["run"]

#: Lockstep runs of ``make bench`` (``--quick``: 5); real-time runs are 2/5 of them.
RUNS = 50
#: Wall time a node has to exit after its SIGINT [s].
STOP_TIMEOUT_S = 10.0
#: Wall time the graph runs before it is stopped [s].
RUN_S = 0.5
#: Stop order: downstream first, the recorder last (it drains what the others sent).
STOP_ORDER = ("reference_node", "hls_controller", "ballscrew_sim", "design_node", "recorder")


def _count(log_text: str, marker: str) -> int:
    return sum(marker in line for line in log_text.splitlines())


def _stop_one_by_one(procs: Processes, tally: Dict[str, int], lines: List[str]) -> None:
    for name in [n for n in STOP_ORDER if n in procs.procs]:
        proc = procs.procs[name]
        proc.send_signal(2)  # SIGINT
        try:
            code = proc.wait(STOP_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired
            proc.kill()
            proc.wait(5)
            tally["hangs"] += 1
            lines.append(f"{name}: no exit within {STOP_TIMEOUT_S:g} s of SIGINT")
            code = 0
        if code != 0:
            tally["non_zero_exits"] += 1
            lines.append(f"{name}: exit {code}")
        del procs.procs[name]
        text = (procs.log_dir / f"{name}.log").read_text(errors="replace")
        for key, marker in (
            ("fatal_lines", "[FATAL]"),
            ("traceback_lines", "Traceback"),
            ("error_lines", "[ERROR]"),
        ):
            found = _count(text, marker)
            tally[key] += found
            if found:
                lines.extend(f"{name}: {line}" for line in text.splitlines() if marker in line)


def _lockstep_once(work: Path, tally: Dict[str, int], lines: List[str]) -> None:
    import rclpy

    from hls_bringup.graph import graph_description
    from hls_bringup.supervisor import GraphSupervisor

    from .graphrun import start_graph, wait_graph_ready

    graph = graph_description("case2", "step", bag_path=work / "bag", duration_s=30.0)
    procs = Processes(work / "logs")
    rclpy.init()
    supervisor = None
    try:
        start_graph(graph, procs, work / "params", {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"})
        supervisor = GraphSupervisor()
        wait_graph_ready(supervisor, procs, 60.0)
        supervisor.resume()
        end = time.monotonic() + RUN_S
        while time.monotonic() < end:
            rclpy.spin_once(supervisor, timeout_sec=0.05)
        _stop_one_by_one(procs, tally, lines)
    finally:
        if supervisor is not None:
            supervisor.destroy_node()
        rclpy.shutdown()
        procs.stop()


def _realtime_once(work: Path, tally: Dict[str, int], lines: List[str]) -> None:
    from hls_bringup.ros2run import resolve_executable
    from hls_common.ament import package_config

    recipe = str(package_config("hls_bringup", "realtime_1khz.yaml"))
    nodes = {
        "design_node": ("hls_design", "design_node"),
        "ballscrew_sim": ("ballscrew_sim", "sim_node"),
        "hls_controller": ("hls_controller", "controller_node"),
        "reference_node": ("hls_controller", "reference_node"),
    }
    procs = Processes(work / "logs")
    try:
        for name, (package, executable) in nodes.items():
            procs.start(
                name, [str(resolve_executable(package, executable)), "--ros-args", "--params-file", recipe]
            )
        # The loop closes within a few seconds (the controller fetches its gains); then it runs.
        time.sleep(4.0 + RUN_S)
        procs.check_alive()
        _stop_one_by_one(procs, tally, lines)
    finally:
        procs.stop()


def run(quick: bool = False, out_dir: Path = Path("runs/bench"), runs: int = 0) -> List[Figure]:
    import tempfile

    lockstep_runs = runs or (5 if quick else RUNS)
    realtime_runs = max(1, round(lockstep_runs / 2.5))
    figures = []
    for mode, count, once in (
        ("lockstep", lockstep_runs, _lockstep_once),
        ("realtime", realtime_runs, _realtime_once),
    ):
        tally = {"hangs": 0, "non_zero_exits": 0, "fatal_lines": 0, "traceback_lines": 0, "error_lines": 0}
        lines: List[str] = []
        started = time.monotonic()
        for k in range(count):
            with tempfile.TemporaryDirectory(prefix=f"hls_shutdown_{mode}_") as work:
                once(Path(work), tally, lines)
            print(f"  {mode} {k + 1}/{count}: {tally}", flush=True)
        command = f"python -m bench shutdown --runs {lockstep_runs}"
        for key in ("hangs", "non_zero_exits", "fatal_lines", "traceback_lines"):
            figure = Figure(
                "shutdown",
                f"[{mode}, {count} runs] {key.replace('_', ' ')}",
                float(tally[key]),
                "",
                target="== 0",
                met=tally[key] == 0,
                command=command,
                extra={
                    "runs": count,
                    "lines": lines[:20],
                    "error_lines": tally["error_lines"],
                    "elapsed_s": round(time.monotonic() - started, 1),
                },
            )
            print_figure(figure)
            figures.append(figure)
        if lines:
            print("  " + "\n  ".join(lines[:20]), flush=True)
    return figures
