"""``controller_node`` (node ``hls_controller``): the loop-shaping controller as a ROS 2 node.

Thin shell around :class:`hls_controller.runtime.ControllerRuntime`:

* topic and service names relative to the node's namespace (default ``/ballscrew``);
* one update per ``joint_states`` message (event-driven: the same in lockstep sim time and
  in real time), publishing ``current_command`` (hls_interfaces/CurrentCommand: the current
  [A], stamped with the measurement it answers) and ``controller_state``
  (hls_interfaces/ControllerState: reference, feedback, error, output and what the
  controller has beyond them);
* references from ``reference`` (Float64 [m]) from any publisher, or a stamped trajectory
  on ``reference_trajectory`` (trajectory_msgs/JointTrajectory, joint ``ballscrew``,
  positions and velocities, transient local), evaluated at each measurement stamp
  (:mod:`hls_controller.trajectory`); the later of the two kinds replaces the other;
* the controller in force on ``controller_record`` (hls_interfaces/ControllerRecord,
  transient local): its parameters and gains, what offline replay rebuilds it from;
* gains from the design node (one ``GetParameters`` call per revision, triggered by
  ``design_revision`` on ``/parameter_events``), from its own ``controller.*``
  parameters, from a design JSON file, or the PID rule (``gains_source``), by the rules of
  :mod:`hls_controller.gains_acquisition`; new gains are switched bumplessly at the next
  update; without gains it commands 0 A and says why;
* services ``~/reset`` (std_srvs/Trigger) and ``~/hold`` (std_srvs/SetBool);
* a wall-clock watchdog (real time only) that commands 0 A when measurements stop;
* software position limits (``soft_limits.*``): references beyond them refused, and near
  them an outward command cut by the braking envelope (:mod:`hls_common.soft_limits`);
* a watch on ``current_command`` (:mod:`hls_controller.command_guard`): a second controller
  that finds the first withdraws, and a later intruder makes this one hold 0 A; the
  publishers of the references are counted;
* with ``drive.plugin`` set, no measurement topic: the node runs the loop itself with that
  drive in a thread of its own (:mod:`hls_controller.drive_loop`, as ros2_control's
  controller manager runs its hardware) and publishes every period on ``loop_samples``
  (hls_interfaces/LoopSamples) in batches, and the drive's state with each batch on
  ``drive_state`` (hls_interfaces/DriveState: CiA 402 state, latched fault, bus counters); a
  latched drive fault stops the loop (0 A) until ``~/fault_reset`` (std_srvs/Trigger), never
  automatically;
* ``/diagnostics`` with loop timing, saturation, rejected references and gains state.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rcl_interfaces.srv import GetParameters
from rclpy.client import Client
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.publisher import Publisher
from rclpy.qos import qos_profile_parameter_events
from rclpy.task import Future
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from hls_interfaces.msg import ControllerRecord, ControllerState, CurrentCommand, DriveState, LoopSamples
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from hls_common import topics
from hls_common.command_claim import publishers_on
from hls_common.errors import HlsError
from hls_common.executors import take_pending
from hls_common.managed_node import ManagedNode
from hls_common.node_main import refuse_unknown_overrides
from hls_common.observation_batch import ObservationPublisher
from hls_common.axis import AXIS_FILE_PARAMETER, node_parameter_comments
from hls_common.parameters import declare_parameters, override_value, parameter_comments
from hls_common.qos import DATA_QOS, LATCHED_QOS, loop_publisher_qos, loop_subscription_qos
from hls_common.realtime import set_realtime_priority
from hls_common.stamps import stamp_to_s
from hls_common.topics import JOINT_NAME

from . import controller_record
from . import drive_state
from . import controller_state as cs
from . import hybrid_integrator
from .anti_windup import observer_gain
from .command_guard import INTRUDER, WITHDRAW, CommandGuard, own_gids, reference_publishers
from .controller_config import (
    CONTROLLER_NODE_NAME,
    CONTROLLER_RANGES,
    ControllerNodeConfig,
    default_params,
    default_params_path,
    drive_clock_problem,
)
from .drive import load_drive
from .drive_loop import DriveLoop
from .realtime_loop import RuntimeLock
from .errors import ControllerConfigError, ControllerError, SampleTimeMismatch
from .gains import CONTROLLER_GAIN_PARAMETERS, gains_from_params
from .gains_acquisition import ApplyGains, GainsAcquisition, Log, PublishDiagnostics, SendRequest
from .runtime import ControllerRuntime
from .set_point_subscription import SetPointSubscription
from .trajectory import ReferenceTrajectory, TrajectoryError

__all__ = ["ControllerNode", "main"]

#: Parameters that only take effect at start-up.
_FIXED_AFTER_START = (
    "axis_file",
    "realtime_priority",
    "loop_qos",
    "observation_batch_steps",
    "executor",
    "control_period_s",
    "autostart",
    "drive.plugin",
    "drive.params_file",
    "drive.compiled",
    "drive.publish_period_s",
    "drive.buffer_s",
    "drive.wake_ahead_s",
    "drive.gil_switch_interval_s",
    "command_claim.check_period_s",
)
#: The standalone gains (gains_source: parameters) have no defaults: their types and words.
_GAIN_PARAMETER_TYPES = {
    **{f"controller.{m}": Parameter.Type.DOUBLE_ARRAY for m in "abcd"},
    **{f"controller.n_{k}": Parameter.Type.INTEGER for k in ("states", "inputs", "outputs")},
    "controller.sample_time": Parameter.Type.DOUBLE,
}
_GAIN_PARAMETER_DESCRIPTIONS = {
    **{
        f"controller.{m}": f"standalone gains (gains_source: parameters): {m.upper()}, row-major"
        for m in "abcd"
    },
    **{
        f"controller.n_{k}": f"standalone gains (gains_source: parameters): number of {k}"
        for k in ("states", "inputs", "outputs")
    },
    "controller.sample_time": "standalone gains (gains_source: parameters): their sample time [s]",
}


class ControllerNode(ManagedNode):
    """The controller node (see the module docstring).

    Parameters
    ----------
    params_file : str or Path, optional
        Params file whose values replace the package's defaults
        (``config/controller_node.yaml``) as declared defaults; it may list a subset.
        ``--params-file`` and ``parameter_overrides`` still override them.
    node_name : str
        Default ``hls_controller``.
    **node_kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    HlsError
        A start-up parameter or params file is invalid (the message names it).
    """

    def __init__(
        self,
        params_file: Union[str, Path, None] = None,
        node_name: str = CONTROLLER_NODE_NAME,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(node_name, **{"namespace": topics.DEFAULT_NAMESPACE, **node_kwargs})
        self._read_parameters(params_file)
        cfg = self._config
        self._runtime = self._new_runtime()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

        self._create_loop_interfaces(cfg)
        self._create_drive_interfaces(cfg)
        self._create_reference_interfaces()
        self._init_bookkeeping(cfg)
        self._create_timers(cfg)
        self.get_logger().info(
            f"controller: gains_source {cfg.gains_source}, limit {cfg.options.current_limit_a:g} A, "
            f"anti-windup {cfg.options.anti_windup}, feed-forward "
            f"{'on' if cfg.options.feedforward.enabled else 'off'}, watchdog "
            f"{self._watchdog_state()}"
        )
        self._autostart = bool(self.get_parameter("autostart").value)
        self._configuring = False
        if self._autostart:
            # `ros2 run` without a lifecycle manager: configure at once, activate with gains.
            self.trigger_configure()
            self._activate_when_ready()

    def _new_runtime(self) -> ControllerRuntime:
        """A fresh runtime for the config in force (no gains, no reference, counters at 0)."""
        cfg = self._config
        return ControllerRuntime(
            cfg.options,
            *cfg.reference_range,
            cfg.use_reference_velocity,
            cfg.bumpless,
            control_period_s=cfg.control_period_s,
        )

    def _read_parameters(self, params_file: Union[str, Path, None]) -> None:
        """Declare every parameter (typed, ranged, described) and read the config; on a bad
        value the node is destroyed, so nothing half-built stays in the caller's context."""
        defaults = default_params(
            CONTROLLER_NODE_NAME, params_file, axis_file=override_value(self, AXIS_FILE_PARAMETER)
        )
        gains_parameters = {name: None for name in CONTROLLER_GAIN_PARAMETERS if name not in defaults}
        try:
            # Typed, described (config/controller_node.yaml's comments) and ranged.
            declare_parameters(
                self,
                {**defaults, **gains_parameters},
                comments={
                    **parameter_comments(default_params_path(CONTROLLER_NODE_NAME)),
                    **node_parameter_comments(CONTROLLER_NODE_NAME),
                },
                ranges=CONTROLLER_RANGES,
                read_only=_FIXED_AFTER_START,
                types=_GAIN_PARAMETER_TYPES,
                descriptions=_GAIN_PARAMETER_DESCRIPTIONS,
            )
        except HlsError:
            self.destroy_node()
            raise
        self._names = list(defaults) + list(gains_parameters)
        try:
            refuse_unknown_overrides(self)
            self._config = ControllerNodeConfig.from_params(self._values())
            self._sim_time = bool(self.get_parameter("use_sim_time").value)
            problem = drive_clock_problem(self._config.drive, self._sim_time)
            if problem is not None:
                raise ControllerConfigError(problem)
        except HlsError:
            self.destroy_node()  # leave nothing half-built in the caller's context
            raise

    def _create_loop_interfaces(self, cfg: ControllerNodeConfig) -> None:
        """The loop's topics: the command, the state, diagnostics, the record, the measurement."""
        self._command = CurrentCommand()
        self._state_msg = ControllerState()
        loop_qos = loop_publisher_qos(lockstep=self._sim_time)
        self._command_qos = loop_qos
        self._command_topic = self.resolve_topic_name(topics.CURRENT_COMMAND)
        self._guard = CommandGuard(cfg.claim_refuse_within_s)
        self._command_pub: Optional[Publisher] = None
        if not cfg.drive.enabled:  # with a drive in this process there is no command topic
            self._create_command_publisher()
        # Observation off the loop's path: the state per update, or in batches of N updates.
        self._state_out = ObservationPublisher(
            self, ControllerState, topics.CONTROLLER_STATE, cfg.observation_batch_steps, loop_qos, self._wall
        )
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self._record_pub = self.create_publisher(ControllerRecord, topics.CONTROLLER_RECORD, LATCHED_QOS)
        # With a drive in this process (drive.plugin) nothing is measured over a topic, and no
        # timer of the measurement path (pending take, watchdog) wakes the executor thread: each
        # wake-up takes the interpreter from the drive loop's thread for a while.
        self._measurement_sub = (
            None
            if cfg.drive.enabled
            else self.create_subscription(
                JointState,
                topics.JOINT_STATES,
                self._on_measurement,
                loop_subscription_qos(cfg.loop_qos, lockstep=self._sim_time),
            )
        )

    def _create_drive_interfaces(self, cfg: ControllerNodeConfig) -> None:
        """With a drive in this process: its lock, priority and topics; the pending-take timer
        without one."""
        # Taken by the drive loop's thread around each update (a compiled block: around the
        # block, which ends when asked), and here around every change of the runtime (gains,
        # references, options, reset, hold); uncontended without a drive.
        self._runtime_lock = RuntimeLock()
        self._drive_loop: Optional[DriveLoop] = None
        self._loop_samples_pub: Optional[Publisher] = None
        self._loop_samples_timer: Optional[Timer] = None
        if not self._sim_time:
            priority = cfg.realtime_priority
            if cfg.drive.enabled and priority > 1:
                priority -= 1  # the drive loop's own thread gets realtime_priority, above the rest
            refused = set_realtime_priority(priority)
            if refused:
                self.get_logger().warning(refused)
        self._drive_state_pub: Optional[Publisher] = None
        self._drive_state_msg = DriveState()
        self._drive_faulted = False  # the loop stopped on a drive fault while active
        if cfg.drive.enabled:
            self._loop_samples_pub = self.create_publisher(LoopSamples, topics.LOOP_SAMPLES, DATA_QOS)
            self._drive_state_pub = self.create_publisher(DriveState, topics.DRIVE_STATE, DATA_QOS)
        # The EventsExecutor of the rclpy 7.1 wheels occasionally misses a wake-up; in lockstep
        # a measurement left queued would stall the loop, so look for one now and then.
        if self._measurement_sub is not None:
            self._pending_timer = self.create_timer(
                0.02, self._take_pending_measurements, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def _create_reference_interfaces(self) -> None:
        """Set points, trajectories, parameter events and the node's services."""
        # Volatile and latched publishers alike; a latched one's last set point reaches a
        # controller that starts after it published (hls_controller.set_point_subscription).
        self._set_points = SetPointSubscription(self, self._on_reference)
        self.create_subscription(
            JointTrajectory, topics.REFERENCE_TRAJECTORY, self._on_trajectory, LATCHED_QOS
        )
        self.create_subscription(
            ParameterEvent, topics.PARAMETER_EVENTS, self._on_parameter_event, qos_profile_parameter_events
        )
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/hold", self._on_hold)
        self.create_service(Trigger, "~/fault_reset", self._on_fault_reset)

    def _init_bookkeeping(self, cfg: ControllerNodeConfig) -> None:
        """Gains acquisition, the watchdog, the command claim and the lifecycle flags."""
        self._joint_index = 0
        self._gains = GainsAcquisition(cfg, namespace=self.get_namespace())
        self._gains_client: Optional[Client] = None
        self._request_future: Optional[Future] = None
        self._watchdog_tripped = False
        self._last_measurement_wall: Optional[float] = None
        # When the first gains were installed: the watchdog counts silence from then at the
        # earliest, since a gap before (a simulator starved while the design node computed, or
        # measurements queued behind the gains fetch) ended no command.
        self._watchdog_armed_wall: Optional[float] = None
        self._window = _Window()
        # The claim on current_command and the references' publishers (command_guard).
        self._claim_fault = False  # an intruder on current_command: 0 A held
        self._claim_since = 0.0
        self._withdrawn = ""  # why this controller withdrew its command publisher
        self._reference_publishers: tuple = (0, [])
        self._soft_limit_cuts = 0
        self._last_measurement_stamp = None

        # Lifecycle, as a ros2_control controller: unconfigured, it answers nothing;
        # configured, it acquires gains and answers every measurement with 0 A; active
        # (only with gains), it runs the loop; deactivated, it commands 0 A and holds.
        self._configured = False
        self._active = False

    def _create_timers(self, cfg: ControllerNodeConfig) -> None:
        """Gains retries, diagnostics, the watchdog and the claim check (on the wall clock), and
        the parameter callbacks."""
        self._retry_timer = self.create_timer(cfg.gains_retry_period_s, self._retry_gains, clock=self._wall)
        self._diagnostics_timer = self.create_timer(
            cfg.diagnostics_period_s, self._publish_diagnostics, clock=self._wall
        )
        if self._measurement_sub is not None:
            self._watchdog_timer = self.create_timer(0.01, self._check_watchdog, clock=self._wall)
        self._claim_timer = self.create_timer(
            cfg.claim_check_period_s, self._check_command_topic, clock=self._wall
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Validate the parameters in force and start acquiring gains."""
        try:
            self._config = ControllerNodeConfig.from_params(self._values())
        except HlsError as exc:
            self.get_logger().error(f"configure: {exc}")
            return TransitionCallbackReturn.FAILURE
        if self._config.drive.enabled and self._drive_loop is None:
            try:
                self._drive_loop = self._build_drive_loop()
            except HlsError as exc:  # a DriveError or a controller parameter
                self.get_logger().error(f"configure: {exc}")
                return TransitionCallbackReturn.FAILURE
        if not self._config.drive.enabled:
            if self._command_pub is None:
                self._create_command_publisher()
            else:
                self._guard.restart(time.monotonic())
            if self._check_command_topic() == WITHDRAW:
                return TransitionCallbackReturn.FAILURE
            self._withdrawn = ""
        self._configured = True
        self._configuring = True  # gains found at once are activated after the transition
        try:
            self._acquire_gains()
        finally:
            self._configuring = False
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Run the loop; refused (stays inactive) while there are no gains."""
        if self._runtime.gains is None:
            # A manager asks again until the gains are in: a wait, not a fault.
            self.get_logger().info(
                f"activate: no gains yet ({self._gains.problem}); staying inactive at 0 A",
                throttle_duration_sec=2.0,
            )
            return TransitionCallbackReturn.FAILURE
        if self._runtime.counters.updates > 0:
            with self._runtime_lock:
                self._runtime.initialise_command(0.0)  # bumpless from the 0 A it held
        self._active = True
        if self._drive_loop is not None:
            self._drive_loop.start()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """0 A at once, and 0 A for every measurement until activated again."""
        self._active = False
        if self._drive_loop is not None:
            self._stop_drive_loop()  # the drive holds 0 A
        else:
            self._publish_hold_command(self.get_clock().now().to_msg())
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured: the gains are dropped; nothing is answered."""
        self._active = self._configured = False
        self._request_future = None
        if self._drive_loop is not None:
            self._stop_drive_loop()
            self._drive_loop.close()  # the drive's bus and threads
            self._soft_limit_cuts += self._drive_loop.timing.soft_limit_cuts
            self._drive_loop = None  # a new configure builds the drive afresh
        self._runtime = self._new_runtime()
        self._gains = GainsAcquisition(self._config, namespace=self.get_namespace())
        self._watchdog_armed_wall = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._drive_loop is not None:
            self._stop_drive_loop()
        elif self._configured:
            self._publish_hold_command(self.get_clock().now().to_msg())
        self._active = self._configured = False
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self) -> None:
        """Stop the drive loop's thread (the drive holds 0 A) before the node goes."""
        # Also called by __init__ on a refused parameter, before the loop's attribute exists.
        loop = getattr(self, "_drive_loop", None)
        if loop is not None:
            self._stop_drive_loop()
            loop.close()
            self._drive_loop = None
        if self.context.ok():
            self.flush_observations()  # the states held, while the context is still valid
        super().destroy_node()

    # -- the drive loop (drive.plugin) ----------------------------------------------------
    def _build_drive_loop(self) -> DriveLoop:
        cfg = self._config
        drive = load_drive(
            cfg.drive.plugin, control_period_s=cfg.control_period_s, params_file=cfg.drive.params_file
        )
        loop = DriveLoop(
            drive,
            self._runtime,
            self._runtime_lock,
            self._loop_samples_pub,
            lambda: self.get_clock().now().to_msg(),
            buffer_s=cfg.drive.buffer_s,
            wake_ahead_s=cfg.drive.wake_ahead_s,
            compiled=cfg.drive.compiled,
            gil_switch_interval_s=cfg.drive.gil_switch_interval_s,
            realtime_priority=cfg.realtime_priority,
            warn=self.get_logger().warning,
            soft_limits=cfg.soft_limits,
        )
        if self._loop_samples_timer is None:
            self._loop_samples_timer = self.create_timer(
                cfg.drive.publish_period_s, self._publish_loop_samples, clock=self._wall
            )
        form = (
            "compiled, off the interpreter"
            if loop.compiled
            else "in Python" + (" (the drive offers no compiled read/write)" if cfg.drive.compiled else "")
        )
        self.get_logger().info(
            f"drive {cfg.drive.plugin!r}: the loop runs in this process every "
            f"{cfg.control_period_s:g} s ({form}; realtime_priority {cfg.realtime_priority}), "
            f"periods on {topics.LOOP_SAMPLES} every {cfg.drive.publish_period_s:g} s"
        )
        return loop

    def _stop_drive_loop(self) -> None:
        loop = self._drive_loop
        assert loop is not None, "only called while the node has a drive loop"
        loop.stop()
        loop.publish()  # the periods since the last timer: nothing of the run is lost
        self._publish_drive_state()  # disabled: the last state of the run

    def _publish_loop_samples(self) -> None:
        loop = self._drive_loop
        if loop is None:
            return
        loop.publish()
        if loop.error is not None and self._active:
            error, loop.error = loop.error, None
            self.get_logger().error(
                f"drive loop stopped: {type(error).__name__}: {error}; "
                "the drive holds 0 A (~/fault_reset clears a drive fault)"
            )
            self._active = False
            self._drive_faulted = True
            self._publish_diagnostics()
        self._publish_drive_state()

    def _publish_drive_state(self) -> None:
        loop = self._drive_loop
        if loop is None or self._drive_state_pub is None:
            return
        drive_state.fill_drive_state(
            self._drive_state_msg,
            loop.drive.status(),
            joint_name=loop.drive.joint_name,
            plugin=self._config.drive.plugin,
            stamp=self.get_clock().now().to_msg(),
        )
        self._drive_state_pub.publish(self._drive_state_msg)

    def _on_fault_reset(self, request, response):
        """Clear a latched drive fault (the request is the rising edge); re-enable the drive
        and run the loop again when the controller is active."""
        loop = self._drive_loop
        response.success = False
        if loop is None:
            response.message = (
                "no drive in this process (drive.plugin is empty)"
                if not self._config.drive.enabled
                else "not configured"
            )
            return response
        status = loop.drive.status()
        if not status.faulted:
            response.success = True
            response.message = f"no fault latched (drive {status.state}): nothing to reset"
            return response
        if loop.running:
            loop.stop()  # the loop has seen the fault: its thread is ending
        try:
            loop.drive.fault_reset()
        except HlsError as exc:
            response.message = f"fault reset refused: {exc}"
            self.get_logger().error(response.message)
            self._publish_drive_state()
            return response
        text = f"fault {status.error_code:#06x} ({status.fault}) cleared"
        if self._drive_faulted and self._runtime.gains is not None:
            with self._runtime_lock:
                self._runtime.initialise_command(0.0)  # bumpless from the 0 A it held
            self._drive_faulted = False
            self._active = True
            loop.start()  # enables the drive before its first period
            text += "; the drive is enabled again and the loop runs"
        else:
            text += "; the drive stays disabled until the controller is activated"
        response.success = True
        response.message = text
        self.get_logger().info(text)
        self._publish_drive_state()
        self._publish_diagnostics()
        return response

    def _activate_when_ready(self) -> None:
        """autostart: activate as soon as the first gains are in force."""
        if (
            self._autostart
            and self._configured
            and not self._configuring
            and not self._active
            and self._runtime.gains is not None
        ):
            self.trigger_activate()

    def _hold_answer(self, msg: JointState) -> None:
        """Inactive (configured, or deactivated): 0 A for the measurement, and a state that
        says so (design revision -1 without gains), so that a bag shows the wait."""
        start = time.perf_counter()
        self._publish_hold_command(msg.header.stamp)
        position = msg.position[0] if msg.position else math.nan
        velocity = msg.velocity[0] if msg.velocity else math.nan
        reference = self._runtime.reference_m
        state = self._state_msg
        state.header.stamp = msg.header.stamp
        state.reference_m = math.nan if reference is None else reference
        state.reference_velocity_m_s = 0.0
        state.feedback_position_m, state.feedback_velocity_m_s = position, velocity
        state.position_error_m = state.reference_m - position
        state.velocity_error_m_s = -velocity
        state.command_unsaturated_a = state.command_a = state.feedforward_a = 0.0
        state.saturated = False
        gains = self._runtime.gains
        state.design_revision = -1 if gains is None else int(gains.revision)
        state.soft_limited = False
        state.command_claim_fault = self._claim_fault
        state.reference_publishers = self._reference_publishers[0]
        state.compute_time_s = time.perf_counter() - start
        self._state_out.publish(state)

    def _publish_hold_command(self, stamp) -> None:
        if self._command_pub is None:  # withdrawn: another controller holds current_command
            return
        out = self._command
        out.header.stamp = stamp
        out.current_a = 0.0
        self._command_pub.publish(out)

    # -- the claim on current_command (hls_controller.command_guard) ---------------------
    def _create_command_publisher(self) -> None:
        """The command publisher, and its GID for the guard (the graph lists it at once)."""
        before = publishers_on(self, self._command_topic)
        self._command_pub = self.create_publisher(CurrentCommand, topics.CURRENT_COMMAND, self._command_qos)
        after = publishers_on(self, self._command_topic)
        self._guard.claimed(own_gids(before, after, self.get_fully_qualified_name()), time.monotonic())

    def _check_command_topic(self) -> Optional[str]:
        """Count the references' publishers; look at current_command's: withdraw when this
        controller came second, hold 0 A while an intruder publishes. Returns the action."""
        references = publishers_on(self, self.resolve_topic_name(topics.REFERENCE)) + publishers_on(
            self, self.resolve_topic_name(topics.REFERENCE_TRAJECTORY)
        )
        self._reference_publishers = reference_publishers(references)
        if self._command_pub is None:
            return None
        now = time.monotonic()
        if self._command_pub.get_subscription_count() == 0:
            # No drive matched yet: this controller has not yet seen the graph it joins, and
            # whether it came second is decided from the first match on.
            self._guard.restart(now)
        verdict = self._guard.look(publishers_on(self, self._command_topic), now)
        if verdict.action == WITHDRAW:
            self._withdrawn = (
                f"{verdict.describe()} published on {self._command_topic} before this controller did"
            )
            self.get_logger().error(
                f"command claim: {self._withdrawn}: this controller came second and withdraws "
                "(no command publisher, unconfigured); stop the other controller, then configure "
                "this one again"
            )
            self.destroy_publisher(self._command_pub)
            self._command_pub = None
            self._guard.released()
            self._claim_fault = False
            if self._active:
                self.trigger_deactivate()
            if self._configured:
                self.trigger_cleanup()
            self._publish_diagnostics()
        elif verdict.action == INTRUDER and not self._claim_fault:
            self._claim_fault, self._claim_since = True, time.monotonic()
            self.get_logger().error(
                f"command claim: {verdict.describe()} publishes on {self._command_topic} too; "
                "holding 0 A (the drive applies 0 A) until it is gone"
            )
            self._publish_diagnostics()
        elif verdict.action != INTRUDER and self._claim_fault:
            self._claim_fault = False
            with self._runtime_lock:
                self._runtime.initialise_command(0.0)  # bumpless from the 0 A it held
            self.get_logger().warning(
                f"command claim: the other publishers on {self._command_topic} are gone after "
                f"{time.monotonic() - self._claim_since:.2f} s; resuming bumplessly from 0 A"
            )
            self._publish_diagnostics()
        return verdict.action

    # -- parameters ---------------------------------------------------------------------
    def _values(self) -> Dict[str, Any]:
        return {name: self.get_parameter(name).value for name in self._names}

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        merged = self._values()
        fixed = [p.name for p in parameters if p.name in _FIXED_AFTER_START and p.value != merged.get(p.name)]
        if fixed:
            return SetParametersResult(successful=False, reason=f"{fixed[0]} is fixed once the node runs")
        for parameter in parameters:
            if parameter.name in merged:
                merged[parameter.name] = parameter.value
        use_sim_time = next((bool(p.value) for p in parameters if p.name == "use_sim_time"), self._sim_time)
        try:
            config = ControllerNodeConfig.from_params(merged)
            problem = drive_clock_problem(config.drive, use_sim_time)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
            if config.gains_source == "parameters" and any(
                p.name in CONTROLLER_GAIN_PARAMETERS for p in parameters
            ):
                gains_from_params(merged, source="parameters")
            gains = self._runtime.gains
            if gains is not None and config.options.anti_windup == "observer":
                # Refuse now what set_options would refuse after the values changed.
                observer_gain(gains, config.options.anti_windup_bandwidth_rad_s)
            if gains is not None:
                config.options.hybrid_integrator.vector(gains)  # needs an integrator
        except ControllerError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        old = self._config
        try:
            config = ControllerNodeConfig.from_params(self._values())
            if config.options != old.options:
                with self._runtime_lock:
                    self._runtime.set_options(config.options)
        except ControllerError as exc:
            # Validated in the on-set callback; only the anti-windup build can still fail.
            self.get_logger().error(f"parameter change not applied: {exc}")
            return
        self._config = config
        self._guard.refuse_within_s = config.claim_refuse_within_s
        self._publish_record()
        with self._runtime_lock:
            self._runtime.set_travel(*config.reference_range)
            if self._drive_loop is not None:
                self._drive_loop.loop.set_soft_limits(config.soft_limits)
            self._runtime.use_reference_velocity = config.use_reference_velocity
            self._runtime.bumpless = config.bumpless
        if "use_sim_time" in names:
            self._sim_time = bool(self.get_parameter("use_sim_time").value)
        source_changed = bool(names & {"gains_source", "design_node_name", "design_json_path"})
        pid_changed = config.gains_source == "pid" and (
            config.pid_rule != old.pid_rule or config.pid_crossover_rad_s != old.pid_crossover_rad_s
        )
        own_gains_changed = config.gains_source == "parameters" and bool(
            names & set(CONTROLLER_GAIN_PARAMETERS)
        )
        if (source_changed or pid_changed or own_gains_changed) and self._configured:
            self._acquire_gains()

    # -- gains (the rules are hls_controller.gains_acquisition's) -------------------------
    def _service_ready(self) -> bool:
        return self._gains_client is not None and self._gains_client.service_is_ready()

    def _acquire_gains(self) -> None:
        """(Re)start getting gains from the configured source."""
        self._request_future = None
        service = self._gains.service_name
        if self._gains_client is not None and self._gains_client.srv_name != service:
            self.destroy_client(self._gains_client)
            self._gains_client = None
        if service and self._gains_client is None:
            self._gains_client = self.create_client(GetParameters, service)
        self._execute(
            self._gains.start(
                self._config,
                self._values(),
                self._runtime.gains,
                service_ready=self._service_ready(),
                now_s=time.monotonic(),
            )
        )

    def _execute(self, actions) -> None:
        for action in actions:
            if isinstance(action, SendRequest):
                assert self._gains_client is not None, "a request needs the gains service"
                future = self._gains_client.call_async(GetParameters.Request(names=list(action.names)))
                self._request_future = future
                future.add_done_callback(
                    lambda f, request_id=action.request_id: self._on_design_response(f, request_id)
                )
            elif isinstance(action, ApplyGains):
                self._apply_gains(action.gains)
            elif isinstance(action, Log):
                # rclpy ties a severity to each call site: one call per level.
                if action.level == "error":
                    self.get_logger().error(action.text)
                elif action.level == "warning":
                    self.get_logger().warning(action.text)
                else:
                    self.get_logger().info(action.text)
            elif isinstance(action, PublishDiagnostics):
                self._publish_diagnostics()

    def _on_design_response(self, future, request_id: int) -> None:
        values = error = None
        try:
            response = future.result()
            if response is not None:
                values = [parameter_value_to_python(value) for value in response.values]
        except Exception as exc:  # noqa: BLE001 - a failed call must not stop the loop
            error = exc
        self._execute(self._gains.on_response(request_id, values, error, self._runtime.gains))

    def _apply_gains(self, gains) -> None:
        running = self._runtime.counters.updates > 0
        try:
            with self._runtime_lock:
                self._runtime.set_gains(gains)
        except ControllerError as exc:
            self._execute(
                self._gains.after_apply(
                    gains, str(exc), self._runtime.gains, error=isinstance(exc, SampleTimeMismatch)
                )
            )
            self._publish_diagnostics()
            return
        if self._watchdog_armed_wall is None:
            self._watchdog_armed_wall = time.perf_counter()
        self._publish_record()
        self._activate_when_ready()
        self._execute(self._gains.after_apply(gains, None, self._runtime.gains, while_running=running))

    def _take_pending_measurements(self) -> None:
        take_pending(self._measurement_sub, self._on_measurement)

    def _publish_record(self) -> None:
        """The controller in force, latched on controller_record, so that a bag explains itself."""
        self._record_pub.publish(
            controller_record.controller_record_message(
                self._values(), self._runtime.gains, self.get_clock().now().to_msg()
            )
        )

    def _retry_gains(self) -> None:
        if not self._configured:
            return
        self._execute(
            self._gains.on_timer(
                time.monotonic(),
                self._runtime.gains,
                service_ready=self._service_ready(),
                design_node_present=self._design_node_present,
            )
        )

    def _design_node_present(self) -> bool:
        """Whether the design node is in the graph. A node that exits or is destroyed leaves at
        once; one that is killed leaves when its DDS participant's lease runs out."""
        name = self._gains.design_node
        return any(f"{ns.rstrip('/')}/{node}" == name for node, ns in self.get_node_names_and_namespaces())

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if not self._configured:
            return
        names = [p.name for p in list(event.new_parameters) + list(event.changed_parameters)]
        self._execute(
            self._gains.on_parameter_event(
                event.node,
                names,
                self._runtime.gains,
                service_ready=self._service_ready(),
                now_s=time.monotonic(),
            )
        )

    # -- topics -------------------------------------------------------------------------
    def _on_measurement(self, msg: JointState) -> None:
        if not self._active:
            if self._configured:
                self._hold_answer(msg)  # inactive: 0 A, holding
            return
        start = time.perf_counter()
        self._last_measurement_stamp = msg.header.stamp
        if self._claim_fault:
            # Another publisher on current_command: the drive applies 0 A, and so does this
            # controller, without updating (no wind-up); it resumes bumplessly afterwards.
            self._last_measurement_wall = start
            self._hold_answer(msg)
            return
        if self._watchdog_tripped:
            self._watchdog_tripped = False
            self._runtime.initialise_command(0.0)
            self.get_logger().warning("measurements are back: resuming bumplessly from 0 A")
        self._last_measurement_wall = start
        index = self._joint_index
        names = msg.name
        if not (index < len(names) and names[index] == JOINT_NAME):
            index = names.index(JOINT_NAME) if JOINT_NAME in names else (0 if not names else -1)
            self._joint_index = max(index, 0)
        if index >= 0 and index < len(msg.position):
            position = msg.position[index]
            velocity = msg.velocity[index] if index < len(msg.velocity) else math.nan
        else:
            position = velocity = math.nan
        stamp = msg.header.stamp
        runtime = self._runtime
        command = runtime.step(stamp_to_s(stamp.sec, stamp.nanosec), position, velocity)
        limits = self._config.soft_limits
        soft_limited = False
        if limits.enabled and math.isfinite(position) and math.isfinite(velocity):
            # Near a soft limit an outward command is cut to what still stops the table
            # before it (the runtime's own state is left as the update made it).
            cut = limits.cut(
                command,
                position,
                velocity,
                self._config.options.current_limit_a,
                self._config.control_period_s,
            )
            if cut != command:
                soft_limited, command = True, cut
                runtime.row[cs.COMMAND_A] = cut
                self._soft_limit_cuts += 1
        # The command carries the stamp of the measurement it answers: the lockstep simulator
        # applies exactly one command per measurement, matched by stamp.
        out = self._command
        out.header.stamp = stamp
        out.current_a = command
        assert self._command_pub is not None, "measurements come over a topic: so do commands"
        self._command_pub.publish(out)
        row = runtime.row
        elapsed = time.perf_counter() - start
        row[cs.COMPUTE_TIME_S] = elapsed
        state = self._state_msg
        state.header.stamp = stamp
        state.reference_m = row[cs.REFERENCE_M]
        state.reference_velocity_m_s = row[cs.REFERENCE_VELOCITY_M_S]
        state.feedback_position_m = position
        state.feedback_velocity_m_s = velocity
        state.position_error_m = row[cs.POSITION_ERROR_M]
        state.velocity_error_m_s = row[cs.VELOCITY_ERROR_M_S]
        state.command_unsaturated_a = row[cs.COMMAND_UNSATURATED_A]
        state.command_a = row[cs.COMMAND_A]
        state.saturated = row[cs.SATURATED] != 0.0
        state.feedforward_a = row[cs.FEEDFORWARD_A]
        state.compute_time_s = elapsed
        state.design_revision = int(row[cs.DESIGN_REVISION])
        state.soft_limited = soft_limited
        state.command_claim_fault = False
        state.reference_publishers = self._reference_publishers[0]
        self._state_out.publish(state)
        self._window.add(elapsed, row[cs.STAMP_S])

    def flush_observations(self) -> None:
        """Publish the controller states held in a batch, if any (a stop calls it)."""
        out: Optional[ObservationPublisher] = getattr(self, "_state_out", None)  # None: __init__ failed early
        if out is not None:
            out.flush()

    def _on_reference(self, msg: Float64) -> None:
        with self._runtime_lock:
            problem = self._runtime.set_reference(msg.data)
        if problem is not None:
            self.get_logger().warning(problem, throttle_duration_sec=1.0)
            self._window.last_rejection = problem

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        points = msg.points
        try:
            trajectory = ReferenceTrajectory.from_points(
                msg.joint_names,
                stamp_to_s(msg.header.stamp.sec, msg.header.stamp.nanosec),
                [stamp_to_s(p.time_from_start.sec, p.time_from_start.nanosec) for p in points],
                [p.positions for p in points],
                [p.velocities for p in points],
                self._runtime.travel_min_m,
                self._runtime.travel_max_m,
            )
        except TrajectoryError as exc:
            self._runtime.counters.rejected_references += 1
            problem = (
                f"trajectory on {topics.REFERENCE_TRAJECTORY} rejected: {exc}; keeping the reference in use"
            )
            self.get_logger().warning(problem)
            self._window.last_rejection = problem
            return
        with self._runtime_lock:
            refused = self._runtime.set_trajectory(trajectory)
        if refused is not None:
            self.get_logger().warning(refused)
            self._window.last_rejection = refused
            return
        start = (
            "the next measurement"
            if trajectory.starts_at_next_measurement
            else f"t = {trajectory.start_time_s:.9g} s"
        )
        self.get_logger().info(
            f"following a trajectory of {trajectory.n_points} points over "
            f"{trajectory.duration_s:g} s from {start}"
            f"{'' if trajectory.velocities_m_s is not None else ' (velocities from the slopes)'}"
        )
        self._publish_diagnostics()

    # -- services -----------------------------------------------------------------------
    def _on_reset(self, request, response):
        with self._runtime_lock:
            self._runtime.reset()
        response.success = True
        response.message = "controller state and command zeroed; holding the next measured position"
        self.get_logger().info(response.message)
        return response

    def _on_hold(self, request, response):
        with self._runtime_lock:
            self._runtime.hold(request.data)
        response.success = True
        reference = self._runtime.reference_m
        response.message = (
            f"holding reference {reference:.9g} m"
            if request.data and reference is not None
            else "holding the next measured position"
            if request.data
            else "following references again"
        )
        self.get_logger().info(response.message)
        return response

    # -- safety -------------------------------------------------------------------------
    def _watchdog_enabled(self) -> bool:
        # With a drive in this process there is no measurement topic to fall silent.
        return self._config.watchdog_timeout_s > 0.0 and not self._sim_time and not self._config.drive.enabled

    def _watchdog_state(self) -> str:
        if self._sim_time:
            return "off (sim time)"
        if self._config.drive.enabled:
            return "off (drive in this process)"
        if self._config.watchdog_timeout_s <= 0.0:
            return "off"
        return f"{self._config.watchdog_timeout_s:g} s"

    def _check_watchdog(self) -> None:
        last = self._last_measurement_wall
        armed = self._watchdog_armed_wall
        # Without gains the controller commands 0 A already: a gap then (a simulator starved
        # while the design node computes, at start) has nothing to stop.
        if (
            self._watchdog_tripped
            or last is None
            or armed is None
            or not self._active
            or not self._watchdog_enabled()
            or self._runtime.gains is None
        ):
            return
        silence = time.perf_counter() - max(last, armed)
        if silence > self._config.watchdog_timeout_s:
            # A measurement waiting in our own queue (a wake-up the executor missed) is not a
            # silent plant: answer it now, before it could resume the loop after the trip
            # with a sample older than the trip (seen once after a simulator's SIGKILL).
            if take_pending(self._measurement_sub, self._on_measurement):
                return
            self._watchdog_tripped = True
            # No new measurement to answer: stamped with the last one, which a drive that
            # follows the stamp rule refuses as answered already (its own command timeout
            # gives 0 A); a drive that applies whatever arrives gets 0 A from it.
            self._publish_hold_command(self._last_measurement_stamp or self.get_clock().now().to_msg())
            self.get_logger().error(
                f"watchdog: no measurement for {silence:.3f} s (> watchdog_timeout_s "
                f"{self._config.watchdog_timeout_s:g} s): commanding 0 A"
            )
            self._publish_diagnostics()

    # -- diagnostics --------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        """One ``DiagnosticStatus`` of the control loop: the worst level of its problems since
        the last one, the problems as its message, and the counters as its values."""
        counters = self._runtime.counters
        window = self._window
        loop = self._drive_loop
        drive_now = loop.drive.status() if loop is not None else None
        problems = self._loop_problems(window)
        if loop is not None:
            problems += self._drive_loop_problems(loop, drive_now, window)
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name()}: control loop", hardware_id="ballscrew"
        )
        status.level = max((level for level, _ in problems), default=DiagnosticStatus.OK)
        status.message = "; ".join(text for _, text in problems) if problems else "running"
        values = self._diagnostic_values(window)
        if loop is not None:
            values.update(self._drive_loop_values(loop, drive_now))
        status.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(message)
        window.reset(counters)

    def _loop_problems(self, window: "_Window") -> List[tuple]:
        """``(level, text)`` of the watchdog, the claim and soft limits, the measurements, the
        gains, the current limit, the sample period and the references since the last
        diagnostics."""
        counters = self._runtime.counters
        problems = []
        if self._watchdog_tripped:
            problems.append(
                (
                    DiagnosticStatus.ERROR,
                    f"watchdog: no measurement for > {self._config.watchdog_timeout_s:g} s, 0 A",
                )
            )
        problems += self._safety_problems(window)
        if counters.measurement_faults > window.faults_reported:
            # With a drive in this process a missing measurement is the drive's (a late TPDO),
            # which it counts and latches as a fault past its own limit: a warning here.
            level = DiagnosticStatus.WARN if self._drive_loop is not None else DiagnosticStatus.ERROR
            problems.append(
                (
                    level,
                    f"{counters.measurement_faults - window.faults_reported} non-finite or "
                    f"missing measurements (command held)",
                )
            )
        problems += self._gains_problems()
        saturated = counters.saturated_updates - window.saturated_reported
        if saturated:
            updates = counters.updates - window.updates_reported
            problems.append(
                (DiagnosticStatus.WARN, f"current limit active in {saturated} of {updates} updates")
            )
        # The shortest stamp step is the simulator's period: measurements the controller
        # missed (late under load, a 'latest' QoS) lengthen the mean, not the shortest step.
        period = window.min_period
        control_period = self._config.control_period_s
        if math.isfinite(period) and abs(period - control_period) > 0.05 * control_period:
            problems.append(
                (
                    DiagnosticStatus.ERROR,
                    f"measurements are stamped every {period:.6g} s but control_period_s is "
                    f"{control_period:g} s",
                )
            )
        rejected = counters.rejected_references - window.rejected_reported
        if rejected:
            problems.append(
                (DiagnosticStatus.WARN, f"{rejected} references rejected (last: {window.last_rejection})")
            )
        return problems

    def _gains_problems(self) -> List[tuple]:
        """``(level, text)`` of the gains: none yet, a problem of their source, a design node
        gone."""
        acquisition = self._gains
        level = DiagnosticStatus.ERROR if acquisition.problem_is_error else DiagnosticStatus.WARN
        if self._runtime.gains is None:
            return [(level, f"no gains, commanding 0 A: {acquisition.problem}")]
        problems = []
        if acquisition.problem:
            problems.append((level, f"gains source: {acquisition.problem}"))
        if acquisition.design_node_gone is not None:
            problems.append((DiagnosticStatus.WARN, acquisition.design_node_gone))
        return problems

    def _drive_loop_problems(self, loop: DriveLoop, drive_now, window: "_Window") -> List[tuple]:
        """``(level, text)`` of the drive loop in this process (missed and lost periods, a loop
        that should run and does not) and of the drive (``drive_now``, its status)."""
        timing = loop.timing
        problems = []
        missed = timing.missed_periods - window.missed_reported
        if missed:
            problems.append((DiagnosticStatus.WARN, f"drive loop: {missed} missed periods"))
        lost = loop.samples.overwritten - window.lost_reported
        if lost:
            problems.append(
                (
                    DiagnosticStatus.ERROR,
                    f"drive loop: {lost} periods lost before {topics.LOOP_SAMPLES} took them",
                )
            )
        if self._configured and not loop.running and self._active:
            problems.append((DiagnosticStatus.ERROR, "drive loop: not running"))
        fault = drive_state.problem(drive_now)
        if fault is not None:
            problems.append((DiagnosticStatus.ERROR, fault))
        window.missed_reported = timing.missed_periods
        window.lost_reported = loop.samples.overwritten
        return problems

    def _diagnostic_values(self, window: "_Window") -> Dict[str, Any]:
        """The loop's counters, its references, gains, watchdog, limits and claim, by key."""
        runtime = self._runtime
        counters = runtime.counters
        gains = runtime.gains
        updates = counters.updates - window.updates_reported
        saturated = counters.saturated_updates - window.saturated_reported
        control_period = self._config.control_period_s
        values = {
            "updates": counters.updates,
            "updates_in_window": updates,
            "compute_time_mean_s": window.mean_compute(),
            "compute_time_max_s": window.max_compute,
            "sample_period_mean_s": window.mean_period(),
            "sample_period_max_s": window.max_period,
            "sample_period_min_s": window.min_period,
            "controller_sample_time_s": gains.sample_time_s if gains else math.nan,
            "control_period_s": control_period,
            "saturated_updates": counters.saturated_updates,
            "saturated_in_window": saturated,
            "rejected_references": counters.rejected_references,
            "measurement_faults": counters.measurement_faults,
            "no_gains_updates": counters.no_gains_updates,
            "gains_switches": counters.switches,
            "gains_source": self._config.gains_source,
            "has_gains": gains is not None,
            "design_revision": gains.revision if gains else -1,
            "switch_pending": bool(runtime.controller is not None and runtime.controller.switch_pending),
            "holding": runtime.holding,
            "reference_m": runtime.reference_m if runtime.reference_m is not None else math.nan,
            "reference_source": (
                "trajectory"
                if runtime.trajectory is not None
                else "held"
                if runtime.holding
                else "none"
                if runtime.reference_m is None
                else "float64"
            ),
            "trajectory_points": (runtime.trajectory.n_points if runtime.trajectory is not None else 0),
            "watchdog": "tripped" if self._watchdog_tripped else self._watchdog_state(),
            "soft_limits": (
                f"[{self._config.soft_limits.lower_m:g}, {self._config.soft_limits.upper_m:g}] m"
                if self._config.soft_limits.enabled
                else "off"
            ),
            "soft_limit_cuts": self._soft_limit_cuts_total(),
            "command_claim": (
                "withdrawn"
                if self._withdrawn
                else "none (drive in this process)"
                if self._config.drive.enabled
                else "intruder"
                if self._claim_fault
                else "held"
                if self._command_pub is not None
                else "none"
            ),
            "command_claim_faults": self._guard.faults,
            "reference_publishers": self._reference_publishers[0],
            "reference_publisher_nodes": ", ".join(self._reference_publishers[1]) or "none",
        }
        if runtime.controller is not None:
            hybrid = runtime.controller.hybrid_vector
            values["hybrid_integrator"] = hybrid_integrator.mode_name(hybrid)
            values.update(
                {
                    f"hybrid_integrator_{name}": count
                    for name, count in hybrid_integrator.counts(hybrid).items()
                }
            )
        return values

    def _drive_loop_values(self, loop: DriveLoop, drive_now) -> Dict[str, Any]:
        """The drive loop's periods and timing, and the drive's state, by key."""
        return {
            "drive": self._config.drive.plugin,
            "drive_loop_running": loop.running,
            "drive_loop_periods": loop.timing.periods,
            "drive_loop_compiled_periods": loop.compiled_periods,
            "drive_loop_missed_periods": loop.timing.missed_periods,
            "drive_loop_skipped_periods": loop.timing.skipped_periods,
            "drive_loop_late_periods": loop.timing.late_periods,
            "drive_loop_max_reaction_latency_s": loop.timing.max_reaction_latency_ns * 1e-9,
            "drive_loop_periods_lost": loop.samples.overwritten,
            **drive_state.diagnostic_values(drive_now),
        }

    def _safety_problems(self, window: "_Window") -> List[tuple]:
        """``(level, text)`` of the claim on current_command and of the soft limits' cuts
        since the last diagnostics."""
        found = []
        if self._withdrawn:
            found.append((DiagnosticStatus.ERROR, f"withdrawn: {self._withdrawn}"))
        if self._claim_fault:
            found.append(
                (
                    DiagnosticStatus.ERROR,
                    f"another publisher on {self._command_topic}: "
                    f"{self._guard.verdict.describe()}; holding 0 A",
                )
            )
        cuts = self._soft_limit_cuts_total()
        if cuts > window.soft_cuts_reported:
            found.append(
                (DiagnosticStatus.WARN, f"soft limits cut {cuts - window.soft_cuts_reported} commands")
            )
        window.soft_cuts_reported = cuts
        return found

    def _soft_limit_cuts_total(self) -> int:
        """Commands the soft limits cut since the start: the topic path's and the drive
        loop's periods."""
        loop = self._drive_loop
        return self._soft_limit_cuts + (loop.timing.soft_limit_cuts if loop is not None else 0)

    @property
    def runtime(self) -> ControllerRuntime:
        """The functional core (for composition and tests)."""
        return self._runtime


class _Window:
    """Loop statistics since the last diagnostics message."""

    def __init__(self) -> None:
        self.count = 0
        self.sum_compute = 0.0
        self.max_compute = 0.0
        self.first_stamp = math.nan
        self.last_stamp = math.nan
        self.max_period = 0.0
        self.min_period = math.inf
        self.updates_reported = 0
        self.saturated_reported = 0
        self.rejected_reported = 0
        self.faults_reported = 0
        self.missed_reported = 0  # drive loop
        self.lost_reported = 0  # drive loop
        self.soft_cuts_reported = 0
        self.last_rejection = ""

    def add(self, compute_s: float, stamp_s: float) -> None:
        if self.count:
            period = stamp_s - self.last_stamp
            if period > self.max_period:
                self.max_period = period
            if 0.0 < period < self.min_period:
                self.min_period = period
        else:
            self.first_stamp = stamp_s
        self.last_stamp = stamp_s
        self.count += 1
        self.sum_compute += compute_s
        if compute_s > self.max_compute:
            self.max_compute = compute_s

    def mean_compute(self) -> float:
        return self.sum_compute / self.count if self.count else math.nan

    def mean_period(self) -> float:
        return (self.last_stamp - self.first_stamp) / (self.count - 1) if self.count > 1 else math.nan

    def reset(self, counters) -> None:
        self.count = 0
        self.sum_compute = 0.0
        self.max_compute = 0.0
        self.max_period = 0.0
        self.min_period = math.inf
        self.updates_reported = counters.updates
        self.saturated_reported = counters.saturated_updates
        self.rejected_reported = counters.rejected_references
        self.faults_reported = counters.measurement_faults


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``controller_node``; returns the exit status."""
    from hls_common.node_main import run_node

    return run_node(
        args,
        "controller_node",
        "Discrete H-infinity loop-shaping controller of the ball-screw axis: one "
        "update per joint_states measurement, current command on "
        "current_command (names relative to the namespace, default /ballscrew).",
        "config/controller_node.yaml of hls_controller",
        ControllerNode,
        (HlsError,),
        lambda node: node._config.executor,
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
