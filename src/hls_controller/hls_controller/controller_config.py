"""Parameters of the controller and reference nodes, validated without ROS.

The defaults live in ``config/controller_node.yaml`` and ``config/reference_node.yaml``
(ROS params-file format); the nodes declare their parameters from these files, and
offline code reads the same files with :func:`default_params` (the suite's one loader,
:mod:`hls_common.params_file`). Validation raises
:class:`ControllerConfigError` naming the parameter, so the nodes can refuse a bad
change with that message and keep their last good configuration.
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple, Union

from hls_common.ament import package_config
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.observation_batch import MAX_BATCH_STEPS
from hls_common.params_file import RosParams, load_node_params
from hls_common.realtime import LOOP_QOS_CHOICES, realtime_priority_problem
from hls_common.soft_limits import SoftLimits

from .discrete_controller import ControllerOptions
from .errors import ControllerConfigError, ControllerError, ReferenceProfileError
from .feedforward import FrictionFeedforward
from .gains import CONTROLLER_GAIN_PARAMETERS
from .hybrid_integrator import HybridIntegrator
from .move_to import MoveToConfig
from .pid import PidRule
from .references import ReferenceProfile
from .validation import as_bool, as_choice, as_int, as_str, finite_float, positive_float

__all__ = [
    "PACKAGE_NAME",
    "CONTROLLER_NODE_NAME",
    "REFERENCE_NODE_NAME",
    "GAINS_SOURCES",
    "EXECUTORS",
    "REFERENCE_OUTPUTS",
    "default_params_path",
    "default_params",
    "ControllerNodeConfig",
    "DriveLoopConfig",
    "ReferenceNodeConfig",
]

PACKAGE_NAME = "hls_controller"
CONTROLLER_NODE_NAME = "hls_controller"
REFERENCE_NODE_NAME = "reference_node"

#: Values of ``gains_source``.
GAINS_SOURCES = ("design_node", "parameters", "design_json", "pid")
#: Values of the reference node's ``output``.
REFERENCE_OUTPUTS = ("trajectory", "stream")
#: Values of ``executor``.
EXECUTORS = ("events", "single_threaded")

_CONFIG_FILES = {CONTROLLER_NODE_NAME: "controller_node.yaml", REFERENCE_NODE_NAME: "reference_node.yaml"}


def default_params_path(node_name: str) -> Path:
    """The package's params file of ``node_name`` (``hls_controller`` or ``reference_node``).

    Raises
    ------
    ControllerConfigError
        Not a node of this package.
    """
    if node_name not in _CONFIG_FILES:
        raise ControllerConfigError(
            f"no parameter file for node {node_name!r}; known: {sorted(_CONFIG_FILES)}"
        )
    return package_config(PACKAGE_NAME, _CONFIG_FILES[node_name])


def default_params(
    node_name: str, *params_files: Union[str, Path, None], axis_file: Optional[str] = None
) -> RosParams:
    """Parameters of ``node_name``: the package's file, overlaid by ``params_files`` in order.

    Each of ``params_files`` may list a subset; a name the node does not have is refused
    ("did you mean ...?"). The controller's standalone gains (``controller.*``, no
    defaults) may be given in them. The controller's axis parameters (the feed-forward's
    friction and force constant) that they do not set come from the axis file
    (``axis_file``, else the files' ``axis_file``, else the suite's default axis).

    Raises
    ------
    ControllerConfigError
        Not a node of this package.
    ParameterError
        A file is unreadable or malformed, or names an unknown parameter.
    """
    if node_name != CONTROLLER_NODE_NAME:
        return load_node_params(
            default_params_path(node_name),
            node_name,
            [p for p in params_files if p is not None],
            what=f"{node_name} parameter",
        )
    flat = load_node_params(
        default_params_path(node_name),
        node_name,
        [p for p in params_files if p is not None],
        extra_names=(*CONTROLLER_GAIN_PARAMETERS, *NODE_PARAMETERS[CONTROLLER_NODE_NAME]),
        what=f"{node_name} parameter",
    )
    return RosParams(with_axis_values(CONTROLLER_NODE_NAME, flat, axis_file), flat.source)


def _float(flat: Mapping[str, Any], name: str, **kwargs) -> float:
    if name not in flat:
        raise ControllerConfigError(f"{name} is missing")
    return finite_float(name, flat[name], **kwargs)


def _get(flat: Mapping[str, Any], name: str) -> Any:
    if name not in flat:
        raise ControllerConfigError(f"{name} is missing")
    return flat[name]


def _realtime_priority(flat: Mapping[str, Any]) -> int:
    value = _get(flat, "realtime_priority")
    problem = realtime_priority_problem(value)
    if problem is not None:
        raise ControllerConfigError(f"realtime_priority {problem}")
    return value


@dataclass(frozen=True)
class DriveLoopConfig:
    """The controller's in-process loop with a drive (``drive.*``; :mod:`hls_controller.drive`).

    ``plugin`` "" (the default) runs no loop of its own: measurements come from
    ``joint_states``. Otherwise the named drive is read and written every
    ``control_period_s`` in a thread of the node (:mod:`hls_controller.realtime_loop`),
    with ``compiled`` each period off the interpreter when the drive offers it
    (:mod:`hls_controller.compiled_loop`).
    """

    plugin: str = ""
    params_file: str = ""
    compiled: bool = True
    publish_period_s: float = 0.1
    wake_ahead_s: float = 0.0
    gil_switch_interval_s: float = 5.0e-3
    buffer_s: float = 1.0

    @property
    def enabled(self) -> bool:
        return bool(self.plugin)

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "DriveLoopConfig":
        """Validate the ``drive.*`` parameters (a missing name takes its default)."""
        defaults = cls()
        values = {
            name: flat.get(f"drive.{name}", getattr(defaults, name))
            for name in (
                "plugin",
                "params_file",
                "compiled",
                "publish_period_s",
                "wake_ahead_s",
                "gil_switch_interval_s",
                "buffer_s",
            )
        }
        plugin = as_str("drive.plugin", values["plugin"]).strip()
        publish = positive_float("drive.publish_period_s", values["publish_period_s"])
        buffer_s = positive_float("drive.buffer_s", values["buffer_s"])
        if buffer_s < 2 * publish:
            raise ControllerConfigError(
                f"drive.buffer_s ({buffer_s:g} s) must be at least twice "
                f"drive.publish_period_s ({publish:g} s)"
            )
        return cls(
            plugin=plugin,
            params_file=as_str("drive.params_file", values["params_file"]),
            compiled=as_bool("drive.compiled", values["compiled"]),
            publish_period_s=publish,
            wake_ahead_s=finite_float("drive.wake_ahead_s", values["wake_ahead_s"], minimum=0.0),
            gil_switch_interval_s=positive_float(
                "drive.gil_switch_interval_s", values["gil_switch_interval_s"]
            ),
            buffer_s=buffer_s,
        )


def drive_clock_problem(drive: DriveLoopConfig, use_sim_time: bool) -> Optional[str]:
    """Why ``use_sim_time`` cannot be set with this drive, or None.

    A drive loop is due every ``control_period_s`` on the wall clock (the drive is the
    plant's time base); with ``use_sim_time`` the node's stamps and the references' times
    would follow ``/clock`` instead, and the two clocks would be mixed in one loop.
    """
    if drive.enabled and use_sim_time:
        return (
            f"use_sim_time must be false with drive.plugin {drive.plugin!r}: the drive loop "
            "runs on the wall clock (set drive.plugin to '' to step a simulator on /clock)"
        )
    return None


@dataclass(frozen=True)
class ControllerNodeConfig:
    """Validated parameters of the controller node (see ``config/controller_node.yaml``)."""

    gains_source: str
    design_node_name: str
    design_json_path: str
    gains_retry_period_s: float
    options: ControllerOptions
    bumpless: bool
    use_reference_velocity: bool
    travel_min_m: float
    travel_max_m: float
    watchdog_timeout_s: float
    diagnostics_period_s: float
    executor: str
    pid_rule: PidRule
    pid_crossover_rad_s: float
    realtime_priority: int = 0
    loop_qos: str = "auto"
    control_period_s: float = 1.0e-4
    drive: DriveLoopConfig = DriveLoopConfig()
    soft_limits: SoftLimits = SoftLimits(False, 0.0, 0.1, 1.0)
    claim_refuse_within_s: float = 3.0
    claim_check_period_s: float = 0.1
    observation_batch_steps: int = 1

    @property
    def reference_range(self) -> Tuple[float, float]:
        """The references the controller takes [m]: within the soft limits, or the stroke
        when they are off."""
        if self.soft_limits.enabled:
            return self.soft_limits.lower_m, self.soft_limits.upper_m
        return self.travel_min_m, self.travel_max_m

    @classmethod
    def from_record(cls, recorded: Mapping[str, Any]) -> "ControllerNodeConfig":
        """Validate the parameters of a recorded ``/hls/controller`` message.

        A bag recorded before a parameter existed ran as that parameter's default does
        (a new parameter keeps the old behaviour by default), so the names the record
        lacks take today's defaults.
        """
        return cls.from_params({**default_params(CONTROLLER_NODE_NAME), **recorded})

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "ControllerNodeConfig":
        """Validate flattened parameters.

        Raises
        ------
        ControllerConfigError
            Naming the first invalid parameter.
        """
        source = as_choice("gains_source", _get(flat, "gains_source"), GAINS_SOURCES)
        design_node = as_str("design_node_name", _get(flat, "design_node_name")).strip().rstrip("/")
        json_path = as_str("design_json_path", _get(flat, "design_json_path"))
        if source in ("design_node",) and not design_node:
            raise ControllerConfigError("design_node_name must be set for gains_source: design_node")
        if source == "design_json" and not json_path:
            raise ControllerConfigError("design_json_path must be set for gains_source: design_json")
        try:
            feedforward = FrictionFeedforward.from_params(flat)
            options = ControllerOptions(
                current_limit_a=_float(flat, "current_limit_a"),
                anti_windup=as_choice("anti_windup", _get(flat, "anti_windup"), ("observer", "none")),
                anti_windup_bandwidth_rad_s=_float(flat, "anti_windup_bandwidth_rad_s"),
                feedforward=feedforward,
                hybrid_integrator=HybridIntegrator.from_params(flat),
            )
            pid_rule = PidRule(
                phase_margin_deg=_float(flat, "pid.phase_margin_deg"),
                integral_ratio=_float(flat, "pid.integral_ratio"),
                filter_ratio=_float(flat, "pid.filter_ratio"),
                include_sample_delay=as_bool(
                    "pid.include_sample_delay", _get(flat, "pid.include_sample_delay")
                ),
            )
        except ControllerConfigError:
            raise
        except ControllerError as exc:
            raise ControllerConfigError(str(exc)) from exc
        pid_crossover = _float(flat, "pid.crossover_rad_s", minimum=0.0)
        if source == "pid" and pid_crossover == 0.0 and not design_node:
            raise ControllerConfigError(
                "gains_source: pid needs design_node_name (to follow the "
                "design's crossover) or pid.crossover_rad_s > 0"
            )
        travel_min = _float(flat, "travel_min_m")
        travel_max = _float(flat, "travel_max_m")
        if travel_min >= travel_max:
            raise ControllerConfigError(
                f"travel_min_m ({travel_min:g}) must be < travel_max_m ({travel_max:g})"
            )
        soft_limits = SoftLimits.from_params(flat, (travel_min, travel_max), error=ControllerConfigError)
        return cls(
            gains_source=source,
            design_node_name=design_node,
            design_json_path=json_path,
            gains_retry_period_s=positive_float("gains_retry_period_s", _get(flat, "gains_retry_period_s")),
            options=options,
            bumpless=as_bool("bumpless", _get(flat, "bumpless")),
            use_reference_velocity=as_bool("use_reference_velocity", _get(flat, "use_reference_velocity")),
            travel_min_m=travel_min,
            travel_max_m=travel_max,
            watchdog_timeout_s=_float(flat, "watchdog_timeout_s", minimum=0.0),
            diagnostics_period_s=positive_float("diagnostics_period_s", _get(flat, "diagnostics_period_s")),
            executor=as_choice("executor", _get(flat, "executor"), EXECUTORS),
            pid_rule=pid_rule,
            pid_crossover_rad_s=pid_crossover,
            realtime_priority=_realtime_priority(flat),
            loop_qos=as_choice("loop_qos", _get(flat, "loop_qos"), LOOP_QOS_CHOICES),
            control_period_s=positive_float("control_period_s", _get(flat, "control_period_s")),
            drive=DriveLoopConfig.from_params(flat),
            soft_limits=soft_limits,
            claim_refuse_within_s=_float(flat, "command_claim.refuse_within_s", minimum=0.0),
            claim_check_period_s=positive_float(
                "command_claim.check_period_s", _get(flat, "command_claim.check_period_s")
            ),
            observation_batch_steps=as_int(
                "observation_batch_steps",
                _get(flat, "observation_batch_steps"),
                minimum=1,
                maximum=MAX_BATCH_STEPS,
            ),
        )


@dataclass(frozen=True)
class ReferenceNodeConfig:
    """Validated parameters of the reference node (see ``config/reference_node.yaml``)."""

    profile: ReferenceProfile
    publish_period_s: float
    travel_min_m: float
    travel_max_m: float
    output: str = "trajectory"
    trajectory_sample_period_s: float = 1.0e-3
    trajectory_horizon_s: float = 10.0
    move_to: MoveToConfig = MoveToConfig()

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "ReferenceNodeConfig":
        """Validate flattened parameters; a bounded profile must stay within the travel.

        Raises
        ------
        ControllerConfigError
            Naming the first invalid parameter (a :class:`ReferenceProfileError`).
        """
        profile = ReferenceProfile.from_params(flat)
        travel_min = finite_float("travel_min_m", _get(flat, "travel_min_m"), error=ReferenceProfileError)
        travel_max = finite_float("travel_max_m", _get(flat, "travel_max_m"), error=ReferenceProfileError)
        if travel_min >= travel_max:
            raise ReferenceProfileError(
                f"travel_min_m ({travel_min:g}) must be < travel_max_m ({travel_max:g})"
            )
        profile.check_travel(travel_min, travel_max)
        period = finite_float(
            "publish_period_s", _get(flat, "publish_period_s"), minimum=0.0, error=ReferenceProfileError
        )
        output = as_choice("output", _get(flat, "output"), REFERENCE_OUTPUTS, error=ReferenceProfileError)
        sample_period = positive_float(
            "trajectory_sample_period_s",
            _get(flat, "trajectory_sample_period_s"),
            error=ReferenceProfileError,
        )
        if sample_period < 1.0e-9:
            raise ReferenceProfileError(
                f"trajectory_sample_period_s = {sample_period:g} s must be >= 1e-9 s (the stamp resolution)"
            )
        horizon = positive_float(
            "trajectory_horizon_s", _get(flat, "trajectory_horizon_s"), error=ReferenceProfileError
        )
        return cls(
            profile=profile,
            publish_period_s=period,
            travel_min_m=travel_min,
            travel_max_m=travel_max,
            output=output,
            trajectory_sample_period_s=sample_period,
            trajectory_horizon_s=horizon,
            move_to=MoveToConfig.from_params(flat),
        )


#: Ranges of the controller node's parameters for their ROS descriptors (inclusive; the
#: node's own checks add what a range cannot say).
CONTROLLER_RANGES = {
    "control_period_s": (0.0, 1.0),
    "gains_retry_period_s": (0.0, math.inf),
    "observation_batch_steps": (1, MAX_BATCH_STEPS),
    "current_limit_a": (0.0, math.inf),
    "anti_windup_bandwidth_rad_s": (0.0, math.inf),
    "watchdog_timeout_s": (0.0, math.inf),
    "diagnostics_period_s": (0.0, math.inf),
    "realtime_priority": (0, 99),
    "feedforward.static_n": (0.0, math.inf),
    "feedforward.coulomb_n": (0.0, math.inf),
    "feedforward.stribeck_velocity_m_s": (0.0, math.inf),
    "feedforward.torque_constant_n_m_per_a": (0.0, math.inf),
    "feedforward.screw_constant_m_per_rad": (0.0, math.inf),
    "feedforward.velocity_threshold_m_s": (0.0, math.inf),
    "feedforward.error_band_m": (0.0, math.inf),
    "feedforward.gain": (0.0, 2.0),
    "pid.crossover_rad_s": (0.0, math.inf),
    "hybrid_integrator.in_position_window_m": (0.0, 1.0e-3),
    "hybrid_integrator.release_window_m": (0.0, 1.0e-3),
    "hybrid_integrator.standstill_time_s": (0.0, 1.0),
    "hybrid_integrator.standstill_band_m": (0.0, 1.0e-3),
    "hybrid_integrator.breakaway_ramp_a_per_s": (0.0, math.inf),
    "hybrid_integrator.breakaway_brake_a": (0.0, math.inf),
    "hybrid_integrator.breakaway_step_m": (0.0, 1.0e-3),
    "hybrid_integrator.holdoff_s": (0.0, 10.0),
    "pid.phase_margin_deg": (0.0, 180.0),
    "pid.integral_ratio": (0.0, math.inf),
    "pid.filter_ratio": (0.0, math.inf),
    "drive.publish_period_s": (0.0, 10.0),
    "drive.wake_ahead_s": (0.0, 1.0),
    "drive.gil_switch_interval_s": (0.0, 0.1),
    "drive.buffer_s": (0.0, 60.0),
    "soft_limits.acceleration_per_ampere_m_s2_per_a": (0.0, math.inf),
    "command_claim.refuse_within_s": (0.0, math.inf),
    "command_claim.check_period_s": (0.0, math.inf),
}
#: Ranges of the reference node's parameters.
REFERENCE_RANGES = {
    "trajectory_sample_period_s": (0.0, math.inf),
    "trajectory_horizon_s": (0.0, math.inf),
    "publish_period_s": (0.0, math.inf),
    "duration_s": (0.0, math.inf),
    "frequency_rad_s": (0.0, math.inf),
    "acceleration_m_s2": (0.0, math.inf),
    "move_to.max_velocity_m_s": (0.0, math.inf),
    "move_to.max_acceleration_m_s2": (0.0, math.inf),
    "move_to.timeout_margin_s": (0.0, math.inf),
    "move_to.fault_timeout_s": (0.0, math.inf),
    "move_to.feedback_period_s": (0.0, math.inf),
    "move_to.limits_timeout_s": (0.0, math.inf),
}
