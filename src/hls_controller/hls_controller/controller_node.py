"""``controller_node`` (node ``hls_controller``): the loop-shaping controller as a ROS 2 node.

Thin shell around :class:`hls_controller.runtime.ControllerRuntime`:

* one update per ``/ballscrew/joint_states`` message (event-driven: the same in lockstep
  sim time and in real time), publishing ``/ballscrew/current_command`` (std_msgs/Float64
  [A]) and ``/ballscrew/controller_state`` (std_msgs/Float64MultiArray, fields
  :data:`hls_controller.controller_state.FIELDS` named in ``layout.dim[0].label``);
* references from ``/ballscrew/reference`` (Float64 [m]) and, optionally,
  ``/ballscrew/reference_velocity`` (Float64 [m/s]) — from any publisher; or a stamped
  trajectory on ``/ballscrew/reference_trajectory`` (trajectory_msgs/JointTrajectory,
  joint ``ballscrew``, transient local), evaluated at each measurement stamp
  (:mod:`hls_controller.trajectory`); the later of the two kinds replaces the other;
* gains from the design node (one ``GetParameters`` call per revision, triggered by
  ``design_revision`` on ``/parameter_events``), from its own ``controller.*``
  parameters, from a design JSON file, or the PID rule (``gains_source``); new gains are
  switched bumplessly at the next update; without gains it commands 0 A and says why;
* services ``~/reset`` (std_srvs/Trigger) and ``~/hold`` (std_srvs/SetBool);
* a wall-clock watchdog (real time only) that commands 0 A when measurements stop;
* ``/diagnostics`` with loop timing, saturation, rejected references and gains state.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterEvent, SetParametersResult
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_parameter_events)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from ballscrew_sim.executors import EXECUTOR_ENV, take_pending
from ballscrew_sim.qos import DATA_QOS, loop_publisher_qos, loop_subscription_qos
from ballscrew_sim.realtime import set_realtime_priority

from . import controller_record
from . import controller_state as cs
from .controller_config import (CONTROLLER_GAIN_PARAMETERS, CONTROLLER_NODE_NAME,
                                ControllerNodeConfig, default_params, gains_from_params)
from .errors import ControllerConfigError, ControllerError
from .gains_client import (DESIGN_GAINS_REQUEST, PID_REQUEST, GainsUnavailable,
                           gains_from_design_json, gains_from_design_values,
                           pid_from_design_values, pid_standalone)
from .runtime import ControllerGains, ControllerRuntime, observer_gain
from .trajectory import JOINT_NAME, ReferenceTrajectory, TrajectoryError, stamp_to_s

__all__ = ["ControllerNode", "main", "DATA_QOS", "TRAJECTORY_QOS", "TRAJECTORY_TOPIC",
           "JOINT_NAME", "EXECUTOR_ENV"]

#: Parameters that only take effect at start-up.
_FIXED_AFTER_START = ("realtime_priority", "loop_qos", "executor")


#: A trajectory is one message for a whole run: latched, so that a controller started
#: after the publisher still receives it.
TRAJECTORY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
TRAJECTORY_TOPIC = "/ballscrew/reference_trajectory"
_REQUEST_TIMEOUT_S = 5.0


class ControllerNode(Node):
    """The controller node (see the module docstring).

    Parameters
    ----------
    params_file : str or Path, optional
        Params file giving the declared defaults (default: the package's
        ``config/controller_node.yaml``); ``--params-file`` and ``parameter_overrides``
        still override them.
    node_name : str
        Default ``hls_controller``.
    **node_kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    ControllerConfigError
        A start-up parameter is invalid (the message names it).
    """

    def __init__(self, params_file: Union[str, Path, None] = None,
                 node_name: str = CONTROLLER_NODE_NAME, **node_kwargs: Any) -> None:
        super().__init__(node_name, **node_kwargs)
        defaults = default_params(CONTROLLER_NODE_NAME, Path(params_file) if params_file else None)
        for name, value in defaults.items():
            self.declare_parameter(name, value, ParameterDescriptor(dynamic_typing=True))
        for name in CONTROLLER_GAIN_PARAMETERS:
            if name not in defaults:
                self.declare_parameter(name, None, ParameterDescriptor(
                    dynamic_typing=True, description="standalone gains (gains_source: parameters)"))
        self._names = list(defaults) + [n for n in CONTROLLER_GAIN_PARAMETERS if n not in defaults]
        self._config = ControllerNodeConfig.from_params(self._values())
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        cfg = self._config
        self._runtime = ControllerRuntime(cfg.options, cfg.travel_min_m, cfg.travel_max_m,
                                          cfg.use_reference_velocity, cfg.bumpless)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

        self._command = Float64()
        self._state_msg = Float64MultiArray()
        self._state_msg.layout.dim = [MultiArrayDimension(label=cs.LABEL, size=len(cs.FIELDS),
                                                          stride=len(cs.FIELDS))]
        loop_qos = loop_publisher_qos(lockstep=self._sim_time)
        self._command_pub = self.create_publisher(Float64, "/ballscrew/current_command", loop_qos)
        self._state_pub = self.create_publisher(Float64MultiArray, "/ballscrew/controller_state",
                                                loop_qos)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._record_pub = self.create_publisher(
            String, controller_record.TOPIC,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST))
        self._measurement_sub = self.create_subscription(
            JointState, "/ballscrew/joint_states", self._on_measurement,
            loop_subscription_qos(cfg.loop_qos, lockstep=self._sim_time))
        if not self._sim_time:
            refused = set_realtime_priority(cfg.realtime_priority)
            if refused:
                self.get_logger().warning(refused)
        # The EventsExecutor of the rclpy 7.1 wheels occasionally misses a wake-up; in lockstep
        # a measurement left queued would stall the loop, so look for one now and then.
        self._pending_timer = self.create_timer(0.02, self._take_pending_measurements,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(Float64, "/ballscrew/reference", self._on_reference, DATA_QOS)
        self.create_subscription(Float64, "/ballscrew/reference_velocity",
                                 self._on_reference_velocity, DATA_QOS)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._on_trajectory,
                                 TRAJECTORY_QOS)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/hold", self._on_hold)

        self._joint_index = 0
        self._gains_problem: Optional[str] = "no gains yet"
        self._gains_client = None
        self._request_future = None
        self._request_sent = 0.0
        self._fetch_wanted = True
        self._design_node_gone: Optional[str] = None  # what is said while the design node is absent
        self._watchdog_tripped = False
        self._last_measurement_wall: Optional[float] = None
        self._window = _Window()

        self._acquire_gains()
        self._retry_timer = self.create_timer(cfg.gains_retry_period_s, self._retry_gains,
                                              clock=self._wall)
        self._diagnostics_timer = self.create_timer(cfg.diagnostics_period_s,
                                                    self._publish_diagnostics, clock=self._wall)
        self._watchdog_timer = self.create_timer(0.01, self._check_watchdog, clock=self._wall)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        self.get_logger().info(
            f"controller: gains_source {cfg.gains_source}, limit {cfg.options.current_limit_a:g} A, "
            f"anti-windup {cfg.options.anti_windup}, feed-forward "
            f"{'on' if cfg.options.feedforward.enabled else 'off'}, watchdog "
            f"{self._watchdog_state()}")

    # -- parameters ---------------------------------------------------------------------
    def _values(self) -> Dict[str, Any]:
        return {name: self.get_parameter(name).value for name in self._names}

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        merged = self._values()
        fixed = [p.name for p in parameters
                 if p.name in _FIXED_AFTER_START and p.value != merged.get(p.name)]
        if fixed:
            return SetParametersResult(successful=False,
                                       reason=f"{fixed[0]} is fixed once the node runs")
        for parameter in parameters:
            if parameter.name in merged:
                merged[parameter.name] = parameter.value
        try:
            config = ControllerNodeConfig.from_params(merged)
            if config.gains_source == "parameters" and any(
                    p.name in CONTROLLER_GAIN_PARAMETERS for p in parameters):
                gains_from_params(merged, source="parameters")
            gains = self._runtime.gains
            if gains is not None and config.options.anti_windup == "observer":
                # Refuse now what set_options would refuse after the values changed.
                observer_gain(gains, config.options.anti_windup_bandwidth_rad_s)
        except ControllerError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        old = self._config
        try:
            config = ControllerNodeConfig.from_params(self._values())
            if config.options != old.options:
                self._runtime.set_options(config.options)
        except ControllerError as exc:
            # Validated in the on-set callback; only the anti-windup build can still fail.
            self.get_logger().error(f"parameter change not applied: {exc}")
            return
        self._config = config
        self._publish_record()
        self._runtime.set_travel(config.travel_min_m, config.travel_max_m)
        self._runtime.use_reference_velocity = config.use_reference_velocity
        self._runtime.bumpless = config.bumpless
        if "use_sim_time" in names:
            self._sim_time = bool(self.get_parameter("use_sim_time").value)
        source_changed = bool(names & {"gains_source", "design_node_name", "design_json_path"})
        pid_changed = config.gains_source == "pid" and (
            config.pid_rule != old.pid_rule or config.pid_crossover_rad_s != old.pid_crossover_rad_s)
        own_gains_changed = (config.gains_source == "parameters"
                             and bool(names & set(CONTROLLER_GAIN_PARAMETERS)))
        if source_changed or pid_changed or own_gains_changed:
            self._acquire_gains()

    # -- gains --------------------------------------------------------------------------
    def _follows_design_node(self) -> bool:
        cfg = self._config
        return cfg.gains_source == "design_node" or (
            cfg.gains_source == "pid" and cfg.pid_crossover_rad_s == 0.0)

    def _acquire_gains(self) -> None:
        """(Re)start getting gains from the configured source."""
        cfg = self._config
        self._request_future = None
        self._fetch_wanted = False
        self._design_node_gone = None
        if self._follows_design_node():
            service = f"/{cfg.design_node_name}/get_parameters"
            if self._gains_client is None or self._gains_client.srv_name != service:
                if self._gains_client is not None:
                    self.destroy_client(self._gains_client)
                self._gains_client = self.create_client(GetParameters, service)
            self._fetch_wanted = True
            self._request_design()
            return
        if self._gains_client is not None:
            self.destroy_client(self._gains_client)
            self._gains_client = None
        try:
            if cfg.gains_source == "parameters":
                gains = gains_from_params(self._values(), source="parameters")
            elif cfg.gains_source == "design_json":
                gains = gains_from_design_json(cfg.design_json_path)
            else:
                gains, pid = pid_standalone(cfg.pid_rule, cfg.pid_crossover_rad_s)
                self.get_logger().info(self._pid_text(pid))
        except ControllerError as exc:
            self._no_gains(str(exc))
            return
        self._apply_gains(gains)

    def _request_design(self) -> None:
        client = self._gains_client
        if client is None or self._request_future is not None:
            return
        if not client.service_is_ready():
            self._no_gains(f"waiting for /{self._config.design_node_name} (parameter service "
                           f"not available)", quiet=True)
            return
        names = PID_REQUEST if self._config.gains_source == "pid" else DESIGN_GAINS_REQUEST
        future = client.call_async(GetParameters.Request(names=list(names)))
        self._request_future = future
        self._request_sent = time.monotonic()
        future.add_done_callback(lambda f, names=names: self._on_design_response(f, names))

    def _on_design_response(self, future, names) -> None:
        if future is not self._request_future:
            return  # superseded by a source change
        self._request_future = None
        try:
            response = future.result()
        except Exception as exc:  # noqa: BLE001 - a failed call must not stop the loop
            self._fetch_wanted = True
            self._no_gains(f"GetParameters on /{self._config.design_node_name} failed: {exc}")
            return
        if response is None or len(response.values) != len(names):
            self._fetch_wanted = True
            self._no_gains(f"/{self._config.design_node_name} returned "
                           f"{0 if response is None else len(response.values)} of {len(names)} values")
            return
        values = {name: parameter_value_to_python(value)
                  for name, value in zip(names, response.values)}
        current = self._runtime.gains
        revision = values.get("design_revision")
        if (current is not None and revision == current.revision
                and current.source == ("pid" if names is PID_REQUEST else "design_node")
                and self._gains_problem is None):
            self._fetch_wanted = False
            return
        try:
            if names is PID_REQUEST:
                gains, pid = pid_from_design_values(values, self._config.pid_rule,
                                                    self._config.pid_crossover_rad_s)
                self.get_logger().info(self._pid_text(pid))
            else:
                gains = gains_from_design_values(values)
        except GainsUnavailable as exc:
            self._fetch_wanted = True
            self._no_gains(str(exc), quiet=True)
            return
        except ControllerError as exc:
            self._fetch_wanted = False
            self._no_gains(str(exc))
            return
        self._fetch_wanted = False
        self._apply_gains(gains)

    def _apply_gains(self, gains: ControllerGains) -> None:
        try:
            self._runtime.set_gains(gains)
        except ControllerError as exc:
            self._no_gains(f"gains refused: {exc}")
            return
        self._gains_problem = None
        self._publish_record()
        self.get_logger().info(
            f"gains from {gains.source}"
            f"{f' (design revision {gains.revision})' if gains.revision else ''}: "
            f"{gains.n_states} states, {gains.n_inputs} inputs, dt {gains.sample_time_s:g} s"
            f"{', bumpless switch' if self._runtime.counters.updates else ''}")
        # Tell a waiting supervisor at once (``has_gains``), not at the next period.
        self._publish_diagnostics()

    def _take_pending_measurements(self) -> None:
        take_pending(self._measurement_sub, self._on_measurement)

    def _publish_record(self) -> None:
        """The controller in force, latched on /hls/controller, so that a bag explains itself."""
        self._record_pub.publish(String(data=controller_record.controller_record(
            self._values(), self._runtime.gains)))

    def _no_gains(self, reason: str, quiet: bool = False) -> None:
        changed = reason != self._gains_problem
        self._gains_problem = reason
        if changed and not quiet:
            self.get_logger().warning(
                f"{reason}; " + ("commanding 0 A until gains arrive" if self._runtime.gains is None
                                 else "keeping the gains in force"))
        elif changed:
            self.get_logger().info(reason)

    @staticmethod
    def _pid_text(pid) -> str:
        return (f"PID baseline: Kp {pid.kp:.6g} A/m, Ki {pid.ki:.6g} A/(m s), Kd {pid.kd:.6g} "
                f"A s/m, derivative filter {pid.filter_rad_s:.6g} rad/s, crossover "
                f"{pid.crossover_rad_s:.6g} rad/s")

    def _retry_gains(self) -> None:
        if self._request_future is not None:
            if time.monotonic() - self._request_sent > _REQUEST_TIMEOUT_S:
                self._request_future = None
                self._fetch_wanted = True
            return
        if not self._follows_design_node():
            return
        if self._fetch_wanted:
            self._request_design()
        elif self._runtime.gains is not None:
            self._check_design_node()

    def _check_design_node(self) -> None:
        """Say so when the design node leaves the graph (its gains are kept), and when it is back.

        A node that exits or is destroyed leaves at once; one that is killed leaves when
        its DDS participant's lease runs out.
        """
        name = self._config.design_node_name
        present = any(f"{ns.rstrip('/')}/{node}".lstrip("/") == name or node == name
                      for node, ns in self.get_node_names_and_namespaces())
        if not present and self._design_node_gone is None:
            gains = self._runtime.gains
            self._design_node_gone = (f"design node /{name} is gone; keeping the gains of design "
                                      f"revision {gains.revision}")
            self.get_logger().warning(self._design_node_gone)
            self._publish_diagnostics()
        elif present and self._design_node_gone is not None:
            self._design_node_gone = None
            self.get_logger().info(f"design node /{name} is back; fetching its design")
            self._fetch_wanted = True
            self._request_design()

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        cfg = self._config
        if not self._follows_design_node() or event.node.lstrip("/") != cfg.design_node_name:
            return
        for parameter in list(event.new_parameters) + list(event.changed_parameters):
            if parameter.name == "design_revision":
                self._fetch_wanted = True
                self._request_design()
                return

    # -- topics -------------------------------------------------------------------------
    def _on_measurement(self, msg: JointState) -> None:
        start = time.perf_counter()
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
        command = runtime.step(stamp.sec + stamp.nanosec * 1e-9, position, velocity)
        self._command.data = command
        self._command_pub.publish(self._command)
        row = runtime.row
        elapsed = time.perf_counter() - start
        row[cs.COMPUTE_TIME_S] = elapsed
        self._state_msg.data = row
        self._state_pub.publish(self._state_msg)
        self._window.add(elapsed, row[cs.STAMP_S])

    def _on_reference(self, msg: Float64) -> None:
        problem = self._runtime.set_reference(msg.data)
        if problem is not None:
            self.get_logger().warning(problem, throttle_duration_sec=1.0)
            self._window.last_rejection = problem

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        points = msg.points
        try:
            trajectory = ReferenceTrajectory.from_points(
                msg.joint_names, stamp_to_s(msg.header.stamp.sec, msg.header.stamp.nanosec),
                [stamp_to_s(p.time_from_start.sec, p.time_from_start.nanosec) for p in points],
                [p.positions for p in points], [p.velocities for p in points],
                self._runtime.travel_min_m, self._runtime.travel_max_m)
        except TrajectoryError as exc:
            self._runtime.counters.rejected_references += 1
            problem = f"trajectory on {TRAJECTORY_TOPIC} rejected: {exc}; keeping the reference in use"
            self.get_logger().warning(problem)
            self._window.last_rejection = problem
            return
        problem = self._runtime.set_trajectory(trajectory)
        if problem is not None:
            self.get_logger().warning(problem)
            self._window.last_rejection = problem
            return
        start = ("the next measurement" if trajectory.starts_at_next_measurement
                 else f"t = {trajectory.start_time_s:.9g} s")
        self.get_logger().info(
            f"following a trajectory of {trajectory.n_points} points over "
            f"{trajectory.duration_s:g} s from {start}"
            f"{'' if trajectory.velocities_m_s is not None else ' (velocities from the slopes)'}")
        self._publish_diagnostics()

    def _on_reference_velocity(self, msg: Float64) -> None:
        problem = self._runtime.set_reference_velocity(msg.data)
        if problem is not None:
            self.get_logger().warning(problem, throttle_duration_sec=1.0)
            self._window.last_rejection = problem

    # -- services -----------------------------------------------------------------------
    def _on_reset(self, request, response):
        self._runtime.reset()
        response.success = True
        response.message = "controller state and command zeroed; holding the next measured position"
        self.get_logger().info(response.message)
        return response

    def _on_hold(self, request, response):
        self._runtime.hold(request.data)
        response.success = True
        reference = self._runtime.reference_m
        response.message = (f"holding reference {reference:.9g} m" if request.data and reference is not None
                            else "holding the next measured position" if request.data
                            else "following references again")
        self.get_logger().info(response.message)
        return response

    # -- safety -------------------------------------------------------------------------
    def _watchdog_enabled(self) -> bool:
        return self._config.watchdog_timeout_s > 0.0 and not self._sim_time

    def _watchdog_state(self) -> str:
        if self._sim_time:
            return "off (sim time)"
        if self._config.watchdog_timeout_s <= 0.0:
            return "off"
        return f"{self._config.watchdog_timeout_s:g} s"

    def _check_watchdog(self) -> None:
        last = self._last_measurement_wall
        if self._watchdog_tripped or last is None or not self._watchdog_enabled():
            return
        silence = time.perf_counter() - last
        if silence > self._config.watchdog_timeout_s:
            self._watchdog_tripped = True
            self._command.data = 0.0
            self._command_pub.publish(self._command)
            self.get_logger().error(
                f"watchdog: no measurement for {silence:.3f} s (> watchdog_timeout_s "
                f"{self._config.watchdog_timeout_s:g} s): commanding 0 A")
            self._publish_diagnostics()

    # -- diagnostics --------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        runtime = self._runtime
        counters = runtime.counters
        window = self._window
        gains = runtime.gains
        status = DiagnosticStatus(name=f"{self.get_name()}: control loop", hardware_id="ballscrew")
        problems = []
        level = DiagnosticStatus.OK
        if self._watchdog_tripped:
            level = DiagnosticStatus.ERROR
            problems.append(f"watchdog: no measurement for > {self._config.watchdog_timeout_s:g} s, 0 A")
        if counters.measurement_faults > window.faults_reported:
            level = DiagnosticStatus.ERROR
            problems.append(f"{counters.measurement_faults - window.faults_reported} non-finite or "
                            f"missing measurements (command held)")
        if gains is None:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"no gains, commanding 0 A: {self._gains_problem}")
        elif self._gains_problem:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"gains source: {self._gains_problem}")
        if gains is not None and self._design_node_gone is not None:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(self._design_node_gone)
        saturated = counters.saturated_updates - window.saturated_reported
        updates = counters.updates - window.updates_reported
        if saturated:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"current limit active in {saturated} of {updates} updates")
        period = window.mean_period()
        if gains is not None and math.isfinite(period) and abs(
                period - gains.sample_time_s) > 0.05 * gains.sample_time_s:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"measurements arrive every {period:.6g} s but the gains are for "
                            f"{gains.sample_time_s:g} s")
        rejected = counters.rejected_references - window.rejected_reported
        if rejected:
            level = max(level, DiagnosticStatus.WARN)
            problems.append(f"{rejected} references rejected (last: {window.last_rejection})")
        status.level = level
        status.message = "; ".join(problems) if problems else "running"
        values = {
            "updates": counters.updates,
            "updates_in_window": updates,
            "compute_time_mean_s": window.mean_compute(),
            "compute_time_max_s": window.max_compute,
            "sample_period_mean_s": window.mean_period(),
            "sample_period_max_s": window.max_period,
            "controller_sample_time_s": gains.sample_time_s if gains else math.nan,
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
            "reference_source": ("trajectory" if runtime.trajectory is not None
                                 else "held" if runtime.holding
                                 else "none" if runtime.reference_m is None else "float64"),
            "trajectory_points": (runtime.trajectory.n_points if runtime.trajectory is not None
                                  else 0),
            "watchdog": "tripped" if self._watchdog_tripped else self._watchdog_state(),
        }
        status.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(message)
        window.reset(counters)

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
        self.updates_reported = 0
        self.saturated_reported = 0
        self.rejected_reported = 0
        self.faults_reported = 0
        self.last_rejection = ""

    def add(self, compute_s: float, stamp_s: float) -> None:
        if self.count:
            period = stamp_s - self.last_stamp
            if period > self.max_period:
                self.max_period = period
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
        return ((self.last_stamp - self.first_stamp) / (self.count - 1) if self.count > 1
                else math.nan)

    def reset(self, counters) -> None:
        self.count = 0
        self.sum_compute = 0.0
        self.max_compute = 0.0
        self.max_period = 0.0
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
    from .node_cli import run_node

    return run_node(args, "controller_node",
                    "Discrete H-infinity loop-shaping controller of the ball-screw axis: one "
                    "update per /ballscrew/joint_states measurement, current command on "
                    "/ballscrew/current_command.", "config/controller_node.yaml of hls_controller",
                    ControllerNode, (ControllerConfigError,), lambda node: node._config.executor)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
