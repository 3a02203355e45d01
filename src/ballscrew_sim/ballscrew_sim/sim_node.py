"""ROS 2 shell of the simulator: ``ros2 run ballscrew_sim sim_node`` (node ``ballscrew_sim``).

Topics (docs/architecture.md)
-----------------------------
Names are relative to the node's namespace (default ``/ballscrew``).

* publishes ``joint_states`` (sensor_msgs/JointState): name ``ballscrew``,
  position = encoder [m], velocity = measured velocity [m/s], effort = motor force over
  the period that ended at the stamp [N]; stamp = sim time t_k of the sample;
* publishes ``true_state`` (hls_interfaces/PlantState): true position [m], velocity [m/s],
  applied current [A], motor and friction force [N], stuck; same stamp. With
  ``observation_batch_steps`` N > 1 the same samples go out instead as one
  ``true_state_batch`` (hls_interfaces/ObservationBatch) every N steps, and at the latest
  every 0.1 s of wall time, at the finish and when the loop stops
  (:mod:`hls_common.observation_batch`);
* publishes ``/clock`` (rosgraph_msgs/Clock) with t_k, one per step, in lockstep when it
  owns the clock (``publish_clock``; sim time exists only in lockstep; in real time every
  node runs on the wall clock);
* publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) every
  ``diagnostics_period_s`` of wall time, and at once on finish, timeout or a rejected
  command;
* subscribes ``current_command`` (hls_interfaces/CurrentCommand) [A]: a command applies only
  if it answers one of the last ``command_window`` measurements within ``command_timeout_s``
  (so in lockstep exactly one command per measurement, the one stamped with that
  measurement's stamp), and only from the claimed controller (``command_claim.controller``):
  another publisher on the topic is a fault, reported by node name and GID on
  ``/diagnostics`` (ERROR) and in ``true_state``, with 0 A until it is gone
  (:mod:`hls_common.command_claim`). Every applied command passes the soft limits.

Per step the order is /clock, joint_states, true_state: the clock first, so that sim-time
nodes (a streaming reference node) have t_k before the measurement that triggers the
controller; the true state, which only a recorder reads, after it, off the loop's path.

Services: ``~/reset`` (std_srvs/Trigger), ``~/pause`` (std_srvs/SetBool: true pauses).

The stepping rules are in :class:`ballscrew_sim.simulator.SimulatorCore`; this module
only wires parameters, topics, services and timers to it. :class:`SimNode` can be
constructed by other code and added to any executor (composition).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from dataclasses import replace
from typing import Any, Dict, List, Optional, Union

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from hls_interfaces.msg import CurrentCommand, PlantState
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.params import NODE_NAME, PARAMETER_RANGES, default_params_path, load_sim_params
from ballscrew_sim.plant import PlantParameters
from ballscrew_sim.simulator import Outcome, SimSettings, SimulatorCore
from hls_common import topics
from hls_common.command_claim import CommandClaim, publishers_on
from hls_common.errors import HlsError
from hls_common.executors import EXECUTOR_ENV, take_pending
from hls_common.managed_node import ManagedNode
from hls_common.node_main import refuse_unknown_overrides
from hls_common.observation_batch import ObservationPublisher
from hls_common.axis import AXIS_FILE_PARAMETER, node_parameter_comments
from hls_common.parameters import declare_parameters, override_value, parameter_comments
from hls_common.qos import loop_publisher_qos, loop_subscription_qos
from hls_common.realtime import set_realtime_priority
from hls_common.topics import JOINT_NAME

__all__ = ["SimNode", "main"]
_READ_ONLY = (
    "axis_file",
    "mode",
    "control_period_s",
    "executor",
    "realtime_priority",
    "loop_qos",
    "publish_clock",
    "observation_batch_steps",
    "autostart",
    "command_claim.controller",
)
_PENDING_CHECK_S = 0.02  # wall period of the look for commands a missed wake-up left queued


_IMMEDIATE_DIAGNOSTICS_MIN_S = 0.2  # a burst of bad commands yields at most 5 reports/s
#: A first measurement held back this long for unmatched endpoints is logged, with what it
#: waits for, every 5 s: a run that never starts then says why [s].
_HELD_MEASUREMENT_REPORT_S = 2.0


def _joint_state() -> JointState:
    message = JointState()
    message.name = [JOINT_NAME]
    message.position = [0.0]
    message.velocity = [0.0]
    message.effort = [0.0]
    return message


class SimNode(ManagedNode):
    """The ball-screw simulator node.

    Parameters
    ----------
    params_file : str or Path, optional
        Params-file whose values replace the package defaults (``config/sim_node.yaml``)
        as declared defaults; it may list a subset. ``--ros-args --params-file`` and
        ``parameter_overrides`` still override them.
    node_name : str
        Node name (default ``ballscrew_sim``).
    **node_kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    PlantParameterError
        A parameter is non-physical or of the wrong type (the message names it).
    ParameterFileError
        A params-file is unreadable, malformed, or names an unknown parameter.
    """

    def __init__(
        self, params_file: Union[str, Path, None] = None, node_name: str = NODE_NAME, **node_kwargs: Any
    ) -> None:
        super().__init__(node_name, **{"namespace": topics.DEFAULT_NAMESPACE, **node_kwargs})
        try:
            defaults = load_sim_params(params_file, axis_file=override_value(self, AXIS_FILE_PARAMETER))
            self._values = self._declare(defaults)
            refuse_unknown_overrides(self)
            plant_params = PlantParameters.from_ros_params(self._values, strict=True)
            settings = SimSettings.from_ros_params(self._values)
        except HlsError:
            self.destroy_node()  # leave nothing half-built in the caller's context
            raise
        # Lifecycle (as ros2_control's hardware): the loop runs only while active; inactive
        # is paused. ~/pause pauses an active simulator besides (start_paused at start).
        self._active = False
        self._user_paused = settings.start_paused
        self._core = SimulatorCore(plant_params, replace(settings, start_paused=True))
        if settings.mode == "realtime":
            refused = set_realtime_priority(settings.realtime_priority)
            if refused:
                self.get_logger().warning(refused)

        self._clock_msg = Clock()
        self._measurement = _joint_state()
        self._truth = PlantState()
        self._command_sub = self.create_subscription(
            CurrentCommand,
            topics.CURRENT_COMMAND,
            self._on_command,
            loop_subscription_qos(settings.loop_qos, lockstep=settings.mode == "lockstep"),
        )
        loop_qos = loop_publisher_qos(settings.mode == "lockstep")
        # Sim time exists only in lockstep; in real time the nodes run on the wall clock, and
        # a /clock at the loop rate would cost every period a publish that nobody reads.
        # With several axes one simulator owns /clock (publish_clock), so the graph has one time.
        self._clock_pub = (
            self.create_publisher(Clock, topics.CLOCK, loop_qos)
            if settings.mode == "lockstep" and settings.publish_clock
            else None
        )
        # Observation off the loop's path: the true state per step, or in batches of N steps.
        self._truth_out = ObservationPublisher(
            self,
            PlantState,
            topics.PLANT_STATE,
            settings.observation_batch_steps,
            loop_qos,
            RosClock(clock_type=ClockType.STEADY_TIME),
        )
        self._measurement_pub = self.create_publisher(JointState, topics.JOINT_STATES, loop_qos)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)

        self._diagnostics_timer = self.create_timer(settings.diagnostics_period_s, self._publish_diagnostics)
        # The claim on current_command: read from the graph now and then, and again whenever
        # the reader's matched publishers change (hls_common.command_claim).
        self._command_topic = self._command_sub.topic_name
        self._claim = CommandClaim(topics.qualify(settings.claim_controller, self.get_namespace()))
        self._claim_matched = -1
        self._claim_reported = (False, ())
        self._claim_since = 0.0
        self._claim_timer = self.create_timer(
            settings.claim_check_period_s, self._check_claim, clock=RosClock(clock_type=ClockType.STEADY_TIME)
        )
        self._deferred_measurement = False  # first measurement held back until matched
        self._deferred_since = 0.0  # monotonic time it was held back
        self._last_immediate_diagnostics = 0.0
        self._rejected_reported = 0
        self._problems_reported = (0, 0, 0, 0)
        self._refused_reported = (0, 0, 0, 0)
        self._rate_mark = (time.monotonic(), 0)
        if settings.mode == "lockstep":
            self._watchdog = self.create_timer(
                min(_PENDING_CHECK_S, settings.lockstep_timeout_s / 2), self._check_timeout
            )
        else:
            self._tick_timer = self.create_timer(plant_params.control_period_s, self._on_tick)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"{settings.mode} simulator, Ts = {plant_params.control_period_s:g} s, "
            f"{plant_params.substeps} sub-steps, stop after {self._core.stop_step or 'no'} steps"
            f"{', paused' if settings.start_paused else ''}"
        )
        if settings.autostart:
            # `ros2 run` without a lifecycle manager: configure and activate at once.
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise PlantParameterError("autostart", "configure failed (see the log)")
            self.trigger_activate()

    def destroy_node(self) -> None:
        """Publish the true states held (the context is still valid here), then destroy."""
        if self.context.ok():
            self.flush_observations()
        super().destroy_node()

    # --- lifecycle (configure: parameters and plant; activate: the loop runs) -----------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Validate the parameters in force and build the plant at step 0 (paused)."""
        try:
            plant_params = PlantParameters.from_ros_params(self._values, strict=True)
            settings = SimSettings.from_ros_params(self._values)
        except HlsError as exc:
            self.get_logger().error(f"configure: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._core = SimulatorCore(plant_params, replace(settings, start_paused=True))
        self._core.set_claim_fault(self._claim.status.faulted)
        self._deferred_measurement = False
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start (or resume) the loop: the first measurement goes out once every subscriber
        is matched, as for a ~/pause(false)."""
        self._active = True
        self._set_effective_pause()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop stepping: the plant holds its state; a pending measurement stays pending."""
        self._active = False
        self._set_effective_pause()
        self.flush_observations()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured: the plant is rebuilt at the next configure."""
        self._active = False
        self._core.set_paused(True)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._core.set_paused(True)
        self.flush_observations()
        return TransitionCallbackReturn.SUCCESS

    def _set_effective_pause(self) -> None:
        """Paused = inactive or ~/pause(true); resuming waits for matched subscribers."""
        paused = self._user_paused or not self._active
        outcome = self._core.set_paused(paused)
        if outcome == Outcome.MEASURED and not self._subscribers_matched():
            # Discovery can report a subscriber before its reader is matched to our writer;
            # a volatile sample published in between never reaches it. Wait for the match.
            self._deferred_measurement = True
            self._deferred_since = time.monotonic()
        else:
            self._apply(outcome)

    # --- parameters ------------------------------------------------------------------
    def _declare(self, defaults: Dict[str, Any]) -> Dict[str, Any]:
        # Typed, described (config/sim_node.yaml's comments) and ranged descriptors.
        comments = {**parameter_comments(default_params_path()), **node_parameter_comments(NODE_NAME)}
        return declare_parameters(
            self,
            defaults,
            comments=comments,
            ranges=PARAMETER_RANGES,
            read_only=_READ_ONLY,
            error=PlantParameterError,
        )

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changed = {p.name: p.value for p in parameters if p.name in self._values}
        if not changed:
            return SetParametersResult(successful=True)
        candidate = {**self._values, **changed}
        try:
            plant_params = PlantParameters.from_ros_params(candidate, strict=True)
            settings = SimSettings.from_ros_params(candidate)
            outcome = self._core.update(plant_params, settings)
        except HlsError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._values = candidate
        if "command_claim.check_period_s" in changed:
            self._claim_timer.cancel()
            self.destroy_timer(self._claim_timer)
            self._claim_timer = self.create_timer(
                settings.claim_check_period_s,
                self._check_claim,
                clock=RosClock(clock_type=ClockType.STEADY_TIME),
            )
        if "diagnostics_period_s" in changed:
            self._diagnostics_timer.cancel()
            self.destroy_timer(self._diagnostics_timer)
            self._diagnostics_timer = self.create_timer(
                settings.diagnostics_period_s, self._publish_diagnostics
            )
        self._apply(outcome)
        return SetParametersResult(successful=True)

    # --- hot path --------------------------------------------------------------------
    def _on_command(self, message: CurrentCommand) -> None:
        # A reader receives only from the writers it is matched to: one writer, the claim's,
        # means every message is the controller's. A change of the count is a look at the
        # graph before this message is applied.
        matched = self._command_sub.get_publisher_count()
        if matched != self._claim_matched:
            self._check_claim(matched)
        stamp = message.header.stamp
        outcome = self._core.on_command(
            message.current_a,
            stamp.sec * 1_000_000_000 + stamp.nanosec,
            claimed=self._claim.may_apply(matched),
        )
        if outcome == Outcome.MEASURED:
            self._publish_measurement()
        elif outcome:
            self._apply(outcome)
        if self._core.rejected_commands != self._rejected_reported:
            self._report_now()

    def _check_claim(self, matched: Optional[int] = None) -> None:
        """Look at the publishers on current_command; report a fault that begins, changes or
        ends (an ERROR line naming the intruders, and at once on /diagnostics)."""
        if matched is None:
            matched = self._command_sub.get_publisher_count()
        status = self._claim.update(publishers_on(self, self._command_topic), matched)
        self._claim_matched = matched
        self._core.set_claim_fault(status.faulted)
        reported = (status.faulted, status.intruders)
        if reported == self._claim_reported:
            return
        was_faulted = self._claim_reported[0]
        self._claim_reported = reported
        holder = status.holder.describe() if status.holder else "nobody"
        if status.faulted:
            if not was_faulted:
                self._claim_since = time.monotonic()
            action = (
                "applying 0 A until it is gone"
                if self._core.settings.on_intruder == "zero_current"
                else "its commands are applied (command_claim.on_intruder: report_only)"
            )
            self.get_logger().error(
                f"command claim: {status.describe_intruders()} on {self._command_topic}, which "
                f"{self._claim.controller} holds (claim: {holder}); {action}"
            )
        else:
            self.get_logger().warning(
                f"command claim: the other publishers on {self._command_topic} are gone after "
                f"{time.monotonic() - self._claim_since:.2f} s ({self._core.claim_refused_commands} "
                f"commands refused so far); claim: {holder}"
            )
        self._last_immediate_diagnostics = 0.0  # a fault is reported at once, not throttled
        self._report_now()

    def _on_tick(self) -> None:
        if self._deferred_measurement:
            # Real time starts like lockstep: the first measurement waits for every matched
            # subscriber (the recorder above all), and the clock of the loop starts with it.
            self._release_deferred_measurement_when_matched()
            return
        self._apply(self._core.on_tick())

    def _release_deferred_measurement_when_matched(self) -> None:
        if self._core.paused:
            return
        waiting = self._unmatched_endpoints()
        if not waiting:
            self._release_deferred_measurement()
            return
        held_s = time.monotonic() - self._deferred_since
        if held_s >= _HELD_MEASUREMENT_REPORT_S:
            self.get_logger().warning(
                f"first measurement held back for {held_s:.1f} s, waiting for: {'; '.join(waiting)}",
                throttle_duration_sec=5.0,
            )

    def _release_deferred_measurement(self) -> None:
        self._deferred_measurement = False
        self._core.restart_wait()
        self._publish_measurement()

    def _publish_measurement(self) -> None:
        core = self._core
        plant = core.plant
        stamp_ns = core.measurement_stamp_ns  # the stamp a command must carry to answer it
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        clock = self._clock_msg.clock
        clock.sec, clock.nanosec = sec, nanosec
        truth, measurement = self._truth, self._measurement
        for message in (truth, measurement):
            message.header.stamp.sec = sec
            message.header.stamp.nanosec = nanosec
        truth.position_m = plant.position_m
        truth.velocity_m_s = plant.velocity_m_s
        truth.applied_current_a = plant.applied_current_a
        truth.motor_force_n = plant.motor_force_n
        truth.friction_force_n = plant.friction_n
        truth.stuck = bool(plant.stuck)
        truth.command_claim_fault = core.claim_fault
        truth.soft_limited = core.soft_limited
        truth.claim_refused_commands = core.claim_refused_commands
        truth.stale_commands = core.stale_commands
        truth.future_commands = core.future_commands
        truth.foreign_commands = core.foreign_commands
        truth.rejected_commands = core.rejected_commands
        truth.soft_limit_cuts = core.soft_limit_cuts
        measurement.position[0] = core.position_m
        measurement.velocity[0] = core.velocity_m_s
        measurement.effort[0] = plant.motor_force_n
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_msg)
        self._measurement_pub.publish(measurement)
        # Only the recorder and the live view want the truth: after the loop's sample.
        self._truth_out.publish(truth)

    def flush_observations(self) -> None:
        """Publish the true states held in a batch, if any (the finish and a stop call it)."""
        out = getattr(self, "_truth_out", None)  # absent when __init__ failed early
        if out is not None:
            out.flush()

    def _apply(self, outcome: int) -> None:
        if outcome == Outcome.MEASURED:
            self._publish_measurement()
        elif outcome == Outcome.FINISHED:
            self.flush_observations()  # the run's last samples before its 'finished'
            self.get_logger().info(
                f"finished after {self._core.plant.step} steps ({self._core.time_s:.6g} s sim time)"
            )
            self._publish_diagnostics()

    # --- services and timers ---------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.flush_observations()  # the samples before the reset, in a batch of their own
        self._apply(self._core.reset())
        response.success = True
        response.message = (
            f"reset to step 0 at {self._core.plant.position_m:.6g} m"
            f"{' (paused)' if self._core.paused else ''}"
        )
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self._user_paused = bool(request.data)
        self._set_effective_pause()
        response.success = True
        response.message = (
            "paused" if self._user_paused else "running" if self._active else "resumed; inactive (lifecycle)"
        )
        return response

    def _subscribers_matched(self) -> bool:
        """Every subscriber the graph knows of is matched to our publishers at the DDS level."""
        return not self._unmatched_endpoints()

    def _unmatched_endpoints(self) -> List[str]:
        """What is not matched yet, one ``'<topic>: <matched> of <known> ...'`` per topic.

        Every subscriber the graph knows of must be matched to our publishers, with at least
        one on the measurement, and at least one command publisher (the controller): our own
        discovery may lag another node's, and "every known endpoint" is vacuous while we know
        none."""
        waiting = []
        for pub, least in ((self._clock_pub, 0), (self._truth_out.publisher, 0), (self._measurement_pub, 1)):
            if pub is None:
                continue
            matched, known = pub.get_subscription_count(), max(least, self.count_subscribers(pub.topic_name))
            if matched < known:
                waiting.append(f"{pub.topic_name}: {matched} of {known} subscribers matched")
        commands = self._command_sub
        matched, known = commands.get_publisher_count(), max(1, self.count_publishers(commands.topic_name))
        if matched < known:
            waiting.append(f"{commands.topic_name}: {matched} of {known} publishers matched")
        return waiting

    def _check_timeout(self) -> None:
        if self._deferred_measurement:
            self._release_deferred_measurement_when_matched()
            return
        # The EventsExecutor of the rclpy 7.1 wheels occasionally misses a wake-up: a command
        # then sits in the queue and the lockstep loop would stall until the timeout.
        if self._core.pending and take_pending(self._command_sub, self._on_command):
            return
        if self._core.check_timeout():
            republish = self._core.settings.lockstep_republish
            self.get_logger().warning(
                f"no current command for step {self._core.plant.step} within "
                f"{self._core.settings.lockstep_timeout_s:g} s"
                + ("; re-publishing the measurement" if republish else "; still waiting"),
                throttle_duration_sec=5.0,
            )
            if republish:
                self._measurement_pub.publish(self._measurement)
            self._report_now()

    def _report_now(self) -> None:
        now = time.monotonic()
        if now - self._last_immediate_diagnostics >= _IMMEDIATE_DIAGNOSTICS_MIN_S:
            self._last_immediate_diagnostics = now
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        core = self._core
        word, values = core.status()
        now = time.monotonic()
        mark_time, mark_step = self._rate_mark
        if now > mark_time:
            values["steps_per_s"] = f"{(core.plant.step - mark_step) / (now - mark_time):.1f}"
        self._rate_mark = (now, core.plant.step)
        level = DiagnosticStatus.OK
        message = word
        problems = (core.timeouts, core.late_commands, core.missed_deadlines, core.command_timeouts)
        refused = (core.stale_commands, core.future_commands, core.foreign_commands, core.soft_limit_cuts)
        claim = self._claim.status
        values["command_claim"] = (
            claim.holder.describe() if claim.holder else f"none ({self._claim.controller} not seen)"
        )
        values["command_claim_intruders"] = claim.describe_intruders() or "none"
        values["command_claim_faults"] = str(self._claim.faults)
        if claim.faulted:
            level = DiagnosticStatus.ERROR
            message = f"another publisher on {self._command_topic}: {claim.describe_intruders()}; " + (
                "applying 0 A"
                if core.settings.on_intruder == "zero_current"
                else "commands applied (report_only)"
            )
        elif core.rejected_commands != self._rejected_reported:
            level = DiagnosticStatus.ERROR
            if not core.finished:
                message = "rejected non-finite current command"
        elif (
            problems != self._problems_reported
            or core.plant.at_limit != 0
            or refused != self._refused_reported
        ):
            level = DiagnosticStatus.WARN
            if not core.finished:
                message = (
                    "at travel limit"
                    if core.plant.at_limit != 0
                    else "command timeout: applying 0 A"
                    if problems[3] != self._problems_reported[3]
                    else "lockstep timeout"
                    if problems[0] != self._problems_reported[0]
                    else "soft limit: command cut"
                    if refused[3] != self._refused_reported[3]
                    else "refused stamps (stale, future or foreign)"
                    if refused[:3] != self._refused_reported[:3]
                    else "late or missing commands"
                )
        self._rejected_reported = core.rejected_commands
        self._refused_reported = refused
        self._problems_reported = problems
        status = DiagnosticStatus(
            level=level,
            name=f"{self.get_fully_qualified_name()}: simulator",
            message=message,
            hardware_id=JOINT_NAME,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)

    # --- public controls (composition) -----------------------------------------------
    @property
    def core(self) -> SimulatorCore:
        return self._core

    def set_paused(self, paused: bool) -> None:
        """Same as the ``~/pause`` service."""
        self._user_paused = bool(paused)
        self._set_effective_pause()

    def reset(self) -> None:
        """Same as the ``~/reset`` service."""
        self._apply(self._core.reset())


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``sim_node``: spin one :class:`SimNode` until SIGINT/SIGTERM.

    The executor is the ``executor`` parameter, overridden by the environment variable
    ``HLS_EXECUTOR`` (``events`` or ``single_threaded``). Returns 1, after printing the
    reason, when the parameters are invalid; ``--help`` prints the usage and returns 0.
    """
    from hls_common.node_main import run_node

    return run_node(
        args,
        "sim_node",
        "Ball-screw table simulator (node 'ballscrew_sim'): Eq. 1 with Tustin/Stribeck friction, "
        "stick/slip, encoder, current and travel limits. Publishes joint_states, true_state "
        "(relative to the namespace, default /ballscrew), /clock and /diagnostics; subscribes "
        f"current_command [A]; services ~/reset, ~/pause. Executor: parameter 'executor' or environment "
        f"{EXECUTOR_ENV}=events|single_threaded.",
        "config/sim_node.yaml of ballscrew_sim",
        SimNode,
        (HlsError,),
        lambda node: node.core.settings.executor,
    )


if __name__ == "__main__":
    sys.exit(main())
