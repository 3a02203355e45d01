"""Start and finish one lockstep experiment: the logic shared by ``hls run`` and the launch file.

The simulators and the controllers are lifecycle nodes started with ``autostart: false``.
The supervisor drives them as a manager does (:mod:`hls_bringup.lifecycle`): it configures
them, waits until the graph is wired (the design is served, every controller accepted its
activation, which it refuses until it has gains, and every topic with a publisher has the
recorder among its subscribers), activates the simulators (the start of the run), shows
progress from the simulators' diagnostics, returns when they report that the scenario has
finished, and deactivates the simulators at the end.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Dict, List, Optional, Sequence, Union

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hls_common.errors import HlsError
from hls_common import topics
from hls_common.executables import INTERRUPTED_EXIT_CODE
from hls_common.observation_batch import batch_topic

from .lifecycle import STATE_ACTIVE, STATE_INACTIVE, STATE_UNCONFIGURED, LifecycleClient
from .readiness import (
    PER_STEP_TOPICS,
    RECORDED_TOPICS,
    GraphNodeNames,
    per_step_topics,
    start_blockers,
    wait_until_ready,
)
from .run_record import RunProgress

__all__ = ["SupervisorError", "GraphSupervisor", "main", "RECORDED_TOPICS", "PER_STEP_TOPICS"]


#: Wall time between two activation requests to a controller still waiting for gains [s]
#: (each refused request is two transition events on the controller's transition_event).
ACTIVATION_RETRY_S = 0.25


class SupervisorError(HlsError, RuntimeError):
    """The graph did not come up, or the run did not finish."""


def _diag_values(status) -> Dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


class GraphSupervisor(Node):
    """Watches the graph of one run; see the module docstring.

    Parameters
    ----------
    names : GraphNodeNames or sequence of them
        The axes of the graph (one per namespace).
    recorder : bool
        The graph has a recorder: the start waits for its subscriptions too.
    """

    def __init__(
        self,
        names: Union[GraphNodeNames, Sequence[GraphNodeNames]] = GraphNodeNames(),
        recorder: bool = True,
        **kwargs,
    ) -> None:
        super().__init__("supervisor", **kwargs)
        self.axes: List[GraphNodeNames] = [names] if isinstance(names, GraphNodeNames) else list(names)
        self.names = self.axes[0]
        self.recorder = recorder
        #: The slowest axis: its steps and sim time; finished when every simulator is.
        self.progress = RunProgress()
        self._axis_progress = {axis.namespace: RunProgress() for axis in self.axes}
        self._lifecycle = {
            axis.namespace: {role: LifecycleClient(self, axis.fqn(role)) for role in ("sim", "controller")}
            for axis in self.axes
        }
        self._controller_active = {axis.namespace: False for axis in self.axes}
        self._next_activation: Dict[str, float] = {}
        #: Per-topic message counts the recorder reports in its diagnostics.
        self.recorded_counts: Dict[str, int] = {}
        #: Samples of the recorder's ObservationBatch topics (``<topic>_batch``).
        self.recorded_samples: Dict[str, int] = {}
        #: The recorder's report that it stopped recording (a full disk), or None.
        self.recording_stopped: Optional[str] = None
        self._design_params = {
            axis.namespace: self.create_client(GetParameters, f"{axis.fqn('design')}/get_parameters")
            for axis in self.axes
        }
        self.create_subscription(
            DiagnosticArray,
            topics.DIAGNOSTICS,
            self._on_diagnostics,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )

    @property
    def controller_has_gains(self) -> bool:
        """Every controller is active (a controller accepts its activation only with gains)."""
        return all(self._controller_active.values())

    # -- lifecycle ----------------------------------------------------------------------
    def configure(self, timeout_s: float = 30.0) -> None:
        """Configure every simulator and controller (parameters validated, gains requested).

        Raises
        ------
        SupervisorError
            A node's lifecycle services did not appear, or a node refused to configure.
        """
        deadline = time.monotonic() + timeout_s
        for axis in self.axes:
            for role, client in self._lifecycle[axis.namespace].items():
                while not client.ready():
                    if time.monotonic() > deadline:
                        raise SupervisorError(
                            f"{client.target}: no lifecycle services after {timeout_s:.0f} s"
                        )
                    rclpy.spin_once(self, timeout_sec=0.05)
                if client.state() == STATE_UNCONFIGURED and not client.change("configure"):
                    raise SupervisorError(f"{client.target}: configure failed (see its log)")

    def _activate_controllers(self) -> None:
        """Ask each inactive controller to activate, at most every
        :data:`ACTIVATION_RETRY_S`; it refuses until it has gains."""
        now = time.monotonic()
        for axis in self.axes:
            client = self._lifecycle[axis.namespace]["controller"]
            state = client.state()
            if state == STATE_INACTIVE and now >= self._next_activation.get(axis.namespace, 0.0):
                self._next_activation[axis.namespace] = now + ACTIVATION_RETRY_S
                client.change("activate")
                state = client.state()
            self._controller_active[axis.namespace] = state == STATE_ACTIVE

    def finish(self) -> None:
        """Deactivate the simulators: the loop stops, the plant is held.

        The controllers stay active until their processes stop: a deactivated controller
        publishes 0 A at once, a command that answers no measurement, and a run's bag holds
        exactly one command per measurement (what replay and the regression tests count).
        """
        for axis in self.axes:
            client = self._lifecycle[axis.namespace]["sim"]
            if client.state() == STATE_ACTIVE:
                client.change("deactivate")

    # -- graph checks -------------------------------------------------------------------
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        recorder = f"{self.names.recorder}: "
        for status in msg.status:
            name = status.name
            if name.startswith(recorder):
                for kv in status.values:
                    kind, _, topic = kv.key.partition(" ")
                    counts = {"count": self.recorded_counts, "samples": self.recorded_samples}.get(kind)
                    if counts is not None and topic:
                        try:
                            counts[topic] = int(kv.value)
                        except ValueError:
                            pass
                values = _diag_values(status)
                if values.get("recording") == "stopped" and self.recording_stopped is None:
                    # A full disk: the recorder closed its bag; the graph goes on, unless
                    # it asks for the run to stop (on_disk_full: stop_run).
                    self.recording_stopped = status.message
                    if values.get("on_disk_full") == "stop_run":
                        self.progress.stopped = f"{name.rsplit(':', 1)[0]}: {status.message}"
            for axis in self.axes:
                if name.startswith(f"{axis.fqn('sim')}:"):  # progress, from the values
                    progress = self._axis_progress[axis.namespace]
                    values = _diag_values(status)
                    try:
                        progress.sim_time_s = float(values.get("sim_time_s", progress.sim_time_s))
                        progress.steps = int(values.get("step_count", progress.steps))
                    except ValueError:
                        pass
                    if "finished" in status.message.lower():
                        progress.finished = True
                    self._aggregate()
            # rclpy delivers the byte-typed `level` as a one-byte bytes object.
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            if level >= 2:  # ERROR
                self.progress.errors.append(f"{name}: {status.message}")

    def _aggregate(self) -> None:
        axes = list(self._axis_progress.values())
        slowest = min(axes, key=lambda progress: progress.steps)
        self.progress.steps, self.progress.sim_time_s = slowest.steps, slowest.sim_time_s
        self.progress.finished = all(progress.finished for progress in axes)

    def design_revision(self, axis: Optional[GraphNodeNames] = None) -> Optional[int]:
        """The ``design_revision`` of an axis's design node (default: the first axis), or
        None while it is not served."""
        client = self._design_params[(axis or self.names).namespace]
        if not client.service_is_ready():
            return None
        future = client.call_async(GetParameters.Request(names=["design_revision"]))
        rclpy.spin_until_future_complete(self, future, timeout_sec=2.0)
        if not future.done() or future.result() is None or not future.result().values:
            return None
        value = future.result().values[0]
        return int(value.integer_value) if value.type == 2 else None

    def node_parameters(
        self, node: str, timeout_s: float = 5.0, skip: Sequence[str] = ("design_json",)
    ) -> Dict[str, object]:
        """Every parameter of node ``node`` (a fully qualified name, or a name in the root
        namespace) as it is in force (ListParameters + GetParameters).

        ``skip`` leaves out bulky values (the design's JSON, which the bag holds anyway).
        Returns ``{}`` when the node does not answer within ``timeout_s``.
        """
        from rcl_interfaces.srv import ListParameters
        from rclpy.parameter import parameter_value_to_python

        def call(service_type, service, request):
            client = self.create_client(service_type, f"{topics.qualify(node, '/')}/{service}")
            try:
                if not client.wait_for_service(timeout_sec=timeout_s):
                    return None
                future = client.call_async(request)
                rclpy.spin_until_future_complete(self, future, timeout_sec=timeout_s)
                return future.result() if future.done() else None
            finally:
                self.destroy_client(client)

        listed = call(ListParameters, "list_parameters", ListParameters.Request())
        if listed is None:
            return {}
        names = sorted(n for n in listed.result.names if n not in skip)
        got = call(GetParameters, "get_parameters", GetParameters.Request(names=names))
        if got is None:
            return {}
        values = {}
        for name, value in zip(names, got.values):
            plain = parameter_value_to_python(value)
            values[name] = list(plain) if hasattr(plain, "__len__") and not isinstance(plain, str) else plain
        return values

    def missing(self) -> List[str]:
        """What still keeps the run from starting (:func:`~hls_bringup.readiness.start_blockers`,
        and the simulator's pause service)."""
        self._activate_controllers()
        missing = start_blockers(
            self,
            design_served=all(self.design_revision(axis) is not None for axis in self.axes),
            controller_has_gains=self.controller_has_gains,
            names=self.axes,
            recorder=self.recorder,
        )
        for axis in self.axes:
            sim = self._lifecycle[axis.namespace]["sim"]
            if sim.state() != STATE_INACTIVE:
                missing.append(f"{sim.target} is not configured (inactive)")
        return missing

    def wait_ready(self, timeout_s: float = 60.0, settle_s: float = 0.5) -> None:
        """Configure the managed nodes (:meth:`configure`), then block until the graph is
        wired; raise :class:`SupervisorError` with what is missing."""
        self.configure(timeout_s)
        wait_until_ready(
            lambda: rclpy.spin_once(self, timeout_sec=0.05),
            self.missing,
            timeout_s,
            settle_s,
            SupervisorError,
        )

    def resume(self, timeout_s: float = 10.0) -> None:
        """Activate every simulator: the run starts (the first axis, the clock owner, last)."""
        for axis in reversed(self.axes):
            sim = self._lifecycle[axis.namespace]["sim"]
            if not sim.change("activate", timeout_s):
                raise SupervisorError(f"{sim.target}: activate failed (see its log)")

    def wait_finished(
        self, duration_s: float, stall_timeout_s: float = 30.0, show_progress: bool = True, alive=lambda: None
    ) -> RunProgress:
        """Spin until the simulator reports 'finished'. ``alive()`` may raise to abort."""
        last_steps, last_change = -1, time.monotonic()
        start = last_shown = time.monotonic()
        tty = sys.stderr.isatty()
        shown_decile = -1
        while not self.progress.finished and self.progress.stopped is None:
            rclpy.spin_once(self, timeout_sec=0.1)
            alive()
            now = time.monotonic()
            if self.progress.steps != last_steps:
                last_steps, last_change = self.progress.steps, now
            elif now - last_change > stall_timeout_s:
                raise SupervisorError(
                    f"no simulation progress for {stall_timeout_s:.0f} s at "
                    f"t = {self.progress.sim_time_s:.4f} s ({self.progress.steps} steps)"
                )
            if not show_progress:
                continue
            frac = min(self.progress.sim_time_s / duration_s, 1.0) if duration_s > 0 else 0.0
            # A terminal gets a redrawn bar twice a second; a log gets a line per 10 %.
            if tty and now - last_shown >= 0.5:
                last_shown = now
                rate = self.progress.steps / max(now - start, 1e-9)
                sys.stderr.write(
                    f"\r  [{'#' * int(30 * frac):<30}] {100 * frac:5.1f} %  "
                    f"t = {self.progress.sim_time_s:7.3f} s  {self.progress.steps:7d} steps"
                    f"  {rate:7.0f} steps/s "
                )
                sys.stderr.flush()
            elif not tty and int(10 * frac) > shown_decile:
                shown_decile = int(10 * frac)
                sys.stderr.write(
                    f"  {100 * frac:5.1f} %  t = {self.progress.sim_time_s:.3f} s  "
                    f"{self.progress.steps} steps  {now - start:.1f} s\n"
                )
        if show_progress and tty:
            sys.stderr.write("\n")
        return self.progress

    def _recorded(self, topic: str) -> int:
        """Messages of per-step ``topic`` the recorder holds, or samples of its batches."""
        return max(self.recorded_counts.get(topic, 0), self.recorded_samples.get(batch_topic(topic), 0))

    def wait_recorded(
        self, steps: int, timeout_s: float = 60.0, topics: Optional[Sequence[str]] = None
    ) -> Dict[str, int]:
        """Wait until the recorder reports ``steps`` messages on every per-step topic
        (default: :func:`~hls_bringup.readiness.per_step_topics` of the graph's axes), or
        ``steps`` samples on its ``<topic>_batch`` where a node sends it in batches.

        Publishers must stay alive until then: samples a writer has not yet delivered are
        gone when its process exits.
        """
        topics = per_step_topics(self.axes) if topics is None else topics
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.05)
            if self.recording_stopped is not None or all(self._recorded(t) >= steps for t in topics):
                return dict(self.recorded_counts)  # a stopped recorder records no more
        short = {t: self._recorded(t) for t in topics if self._recorded(t) < steps}
        raise SupervisorError(
            f"the recorder holds fewer than {steps} messages after {timeout_s:.0f} s: {short}"
        )


def main(argv: Optional[List[str]] = None) -> int:
    args_in = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in args_in:
        i = args_in.index("--ros-args")
        args_in, ros_args = args_in[:i], args_in[i:]
    parser = argparse.ArgumentParser(prog="supervisor", description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, required=True, help="scenario duration [s]")
    parser.add_argument("--ready-timeout", type=float, default=60.0, help="graph start timeout [s]")
    parser.add_argument(
        "--axes",
        default="",
        metavar="X,Y",
        help="axis names of a graph of several axes (namespaces /X, /Y); "
        f"default: one axis in {topics.DEFAULT_NAMESPACE}",
    )
    args = parser.parse_args(args_in)
    try:
        namespaces = (
            [topics.axis_namespace(a) for a in args.axes.split(",")]
            if args.axes
            else [topics.DEFAULT_NAMESPACE]
        )
    except ValueError as exc:
        parser.error(f"--axes: {exc}")
    rclpy.init(args=["supervisor", *ros_args])
    node = GraphSupervisor([GraphNodeNames(namespace=ns) for ns in namespaces])
    try:
        node.configure(args.ready_timeout)
        node.wait_ready(args.ready_timeout)
        node.resume()
        progress = node.wait_finished(args.duration)
        node.wait_recorded(progress.steps)
        node.finish()
        node.get_logger().info(f"scenario finished: {progress.steps} steps, t = {progress.sim_time_s:.4f} s")
        return 0
    except SupervisorError as exc:
        node.get_logger().error(str(exc))
        return 1
    except KeyboardInterrupt:
        return INTERRUPTED_EXIT_CODE
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
