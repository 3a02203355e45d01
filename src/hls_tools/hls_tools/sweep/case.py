"""One case of a sweep: the graph's parameters in, the metrics of ``hls report`` out.

A case is what ``hls run`` would start, given as each node's complete flat parameters
(package defaults, case, scenario and the swept values, layered as ``hls run`` does). It
runs through the same code the nodes run, without ROS:

1. the design node's synthesis (:func:`hls_design.design_from_params`), and the gains the
   controller would acquire from it (``gains_source: design_node`` or ``pid``,
   :mod:`hls_controller.gains_sources`): :func:`case_design`, computed once per distinct
   design and shared by its cases;
2. the reference the controller follows in a lockstep run: the reference node's trajectory
   (:func:`hls_controller.references.trajectory_points`) evaluated by the controller's
   :class:`~hls_controller.trajectory.TrajectoryCursor` at each measurement stamp ``k·Ts``;
3. the fused closed loop (:func:`hls_tools.closed_loop.simulate_closed_loop`), bit-identical
   to a lockstep run of the graph;
4. the report's metrics of those signals (:func:`hls_tools.report.signal_metrics`), and the
   ν-gap certificate (:mod:`hls_tools.sweep.certificate`).

Parameters that only shape the ROS side (executors, QoS, timeouts, diagnostics) change
nothing here and cannot be swept (:data:`ROS_ONLY_PARAMETERS`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ballscrew_sim.plant import PlantParameters
from hls_common.stamps import ns_to_s
from hls_common.topics import JOINT_NAME
from hls_controller.controller_config import ControllerNodeConfig, ReferenceNodeConfig
from hls_controller.move_to import MoveToConfig
from hls_controller.discrete_controller import DiscreteController
from hls_controller.gains import ControllerGains
from hls_controller.references import trajectory_points
from hls_controller.trajectory import ReferenceTrajectory, TrajectoryCursor

from .. import metrics
from ..closed_loop import simulate_closed_loop
from ..report import (
    PRESET_LABELS,
    SIGNAL_METRICS,
    ReportOptions,
    RunSignals,
    controller_label,
    signal_metrics,
)
from .errors import SweepError

__all__ = [
    "DESIGN_NODE",
    "SIM_NODE",
    "CONTROLLER_NODE",
    "REFERENCE_NODE",
    "LOOP_NODES",
    "ROS_ONLY_PARAMETERS",
    "CaseInputs",
    "CaseDesign",
    "case_design",
    "run_case",
    "VERDICTS",
    "case_verdict",
    "lockstep_reference",
    "measurement_stamps",
    "case_signals",
]

DESIGN_NODE, SIM_NODE, CONTROLLER_NODE, REFERENCE_NODE = (
    "design_node",
    "ballscrew_sim",
    "hls_controller",
    "reference_node",
)
#: The nodes whose parameters shape the closed loop (the recorder's do not).
LOOP_NODES = (DESIGN_NODE, SIM_NODE, CONTROLLER_NODE, REFERENCE_NODE)

#: Parameters of the loop nodes that only shape the ROS side: sweeping them would give the
#: same row for every value, so they are refused.
ROS_ONLY_PARAMETERS: Dict[str, Tuple[str, ...]] = {
    SIM_NODE: (
        "mode",
        "start_paused",
        "stop_time_s",
        "lockstep_timeout_s",
        "lockstep_republish",
        "command_timeout_s",
        "diagnostics_period_s",
        "executor",
        "realtime_priority",
        "loop_qos",
        "use_sim_time",
    ),
    CONTROLLER_NODE: (
        "design_node_name",
        "gains_retry_period_s",
        "watchdog_timeout_s",
        "diagnostics_period_s",
        "executor",
        "realtime_priority",
        "loop_qos",
        "use_sim_time",
    ),
    # move_to.*: how the node serves MoveTo goals, which a sweep's runs do not send.
    REFERENCE_NODE: (
        "publish_period_s",
        "output",
        "use_sim_time",
        *(f"move_to.{f.name}" for f in dataclasses.fields(MoveToConfig)),
    ),
    DESIGN_NODE: ("use_sim_time",),
}

#: Gains sources a case can run offline (``design_json`` and ``parameters`` need files or
#: values from outside the graph's parameters).
OFFLINE_GAINS_SOURCES = ("design_node", "pid")


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=float)


def _digest(value: Any, length: int = 16) -> str:
    return hashlib.sha256(_canonical(value).encode()).hexdigest()[:length]


@dataclass(frozen=True)
class CaseInputs:
    """Complete flat parameters of the loop's nodes for one case.

    Attributes
    ----------
    duration_s : float
        Sim time of the run [s]; the run has ``round(duration_s / control_period_s)``
        measurements, as the lockstep simulator's ``stop_time_s``.
    parameters : dict of {str: dict}
        ``{node name: {dotted parameter: value}}`` for :data:`LOOP_NODES`.
    values : dict of {str: Any}
        The swept values of this case, ``{'NODE.PARAMETER': value}`` (columns of the row).
    """

    duration_s: float
    parameters: Dict[str, Dict[str, Any]]
    values: Dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def case_id(self) -> str:
        """16 hex digits of the SHA-256 of the loop's parameters and duration: the same
        inputs give the same id in every sweep (what a resumed sweep skips)."""
        return _digest({"duration_s": self.duration_s, "parameters": self.parameters})

    @functools.cached_property
    def design_key(self) -> str:
        """Id of what the design, the gains and its label depend on (cases sharing it share
        a design)."""
        controller = self.parameters[CONTROLLER_NODE]
        return _digest(
            {
                "design": self.parameters[DESIGN_NODE],
                "gains": {
                    k: v
                    for k, v in controller.items()
                    if k == "gains_source"
                    or k.startswith("pid.")
                    or k in ("control_period_s", "hybrid_integrator.enabled")
                },
            }
        )


@dataclass(frozen=True)
class CaseDesign:
    """A design and the gains the controller runs, with what certifies them.

    Attributes
    ----------
    key : str
        :attr:`CaseInputs.design_key`.
    label : str
        ``Case 2``, ``PID``, ... (the report's case labels).
    gains : ControllerGains
    gamma : float or None
        γ of the H∞ design (None for a PID).
    ncf_margin : float
        ``b`` of the loop that runs, in the certificate's coordinates
        (:mod:`hls_tools.sweep.certificate`).
    certificate : dict
        What :func:`hls_tools.sweep.certificate.nu_gap_certificate` needs: the nominal plant's
        parameters, W, Q^½ and the controller in the certificate's coordinates.
    design_time_s : float
        Wall time of the synthesis and the gains [s].
    analysis : dict
        The design node's ``analysis.*`` values without the prefix (margins, crossover,
        stability of the sampled loop) of the H∞ loop; empty for a PID, whose loop the design
        node does not analyse.
    """

    key: str
    label: str
    gains: ControllerGains
    gamma: Optional[float]
    ncf_margin: float
    certificate: Dict[str, Any]
    design_time_s: float
    analysis: Dict[str, Any] = field(default_factory=dict)


def _label(design_params: Mapping[str, Any], controller: Mapping[str, Any]) -> str:
    """The report's label of a case's loop (:func:`hls_tools.report.case_label` for a bag)."""
    if controller.get("gains_source") == "pid":
        return controller_label("PID", controller)
    preset = design_params.get("weight.preset", "custom")
    label = PRESET_LABELS.get(preset, str(preset))
    if design_params.get("two_dof.enabled") is True:
        label = f"{label} 2-DOF"
    return controller_label(label, controller)


def case_design(inputs: CaseInputs) -> CaseDesign:
    """The design node's result and the controller's gains for ``inputs``.

    Raises
    ------
    SweepError
        The design fails (naming the parameter) or the gains source cannot run offline.
    """
    from hls_design import DesignError, design_from_params
    from hls_controller.errors import ControllerError
    from hls_controller.gains_sources import gains_from_design_values, pid_from_design_values

    from .certificate import hinf_certificate, pid_certificate

    start = time.perf_counter()
    design_params = inputs.parameters[DESIGN_NODE]
    controller = _controller_config(inputs)
    if controller.gains_source not in OFFLINE_GAINS_SOURCES:
        raise SweepError(
            f"{CONTROLLER_NODE}.gains_source = {controller.gains_source!r} cannot run "
            f"in a sweep; use one of {', '.join(OFFLINE_GAINS_SOURCES)}"
        )
    try:
        result = design_from_params(design_params)
    except DesignError as exc:
        raise SweepError(f"{DESIGN_NODE}: {exc}") from exc
    served = {**design_params, **result.served_parameters(), "design_revision": 1}
    try:
        if controller.gains_source == "pid":
            gains, pid = pid_from_design_values(served, controller.pid_rule, controller.pid_crossover_rad_s)
            gamma = None
            margin, certificate = pid_certificate(result, pid)
        else:
            gains = gains_from_design_values(served)
            gamma = float(result.gamma)
            margin, certificate = hinf_certificate(result)
    except ControllerError as exc:
        raise SweepError(f"{CONTROLLER_NODE}: {exc}") from exc
    analysis = (
        {}
        if controller.gains_source == "pid"
        else {k[len("analysis.") :]: v for k, v in served.items() if k.startswith("analysis.")}
    )
    return CaseDesign(
        inputs.design_key,
        _label(design_params, inputs.parameters[CONTROLLER_NODE]),
        gains,
        gamma,
        margin,
        certificate,
        time.perf_counter() - start,
        analysis,
    )


def _controller_config(inputs: CaseInputs) -> ControllerNodeConfig:
    from hls_controller.errors import ControllerError

    try:
        return ControllerNodeConfig.from_params(inputs.parameters[CONTROLLER_NODE])
    except ControllerError as exc:
        raise SweepError(f"{CONTROLLER_NODE}: {exc}") from exc


def plant_parameters(inputs: CaseInputs) -> PlantParameters:
    """The simulator's plant of the case (validated as the node validates it)."""
    from ballscrew_sim.errors import BallscrewSimError

    try:
        return PlantParameters.from_ros_params(inputs.parameters[SIM_NODE], strict=True)
    except BallscrewSimError as exc:
        raise SweepError(f"{SIM_NODE}: {exc}") from exc


def lockstep_reference(
    reference: ReferenceNodeConfig,
    controller: ControllerNodeConfig,
    n_steps: int,
    control_period_s: float,
    stamps_s: Optional[np.ndarray] = None,
) -> Tuple[np.ndarray, np.ndarray]:
    """The reference a lockstep run's controller uses at measurements ``k = 0 .. n-1``.

    The reference node publishes its profile once as a trajectory of stamp 0 (start at the
    first measurement, ``t_0 = 0``); the controller evaluates it at each measurement stamp
    ``k·Ts``, the stamp the simulator writes (integer nanoseconds), converted as the
    controller converts stamps. The same steps give the same floats.

    ``stamps_s``, when given, are :func:`measurement_stamps` of these steps (a caller that
    needs them too computes them once).

    Returns
    -------
    reference_m, reference_velocity_m_s : ndarray, shape (n_steps,)
        ``reference_velocity_m_s`` is zero where the controller ignores velocity
        references (``use_reference_velocity: false``).
    """
    points = trajectory_points(
        reference.profile,
        reference.travel_min_m,
        reference.travel_max_m,
        reference.trajectory_sample_period_s,
        reference.trajectory_horizon_s,
    )
    trajectory = ReferenceTrajectory.from_points(
        [JOINT_NAME],
        0.0,
        [ns_to_s(ns) for ns in points.times_ns],
        [[p] for p in points.positions_m],
        [[v] for v in points.velocities_m_s],
        controller.travel_min_m,
        controller.travel_max_m,
    )
    cursor = TrajectoryCursor(trajectory)
    stamps = measurement_stamps(n_steps, control_period_s) if stamps_s is None else stamps_s
    r = np.empty(stamps.size)
    rv = np.empty(stamps.size)
    for k, stamp in enumerate(stamps.tolist()):
        r[k], rv[k] = cursor.evaluate(stamp)
    if not controller.use_reference_velocity:
        rv[:] = 0.0
    return r, rv


def measurement_stamps(n_steps: int, control_period_s: float) -> np.ndarray:
    """The stamps of the simulator's measurements ``k = 0 .. n-1`` [s], shape (n_steps,):
    ``k·Ts`` rounded to integer nanoseconds, as the node writes them, converted as every
    reader converts stamps (the bag's time base, to the last bit)."""
    period_ns = control_period_s * 1e9
    return np.array([ns_to_s(int(round(k * period_ns))) for k in range(n_steps)])


def _reference_config(inputs: CaseInputs) -> ReferenceNodeConfig:
    from hls_controller.errors import ControllerError

    try:
        return ReferenceNodeConfig.from_params(inputs.parameters[REFERENCE_NODE])
    except ControllerError as exc:
        raise SweepError(f"{REFERENCE_NODE}: {exc}") from exc


def n_steps(inputs: CaseInputs, plant: PlantParameters) -> int:
    """Measurements of the run: ``round(duration_s / control_period_s)``."""
    return int(round(inputs.duration_s / plant.control_period_s))


def case_signals(
    inputs: CaseInputs, design: CaseDesign, reference_cache: Optional[Dict[Any, Any]] = None
) -> Dict[str, np.ndarray]:
    """The fused closed loop of one case (:func:`hls_tools.closed_loop.simulate_closed_loop`).

    ``reference_cache`` (a chunk's dict) spares re-evaluating the same trajectory and the
    same anti-windup gain for every case of a chunk.
    """
    plant = plant_parameters(inputs)
    controller = _controller_config(inputs)
    n = n_steps(inputs, plant)
    if abs(design.gains.sample_time_s - plant.control_period_s) > 1e-9 * plant.control_period_s:
        raise SweepError(
            f"the design's sample_time ({design.gains.sample_time_s:g} s) differs from "
            f"{SIM_NODE}.control_period_s ({plant.control_period_s:g} s); sweep both together"
        )
    cache: Dict[Any, Any] = {} if reference_cache is None else reference_cache

    def cached(key: Any, compute):
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    stamps = cached(
        ("stamps", n, plant.control_period_s), lambda: measurement_stamps(n, plant.control_period_s)
    )
    r, rv = cached(
        (
            "reference",
            _digest(
                {
                    "reference": inputs.parameters[REFERENCE_NODE],
                    "travel": [controller.travel_min_m, controller.travel_max_m],
                    "velocity": controller.use_reference_velocity,
                }
            ),
            n,
            plant.control_period_s,
        ),
        lambda: lockstep_reference(_reference_config(inputs), controller, n, plant.control_period_s, stamps),
    )
    gain = cached(
        ("anti-windup", design.key, _digest(dataclasses.asdict(controller.options))),
        lambda: DiscreteController(design.gains, controller.options).anti_windup_gain,
    )
    signals = simulate_closed_loop(
        design.gains,
        plant,
        r,
        rv,
        controller.options,
        anti_windup_gain=gain,
        controller_soft_limits=controller.soft_limits,
        drive_soft_limits=_drive_soft_limits(inputs, plant),
    )
    # The bag's time base: the same k·Ts as the loop's t_s, but stamped in nanoseconds.
    signals["t_s"] = stamps
    return signals


def _drive_soft_limits(inputs: CaseInputs, plant):
    """The simulator's soft limits of ``inputs``, as its node applies them."""
    from ballscrew_sim.simulator import SimSettings, drive_soft_limits

    return drive_soft_limits(plant, SimSettings.from_ros_params(inputs.parameters[SIM_NODE]))


def diverged(signals: Mapping[str, np.ndarray]) -> bool:
    """Whether the simulated loop went unstable: a non-finite value, an end stop reached, or
    the current saturated in more than half of the second half of the run (a stable loop
    saturates only in transients; an unstable one, held by the current limit, all along)."""
    position = signals["true_position_m"]
    if not np.all(np.isfinite(position)) or not np.all(np.isfinite(signals["command_a"])):
        return True
    if np.any(signals["at_limit"] != 0.0):
        return True
    tail = signals["saturated"][signals["saturated"].size // 2 :]
    return bool(tail.size and np.mean(tail) > 0.5)


#: Values of a row's ``verdict``, worst first.
VERDICTS = ("diverged", "hunting", "uncertified", "robust")


def case_verdict(row: Mapping[str, Any]) -> str:
    """One verdict of a case over both of its plant's changes: the linear one (the ν-gap
    certificate: ``certified_stable``) and the friction (the simulation: ``hunting``).

    ``diverged`` (the simulated loop went unstable), else ``hunting`` (it ends in a stick-slip
    limit cycle), else ``uncertified`` (no hunting, but linear theory does not vouch for the
    stability of this plant), else ``robust`` (certified, and free of hunting here).
    """
    if row.get("diverged"):
        return "diverged"
    if row.get("hunting"):
        return "hunting"
    if not row.get("certified_stable"):
        return "uncertified"
    return "robust"


def run_case(
    inputs: CaseInputs,
    design: CaseDesign,
    options: ReportOptions = ReportOptions(),
    reference_cache: Optional[Dict[Any, Any]] = None,
) -> Dict[str, Any]:
    """One row of the sweep's results.

    Returns
    -------
    dict
        ``case_id``, ``design`` (label), the swept values under their dotted names, the
        :data:`hls_tools.report.SIGNAL_METRICS` (``None`` where they do not apply, NaN kept),
        ``gamma``, ``ncf_margin``, ``nu_gap``, ``certified_stable``, ``diverged``,
        ``verdict`` (:func:`case_verdict`), ``error`` (None, or why the case could not run)
        and ``wall_time_s``.
    """
    from .certificate import nu_gap_certificate

    start = time.perf_counter()
    row: Dict[str, Any] = {"case_id": inputs.case_id, "design": design.label}
    row.update(inputs.values)
    row.update(dict.fromkeys(SIGNAL_METRICS))
    row.update(
        {
            "reference_kind": None,
            "gamma": design.gamma,
            "ncf_margin": design.ncf_margin,
            "nu_gap": None,
            "certified_stable": None,
            "diverged": None,
            "verdict": None,
            "error": None,
        }
    )
    try:
        signals = case_signals(inputs, design, reference_cache)
        # The signals hls report takes from a bag: true state, the controller's reference
        # and command at the measurement stamps, the encoder position.
        run = RunSignals(
            label=design.label,
            name=inputs.case_id,
            bag=None,
            kind=metrics.classify_reference(signals["t_s"], signals["reference_m"]),
            time_s=signals["t_s"],
            position_m=signals["true_position_m"],
            velocity_m_s=signals["true_velocity_m_s"],
            reference_m=signals["reference_m"],
            current_time_s=signals["t_s"],
            current_a=signals["command_a"],
            encoder_position_m=signals["position_m"],
        )
        found = signal_metrics(run, options)
        row.update({k: found[k] for k in SIGNAL_METRICS})
        row["reference_kind"] = found["reference_kind"]
        row["diverged"] = diverged(signals)
        gap = nu_gap_certificate(design, plant_parameters(inputs))
        row["nu_gap"] = gap
        row["certified_stable"] = bool(gap < design.ncf_margin)
        row["verdict"] = case_verdict(row)
    except SweepError as exc:
        row["error"] = str(exc)
    except Exception as exc:  # a metric or the loop failed: the row says why, the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
    for key, value in row.items():
        if isinstance(value, np.generic):
            row[key] = value.item()
        if isinstance(row[key], float) and math.isinf(row[key]):
            row[key] = math.nan
    row["wall_time_s"] = time.perf_counter() - start
    return row
