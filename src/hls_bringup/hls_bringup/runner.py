"""``hls run``: one case and scenario through the ROS graph, as separate processes, into a bag.

The graph comes from :func:`hls_bringup.graph.graph_description` (the same description the
launch file uses). Every node is started the way ``ros2 run`` would start it (the executable
is resolved through the ament index). Its parameters, later ones winning: the package's
params file, the case/scenario overrides, the user's ``--params`` files, and what the run
itself needs (lockstep, a paused start, sim time, ``stop_time_s``, ``bag_path``; a user file
that sets one of these is named in a warning). The :class:`GraphSupervisor` starts the
lockstep simulator once everything is wired and reports progress; at the end every process
is stopped with SIGINT, the recorder last so that it drains and closes the bag.

``run.json`` records the effective parameters of every node (read back from the nodes) and
``node_errors``: ERROR diagnostics during the run and every FATAL, ERROR or traceback line
of a node's log. Any of them, or a node that does not exit with 0, fails the run.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence

from hls_common.errors import HlsError
from hls_common.executables import INTERRUPTED_EXIT_CODE
from hls_common.lifeline import dying_with_parent

from .graph import VIEW_NODE, GraphError, write_params_files
from .readiness import GraphNodeNames
from .ros2run import ExecutableNotFound, resolve_executable
from .run_record import begin_run, check_stopped_cleanly, log_errors, record_timing, write_run_json

__all__ = ["RunError", "run_scenario", "main"]


class RunError(HlsError, RuntimeError):
    """A node failed or the scenario did not finish."""


class _Process:
    def __init__(self, name: str, popen: subprocess.Popen, log_path: Path) -> None:
        self.name, self.popen, self.log_path = name, popen, log_path

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])


def _stop(proc: _Process, timeout_s: float, signalled: bool = False) -> Optional[int]:
    """SIGINT (unless already sent), wait, then SIGKILL; the exit code or None if killed."""
    if not signalled and proc.popen.poll() is None:
        proc.popen.send_signal(signal.SIGINT)
    try:
        return proc.popen.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.popen.kill()
        proc.popen.wait(5)
        return None


def start_node(spec, out_dir: Path, env: Dict[str, str], error) -> _Process:
    """Start one node of a graph as ``ros2 run`` would, its log in ``OUT/logs/<label>.log``
    and its parameter files in ``OUT/params``; ``error`` names an executable not found."""
    try:
        exe = resolve_executable(spec.package, spec.executable)
    except ExecutableNotFound as exc:
        raise error(str(exc)) from exc
    override, run_file = write_params_files(spec, out_dir / "params")
    log_path = out_dir / "logs" / f"{spec.label.replace('/', '.')}.log"
    with open(log_path, "wb") as log:
        # A node dies with this runner, even with a kill -9 of it (hls_common.lifeline).
        popen = subprocess.Popen(
            [str(exe), *spec.ros_args(override, run_file)],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            preexec_fn=dying_with_parent(signal.SIGTERM),
        )
    return _Process(spec.label, popen, log_path)


def check_running(procs: Dict[str, _Process], error) -> None:
    """Raise ``error`` naming a node that exited, with the end of its log."""
    for proc in procs.values():
        code = proc.popen.poll()
        if code is not None:
            raise error(
                f"node {proc.name} exited early with code {code}; log {proc.log_path}:\n{proc.tail()}"
            )


#: The signals that stop a run: Ctrl-C, and SIGTERM from a supervisor or a dying parent.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _ignore_while_stopping(_signum: int, _frame: Any) -> None:
    """The stop under way goes on: a repeated signal must not cut it short."""


#: The stop signal received in this run, if any (:func:`raise_if_stopped`).
_stop_received: List[str] = []


def _raise_interrupt(signum: int, _frame: Any) -> None:
    # The first signal ends the run; the ones after it (a parent killed with SIGKILL sends its
    # death signal once per thread, milliseconds apart; a second Ctrl-C) would otherwise
    # interrupt the orderly stop in the finally, and the nodes would be left to stop alone.
    for sig in STOP_SIGNALS:
        signal.signal(sig, _ignore_while_stopping)
    _stop_received.append(signal.Signals(signum).name)
    raise KeyboardInterrupt(signal.Signals(signum).name)


def raise_if_stopped() -> None:
    """Raise the stop signal's KeyboardInterrupt again if one came in this run.

    A signal handler's exception is lost when the handler runs inside a finaliser (Python
    prints "Exception ignored in ... __del__" and goes on: seen with an rclpy ``Future``
    collected mid-run), and the handler has already set the later signals to be ignored, so
    without this check the run would go on to its end however often it is stopped.
    """
    if _stop_received:
        raise KeyboardInterrupt(_stop_received[0])


@contextlib.contextmanager
def _waiting_for_the_stop(previous_handlers: Dict[int, Any]) -> Iterator[None]:
    """Within: SIGINT and SIGTERM do not cut the orderly stop short; after it the handlers
    before :func:`_stop_signals_as_interrupt` are back (nothing changes without them)."""
    if previous_handlers:
        for sig in STOP_SIGNALS:
            signal.signal(sig, _ignore_while_stopping)
    try:
        yield
    finally:
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)


def _stop_signals_as_interrupt() -> Dict[int, Any]:
    """SIGINT and SIGTERM raise KeyboardInterrupt once, from now on (in the main thread only,
    where Python runs signal handlers); returns the previous handlers, empty where nothing
    changed."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    _stop_received.clear()
    return {sig: signal.signal(sig, _raise_interrupt) for sig in STOP_SIGNALS}


def run_scenario(
    case: str,
    scenario: str,
    out_dir: Path,
    params_files: List[Path] = (),
    ready_timeout_s: float = 60.0,
    stall_timeout_s: float = 30.0,
    show_progress: bool = True,
    duration_s: Optional[float] = None,
    axes: Sequence[str] = (),
    view: bool = False,
    min_free_bytes: Optional[int] = None,
) -> Dict[str, object]:
    """Run one experiment; returns the run summary (also written to ``out_dir/run.json``).

    ``axes`` (``['x', 'y']``) runs one design node, simulator, controller and reference node
    per axis, in the namespaces ``/x``, ``/y``, and one recorder for all
    (:func:`~hls_bringup.graph.graph_description`); default: one axis in ``/ballscrew``.
    ``view`` starts the live view (``hls_tools foxglove_bridge``, ws://127.0.0.1:8765 unless
    a ``--params`` file sets ``/foxglove_bridge``'s ``host``/``port``) with the graph; it is
    stopped with the other nodes when the run ends. ``min_free_bytes`` is the free space
    the run needs under ``out_dir`` (default: its estimated bag and a margin).

    A full disk stops the recording, not the run: the recorder closes its bag for what it
    holds, the run goes on to its end, ``run.json`` says ``recording_stopped`` and the run
    fails; with the recorder's ``on_disk_full: stop_run`` the run is stopped at once, in
    order, and ``run.json`` says ``stopped`` and why.

    Raises
    ------
    RunError
        A node exited early or with an error, the graph did not come up, or the
        scenario stalled. The message names the node and quotes the end of its log.
    """
    import rclpy  # noqa: PLC0415 - only the runner, not the graph description, needs ROS
    from rclpy.signals import SignalHandlerOptions

    from .supervisor import GraphSupervisor, SupervisorError

    out_dir = Path(out_dir)
    graph, summary = begin_run(
        case, scenario, out_dir, params_files, duration_s, RunError, axes, view, min_free_bytes=min_free_bytes
    )
    (out_dir / "logs").mkdir(parents=True, exist_ok=True)
    summary["warnings"] = list(graph.warnings)
    for warning in graph.warnings:
        print(f"hls run: warning: {warning}", file=sys.stderr)
    procs: Dict[str, _Process] = {}
    # Synchronous publication: a sample is on the wire when publish() returns, so nothing a
    # node published is lost if it dies, and the lockstep round trip is shorter.
    env = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS", **os.environ, "PYTHONUNBUFFERED": "1"}

    def check_alive() -> None:
        raise_if_stopped()
        check_running(procs, RunError)

    t_start = time.monotonic()
    # Without rclpy's signal handlers a Ctrl-C (or SIGTERM, made one here) is a
    # KeyboardInterrupt, and the finally below stops the nodes and closes the bag; rclpy's
    # own handler shut the context down under the supervisor instead (ExternalShutdownException,
    # then a traceback, exit 1).
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    previous_handlers = _stop_signals_as_interrupt()
    supervisor = None
    try:
        for spec in graph.nodes:  # in START_ORDER, axis by axis
            procs[spec.label] = start_node(spec, out_dir, env, RunError)
        supervisor = GraphSupervisor([GraphNodeNames(namespace=ns) for ns in graph.namespaces])
        if show_progress:
            print(
                f"hls run: {case}/{scenario} for {graph.duration_s} s of sim time -> {out_dir}",
                file=sys.stderr,
            )
        if view:
            bridge = graph.node(VIEW_NODE).flat_parameters()
            print(
                f"hls run: live view at ws://{bridge['host']}:{bridge['port']} (Foxglove: Open "
                "connection -> Foxglove WebSocket; layout: "
                "src/hls_tools/config/foxglove_layout.json)",
                file=sys.stderr,
            )
        deadline = time.monotonic() + ready_timeout_s
        while True:
            check_alive()
            try:
                supervisor.wait_ready(timeout_s=min(2.0, max(deadline - time.monotonic(), 0.1)))
                break
            except SupervisorError as exc:
                if time.monotonic() > deadline:
                    # The waits are short, to notice a node that died; the message is the
                    # whole wait's (it said "after 1 s" of a 60 s timeout).
                    missing = str(exc).split(": ", 1)[-1]
                    raise RunError(
                        f"graph not ready after {ready_timeout_s:g} s (--ready-timeout): {missing}"
                    ) from exc
        summary["parameters"] = {
            spec.label: supervisor.node_parameters(spec.fully_qualified_name) for spec in graph.nodes
        }
        t_go = time.monotonic()
        supervisor.resume()
        progress = supervisor.wait_finished(
            graph.duration_s, stall_timeout_s=stall_timeout_s, show_progress=show_progress, alive=check_alive
        )
        t_done = time.monotonic()
        summary["recorded_counts"] = supervisor.wait_recorded(progress.steps)
        raise_if_stopped()
        if supervisor.recorded_samples:
            summary["recorded_samples"] = dict(supervisor.recorded_samples)
        if supervisor.recording_stopped is not None:
            summary["recording_stopped"] = supervisor.recording_stopped
        if progress.stopped is not None:
            summary["stopped"] = progress.stopped
        supervisor.finish()  # the simulators deactivated (held) before the stop
        record_timing(summary, progress.steps, progress.sim_time_s, t_start, t_go, t_done, progress.errors)
    except (SupervisorError, GraphError) as exc:
        raise RunError(str(exc)) from exc
    finally:
        with _waiting_for_the_stop(previous_handlers):
            if supervisor is not None:
                supervisor.destroy_node()
            rclpy.shutdown()
            codes: Dict[str, Optional[int]] = {}
            publishers = [n for n in procs if n != "recorder"]
            for name in publishers:
                if procs[name].popen.poll() is None:
                    procs[name].popen.send_signal(signal.SIGINT)
            for name in publishers:
                codes[name] = _stop(procs[name], 15.0, signalled=True)
            if "recorder" in procs:
                codes["recorder"] = _stop(procs["recorder"], 60.0)
            summary["exit_codes"] = codes
            logged = [line for name in procs for line in log_errors(name, procs[name].log_path)]
            summary["node_errors"] = list(summary.get("node_errors", [])) + logged
            bag = Path(summary["bag"])
            if bag.is_dir() and not (bag / "metadata.yaml").exists():
                summary["node_errors"].append(
                    f"the bag {bag} was not closed; rebuild it with `hls recover {bag}`"
                )
            try:
                write_run_json(out_dir, summary)
            except OSError as exc:
                print(
                    f"hls run: error: cannot write {out_dir / 'run.json'} ({exc.strerror}); the "
                    f"summary:\n{summary}",
                    file=sys.stderr,
                )
    if summary.get("stopped"):
        raise RunError(
            f"the run was stopped at {summary.get('sim_time_s', 0.0)} s of sim time: "
            f"{summary['stopped']} (run.json: stopped)"
        )
    check_stopped_cleanly(summary, procs, codes, RunError)
    return summary


def main(argv: Optional[List[str]] = None) -> int:
    from .graph import load_scenarios

    scenarios = load_scenarios()
    parser = argparse.ArgumentParser(prog="hls run", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--case",
        default=None,
        help=" | ".join(scenarios["cases"])
        + " (config/scenarios.yaml; required, but with --drive: default case2)",
    )
    parser.add_argument("--scenario", required=True, help=" | ".join(scenarios["scenarios"]))
    parser.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="FILE",
        help="extra ROS params file (sections by fully qualified node name, "
        "e.g. /ballscrew/design_node, /x/ballscrew_sim or /**/design_node "
        "for every axis); repeatable",
    )
    parser.add_argument(
        "--axes",
        default="",
        metavar="X,Y",
        help="run several axes: one design node, simulator, controller and "
        "reference node per axis in the namespaces /X, /Y, one recorder "
        "for all (default: one axis in /ballscrew)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output directory (bag in OUT/bag)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="sim time to run [s] (default: the scenario's duration_s)",
    )
    parser.add_argument("--ready-timeout", type=float, default=60.0, help="graph start timeout [s]")
    parser.add_argument(
        "--compose",
        action="store_true",
        help="run the same nodes composed in this one process (one executor); "
        "same parameters, same bag, about 3x the lockstep rate",
    )
    parser.add_argument(
        "--executor",
        choices=("events", "single_threaded"),
        default="events",
        help="executor of the composed graph (with --compose; default events)",
    )
    parser.add_argument(
        "--view",
        action="store_true",
        help="start the live view with the graph: a Foxglove WebSocket server "
        "on ws://127.0.0.1:8765 (hls_tools foxglove_bridge; "
        "docs/live-view.md)",
    )
    parser.add_argument(
        "--drive",
        choices=("canopen", "simulated"),
        default=None,
        help="real time at the 1 kHz design of realtime_1khz.yaml with the drive "
        "in the controller's process: canopen (a CiA 402 drive over CANopen, "
        "the simulated one in a process of its own; canopen_1khz.yaml) or "
        "simulated (the plant in the controller's process)",
    )
    parser.add_argument(
        "--min-free-mb",
        type=float,
        default=None,
        metavar="MB",
        help="refuse to start with less free space under --out [MiB] (default: the estimated bag and 16 MiB)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.case is None and args.drive is None:
        parser.error("the following arguments are required: --case")
    min_free = None if args.min_free_mb is None else int(args.min_free_mb * 2**20)
    try:
        axes = [a.strip() for a in args.axes.split(",")] if args.axes else []
        if args.drive:
            if axes or args.compose or args.view:
                raise RunError("--drive runs one axis as processes, without --axes, --compose or --view")
            from .drive_run import run_drive_scenario

            summary = run_drive_scenario(
                args.drive,
                args.case or "case2",
                args.scenario,
                args.out,
                args.params,
                duration_s=args.duration,
                ready_timeout_s=args.ready_timeout,
                show_progress=not args.quiet,
                error=RunError,
            )
            print(
                f"hls run: {summary['periods']} periods of {summary['control_period_s']:g} s "
                f"in {summary['wall_time_s']} s ({summary['missed_periods']} missed); drive "
                f"{summary['drive_state_after_stop'].get('state')} after the stop; bag: "
                f"{summary['bag']}"
            )
            return 0
        if args.compose:
            if axes:
                raise RunError("--axes runs the nodes as processes; --compose runs one axis")
            if args.view:
                raise RunError(
                    "--view starts the live view beside the nodes' processes; "
                    "--compose runs the graph in one process without it (drop one)"
                )
            from .composed import ComposedError, run_composed

            try:
                summary = run_composed(
                    args.case,
                    args.scenario,
                    args.out,
                    args.params,
                    ready_timeout_s=args.ready_timeout,
                    show_progress=not args.quiet,
                    duration_s=args.duration,
                    executor=args.executor,
                    min_free_bytes=min_free,
                )
            except ComposedError as exc:
                raise RunError(str(exc)) from exc
        else:
            summary = run_scenario(
                args.case,
                args.scenario,
                args.out,
                args.params,
                ready_timeout_s=args.ready_timeout,
                show_progress=not args.quiet,
                duration_s=args.duration,
                axes=axes,
                view=args.view,
                min_free_bytes=min_free,
            )
    except (RunError, GraphError, HlsError) as exc:
        print(f"hls run: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        bag = Path(args.out) / "bag"
        hint = (
            ""
            if (bag / "metadata.yaml").exists() or not bag.exists()
            else f" (not closed: rebuild it with `hls recover {bag}`)"
        )
        print(
            f"hls run: interrupted; the nodes are stopped, what was recorded is in {bag}{hint}",
            file=sys.stderr,
        )
        return INTERRUPTED_EXIT_CODE
    print(
        f"hls run: {summary['steps']} steps in {summary['wall_time_s']} s "
        f"({summary['steps_per_s']} steps/s); bag: {summary['bag']}"
    )
    return 0
