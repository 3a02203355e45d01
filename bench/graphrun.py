"""The experiment graph as separate node processes, for the benchmarks.

Like ``hls run`` (``hls_bringup.runner``): every node of
:func:`hls_bringup.graph.graph_description` is started as ``ros2 run`` would start it,
with its package params file and the case/scenario overrides; the
:class:`~hls_bringup.supervisor.GraphSupervisor` waits until the graph is wired, resumes
the lockstep simulator and reports when it finished. Unlike ``hls run`` the recorder is
optional (to measure the loop with and without it), the environment of the nodes is given
per run (executor, Fast DDS publication mode), and each process gets one SIGINT at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Mapping, Optional, Sequence

from . import Processes

__all__ = [
    "LockstepRun",
    "graph_without",
    "start_graph",
    "wait_graph_ready",
    "stop_graph",
    "run_lockstep_processes",
]


@dataclass
class LockstepRun:
    """Outcome of one lockstep run through separate processes."""

    steps: int
    wall_time_s: float
    startup_s: float
    exit_codes: Dict[str, int]
    #: Monotonic times [s] of the resume and of the simulator's 'finished'.
    t_go: float = 0.0
    t_done: float = 0.0

    @property
    def steps_per_s(self) -> float:
        return self.steps / max(self.wall_time_s, 1e-9)


def graph_without(graph, names: Sequence[str]):
    """The same scenario without the nodes ``names`` (e.g. the recorder)."""
    from hls_bringup.graph import Scenario

    return Scenario(
        graph.case, graph.scenario, graph.duration_s, [spec for spec in graph.nodes if spec.name not in names]
    )


def start_graph(
    graph, procs: Processes, params_dir: Path, env: Optional[Mapping[str, Optional[str]]] = None
) -> None:
    """Start every node of ``graph`` as its own process (recorder first)."""
    from hls_bringup.graph import write_params_files
    from hls_bringup.ros2run import resolve_executable
    from hls_bringup.graph import START_ORDER

    names = [spec.name for spec in graph.nodes]
    for name in [n for n in START_ORDER if n in names] + [n for n in names if n not in START_ORDER]:
        spec = graph.node(name)
        override, run_file = write_params_files(spec, Path(params_dir))
        exe = resolve_executable(spec.package, spec.executable)
        procs.start(name, [str(exe), *spec.ros_args(override, run_file)], env)


def wait_graph_ready(supervisor, procs: Processes, timeout_s: float = 60.0) -> None:
    """Wait until the supervisor finds the graph wired, failing early when a process died.

    Raises
    ------
    SupervisorError
        Not wired after ``timeout_s``.
    """
    from hls_bringup.supervisor import SupervisorError

    deadline = time.monotonic() + timeout_s
    while True:
        procs.check_alive()
        try:
            supervisor.wait_ready(timeout_s=2.0)
            return
        except SupervisorError:  # not wired yet
            if time.monotonic() > deadline:
                raise


def stop_graph(procs: Processes) -> Dict[str, int]:
    """SIGINT every node by pid, the recorder last (it drains what the others sent)."""
    codes = procs.stop([n for n in procs.procs if n != "recorder"])
    if "recorder" in procs.procs:
        codes.update(procs.stop(["recorder"], timeout_s=60.0))
    return codes


def run_lockstep_processes(
    graph,
    work_dir: Path,
    env: Optional[Mapping[str, Optional[str]]] = None,
    ready_timeout_s: float = 60.0,
    before_go: Optional[Callable[[], None]] = None,
) -> LockstepRun:
    """Start ``graph`` as processes, run it to the end, stop every process by pid.

    The bench process must have called ``rclpy.init()`` (the supervisor node lives there).
    Steps per second are counted from the resume to the simulator's 'finished', as
    ``hls run`` counts them. ``before_go()`` runs once the graph is wired, just before the
    resume (e.g. a live-view client subscribing).
    """
    from hls_bringup.supervisor import GraphSupervisor

    with_recorder = any(spec.name == "recorder" for spec in graph.nodes)
    t_start = time.monotonic()
    procs = Processes(Path(work_dir) / "logs")
    supervisor = None
    codes: Dict[str, int] = {}
    try:
        start_graph(graph, procs, Path(work_dir) / "params", env)
        supervisor = GraphSupervisor(recorder=with_recorder)
        wait_graph_ready(supervisor, procs, ready_timeout_s)
        if before_go is not None:
            before_go()
        t_go = time.monotonic()
        supervisor.resume()
        progress = supervisor.wait_finished(
            graph.duration_s, stall_timeout_s=30.0, show_progress=False, alive=procs.check_alive
        )
        t_done = time.monotonic()
    finally:
        if supervisor is not None:
            supervisor.destroy_node()
        codes = stop_graph(procs)
    return LockstepRun(
        steps=progress.steps,
        wall_time_s=t_done - t_go,
        startup_s=t_go - t_start,
        exit_codes=codes,
        t_go=t_go,
        t_done=t_done,
    )
