"""The ``move_to`` action server of the reference node (hls_interfaces/action/MoveTo).

Served in front of the controller: a goal becomes a stamped trajectory on
``reference_trajectory`` (the topic the controller already follows, latched), planned by
:func:`hls_controller.move_profile.plan_move` from the set point the controller follows at
the latest measurement (its position and velocity: a goal that preempts a moving one goes on
from where that one is, without a jump), and judged on the controller's measurements by
:class:`hls_controller.move_to.GoalTracker`. The controller is not touched: any node that
can publish a trajectory could serve this.

One goal is in force per axis:

* a goal is checked first (:func:`~hls_controller.move_to.check_goal`; the limits are read
  from the parameters ``move_to.limit_parameters`` of ``move_to.limits_node`` at each goal);
  a goal that cannot start ends ``REFUSED`` and leaves the goal in force alone;
* a goal that starts preempts the one in force (``ABORTED``, ``ABORT_PREEMPTED``), as do a
  Float64 set point on ``reference``, another node's trajectory and the node's own profile
  (a parameter change);
* a cancel brakes the set point at the goal's acceleration limit and holds where it stops
  (``CANCELED``);
* no measurement for ``move_to.fault_timeout_s`` (steady clock: a simulator or drive that
  died stops sim time too), or an ERROR diagnostic of a node of ``move_to.watched_nodes``,
  is ``ABORT_FAULT``; such a node leaving the active lifecycle state (a deactivated
  controller commands 0 A) is ``ABORT_DRIVE_DISABLED``.

The measurements come from ``controller_state`` (one per update) or, for a controller that
runs its drive in-process, ``loop_samples`` (every period, in batches); both subscriptions,
and those that watch for preemption and faults, exist only while a goal runs, so an idle
reference node takes no 10 kHz topic.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional, Tuple

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import State, TransitionEvent
from rcl_interfaces.srv import GetParameters
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hls_common import topics
from hls_common.observation_batch import batch_topic
from hls_common.stamps import ns_to_s, stamp_to_s
from hls_common.topics import JOINT_NAME
from hls_interfaces.action import MoveTo
from hls_interfaces.msg import ControllerState, LoopSamples, ObservationBatch

from .move_profile import MoveProfile, plan_move, stop_profile
from .move_to import (
    IN_POSITION,
    MOVING,
    REACHED,
    SETTLING,
    GoalRefused,
    GoalTracker,
    MoveToConfig,
    check_goal,
)
from .errors import ReferenceProfileError

__all__ = ["MoveToServer"]

_RESULT = MoveTo.Result
_FEEDBACK_STATE = {
    MOVING: MoveTo.Feedback.MOVING,
    SETTLING: MoveTo.Feedback.SETTLING,
    IN_POSITION: MoveTo.Feedback.IN_POSITION,
}
#: Deep enough that the judge sees every sample of a lockstep run (reliable, like the
#: recorder's); the controller's publisher keeps 10,000 in lockstep, 100 in real time.
_SAMPLES_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: Only trajectories published after the goal started matter (not the latched last one).
_NEW_ONLY_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


@dataclass
class _Sample:
    stamp_s: float
    position_m: float
    reference_m: float
    reference_velocity_m_s: float


@dataclass
class _Goal:
    """One goal being served: its handle, tracker and how it ended."""

    handle: Any
    tracker: Optional[GoalTracker] = None
    profile: Optional[MoveProfile] = None
    start_s: float = math.nan
    done: Future = field(default_factory=Future)
    last_feedback_s: float = -math.inf
    last_state: str = ""

    def finish(self, outcome: int, reason: int = _RESULT.ABORT_NONE, message: str = "") -> None:
        if not self.done.done():
            self.done.set_result((outcome, reason, message))


class MoveToServer:
    """The action server (see the module docstring), owned by the reference node.

    Parameters
    ----------
    node : rclpy.node.Node
        The reference node.
    config : callable returning MoveToConfig
        The node's ``move_to.*`` parameters in force.
    trajectory_output : callable returning bool
        Whether the node publishes trajectories (``output: trajectory``); goals are refused
        while it streams Float64 set points.
    sample_period_s : callable returning float
        Spacing of the points on the accelerating phases [s] (``trajectory_sample_period_s``).
    publish : callable
        Publishes a JointTrajectory on ``reference_trajectory`` (the node's latched publisher).
    """

    def __init__(
        self,
        node,
        config: Callable[[], MoveToConfig],
        trajectory_output: Callable[[], bool],
        sample_period_s: Callable[[], float],
        publish: Callable[[JointTrajectory], None],
    ) -> None:
        self._node = node
        self._config = config
        self._trajectory_output = trajectory_output
        self._sample_period_s = sample_period_s
        self._publish = publish
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._active: Optional[_Goal] = None
        self._pending: List[_Goal] = []  # accepted, not yet started or refused
        self._latest: Optional[_Sample] = None
        self._latest_wall = -math.inf
        self._waiting: List[Future] = []  # futures resolved by the next measurement
        self._own_trajectory: Optional[JointTrajectory] = None
        self._subscriptions: List[Any] = []
        self._fault_timer = None
        self._server = ActionServer(
            node,
            MoveTo,
            topics.MOVE_TO,
            execute_callback=self._execute,
            goal_callback=lambda _request: GoalResponse.ACCEPT,
            cancel_callback=self._on_cancel,
        )

    # -- the goal's life ---------------------------------------------------------------
    async def _execute(self, handle):
        goal = _Goal(handle)
        self._pending.append(goal)
        self._watch(True)
        try:
            problem = await self._start(goal)
            if problem is not None:
                goal.finish(*problem)
            outcome, reason, message = await goal.done
        finally:
            if goal in self._pending:
                self._pending.remove(goal)
            if self._active is goal:
                self._active = None
            self._watch(bool(self._pending or self._active))
        return self._result(goal, handle, outcome, reason, message)

    async def _start(self, goal: _Goal) -> Optional[Tuple[int, int, str]]:
        """Check, plan and start ``goal``; None once it runs, else how it ends."""
        cfg = self._config()
        if not cfg.enabled:
            return _RESULT.REFUSED, _RESULT.ABORT_NONE, "move_to.enabled is false"
        if not self._trajectory_output():
            return (
                _RESULT.REFUSED,
                _RESULT.ABORT_NONE,
                "the reference node streams its profile (output: stream); MoveTo needs output: trajectory",
            )
        request = goal.handle.request
        limits, source = await self._limits(cfg)
        if limits is None:
            return _RESULT.REFUSED, _RESULT.ABORT_NONE, source
        fields = (
            "target_position_m",
            "max_velocity_m_s",
            "max_acceleration_m_s2",
            "tolerance_m",
            "settle_time_s",
            "timeout_s",
        )
        try:
            spec = check_goal({name: getattr(request, name) for name in fields}, limits, cfg.defaults, source)
        except GoalRefused as exc:
            return _RESULT.REFUSED, _RESULT.ABORT_NONE, str(exc)
        sample = await self._next_sample(cfg.fault_timeout_s)
        if goal.done.done():  # canceled or preempted while it waited
            return None
        if sample is None:
            return (
                _RESULT.ABORTED,
                _RESULT.ABORT_FAULT,
                f"no measurement on {self._node.get_namespace()}/{topics.CONTROLLER_STATE} "
                f"or {topics.LOOP_SAMPLES} for {cfg.fault_timeout_s:g} s: the loop is not "
                "running",
            )
        p0, v0 = self._set_point(sample)
        try:
            profile = plan_move(
                p0, v0, spec.target_position_m, spec.max_velocity_m_s, spec.max_acceleration_m_s2
            )
        except ReferenceProfileError as exc:
            return _RESULT.REFUSED, _RESULT.ABORT_NONE, str(exc)
        low, high = profile.extent_m()
        if low < limits[0] or high > limits[1]:
            return (
                _RESULT.REFUSED,
                _RESULT.ABORT_NONE,
                f"braking from the set point's motion ({v0:.6g} m/s) first would reach "
                f"[{low:.9g}, {high:.9g}] m, outside [{limits[0]:.9g}, {limits[1]:.9g}] m "
                f"({source})",
            )
        timeout = spec.timeout_s or (profile.duration_s + spec.settle_time_s + cfg.timeout_margin_s)
        # Every goal accepted before this one and still running, or waiting to start, is
        # preempted by it (a refused goal preempts nothing).
        older = [g for g in self._pending[: self._pending.index(goal)]]
        if self._active is not None:
            older.append(self._active)
        goal.profile, goal.start_s = profile, sample.stamp_s
        goal.tracker = GoalTracker(spec, sample.stamp_s, sample.stamp_s + profile.duration_s, timeout)
        self._pending.remove(goal)
        self._active = goal
        for previous in older:
            previous.finish(
                _RESULT.ABORTED,
                _RESULT.ABORT_PREEMPTED,
                f"preempted by a newer goal to {spec.target_position_m:.9g} m",
            )
        self._publish_profile(profile, sample.stamp_s)
        self._node.get_logger().info(
            f"MoveTo: to {spec.target_position_m:.9g} m from {p0:.9g} m ({v0:.3g} m/s) in "
            f"{profile.duration_s:.4g} s at <= {spec.max_velocity_m_s:g} m/s, "
            f"{spec.max_acceleration_m_s2:g} m/s^2; within {spec.tolerance_m:g} m for "
            f"{spec.settle_time_s:g} s, timeout {timeout:.4g} s"
        )
        return None

    def _set_point(self, sample: _Sample) -> Tuple[float, float]:
        """``(position, velocity)`` of the set point at ``sample``: the trajectory in force
        when it is this node's (its velocity too), else what the controller reports."""
        goal = self._active
        if goal is not None and goal.profile is not None:
            r, v = goal.profile.evaluate(sample.stamp_s - goal.start_s)
            if abs(r - sample.reference_m) <= 1e-9:
                return r, v
        if math.isfinite(sample.reference_m):
            velocity = sample.reference_velocity_m_s
            return sample.reference_m, velocity if math.isfinite(velocity) else 0.0
        return sample.position_m, 0.0

    def _on_cancel(self, handle) -> CancelResponse:
        goal = self._active if self._active is not None and self._active.handle is handle else None
        if goal is None:
            for pending in self._pending:
                if pending.handle is handle:
                    pending.finish(_RESULT.CANCELED, _RESULT.ABORT_NONE, "canceled before it started")
            return CancelResponse.ACCEPT
        assert goal.profile is not None, "an active goal has its profile"
        stamp = self._latest.stamp_s if self._latest is not None else goal.start_s
        position, velocity = goal.profile.evaluate(stamp - goal.start_s)
        acceleration = (
            max(abs(a) for _, a in goal.profile.phases)
            if goal.profile.phases
            else self._config().max_acceleration_m_s2
        )
        stop = stop_profile(position, velocity, acceleration)
        goal.profile, goal.start_s = stop, stamp
        self._publish_profile(stop, stamp)
        goal.finish(
            _RESULT.CANCELED, _RESULT.ABORT_NONE, f"stopped at {stop.target_m:.9g} m and holding there"
        )
        return CancelResponse.ACCEPT

    def _result(self, goal: _Goal, handle, outcome: int, reason: int, message: str):
        tracker = goal.tracker
        position = (
            tracker.last_position_m
            if tracker is not None
            else (self._latest.position_m if self._latest is not None else math.nan)
        )
        target = handle.request.target_position_m
        result = MoveTo.Result(
            outcome=outcome,
            abort_reason=reason,
            message=message,
            final_position_m=position,
            final_error_m=target - position,
            elapsed_s=tracker.elapsed_s if tracker is not None else 0.0,
        )
        if outcome == _RESULT.REACHED:
            handle.succeed()
        elif outcome == _RESULT.CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        log = self._node.get_logger()
        text = (
            f"MoveTo to {target:.9g} m: {_OUTCOME_NAMES.get(outcome, outcome)}"
            f"{': ' + message if message else ''} (final error {result.final_error_m:.3g} m)"
        )
        if outcome in (_RESULT.REACHED, _RESULT.CANCELED):
            log.info(text)
        else:
            log.warning(text)
        return result

    # -- what ends a goal --------------------------------------------------------------
    def preempt(self, why: str) -> None:
        """End the goal in force as preempted (the node's own profile, another source)."""
        if self._active is not None:
            self._active.finish(_RESULT.ABORTED, _RESULT.ABORT_PREEMPTED, why)

    def _on_measurement(self, sample: _Sample) -> None:
        self._latest = sample
        self._latest_wall = time.monotonic()
        waiting, self._waiting = self._waiting, []
        for future in waiting:
            if not future.done():
                future.set_result(sample)
        goal = self._active
        if goal is None or goal.tracker is None or goal.done.done():
            return
        outcome = goal.tracker.update(sample.stamp_s, sample.position_m, sample.reference_m)
        self._feedback(goal, sample.stamp_s, force=outcome is not None)
        if outcome == REACHED:
            spec = goal.tracker.spec
            goal.finish(
                _RESULT.REACHED,
                _RESULT.ABORT_NONE,
                f"within {spec.tolerance_m:g} m for {spec.settle_time_s:g} s",
            )
        elif outcome is not None:
            goal.finish(
                _RESULT.TIMED_OUT,
                _RESULT.ABORT_NONE,
                f"not within {goal.tracker.spec.tolerance_m:g} m for "
                f"{goal.tracker.spec.settle_time_s:g} s after {goal.tracker.timeout_s:.4g} "
                "s; holding the target",
            )

    def _feedback(self, goal: _Goal, stamp_s: float, force: bool = False) -> None:
        tracker = goal.tracker
        assert tracker is not None, "feedback is for an active goal, which has its tracker"
        period = self._config().feedback_period_s
        if not (force or tracker.state != goal.last_state or stamp_s - goal.last_feedback_s >= period):
            return
        goal.last_feedback_s, goal.last_state = stamp_s, tracker.state
        goal.handle.publish_feedback(
            MoveTo.Feedback(
                state=_FEEDBACK_STATE[tracker.state],
                position_m=tracker.last_position_m,
                reference_m=tracker.last_reference_m,
                error_m=tracker.error_m,
                elapsed_s=tracker.elapsed_s,
            )
        )

    def _on_controller_state(self, msg: ControllerState) -> None:
        self._on_measurement(
            _Sample(
                stamp_to_s(msg.header.stamp.sec, msg.header.stamp.nanosec),
                msg.feedback_position_m,
                msg.reference_m,
                msg.reference_velocity_m_s,
            )
        )

    def _on_controller_state_batch(self, msg: ObservationBatch) -> None:
        # A controller with observation_batch_steps > 1: its states, N at a time.
        fields = list(msg.fields)
        width = len(fields)
        y, r, rv = (fields.index(n) for n in ("feedback_position_m", "reference_m", "reference_velocity_m_s"))
        values = msg.values
        for k, stamp_ns in enumerate(msg.stamp_ns):
            row = k * width
            self._on_measurement(
                _Sample(ns_to_s(stamp_ns), values[row + y], values[row + r], values[row + rv])
            )

    def _on_loop_samples(self, msg: LoopSamples) -> None:
        # The drive loop's controller is stepped at k·Ts: the stamps of its trajectories.
        for k, y, r, rv in zip(msg.period, msg.position_m, msg.reference_m, msg.reference_velocity_m_s):
            self._on_measurement(_Sample(int(k) * msg.period_s, y, r, rv))

    def _on_reference(self, _msg: Float64) -> None:
        self.preempt(f"preempted by a set point on {self._node.get_namespace()}/{topics.REFERENCE}")

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        if msg != self._own_trajectory:
            self.preempt(
                "preempted by another node's trajectory on "
                f"{self._node.get_namespace()}/{topics.REFERENCE_TRAJECTORY}"
            )

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        goal = self._active
        if goal is None:
            return
        prefixes = [f"{self._qualified(name)}:" for name in self._config().watched_nodes]
        for status in msg.status:
            if status.level == DiagnosticStatus.ERROR and status.name.startswith(tuple(prefixes)):
                goal.finish(_RESULT.ABORTED, _RESULT.ABORT_FAULT, f"{status.name}: {status.message}")
                return

    def _on_transition(self, node: str, msg: TransitionEvent) -> None:
        if self._active is not None and msg.goal_state.id != State.PRIMARY_STATE_ACTIVE:
            self._active.finish(
                _RESULT.ABORTED,
                _RESULT.ABORT_DRIVE_DISABLED,
                f"{self._qualified(node)} left the active state "
                f"({msg.transition.label or msg.goal_state.label}): the drive "
                "holds 0 A",
            )

    def _check_faults(self) -> None:
        timeout = self._config().fault_timeout_s
        silent = time.monotonic() - self._latest_wall
        if self._active is not None and silent > timeout:
            self._active.finish(
                _RESULT.ABORTED,
                _RESULT.ABORT_FAULT,
                f"no measurement for {silent:.3g} s (> move_to.fault_timeout_s "
                f"{timeout:g} s): the simulator or the drive stopped",
            )

    # -- plumbing ----------------------------------------------------------------------
    def _qualified(self, name: str) -> str:
        return topics.qualify(name, self._node.get_namespace())

    def _publish_profile(self, profile: MoveProfile, start_s: float) -> None:
        times, positions, velocities = profile.points(self._sample_period_s())
        start_ns = max(1, int(round(start_s * 1e9)))  # 0 would mean "at the next measurement"
        msg = JointTrajectory(joint_names=[JOINT_NAME])
        msg.header.stamp = Time(sec=start_ns // 1_000_000_000, nanosec=start_ns % 1_000_000_000)
        points = []
        for t, p, v in zip(times, positions, velocities):
            ns = int(round(t * 1e9))
            points.append(
                JointTrajectoryPoint(
                    positions=[p],
                    velocities=[v],
                    time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                )
            )
        msg.points = points
        self._own_trajectory = msg
        self._publish(msg)

    async def _limits(self, cfg: MoveToConfig) -> Tuple[Optional[Tuple[float, float]], str]:
        """``((low, high), source)`` read from the limits node, or ``(None, why not)``."""
        node_name = self._qualified(cfg.limits_node)
        names = list(cfg.limit_parameters)
        source = f"{node_name}'s {', '.join(names)}"
        client = self._node.create_client(GetParameters, f"{node_name}/get_parameters")
        try:
            deadline = time.monotonic() + cfg.limits_timeout_s
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    return None, (
                        f"the limits are not known: {node_name} does not answer for "
                        f"its parameters {', '.join(names)}"
                    )
                await self._sleep(0.05)
            response = await self._with_timeout(
                client.call_async(GetParameters.Request(names=names)), max(deadline - time.monotonic(), 0.1)
            )
            if response is None or len(response.values) != 2:
                return None, f"the limits are not known: {node_name} did not answer in time"
            values = [parameter_value_to_python(v) for v in response.values]
            if (
                not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in values
                )
                or values[0] >= values[1]
            ):
                return None, f"the limits are not usable: {source} = {values!r}"
            return (float(values[0]), float(values[1])), source
        finally:
            self._node.destroy_client(client)

    async def _next_sample(self, timeout_s: float) -> Optional[_Sample]:
        future = Future()
        self._waiting.append(future)
        return await self._with_timeout(future, timeout_s)

    def _with_timeout(self, future: Future, timeout_s: float) -> Future:
        """A future that has ``future``'s result, or None after ``timeout_s`` (steady clock)."""
        out = Future()
        timer = None

        def finish(value) -> None:
            if timer is not None:
                self._node.destroy_timer(timer)
            if not out.done():
                out.set_result(value)

        timer = self._node.create_timer(timeout_s, lambda: finish(None), clock=self._steady)
        future.add_done_callback(lambda f: finish(f.result()))
        return out

    def _sleep(self, seconds: float) -> Future:
        return self._with_timeout(Future(), seconds)

    def _watch(self, on: bool) -> None:
        """Create (or destroy) the subscriptions and the fault timer a running goal needs."""
        node = self._node
        if on and not self._subscriptions:
            subs = [
                node.create_subscription(
                    ControllerState, topics.CONTROLLER_STATE, self._on_controller_state, _SAMPLES_QOS
                ),
                node.create_subscription(
                    ObservationBatch,
                    batch_topic(topics.CONTROLLER_STATE),
                    self._on_controller_state_batch,
                    _SAMPLES_QOS,
                ),
                node.create_subscription(
                    LoopSamples, topics.LOOP_SAMPLES, self._on_loop_samples, _SAMPLES_QOS
                ),
                node.create_subscription(Float64, topics.REFERENCE, self._on_reference, _NEW_ONLY_QOS),
                node.create_subscription(
                    JointTrajectory, topics.REFERENCE_TRAJECTORY, self._on_trajectory, _NEW_ONLY_QOS
                ),
                node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 50),
            ]
            for watched in self._config().watched_nodes:
                subs.append(
                    node.create_subscription(
                        TransitionEvent,
                        f"{watched}/transition_event",
                        lambda msg, name=watched: self._on_transition(name, msg),
                        10,
                    )
                )
            self._subscriptions = subs
            self._latest, self._latest_wall = None, time.monotonic()
            self._fault_timer = node.create_timer(0.05, self._check_faults, clock=self._steady)
        elif not on and self._subscriptions:
            for sub in self._subscriptions:
                node.destroy_subscription(sub)
            self._subscriptions = []
            node.destroy_timer(self._fault_timer)
            self._fault_timer = None

    def destroy(self) -> None:
        """End every goal and remove the server (before the node is destroyed)."""
        for goal in [*self._pending, *([self._active] if self._active else [])]:
            goal.finish(_RESULT.ABORTED, _RESULT.ABORT_FAULT, "the reference node stops")
        self._watch(False)
        self._server.destroy()


_OUTCOME_NAMES = {
    _RESULT.REACHED: "reached",
    _RESULT.TIMED_OUT: "timed out",
    _RESULT.REFUSED: "refused",
    _RESULT.ABORTED: "aborted",
    _RESULT.CANCELED: "canceled",
}
