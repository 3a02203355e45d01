"""``hls run --drive KIND``: one case and scenario in real time with the drive in the controller.

The lockstep graph (:mod:`hls_bringup.runner`) steps a simulator node; here the controller
runs the loop itself with a drive plugin (``drive.plugin``), at the 1 kHz design of
``config/realtime_1khz.yaml``, on the wall clock:

=============  ==============================================================================
``canopen``    ``canopen_cia402`` (hls_canopen): a CiA 402 drive over CANopen; the drive is
               ballscrew_sim's simulated one (``cia402_drive``), a process of its own that
               serves its bus over python-can-remote on 127.0.0.1
``simulated``  ballscrew_sim's plant in the controller's process (the same plant, design and
               controller settings: the run to compare a CANopen run's bag with)
=============  ==============================================================================

The graph: the recorder, the design node, the drive (``canopen``), the controller
(``autostart: false``) and the reference node, each a process started as ``ros2 run`` would.
Parameters, later ones winning: each package's defaults, ``realtime_1khz.yaml``,
``canopen_1khz.yaml`` (the controller's settings for both drives, and the CANopen ones), the case and the scenario, the user's ``--params`` files, and what the run needs. A
design for a period the bus cannot carry is refused before anything starts, with the bus's
reason (:func:`check_bus`).

The run: configure the controller (the drive's bring-up), wait until the design is served and
the recorder reads the loop's topics, activate the controller (the loop starts, period 0),
show the loop's progress until ``duration_s`` of periods ran, deactivate it (the drive is
disabled) and check that the drive reports *Switch on disabled*, then stop every process with
SIGINT, the recorder last. ``run.json`` records the parameters, the drive's states and the
nodes' errors; any error fails the run.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from hls_common.ament import package_config
from hls_common.params_file import load_ros_params, section_applies, section_names
from hls_common.topics import DEFAULT_NAMESPACE

from .graph import GraphError, NodeSpec, load_scenarios
from .run_record import check_stopped_cleanly, log_errors, write_run_json
from .runner import _Process, _stop, check_running, start_node

__all__ = ["DRIVES", "DriveGraph", "check_bus", "drive_graph", "run_drive_scenario"]

#: ``--drive`` choices: the drive plugin and the params file beside ``realtime_1khz.yaml``.
DRIVES = {"canopen": "canopen_cia402", "simulated": "simulated"}
#: The controller's settings of both drives' runs (and the CANopen drive's): one file, so that
#: a simulated run is the CANopen run's comparison with nothing else changed.
DRIVE_FILE = "canopen_1khz.yaml"
#: The design the drive runs default to.
DESIGN_FILE = "realtime_1khz.yaml"
#: Stop order: the publishers, then the drive, the recorder last.
_STOP_ORDER = ("reference_node", "design_node", "hls_controller", "cia402_drive", "recorder")


@dataclass(frozen=True)
class DriveGraph:
    """The nodes of one drive run, and what it runs."""

    drive: str
    case: str
    scenario: str
    duration_s: float
    period_s: float
    nodes: List[NodeSpec]

    def node(self, name: str) -> NodeSpec:
        return next(spec for spec in self.nodes if spec.name == name)


def check_bus(drive_file: Path, period_s: float) -> None:
    """Refuse a period the CANopen bus of ``drive_file`` (its ``/**/canopen_cia402``
    section) cannot carry, with the bus's reason.

    Raises
    ------
    GraphError
        The period's cycle takes more of the bus than ``bus.max_load``.
    """
    from hls_canopen import bus_load
    from hls_canopen.config import SECTION
    from hls_canopen.drive import cycle_frames

    flat = load_ros_params(package_config("hls_canopen", "canopen_cia402.yaml"), SECTION)
    flat.update(load_ros_params(drive_file, SECTION, required=False))
    pdo_bytes, sync_bytes = cycle_frames(int(flat["cycle.sync_counter_echo_index"]))
    bitrate, max_load = int(flat["bus.bitrate_bit_s"]), float(flat["bus.max_load"])
    heartbeat = min(float(flat["heartbeat.drive_period_s"]), float(flat["heartbeat.master_period_s"]))
    load = bus_load.bus_load(pdo_bytes, period_s, bitrate, heartbeat, sync_bytes)
    if load > max_load:
        shortest = bus_load.shortest_period_s(pdo_bytes, bitrate, max_load, sync_bytes)
        raise GraphError(
            f"control_period_s: the case is designed for {period_s:g} s, which the CANopen bus "
            f"cannot carry: one cycle (SYNC, RPDO, TPDOs: "
            f"{bus_load.cycle_bits(pdo_bytes, sync_bytes)} bits) "
            f"with the heartbeats takes {100 * load:.0f} % of {bitrate / 1e6:g} Mbit/s, above "
            f"bus.max_load {100 * max_load:.0f} % ({drive_file}); periods from "
            f"{shortest * 1e3:.3g} ms fit (the 1 kHz design: {DESIGN_FILE})"
        )


def drive_graph(
    drive: str,
    case: str,
    scenario: str,
    bag_path: Path,
    params_files: Sequence[Path] = (),
    duration_s: Optional[float] = None,
) -> DriveGraph:
    """The nodes of a ``--drive`` run (see the module docstring).

    Raises
    ------
    GraphError
        Unknown drive, case or scenario; the design's period and the controller's differ;
        or the bus cannot carry the period (:func:`check_bus`).
    """
    if drive not in DRIVES:
        raise GraphError(f"--drive: one of {', '.join(DRIVES)}, got {drive!r}")
    plugin = DRIVES[drive]
    data = load_scenarios()
    if case not in data["cases"]:
        raise GraphError(f"unknown case {case!r}; choose one of {', '.join(data['cases'])}")
    if scenario not in data["scenarios"]:
        raise GraphError(f"unknown scenario {scenario!r}; choose one of {', '.join(data['scenarios'])}")
    scen = data["scenarios"][scenario]
    duration = float(scen["duration_s"] if duration_s is None else duration_s)
    if not duration > 0.0:
        raise GraphError(f"--duration must be > 0, got {duration}")
    design = package_config("hls_bringup", DESIGN_FILE)
    drive_file = package_config("hls_bringup", DRIVE_FILE)
    shared = [design, drive_file]
    user = [Path(p) for p in params_files]
    entries = {entry["name"]: entry for entry in data["nodes"]}
    overrides: Dict[str, Dict[str, Any]] = {}
    for source in (data["cases"][case], scen):
        for node, values in (source or {}).items():
            if node != "duration_s":
                overrides.setdefault(node, {}).update(values)
    controller_run: Dict[str, Any] = {"autostart": False, "drive.plugin": plugin}
    if drive == "simulated":
        controller_run["drive.params_file"] = str(design)  # its /**/ballscrew_sim section
    run = {
        "recorder": {"diagnostics_period_s": 0.2, "bag_path": str(bag_path)},
        "hls_controller": controller_run,
    }
    nodes = []
    for name in ("recorder", "design_node", "cia402_drive", "hls_controller", "reference_node"):
        if name == "cia402_drive":
            if drive != "canopen":
                continue
            package, executable = "ballscrew_sim", "cia402_drive"
        else:
            package, executable = entries[name]["package"], entries[name]["executable"]
        namespace = "/" if name == "recorder" else DEFAULT_NAMESPACE
        defaults = [package_config(package, f"{executable}.yaml")]
        files = defaults + [
            path
            for path in shared
            if any(section_applies(section, name, namespace) for section in section_names(path))
        ]
        nodes.append(
            NodeSpec(
                package,
                executable,
                name,
                files,
                dict(overrides.get(name, {})),
                list(user),
                dict(run.get(name, {})),
                namespace,
            )
        )
    graph = DriveGraph(drive, case, scenario, duration, 0.0, nodes)
    period = float(graph.node("design_node").flat_parameters().get("sample_time", 0.0))
    controller_period = float(graph.node("hls_controller").flat_parameters()["control_period_s"])
    if abs(period - controller_period) > 1e-12:
        raise GraphError(
            f"control_period_s: the controller runs at {controller_period:g} s but "
            f"the design is for {period:g} s (design_node sample_time)"
        )
    if drive == "canopen":
        check_bus(drive_file, period)
        for path in user:
            check_bus(path, period)
    return DriveGraph(drive, case, scenario, duration, period, nodes)


def run_drive_scenario(
    drive: str,
    case: str,
    scenario: str,
    out_dir: Path,
    params_files: Sequence[Path] = (),
    duration_s: Optional[float] = None,
    ready_timeout_s: float = 60.0,
    show_progress: bool = True,
    error=RuntimeError,
) -> Dict[str, Any]:
    """Run one experiment with ``drive``; returns the summary (also ``OUT/run.json``).

    Raises
    ------
    error
        A node exited early or with an error, the graph did not come up, the loop stalled,
        or the drive was not disabled at the end; the message names the node and quotes its log.
    """
    out_dir = Path(out_dir)
    bag = out_dir / "bag"
    if bag.exists():
        raise error(f"{bag} exists already; choose a new --out directory")
    graph = drive_graph(drive, case, scenario, bag, params_files, duration_s)
    (out_dir / "logs").mkdir(parents=True, exist_ok=True)
    summary: Dict[str, Any] = {
        "case": case,
        "scenario": scenario,
        "drive": drive,
        "duration_s": graph.duration_s,
        "control_period_s": graph.period_s,
        "bag": str(bag),
    }
    env = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS", **os.environ, "PYTHONUNBUFFERED": "1"}
    procs: Dict[str, _Process] = {}

    def check_alive() -> None:
        check_running(procs, error)

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    watcher = None
    codes: Dict[str, Optional[int]] = {}
    try:
        for spec in graph.nodes:
            procs[spec.name] = start_node(spec, out_dir, env, error)
        from .drive_watcher import DriveRunWatcher, WatchError

        watcher = DriveRunWatcher(namespace=DEFAULT_NAMESPACE)
        try:
            _watch(watcher, graph, summary, check_alive, ready_timeout_s, show_progress)
        except WatchError as exc:
            raise error(
                f"{exc}; log {procs['hls_controller'].log_path}:\n{procs['hls_controller'].tail()}"
            ) from exc
    finally:
        if watcher is not None:
            watcher.destroy_node()
        rclpy.try_shutdown()
        for name in _STOP_ORDER:
            if name in procs:
                codes[name] = _stop(procs[name], 60.0 if name == "recorder" else 15.0)
        summary["exit_codes"] = codes
        logged = [line for name, proc in procs.items() for line in log_errors(name, proc.log_path)]
        summary["node_errors"] = list(summary.get("node_errors", [])) + logged
        if "cia402_drive" in procs:
            summary["drive_final_log"] = _last_line(procs["cia402_drive"].log_path, "stopping")
        write_run_json(out_dir, summary)
    check_stopped_cleanly(summary, procs, codes, error)
    return summary


def _watch(
    watcher,
    graph: DriveGraph,
    summary: Dict[str, Any],
    check_alive,
    ready_timeout_s: float,
    show_progress: bool,
) -> None:
    if show_progress:
        print(
            f"hls run: {graph.case}/{graph.scenario} with the {graph.drive} drive for "
            f"{graph.duration_s} s in real time at {graph.period_s:g} s -> {summary['bag']}",
            file=sys.stderr,
        )
    t_start = time.monotonic()
    watcher.configure(ready_timeout_s, check_alive)
    watcher.wait_ready(ready_timeout_s, check_alive)
    summary["parameters"] = {
        spec.name: watcher.node_parameters(spec.fully_qualified_name)
        for spec in graph.nodes
        if spec.name != "cia402_drive"
    }
    t_go = time.monotonic()
    watcher.activate(ready_timeout_s, check_alive)
    periods = int(round(graph.duration_s / graph.period_s))
    watcher.wait_periods(periods, graph.period_s, show_progress, check_alive)
    t_done = time.monotonic()
    summary["drive_state_running"] = watcher.drive_state_summary()
    watcher.deactivate(check_alive)
    summary["drive_state_after_stop"] = watcher.drive_state_summary()
    summary.update(
        periods=watcher.last_period + 1,
        missed_periods=watcher.missed_periods,
        wall_time_s=round(t_done - t_go, 3),
        startup_s=round(t_go - t_start, 3),
        node_errors=list(watcher.errors),
    )
    state = summary["drive_state_after_stop"].get("state")
    if state != "switch_on_disabled":
        summary["node_errors"].append(
            f"hls run: the drive is {state!r} after the controller was deactivated, not 'switch_on_disabled'"
        )


def _last_line(path: Path, marker: str) -> str:
    try:
        lines = [line for line in Path(path).read_text(errors="replace").splitlines() if marker in line]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""
