"""``design_node``: serves the loop-shaping design as ROS parameters and on ``design_record``.

Thin shell around :func:`hls_design.design.design_from_params`:

* every design input (``config/design_node.yaml``) is a ROS parameter with its default
  from that file; ``--ros-args --params-file`` overrides them;
* the node designs at start-up and again on every accepted input change; a change whose
  design fails is rejected through ``SetParametersResult(successful=False)`` with the
  reason naming the parameter, and the previous design stays in force;
* the result is served as the output parameters of docs/architecture.md, all outputs of a
  revision in one atomic update (one ``/parameter_events`` message), and published as an
  ``hls_interfaces/DesignRecord`` (reliable, transient local, depth 1) on ``design_record``,
  relative to the node's namespace (default ``/ballscrew``).

Outputs are read-only for everybody else. rclpy's ``read_only`` descriptor cannot be used:
it also refuses the node's own later updates (``Node._apply_descriptor`` checks it on every
set, and there is no public override). So the outputs keep an ordinary descriptor whose
description says "read-only output", and the on-set callback rejects any set that names an
output unless it is the node's own update.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from hls_interfaces.msg import DesignRecord

from hls_common import topics
from hls_common.errors import ParameterError
from hls_common.node_main import refuse_unknown_overrides
from hls_common.parameters import declare_parameters, describe, override_value
from hls_common.qos import LATCHED_QOS

from .blas import limit_blas_threads
from .design import OUTPUT_PARAMETER_NAMES, PARAMETER_NAMES, DesignResult, design_from_params
from .errors import DesignError
from .params import DESIGN_NODE_NAME, default_params

__all__ = ["DesignNode", "main", "DESIGN_TOPIC", "INPUT_DESCRIPTIONS"]

DESIGN_TOPIC = topics.DESIGN_RECORD
DIAGNOSTICS_PERIOD_S = 1.0

#: What each read-only output is (docs/architecture.md, "Design parameters served").
OUTPUT_DESCRIPTIONS: Dict[str, str] = {
    "design_revision": "revision of the design in force, +1 per accepted design",
    **{f"controller.{m}": f"{m.upper()} of the discrete controller C(z), row-major" for m in "abcd"},
    "controller.n_states": "states of C(z)",
    "controller.n_inputs": "inputs of C(z) (1, 2 or 4)",
    "controller.n_outputs": "outputs of C(z) (1: the current)",
    "controller.sample_time": "sample time of C(z) [s]",
    "analysis.gamma_min": "optimal gamma of the ncf robust stabilisation",
    "analysis.gamma": "gamma of the design, gamma_factor * gamma_min",
    "analysis.ncf_margin": "ncf robustness margin b of the loop",
    "analysis.crossover_rad_s": "loop crossover frequency",
    "analysis.phase_margin_deg": "phase margin of the loop",
    "analysis.gain_margin_db": "gain margin of the loop (+inf: unbounded)",
    "analysis.discrete_closed_loop_stable": "the sampled closed loop is stable",
    "design_json": "the whole design as JSON (hls design --json)",
}

#: Ranges of the design inputs for their ROS descriptors (inclusive; the design's own checks
#: add what a range cannot say, such as gamma_factor > 1).
INPUT_RANGES = {
    "plant.torque_constant_n_m_per_a": (0.0, math.inf),
    "plant.viscous_friction_n_s_per_m": (0.0, math.inf),
    "plant.mass_kg": (0.0, math.inf),
    "plant.screw_constant_m_per_rad": (0.0, math.inf),
    "compliance.motor_mass_kg": (0.0, math.inf),
    "compliance.stiffness_n_per_m": (0.0, math.inf),
    "compliance.damping_n_s_per_m": (0.0, math.inf),
    "gamma_factor": (1.0, 1.0e6),
    "reduced_order": (0, 1000),
    "sample_time": (0.0, 1.0),
    "checks.max_crossover_fraction": (0.0, 1.0),
    "two_dof.rho": (0.0, math.inf),
    "two_dof.reference_model.natural_frequency_rad_s": (0.0, math.inf),
    "two_dof.reference_model.damping": (0.0, math.inf),
    "two_dof.reference_model.time_constant_s": (0.0, math.inf),
    "two_dof.reduced_order": (0, 1000),
}

INPUT_DESCRIPTIONS: Dict[str, str] = {
    "axis_file": "the axis file the plant.* defaults come from (hls_common.axis); '' = the "
    "suite's default axis; fixed once the node runs",
    "plant.torque_constant_n_m_per_a": "motor torque constant Kt [N·m/A], > 0 (default: the axis file's)",
    "plant.viscous_friction_n_s_per_m": "viscous friction Fv [N·s/m], >= 0 (default: the axis file's)",
    "plant.mass_kg": "table mass M [kg], > 0 (default: the axis file's)",
    "plant.screw_constant_m_per_rad": "ball-screw constant R [m/rad], > 0 (default: the axis file's)",
    "plant.outputs": "measured outputs: both ([y, y']) | position ([y])",
    "compliance.enabled": "design for the two-mass table (the first resonance) instead of Eq. 1 (default: the axis file's)",
    "compliance.motor_mass_kg": "two-mass table: motor-side mass J/R^2 [kg], < plant.mass_kg (default: the axis file's)",
    "compliance.stiffness_n_per_m": "two-mass table: axial stiffness [N/m], > 0 (default: the axis file's)",
    "compliance.damping_n_s_per_m": "two-mass table: damping of the stiffness [N·s/m], >= 0 (default: the axis file's)",
    "weight.preset": "W(s): eq9 | case1 | case2 | custom (custom uses weight.numerator/denominator)",
    "weight.numerator": "custom W(s) numerator, descending powers of s",
    "weight.denominator": "custom W(s) denominator, descending powers of s (W proper, no RHP poles)",
    "q_sqrt": "Q^1/2: p entries = diagonal, p*p entries = full matrix row-major (p = plant outputs)",
    "gamma_factor": "gamma / gamma_min, > 1",
    "reduced_order": "balanced-truncation order of C_inf, 1 .. full order",
    "sample_time": "control period T [s], > 0",
    "discretisation.method": "controller discretisation: tustin | zoh",
    "discretisation.computation_delay": "one-sample computation delay: none | loop | controller",
    "checks.max_crossover_fraction": "max continuous crossover as a fraction of pi/T, in (0, 1]",
    "two_dof.enabled": "two-degree-of-freedom design (prefilter + feedback, 4-input controller): true | false",
    "two_dof.rho": "2-DOF: weight rho of model matching against robustness, >= 0",
    "two_dof.reference_model.natural_frequency_rad_s": "2-DOF: reference model natural frequency wn [rad/s], > 0",
    "two_dof.reference_model.damping": "2-DOF: reference model damping zeta, > 0",
    "two_dof.reference_model.time_constant_s": "2-DOF: > 0 selects the first-order model 1/(tau s + 1) [s]",
    "two_dof.reduced_order": "2-DOF: states kept of K = [K1 K2] by balanced truncation",
}

_OUTPUT_TYPES = {
    "design_revision": Parameter.Type.INTEGER,
    "controller.a": Parameter.Type.DOUBLE_ARRAY,
    "controller.b": Parameter.Type.DOUBLE_ARRAY,
    "controller.c": Parameter.Type.DOUBLE_ARRAY,
    "controller.d": Parameter.Type.DOUBLE_ARRAY,
    "controller.n_states": Parameter.Type.INTEGER,
    "controller.n_inputs": Parameter.Type.INTEGER,
    "controller.n_outputs": Parameter.Type.INTEGER,
    "controller.sample_time": Parameter.Type.DOUBLE,
    "analysis.gamma_min": Parameter.Type.DOUBLE,
    "analysis.gamma": Parameter.Type.DOUBLE,
    "analysis.ncf_margin": Parameter.Type.DOUBLE,
    "analysis.crossover_rad_s": Parameter.Type.DOUBLE,
    "analysis.phase_margin_deg": Parameter.Type.DOUBLE,
    "analysis.gain_margin_db": Parameter.Type.DOUBLE,
    "analysis.discrete_closed_loop_stable": Parameter.Type.BOOL,
    "design_json": Parameter.Type.STRING,
}
assert set(_OUTPUT_TYPES) == set(OUTPUT_PARAMETER_NAMES)


def design_record_message(result: DesignResult, revision: int, stamp=None):
    """The ``hls_interfaces/DesignRecord`` of one served design (schema version 1).

    The matrices of the discrete controller (the served gains), the continuous controller,
    the plant and the shaped plant; the analysis figures; the design inputs as
    ``rcl_interfaces/Parameter[]``. :func:`hls_tools.bag.records.design_record` reads it.
    """
    from hls_interfaces.msg import DesignRecord

    from hls_common.interfaces import parameter_messages, state_space_message

    def system(sys, inputs=(), outputs=()):
        return state_space_message(sys.A, sys.B, sys.C, sys.D, float(sys.dt or 0.0), inputs, outputs)

    continuous, discrete = result.continuous_margins, result.discrete_margins
    msg = DesignRecord(
        schema_version=DesignRecord.SCHEMA_VERSION,
        revision=int(revision),
        weight_preset=str(result.spec.weight.preset),
        parameters=parameter_messages(result.spec.to_params()),
    )
    if stamp is not None:
        msg.header.stamp = stamp
    inputs = list(result.input_names)
    msg.controller = system(result.controller_discrete, inputs, ["current_a"])
    msg.controller_continuous = system(result.controller_continuous, inputs, ["current_a"])
    msg.plant = system(result.plant, ["current_a"])
    msg.shaped_plant = system(result.synthesis.shaped_plant)
    msg.gamma_min, msg.gamma = float(result.gamma_min), float(result.gamma)
    msg.ncf_margin, msg.ncf_margin_reduced = float(result.ncf_margin), float(result.ncf_margin_reduced)
    msg.crossover_rad_s = float(continuous.crossover_rad_s)
    msg.phase_margin_deg = float(continuous.phase_margin_deg)
    msg.gain_margin_db = float(continuous.gain_margin_db)
    msg.discrete_crossover_rad_s = float(discrete.crossover_rad_s)
    msg.discrete_phase_margin_deg = float(discrete.phase_margin_deg)
    msg.discrete_gain_margin_db = float(discrete.gain_margin_db)
    msg.discrete_closed_loop_stable = bool(result.discrete_closed_loop_stable)
    msg.discrete_closed_loop_max_abs_pole = float(result.max_abs_discrete_pole)
    msg.full_order, msg.reduced_order = int(result.reduction.full_order), int(result.reduction.order)
    msg.reduction_error_bound = float(result.reduction.error_bound)
    msg.hankel_singular_values = [float(v) for v in result.reduction.hankel_singular_values]
    msg.two_dof = result.two_dof is not None
    if result.two_dof is not None:
        msg.two_dof_rho = float(result.two_dof.synthesis.rho)
        msg.two_dof_gamma = float(result.two_dof.synthesis.gamma)
        msg.model_matching_error = float(result.two_dof.model_matching_error)
    msg.design_time_s = float(result.design_time_s)
    return msg


def _plain(value: Any) -> Any:
    """rclpy array values (array.array) as lists, so the core and JSON see plain types."""
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return value.tolist()
    return value


class DesignNode(Node):
    """Designs on start-up and on every accepted parameter change; serves the result.

    Raises
    ------
    DesignError
        From the constructor, if the start-up parameters give no valid design (the
        process then exits with status 1 rather than serve nothing).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(DESIGN_NODE_NAME, **{"namespace": topics.DEFAULT_NAMESPACE, **kwargs})
        self._internal_update = False
        self._pending: Optional[DesignResult] = None
        self._result: Optional[DesignResult] = None
        self._revision = 0
        self._last_rejection = ""

        try:
            defaults = default_params(axis_file=override_value(self, "axis_file"))
            # Typed and ranged; a value of another type (an integer 5000 for a double) is
            # refused naming the parameter.
            declare_parameters(
                self,
                {name: defaults[name] for name in PARAMETER_NAMES},
                comments={},
                descriptions=INPUT_DESCRIPTIONS,
                ranges=INPUT_RANGES,
                read_only=("axis_file",),
                error=DesignError,
            )
        except ParameterError:
            self.destroy_node()
            raise
        for name in OUTPUT_PARAMETER_NAMES:
            self.declare_parameter(
                name,
                _OUTPUT_TYPES[name],
                ParameterDescriptor(
                    description=describe(
                        name,
                        f"{OUTPUT_DESCRIPTIONS[name]} (read-only output of "
                        "design_node, set by each design revision)",
                    )
                ),
                ignore_override=True,
            )
        try:
            refuse_unknown_overrides(self, "design parameter")
            outputs = sorted(set(self._parameter_overrides) & set(OUTPUT_PARAMETER_NAMES))
            if outputs:
                raise DesignError(
                    outputs[0], "is a read-only output of design_node; a params file or -p cannot set it"
                )
        except ParameterError:
            self.destroy_node()
            raise

        self._design_publisher = self.create_publisher(DesignRecord, DESIGN_TOPIC, LATCHED_QOS)
        self._diagnostics_publisher = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)

        result = design_from_params(self._current_inputs())
        self._serve(result)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self.get_logger().info(
            f"design revision {self._revision}: gamma_min {result.gamma_min:.4g}, "
            f"crossover {result.continuous_margins.crossover_rad_s:.4g} rad/s, "
            f"PM {result.continuous_margins.phase_margin_deg:.3g} deg, "
            f"{result.design_time_s * 1e3:.1f} ms"
        )

    @property
    def result(self) -> Optional[DesignResult]:
        """The design in force."""
        return self._result

    @property
    def revision(self) -> int:
        return self._revision

    def _current_inputs(self) -> Dict[str, Any]:
        return {name: _plain(self.get_parameter(name).value) for name in PARAMETER_NAMES}

    def _reject(self, reason: str) -> SetParametersResult:
        self._last_rejection = reason
        self.get_logger().warning(f"parameter change rejected: {reason}")
        self._publish_diagnostics()
        return SetParametersResult(successful=False, reason=reason)

    def _on_set_parameters(self, parameters: List[Parameter]) -> SetParametersResult:
        if self._internal_update:
            return SetParametersResult(successful=True)
        outputs = [p.name for p in parameters if p.name in OUTPUT_PARAMETER_NAMES]
        if outputs:
            return self._reject(
                f"{outputs[0]}: is a read-only output of {DESIGN_NODE_NAME}; change the design inputs instead"
            )
        candidate = self._current_inputs()
        for parameter in parameters:
            if parameter.type_ == Parameter.Type.NOT_SET:
                return self._reject(f"{parameter.name}: a design input cannot be unset")
            candidate[parameter.name] = _plain(parameter.value)
        self._pending = None
        try:
            self._pending = design_from_params(candidate)
        except DesignError as error:
            return self._reject(str(error))
        except Exception as error:  # noqa: BLE001 - a core bug must not kill the node
            self.get_logger().error(f"design raised unexpectedly:\n{traceback.format_exc()}")
            names = ", ".join(p.name for p in parameters)
            return self._reject(
                f"{names}: the design failed unexpectedly "
                f"({type(error).__name__}: {error}); previous design kept"
            )
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, parameters: List[Parameter]) -> None:
        if self._internal_update or self._pending is None:
            return
        result, self._pending = self._pending, None
        self._serve(result)
        self.get_logger().info(
            f"design revision {self._revision} ({', '.join(p.name for p in parameters)}): "
            f"gamma {result.gamma:.4g}, crossover "
            f"{result.continuous_margins.crossover_rad_s:.4g} rad/s, "
            f"{result.design_time_s * 1e3:.1f} ms"
        )

    def _serve(self, result: DesignResult) -> None:
        """Set all outputs of the next revision atomically and publish the JSON."""
        revision = self._revision + 1
        document = result.to_dict()
        document["design_revision"] = revision
        text = json.dumps(document, allow_nan=False)
        values = {"design_revision": revision, **result.served_parameters(), "design_json": text}
        parameters = [Parameter(name, _OUTPUT_TYPES[name], values[name]) for name in OUTPUT_PARAMETER_NAMES]
        self._internal_update = True
        try:
            outcome = self.set_parameters_atomically(parameters)
        finally:
            self._internal_update = False
        if not outcome.successful:  # pragma: no cover - only if rclpy changes behaviour
            raise RuntimeError(f"could not serve design revision {revision}: {outcome.reason}")
        self._revision = revision
        self._result = result
        self._last_rejection = ""
        self._design_publisher.publish(
            design_record_message(result, revision, self.get_clock().now().to_msg())
        )
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        result = self._result
        status = DiagnosticStatus(name=f"{self.get_fully_qualified_name()}: design", hardware_id="hls_design")
        if result is None:
            status.level = DiagnosticStatus.ERROR
            status.message = "no design"
        else:
            status.level = DiagnosticStatus.WARN if self._last_rejection else DiagnosticStatus.OK
            status.message = f"revision {self._revision} in force" + (
                f"; last change rejected: {self._last_rejection}" if self._last_rejection else ""
            )
            status.values = [
                KeyValue(key="design_revision", value=str(self._revision)),
                KeyValue(key="gamma", value=f"{result.gamma:.6g}"),
                KeyValue(key="crossover_rad_s", value=f"{result.continuous_margins.crossover_rad_s:.6g}"),
                KeyValue(key="max_abs_discrete_pole", value=f"{result.max_abs_discrete_pole:.6g}"),
                KeyValue(key="design_time_ms", value=f"{result.design_time_s * 1e3:.3f}"),
            ]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_publisher.publish(message)


#: ``design_node --help``'s description.
DESCRIPTION = (
    "Serve the H-infinity loop-shaping design of the ball-screw controller as ROS "
    "parameters (controller.a/b/c/d, analysis.*, design_revision) and on "
    "design_record (hls_interfaces/DesignRecord, relative to the namespace, default "
    "/ballscrew); redesign on every parameter change."
)


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``design_node``; returns the exit status (1: no valid design)."""
    from hls_common.errors import HlsError
    from hls_common.node_main import run_node

    limit_blas_threads(1)
    return run_node(
        args,
        "design_node",
        DESCRIPTION,
        "config/design_node.yaml of package hls_design",
        DesignNode,
        (HlsError,),
        lambda node: "single_threaded",
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
