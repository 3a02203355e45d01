"""Turning served design parameters, design files and the PID rule into gains (no ROS).

The controller node reads the design node's outputs with ONE ``GetParameters`` call
(:data:`DESIGN_GAINS_REQUEST` or :data:`PID_REQUEST`) and hands the values, converted to
plain Python, to :func:`gains_from_design_values` / :func:`pid_from_design_values`. The
design node sets all outputs of a revision in one atomic update, so the values of one
call always belong to one revision; a set that is incomplete or inconsistent is refused
as a whole (:class:`GainsUnavailable`) and the controller keeps what it has.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Tuple

from hls_common import plant_constants
from hls_common.ament import PackageNotFound, package_config
from hls_common.axis import with_axis_values
from hls_common.params_file import load_ros_params

from .errors import ControllerConfigError, ControllerError
from .gains import ControllerGains, gains_from_params
from .pid import PidGains, PidRule, pid_controller, plant_coefficients, tune_pid

__all__ = [
    "GainsUnavailable",
    "DESIGN_GAINS_REQUEST",
    "PID_REQUEST",
    "PID_PLANT_PARAMETERS",
    "gains_from_design_values",
    "pid_from_design_values",
    "pid_standalone",
    "gains_from_design_json",
]

#: Parameters of ``design_node`` fetched for ``gains_source: design_node``.
DESIGN_GAINS_REQUEST: Tuple[str, ...] = (
    "design_revision",
    "controller.a",
    "controller.b",
    "controller.c",
    "controller.d",
    "controller.n_states",
    "controller.n_inputs",
    "controller.n_outputs",
    "controller.sample_time",
)

#: The design inputs the PID rule needs (the design node's names).
PID_PLANT_PARAMETERS: Tuple[str, ...] = (
    plant_constants.MASS,
    plant_constants.VISCOUS_FRICTION,
    plant_constants.TORQUE_CONSTANT,
    plant_constants.SCREW_CONSTANT,
)

#: Parameters of ``design_node`` fetched for ``gains_source: pid``.
PID_REQUEST: Tuple[str, ...] = (
    "design_revision",
    "analysis.crossover_rad_s",
    "controller.sample_time",
    "controller.n_inputs",
) + PID_PLANT_PARAMETERS


class GainsUnavailable(ControllerError):
    """The source has no usable gains (yet); the message says why."""


def _revision(values: Mapping[str, Any]) -> int:
    revision = values.get("design_revision")
    if revision is None:
        raise GainsUnavailable("design_revision is not set: the design node serves no design yet")
    if isinstance(revision, bool) or not isinstance(revision, int):
        raise GainsUnavailable(f"design_revision must be an integer, got {revision!r}")
    return revision


def gains_from_design_values(values: Mapping[str, Any]) -> ControllerGains:
    """Gains from the values of :data:`DESIGN_GAINS_REQUEST` (``None`` for unset ones).

    Raises
    ------
    GainsUnavailable
        No design yet, or the set is incomplete/inconsistent (message names the parameter).
    """
    revision = _revision(values)
    try:
        return gains_from_params(values, revision=revision, source="design_node")
    except ControllerConfigError as exc:
        raise GainsUnavailable(f"design revision {revision}: {exc}") from None


def _pid(
    plant: Mapping[str, Any],
    crossover_rad_s: float,
    sample_time_s: float,
    velocity_input: bool,
    rule: PidRule,
    revision: int,
    source: str,
) -> Tuple[ControllerGains, PidGains]:
    b, a = plant_coefficients(
        plant[plant_constants.MASS],
        plant[plant_constants.VISCOUS_FRICTION],
        plant[plant_constants.TORQUE_CONSTANT],
        plant[plant_constants.SCREW_CONSTANT],
    )
    gains = tune_pid(b, a, crossover_rad_s, sample_time_s, rule)
    return pid_controller(gains, sample_time_s, velocity_input, revision, source), gains


def pid_from_design_values(
    values: Mapping[str, Any], rule: PidRule, crossover_rad_s: float = 0.0
) -> Tuple[ControllerGains, PidGains]:
    """PID tuned to the served design (values of :data:`PID_REQUEST`).

    Parameters
    ----------
    values : mapping
    rule : PidRule
    crossover_rad_s : float
        > 0 overrides the design's ``analysis.crossover_rad_s``.

    Raises
    ------
    GainsUnavailable
        No design yet or a value is missing.
    PidTuningError
        The rule cannot be met.
    """
    revision = _revision(values)
    missing = [name for name in PID_REQUEST if values.get(name) is None]
    if missing:
        raise GainsUnavailable(f"design revision {revision}: {', '.join(missing)} not set")
    crossover = crossover_rad_s if crossover_rad_s > 0.0 else values["analysis.crossover_rad_s"]
    return _pid(
        values,
        crossover,
        values["controller.sample_time"],
        values["controller.n_inputs"] in (2, 4),
        rule,
        revision,
        "pid",
    )


#: Where the standalone PID finds the design's measured outputs: the design node's defaults file.
DESIGN_PACKAGE, DESIGN_DEFAULTS_FILE, DESIGN_NODE = "hls_design", "design_node.yaml", "design_node"


def pid_standalone(
    rule: PidRule, crossover_rad_s: float, sample_time_s: float, axis_file: str = ""
) -> Tuple[ControllerGains, PidGains]:
    """PID for ``crossover_rad_s`` at ``sample_time_s`` (the controller's period) [s], with the
    nominal plant of the axis file ``axis_file`` ("": the suite's default axis).

    Reads the plant from the axis file (:mod:`hls_common.axis`, the one place it is written
    down) and the measured outputs from ``hls_design``'s ``config/design_node.yaml``, as files,
    so no design node runs and no synthesis code is imported. A machine with the controller
    but not ``hls_design`` installed gets a clear error.

    Raises
    ------
    GainsUnavailable
        ``hls_design``'s defaults file is not installed.
    """
    try:
        path = package_config(DESIGN_PACKAGE, DESIGN_DEFAULTS_FILE)
    except PackageNotFound as exc:
        raise GainsUnavailable(
            f"gains_source pid with pid.crossover_rad_s > 0 takes the nominal plant from "
            f"{DESIGN_PACKAGE}'s config/{DESIGN_DEFAULTS_FILE}, which is not installed ({exc}); "
            "use pid.crossover_rad_s: 0 with a design node"
        ) from None
    flat = with_axis_values(DESIGN_NODE, load_ros_params(path, DESIGN_NODE), axis_file)
    return _pid(flat, crossover_rad_s, sample_time_s, flat["plant.outputs"] == "both", rule, 0, "pid")


def gains_from_design_json(path: str) -> ControllerGains:
    """Gains from a design file (``hls design --json``, or a design record's JSON).

    Raises
    ------
    GainsUnavailable
        Unreadable file, invalid JSON, or no valid ``controller_discrete``.
    """
    try:
        document = json.loads(Path(path).read_text())
    except OSError as exc:
        raise GainsUnavailable(f"design_json_path {path!r}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise GainsUnavailable(f"design_json_path {path!r}: not valid JSON ({exc})") from None
    if not isinstance(document, dict):
        raise GainsUnavailable(f"design_json_path {path!r}: expected a JSON object")
    revision = document.get("design_revision", 0)
    if isinstance(revision, bool) or not isinstance(revision, int):
        revision = 0
    try:
        return ControllerGains.from_design(document, revision=revision, source="design_json")
    except ControllerError as exc:
        raise GainsUnavailable(f"design_json_path {path!r}: {exc}") from None
