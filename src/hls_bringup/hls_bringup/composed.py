"""The graph of one run composed in ONE process: every node on one executor.

``hls run`` starts each node of :func:`hls_bringup.graph.graph_description` as its own
process. :func:`run_composed` builds the *same* node classes from the *same* description in
this process instead, each with exactly the command-line arguments its process would get
(``-r __node:=<name> --params-file <package file> [--params-file <user file> ...]
--params-file <overrides>``, passed as the node's ``cli_args``), and spins them all on one
executor. Messages still go through the RMW (Fast DDS delivers them intra-process), so the
topics, QoS, parameters, services and the recorded bag are those of a multi-process run;
what goes away is the inter-process transport and the context switches between processes,
which bound a lockstep loop that needs several messages per control step.

The run follows the supervisor's sequence (``supervisor.py``) with direct access to the
nodes instead of graph round trips: wait until the graph may start (the one readiness
check, :mod:`hls_bringup.readiness`); resume the paused lockstep simulator; spin until it
reports *finished*; stop every other node's callbacks, let the recorder drain and close
the bag.

:class:`ComposedGraph` is the reusable part (build, wait, run, close) for the runner,
benchmarks and tests; :func:`run_composed` is the ``hls run --compose`` equivalent of
:func:`hls_bringup.runner.run_scenario` (same arguments, same summary, ``run.json``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

from hls_common.errors import HlsError
from hls_common.signals import ShutdownSignals
from hls_common.realtime import freeze_start_up_heap

from .graph import START_ORDER, NodeSpec, Scenario, write_params_files
from .readiness import start_blockers, wait_until_ready
from .run_record import RunProgress, begin_run, record_timing, write_run_json

__all__ = ["ComposedError", "ComposedGraph", "NODE_CLASSES", "EXECUTORS", "run_composed"]

#: Executors the composed graph can be spun with.
EXECUTORS = ("events", "single_threaded")

#: (package, executable) -> "module:Class" of the node the executable spins.
NODE_CLASSES: Dict[tuple, str] = {
    ("hls_design", "design_node"): "hls_design.design_node:DesignNode",
    ("ballscrew_sim", "sim_node"): "ballscrew_sim.sim_node:SimNode",
    ("hls_controller", "controller_node"): "hls_controller.controller_node:ControllerNode",
    ("hls_controller", "reference_node"): "hls_controller.reference_node:ReferenceNode",
    ("hls_tools", "recorder"): "hls_tools.recorder_node:RecorderNode",
}

#: Nodes the lockstep loop cannot run without (the recorder is optional).
REQUIRED_NODES = ("design_node", "ballscrew_sim", "hls_controller", "reference_node")


class ComposedError(HlsError, RuntimeError):
    """The composed graph could not be built, did not come up, or did not finish."""


def _import(path: str):
    import importlib

    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def _node_class(spec: NodeSpec):
    try:
        return _import(NODE_CLASSES[(spec.package, spec.executable)])
    except KeyError:
        raise ComposedError(
            f"node {spec.name!r}: no in-process class for {spec.package} "
            f"{spec.executable} (known: "
            f"{', '.join(f'{p} {e}' for p, e in NODE_CLASSES)})"
        ) from None


class ComposedGraph:
    """All nodes of a :class:`~hls_bringup.graph.Scenario` in this process, one executor.

    Parameters
    ----------
    graph : Scenario
        From :func:`~hls_bringup.graph.graph_description`.
    params_dir : Path
        Where the per-node override params files are written (as ``hls run`` does).
    executor : {'events', 'single_threaded'}
        ``events`` is rclpy's EventsExecutor (C++ dispatch, several times the throughput of
        the single-threaded executor); it is spun with ``spin_once(timeout)``, never
        ``spin()`` (see ``ballscrew_sim.sim_node.spin``).
    synchronous_publication : bool
        Set ``RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS`` for this process before the
        context is created, unless it is set already: Fast DDS then writes each sample to
        the matched readers in ``publish()`` instead of handing it to a sender thread,
        which removes a thread hand-off per message.
    share_sim_clock : bool
        Let one node's ``/clock`` subscription drive the sim-time clocks of every node
        with ``use_sim_time`` (see :meth:`share_sim_clock`).

    Notes
    -----
    The constructor creates a context of its own (``rclpy.Context``) without rclpy's
    signal handlers, so Ctrl-C does not tear the context down before the recorder closed
    the bag; :meth:`run` handles SIGINT/SIGTERM itself when called from the main thread.
    Use as a context manager, or call :meth:`close`.

    Raises
    ------
    ComposedError
        A node has no in-process class, or a node refused its parameters (the message
        names the node and quotes the node's own error).
    """

    def __init__(
        self,
        graph: Scenario,
        params_dir: Path,
        executor: str = "events",
        synchronous_publication: bool = True,
        share_sim_clock: bool = True,
    ) -> None:
        if executor not in EXECUTORS:
            raise ComposedError(f"executor must be one of {EXECUTORS}, got {executor!r}")
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from hls_design.blas import limit_blas_threads

        self.graph = graph
        self.nodes: Dict[str, Any] = {}
        self._closed = False
        names = [spec.name for spec in graph.nodes]
        missing = [name for name in REQUIRED_NODES if name not in names]
        if missing:
            raise ComposedError(f"graph has no node {', '.join(missing)} (nodes: {', '.join(names)})")
        if synchronous_publication:
            os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
        # The design node's process limits BLAS to one thread; here it shares the process
        # (and two cores) with the loop, so the same limit matters even more.
        limit_blas_threads(1)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        try:
            order = [n for n in START_ORDER if n in names] + [n for n in names if n not in START_ORDER]
            for name in order:
                spec = graph.node(name)
                override, run_file = write_params_files(spec, Path(params_dir))
                cls = _node_class(spec)
                kwargs: Dict[str, Any] = {
                    "context": self.context,
                    "cli_args": spec.ros_args(override, run_file),
                }
                try:
                    self.nodes[name] = cls(**kwargs)
                except ComposedError:
                    raise
                except Exception as exc:  # noqa: BLE001 - each node class has its own error type
                    raise ComposedError(f"node {name}: {type(exc).__name__}: {exc}") from exc
            self.shared_clocks = self.share_sim_clock() if share_sim_clock else 0
            from hls_common.executors import make_executor

            self.executor = make_executor(executor, self.context)
            for node in self.nodes.values():
                self.executor.add_node(node)
        except BaseException:
            self.close()
            raise

    def share_sim_clock(self) -> int:
        """Drive every sim-time clock from the first node's ``/clock`` subscription.

        Each rclpy node has a ``TimeSource`` that subscribes to ``/clock`` when
        ``use_sim_time`` is true; in one process that is one deserialisation and one
        callback per node and step for the same value (bench.pingpong.GraphStep counts a
        step's subscriptions with and without it). rclpy's ``TimeSource.attach_clock`` lets one source drive several clocks:
        the other sources are detached from their nodes (dropping their subscriptions)
        and their nodes' clocks attached to the first source. Every clock then advances
        in the same callback, earlier than or at the same time as each node's own
        subscription would have moved it.

        Uses the node attribute ``_time_source`` (rclpy has no public accessor); without
        it nothing is changed. A later ``use_sim_time`` change on a follower still
        switches its clock between sim and system time; a change on the leader switches
        the shared subscription.

        Returns
        -------
        int
            Clocks now driven by another node's subscription.
        """
        sources = []
        for node in self.nodes.values():
            source = getattr(node, "_time_source", None)
            if source is not None and hasattr(source, "attach_clock") and source.ros_time_is_active:
                sources.append((node, source))
        if len(sources) < 2:
            return 0
        leader = sources[0][1]
        for node, source in sources[1:]:
            source.detach_node()
            leader.attach_clock(node.get_clock())
        return len(sources) - 1

    # -- context manager ----------------------------------------------------------------
    def __enter__(self) -> "ComposedGraph":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- nodes --------------------------------------------------------------------------
    @property
    def sim(self):
        return self.nodes["ballscrew_sim"]

    @property
    def controller(self):
        return self.nodes["hls_controller"]

    @property
    def recorder(self):
        """The recorder node, or None when the graph has none."""
        return self.nodes.get("recorder")

    @property
    def design(self):
        return self.nodes["design_node"]

    def progress(self) -> RunProgress:
        core = self.sim.core
        return RunProgress(steps=core.plant.step, sim_time_s=core.time_s, finished=core.finished)

    def spin_for(self, duration_s: float, timeout_sec: float = 0.02) -> None:
        """Spin the executor for ``duration_s`` of wall time [s]."""
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=timeout_sec)

    # -- readiness ----------------------------------------------------------------------
    def configure(self) -> None:
        """Configure the simulator and the controller (lifecycle), as ``hls run`` does.

        Raises
        ------
        ComposedError
            A node refused to configure.
        """
        from rclpy.lifecycle import TransitionCallbackReturn

        for node in (self.sim, self.controller):
            if node.lifecycle_state == "unconfigured":
                if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                    raise ComposedError(f"{node.get_fully_qualified_name()}: configure failed")

    def missing(self) -> List[str]:
        """What still keeps the run from starting (empty when it can start); activates the
        controller once it has gains (it refuses before)."""
        controller = self.controller
        if not controller.active and controller.runtime.has_gains:
            controller.trigger_activate()
        return start_blockers(
            self.sim,
            design_served=self.design.revision >= 1,
            controller_has_gains=controller.active,
            recorder=self.recorder is not None,
        )

    def wait_ready(self, timeout_s: float = 30.0, settle_s: float = 0.3) -> float:
        """Spin until :meth:`missing` is empty, then ``settle_s`` more; returns the wait [s].

        Raises
        ------
        ComposedError
            Not ready after ``timeout_s``; the message lists what is missing.
        """
        self.configure()
        return wait_until_ready(
            lambda: self.executor.spin_once(timeout_sec=0.02),
            self.missing,
            timeout_s,
            settle_s,
            ComposedError,
        )

    # -- the run ------------------------------------------------------------------------
    def run(
        self,
        stall_timeout_s: float = 30.0,
        on_progress: Optional[Callable[[RunProgress, float], None]] = None,
        progress_period_s: float = 0.5,
    ) -> RunProgress:
        """Resume the lockstep simulator and spin until it has finished.

        Parameters
        ----------
        stall_timeout_s : float
            Give up when the step count has not changed for this long [s].
        on_progress : callable, optional
            ``on_progress(progress, elapsed_s)`` every ``progress_period_s`` of wall time.

        Returns
        -------
        RunProgress
            Steps and sim time reached; ``errors`` holds what interrupted the run.

        Raises
        ------
        ComposedError
            The run stalled, or SIGINT/SIGTERM arrived (after the graph is left in a state
            :meth:`finish` can still close cleanly).
        """
        from rclpy.clock import Clock, ClockType
        from rclpy.task import Future

        sim, executor = self.sim, self.executor
        core = sim.core
        done = Future()
        start = time.monotonic()
        watch = {"step": -1, "change": start, "shown": start, "problem": None}
        stop = ShutdownSignals()

        def check() -> None:
            # A wall-clock timer instead of a Python loop around spin_once: the executor
            # then dispatches every message of the loop without returning to Python.
            now = time.monotonic()
            step = core.plant.step
            if core.finished:
                pass
            elif stop.received:
                watch["problem"] = f"interrupted by signal {stop.name} at step {step}"
            elif self._recorder_stops_run():
                watch["problem"] = f"stopped: {self._recorder_stops_run()}"
            elif step != watch["step"]:
                watch["step"], watch["change"] = step, now
            elif now - watch["change"] > stall_timeout_s:
                watch["problem"] = f"no simulation progress for {stall_timeout_s:.0f} s at step {step}"
            if (core.finished or watch["problem"]) and not done.done():
                done.set_result(True)
            elif on_progress is not None and now - watch["shown"] >= progress_period_s:
                watch["shown"] = now
                on_progress(self.progress(), now - start)

        timer = sim.create_timer(0.02, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            with stop:
                freeze_start_up_heap()
                if not sim.active:
                    sim.trigger_activate()  # the go: the lifecycle's activation
                sim.set_paused(False)
                while not done.done() and self.context.ok():
                    executor.spin_until_future_complete(done, timeout_sec=1.0)
        finally:
            sim.destroy_timer(timer)
        if watch["problem"]:
            raise ComposedError(watch["problem"])
        return self.progress()

    def _recorder_stops_run(self) -> Optional[str]:
        """The recorder's reason to stop the run (a full disk, ``on_disk_full: stop_run``)."""
        recorder = self.recorder
        if (
            recorder is not None
            and recorder.recording_stopped is not None
            and recorder.config.on_disk_full == "stop_run"
        ):
            return f"{recorder.get_fully_qualified_name()}: {recorder.recording_stopped}"
        return None

    def finish(self, drain: bool = True) -> Optional[Path]:
        """Stop every node but the recorder, let the recorder drain, close the bag.

        The other nodes are taken off the executor (their 1 s diagnostics timers would keep
        the bag from going idle) but stay alive while draining, so samples already written
        to the recorder's readers are still taken, as when ``hls run`` stops the other
        processes before the recorder.
        """
        recorder = self.recorder
        for name, node in self.nodes.items():
            if name != "recorder":
                flush = getattr(node, "flush_observations", None)
                if flush is not None:
                    flush()  # the observation samples a node holds in its next batch
                self.executor.remove_node(node)
        if recorder is None:
            return None
        if drain:
            stop = ShutdownSignals()
            with stop:
                recorder.finish(self.executor, abort=lambda: stop.received)
        return recorder.close()

    def close(self) -> None:
        """Close the bag (if still open), destroy every node and shut the context down."""
        if self._closed:
            return
        self._closed = True
        import rclpy

        recorder = self.nodes.get("recorder")
        try:
            if recorder is not None:
                recorder.close()
        finally:
            executor = getattr(self, "executor", None)
            if executor is not None:
                executor.shutdown()
            for node in reversed(list(self.nodes.values())):
                node.destroy_node()
            if self.context.ok():
                rclpy.shutdown(context=self.context)


def run_composed(
    case: str,
    scenario: str,
    out_dir: Path,
    params_files: Sequence[Path] = (),
    ready_timeout_s: float = 60.0,
    stall_timeout_s: float = 30.0,
    show_progress: bool = True,
    executor: str = "events",
    synchronous_publication: bool = True,
    share_sim_clock: bool = True,
    duration_s: Optional[float] = None,
    min_free_bytes: Optional[int] = None,
) -> Dict[str, object]:
    """``hls run`` with every node in this process; returns the run summary.

    Same arguments, output layout (``OUT/bag``, ``OUT/params``, ``OUT/run.json``) and
    summary keys as :func:`hls_bringup.runner.run_scenario`, plus ``composed: true``
    and the ``executor`` used; ``exit_codes`` is empty (there are no processes).

    Raises
    ------
    ComposedError
        The bag directory exists, a node refused its parameters, the graph did not come
        up, the run stalled or was interrupted. The bag is closed in every case once the
        recorder exists.
    GraphError
        Unknown case or scenario.
    """
    import sys

    out_dir = Path(out_dir)
    graph, summary = begin_run(
        case, scenario, out_dir, params_files, duration_s, ComposedError, min_free_bytes=min_free_bytes
    )
    summary.update(composed=True, executor=executor)
    t_start = time.monotonic()

    def show(progress: RunProgress, elapsed_s: float) -> None:
        frac = min(progress.sim_time_s / graph.duration_s, 1.0)
        sys.stderr.write(
            f"  {100 * frac:5.1f} %  t = {progress.sim_time_s:.3f} s  "
            f"{progress.steps} steps  {progress.steps / max(elapsed_s, 1e-9):.0f} steps/s\n"
        )

    composed = ComposedGraph(
        graph,
        out_dir / "params",
        executor=executor,
        synchronous_publication=synchronous_publication,
        share_sim_clock=share_sim_clock,
    )
    try:
        if show_progress:
            print(
                f"hls run --compose: {case}/{scenario} for {graph.duration_s} s of sim time -> {out_dir}",
                file=sys.stderr,
            )
        composed.wait_ready(timeout_s=ready_timeout_s)
        t_go = time.monotonic()
        try:
            progress = composed.run(
                stall_timeout_s=stall_timeout_s, on_progress=show if show_progress else None
            )
        except ComposedError as exc:
            if str(exc).startswith("stopped: "):
                summary["stopped"] = str(exc)[len("stopped: ") :]
                summary.update(
                    steps=composed.progress().steps, sim_time_s=round(composed.progress().sim_time_s, 9)
                )
            raise
        t_done = time.monotonic()
        record_timing(summary, progress.steps, progress.sim_time_s, t_start, t_go, t_done, progress.errors)
        composed.finish()
    finally:
        recorder = composed.recorder
        if recorder is not None and recorder.recording_stopped is not None:
            summary["recording_stopped"] = recorder.recording_stopped
        composed.close()
        summary["exit_codes"] = {}
        write_run_json(out_dir, summary)
    if summary.get("recording_stopped") and not summary.get("stopped"):
        raise ComposedError(
            f"the run completed, but the recording stopped: "
            f"{summary['recording_stopped']} (run.json: recording_stopped)"
        )
    return summary
