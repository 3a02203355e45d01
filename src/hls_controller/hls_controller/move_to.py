"""A MoveTo goal without ROS: its checks, and the judgement of the measurements it sees.

The action (``hls_interfaces/action/MoveTo``) is served by the reference node
(:mod:`hls_controller.move_to_server`); this module holds what can be said without a node:

* :func:`check_goal` refuses a goal that cannot be started (a value not finite or out of
  range, a target outside the limits the controller accepts references in) and fills in the
  server's defaults: a :class:`GoalSpec`;
* :class:`GoalTracker` takes the measurements in stamp order and says when the goal ends:

  - ``moving`` until the profile's end (the reference is not at the target yet);
  - then ``settling``: from the first sample at or after the profile's end with
    ``|target - position| <= tolerance`` a run of such samples starts; a sample outside ends
    it;
  - ``in position`` when a run has lasted ``settle_time_s``: the goal is reached;
  - timed out when ``timeout_s`` has passed since the start without that.

Times are the measurements' stamps (sim time in lockstep, the drive loop's ``k·Ts``), never
the clock of the node that judges, so that a lockstep run judges the same way however fast
it runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Tuple

from .errors import ControllerError, ReferenceProfileError
from .validation import as_bool, finite_float, positive_float

__all__ = [
    "GoalRefused",
    "GoalSpec",
    "MoveDefaults",
    "MoveToConfig",
    "check_goal",
    "GoalTracker",
    "MOVING",
    "SETTLING",
    "IN_POSITION",
    "REACHED",
    "TIMED_OUT",
]

MOVING, SETTLING, IN_POSITION = "moving", "settling", "in position"
REACHED, TIMED_OUT = "reached", "timed out"


class GoalRefused(ControllerError):
    """A goal that is not started; the message names the field and the value."""


@dataclass(frozen=True)
class MoveDefaults:
    """The server's values for what a goal leaves at 0 (``move_to.*`` parameters)."""

    max_velocity_m_s: float
    max_acceleration_m_s2: float
    timeout_margin_s: float


def _names(flat: Mapping[str, Any], name: str, count: Optional[int] = None) -> Tuple[str, ...]:
    value = flat[name]
    if isinstance(value, str) or not all(isinstance(v, str) and v for v in value):
        raise ReferenceProfileError(f"{name} must be a list of node or parameter names, got {value!r}")
    if count is not None and len(value) != count:
        raise ReferenceProfileError(f"{name} must name {count} parameters, got {list(value)!r}")
    return tuple(value)


@dataclass(frozen=True)
class MoveToConfig:
    """The ``move_to.*`` parameters of the reference node (``config/reference_node.yaml``)."""

    enabled: bool = True
    # What a goal that gives none gets.
    max_velocity_m_s: float = 0.01
    max_acceleration_m_s2: float = 0.5
    timeout_margin_s: float = 2.0
    # Where the limits come from.
    limits_node: str = "hls_controller"
    limit_parameters: Tuple[str, str] = ("soft_limits.min_m", "soft_limits.max_m")
    limits_timeout_s: float = 2.0
    # Faults and feedback.
    fault_timeout_s: float = 1.0
    watched_nodes: Tuple[str, ...] = ("hls_controller", "ballscrew_sim")
    feedback_period_s: float = 0.02

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "MoveToConfig":
        """From flattened reference-node parameters (``move_to.enabled``, ...).

        Raises
        ------
        ReferenceProfileError
            Naming the first invalid parameter.
        """
        err = ReferenceProfileError
        p = "move_to."
        node = flat[p + "limits_node"]
        if not isinstance(node, str) or not node:
            raise err(f"{p}limits_node must be a node name, got {node!r}")
        return cls(
            enabled=as_bool(p + "enabled", flat[p + "enabled"], error=err),
            max_velocity_m_s=positive_float(p + "max_velocity_m_s", flat[p + "max_velocity_m_s"], error=err),
            max_acceleration_m_s2=positive_float(
                p + "max_acceleration_m_s2", flat[p + "max_acceleration_m_s2"], error=err
            ),
            timeout_margin_s=finite_float(
                p + "timeout_margin_s", flat[p + "timeout_margin_s"], minimum=0.0, error=err
            ),
            fault_timeout_s=positive_float(p + "fault_timeout_s", flat[p + "fault_timeout_s"], error=err),
            feedback_period_s=finite_float(
                p + "feedback_period_s", flat[p + "feedback_period_s"], minimum=0.0, error=err
            ),
            limits_node=node,
            limit_parameters=_names(flat, p + "limit_parameters", 2),  # type: ignore[arg-type]
            limits_timeout_s=positive_float(p + "limits_timeout_s", flat[p + "limits_timeout_s"], error=err),
            watched_nodes=_names(flat, p + "watched_nodes"),
        )

    @property
    def defaults(self) -> "MoveDefaults":
        return MoveDefaults(self.max_velocity_m_s, self.max_acceleration_m_s2, self.timeout_margin_s)


@dataclass(frozen=True)
class GoalSpec:
    """A goal that may start: every limit filled in (SI units, as in the action)."""

    target_position_m: float
    max_velocity_m_s: float
    max_acceleration_m_s2: float
    tolerance_m: float
    settle_time_s: float
    timeout_s: float  # 0: profile duration + settle time + the margin, set at the start


def _finite(name: str, value: float, minimum: Optional[float] = None, positive: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise GoalRefused(f"{name} = {value!r} is not finite")
    if positive and value <= 0.0:
        raise GoalRefused(f"{name} = {value!r} must be > 0")
    if minimum is not None and value < minimum:
        raise GoalRefused(f"{name} = {value!r} must be >= {minimum:g}")
    return value


def check_goal(
    goal: Mapping[str, float],
    limits: Tuple[float, float],
    defaults: MoveDefaults,
    limits_source: str = "the limits",
) -> GoalSpec:
    """Check a goal's fields against the limits; a 0 speed or acceleration limit is the
    server's default.

    Parameters
    ----------
    goal : mapping
        ``target_position_m``, ``max_velocity_m_s``, ``max_acceleration_m_s2``,
        ``tolerance_m``, ``settle_time_s``, ``timeout_s`` (the action's goal fields).
    limits : (float, float)
        ``(lowest, highest)`` target [m] the controller accepts.
    defaults : MoveDefaults
    limits_source : str
        What the limits are, for the message (``"/x/hls_controller's soft_limits.min_m,
        soft_limits.max_m"``).

    Raises
    ------
    GoalRefused
        Naming the field.
    """
    target = _finite("target_position_m", goal["target_position_m"])
    low, high = limits
    if not low <= target <= high:
        raise GoalRefused(
            f"target_position_m = {target:.9g} m is outside [{low:.9g}, {high:.9g}] m ({limits_source})"
        )
    velocity = _finite("max_velocity_m_s", goal["max_velocity_m_s"], minimum=0.0)
    acceleration = _finite("max_acceleration_m_s2", goal["max_acceleration_m_s2"], minimum=0.0)
    return GoalSpec(
        target_position_m=target,
        max_velocity_m_s=velocity if velocity > 0.0 else defaults.max_velocity_m_s,
        max_acceleration_m_s2=acceleration if acceleration > 0.0 else defaults.max_acceleration_m_s2,
        tolerance_m=_finite("tolerance_m", goal["tolerance_m"], positive=True),
        settle_time_s=_finite("settle_time_s", goal["settle_time_s"], minimum=0.0),
        timeout_s=_finite("timeout_s", goal["timeout_s"], minimum=0.0),
    )


class GoalTracker:
    """Judges one goal from its measurements (module docstring).

    Parameters
    ----------
    spec : GoalSpec
    start_s : float
        Stamp of the profile's start [s].
    profile_end_s : float
        Stamp at which the reference reaches the target [s].
    timeout_s : float
        From ``start_s`` [s] (the goal's, or the server's default).
    """

    def __init__(self, spec: GoalSpec, start_s: float, profile_end_s: float, timeout_s: float) -> None:
        self.spec = spec
        self.start_s = start_s
        self.profile_end_s = profile_end_s
        self.timeout_s = timeout_s
        self.state = MOVING
        self.outcome: Optional[str] = None
        self.inside_since: Optional[float] = None
        self.last_stamp_s = -math.inf
        self.last_position_m = math.nan
        self.last_reference_m = math.nan

    @property
    def error_m(self) -> float:
        """``target - position`` of the last measurement [m] (NaN before one)."""
        return self.spec.target_position_m - self.last_position_m

    @property
    def elapsed_s(self) -> float:
        """From the start to the last measurement [s] (0 before one)."""
        return max(0.0, self.last_stamp_s - self.start_s) if math.isfinite(self.last_stamp_s) else 0.0

    def update(self, stamp_s: float, position_m: float, reference_m: float) -> Optional[str]:
        """Take one measurement; returns ``'reached'`` or ``'timed out'`` when the goal ends
        with it, else None. Samples older than the last one are ignored. A missing
        measurement (NaN: a drive's late TPDO, while the controller holds its command) breaks
        a run inside the tolerance, and the last measured position stays the one reported."""
        if self.outcome is not None or stamp_s <= self.last_stamp_s:
            return self.outcome
        self.last_stamp_s = stamp_s
        if math.isfinite(position_m):
            self.last_position_m = position_m
        if math.isfinite(reference_m):
            self.last_reference_m = reference_m
        spec = self.spec
        if stamp_s >= self.profile_end_s:
            inside = abs(spec.target_position_m - position_m) <= spec.tolerance_m
            if not inside:
                self.inside_since = None
                self.state = SETTLING
            else:
                if self.inside_since is None:
                    self.inside_since = stamp_s
                if stamp_s - self.inside_since >= spec.settle_time_s:
                    self.state = IN_POSITION
                    self.outcome = REACHED
                    return self.outcome
                self.state = SETTLING
        if stamp_s - self.start_s > self.timeout_s:
            self.outcome = TIMED_OUT
        return self.outcome
