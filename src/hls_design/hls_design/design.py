"""The design pipeline: plant -> shaped plant -> C∞ -> reduction -> C -> c2d -> analysis.

:func:`design_from_params` is the entry point for the node and the command line; it takes
flat dotted ROS parameter names (missing ones default from ``config/design_node.yaml``)
and returns a :class:`DesignResult`, or raises a :class:`~hls_design.errors.DesignError`
naming the parameter at fault.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

import control as ct
import numpy as np

from .analysis import (
    LoopMargins,
    closed_loop_poles,
    frequency_grid,
    loop_gain_function,
    loop_margins,
    ncf_margin,
)
from .discretise import COMPUTATION_DELAYS, DISCRETISATION_METHODS, add_output_delay, discretise, sample_plant
from .errors import DesignError, ReductionError, SampleRateError
from .params import (
    check_known,
    default_params,
    require_choice,
    require_float,
    require_float_list,
    require_int,
)
from .plant import NominalPlant, ballscrew_plant, output_names
from .reduction import ReducedController, balanced_truncation
from .synthesis import MAX_GAMMA_FACTOR, NcfSynthesis, ncf_synthesis, shaped_plant
from .two_dof import (
    TwoDofDesign,
    TwoDofSpec,
    model_matching_error,
    two_dof_final_controller,
    two_dof_synthesis,
)
from .weights import WeightSpec, q_sqrt_matrix

__all__ = [
    "PARAMETER_NAMES",
    "OUTPUT_PARAMETER_NAMES",
    "DesignSpec",
    "DesignResult",
    "design",
    "design_from_params",
]

#: Every design input, as dotted ROS parameter names (the keys of config/design_node.yaml).
PARAMETER_NAMES: Tuple[str, ...] = (
    "axis_file",
    "plant.torque_constant_n_m_per_a",
    "plant.viscous_friction_n_s_per_m",
    "plant.mass_kg",
    "plant.screw_constant_m_per_rad",
    "plant.outputs",
    "compliance.enabled",
    "compliance.motor_mass_kg",
    "compliance.stiffness_n_per_m",
    "compliance.damping_n_s_per_m",
    "weight.preset",
    "weight.numerator",
    "weight.denominator",
    "q_sqrt",
    "gamma_factor",
    "reduced_order",
    "sample_time",
    "discretisation.method",
    "discretisation.computation_delay",
    "checks.max_crossover_fraction",
    "two_dof.enabled",
    "two_dof.rho",
    "two_dof.reference_model.natural_frequency_rad_s",
    "two_dof.reference_model.damping",
    "two_dof.reference_model.time_constant_s",
    "two_dof.reduced_order",
)

#: Read-only outputs served by design_node (docs/architecture.md), in serving order.
OUTPUT_PARAMETER_NAMES: Tuple[str, ...] = (
    "design_revision",
    "controller.a",
    "controller.b",
    "controller.c",
    "controller.d",
    "controller.n_states",
    "controller.n_inputs",
    "controller.n_outputs",
    "controller.sample_time",
    "analysis.gamma_min",
    "analysis.gamma",
    "analysis.ncf_margin",
    "analysis.crossover_rad_s",
    "analysis.phase_margin_deg",
    "analysis.gain_margin_db",
    "analysis.discrete_closed_loop_stable",
    "design_json",
)

SCHEMA = "hls_design.DesignResult/1"


@dataclass(frozen=True)
class DesignSpec:
    """Validated design inputs.

    Attributes
    ----------
    plant : NominalPlant
    weight : WeightSpec
    q_sqrt : ndarray, shape (p, p)
    gamma_factor : float
        γ / γ_min, > 1.
    reduced_order : int
        Order of the truncated C∞, >= 1.
    sample_time : float
        Control period T [s], > 0.
    discretisation : str
        ``'tustin'`` or ``'zoh'``.
    computation_delay : str
        ``'none'``, ``'loop'`` or ``'controller'`` (see :mod:`hls_design.discretise`).
    max_crossover_fraction : float
        Largest allowed continuous crossover as a fraction of π/T, in (0, 1].
    two_dof_block : TwoDofSpec
        The ``two_dof.*`` inputs (:mod:`hls_design.two_dof`); :attr:`two_dof` is the block
        when it is enabled, None for the paper's 1-DOF design.
    """

    plant: NominalPlant
    weight: WeightSpec
    q_sqrt: np.ndarray
    gamma_factor: float
    reduced_order: int
    sample_time: float
    discretisation: str
    computation_delay: str
    max_crossover_fraction: float
    two_dof_block: TwoDofSpec = field(default_factory=TwoDofSpec)

    @property
    def two_dof(self) -> Optional[TwoDofSpec]:
        """The two-degree-of-freedom block when enabled, else None."""
        return self.two_dof_block if self.two_dof_block.enabled else None

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "DesignSpec":
        """Validate a complete flat parameter set (all of :data:`PARAMETER_NAMES`).

        Raises
        ------
        DesignError
            Unknown, missing or invalid parameter, named.
        """
        check_known(params, PARAMETER_NAMES)
        plant = NominalPlant.from_params(params)
        weight = WeightSpec.from_params(params)
        q_sqrt = q_sqrt_matrix(require_float_list(params, "q_sqrt"), plant.n_outputs)
        return cls(
            plant=plant,
            weight=weight,
            q_sqrt=q_sqrt,
            gamma_factor=require_float(params, "gamma_factor", lower=1.0, upper=MAX_GAMMA_FACTOR),
            reduced_order=require_int(params, "reduced_order", lower=1),
            sample_time=require_float(params, "sample_time", lower=0.0),
            discretisation=require_choice(params, "discretisation.method", DISCRETISATION_METHODS),
            computation_delay=require_choice(params, "discretisation.computation_delay", COMPUTATION_DELAYS),
            max_crossover_fraction=require_float(
                params, "checks.max_crossover_fraction", lower=0.0, upper=1.0
            ),
            two_dof_block=_two_dof_block(params, plant),
        )

    def to_params(self) -> Dict[str, Any]:
        """Flat parameters (JSON-friendly) that reproduce this spec."""
        params = self.plant.to_params()
        params.update(self.weight.to_params())
        params.update(
            {
                "q_sqrt": self.q_sqrt.ravel().tolist(),
                "gamma_factor": self.gamma_factor,
                "reduced_order": self.reduced_order,
                "sample_time": self.sample_time,
                "discretisation.method": self.discretisation,
                "discretisation.computation_delay": self.computation_delay,
                "checks.max_crossover_fraction": self.max_crossover_fraction,
            }
        )
        params.update(self.two_dof_block.to_params())
        return params

    @property
    def weight_parameter(self) -> str:
        """Parameter to blame for a W that breaks the synthesis."""
        return "weight.numerator" if self.weight.preset == "custom" else "weight.preset"

    @property
    def nyquist_rad_s(self) -> float:
        """π / T."""
        return math.pi / self.sample_time


def _two_dof_block(params: Mapping[str, Any], plant: NominalPlant) -> TwoDofSpec:
    spec = TwoDofSpec.from_params(params)
    if spec.enabled and plant.outputs != "both":
        raise DesignError(
            "two_dof.enabled",
            "a two-degree-of-freedom design needs the outputs [y, y'] (plant.outputs: both)",
        )
    return spec


def _json_float(value: float) -> Optional[float]:
    """JSON has no inf/NaN: those become null."""
    value = float(value)
    return value if math.isfinite(value) else None


def _matrices(system: ct.StateSpace) -> Dict[str, List[List[float]]]:
    return {
        key: np.asarray(getattr(system, key.upper()), dtype=float).tolist() for key in ("a", "b", "c", "d")
    }


def _poles(values: np.ndarray) -> List[List[float]]:
    ordered = sorted(np.asarray(values, dtype=complex), key=lambda v: (abs(v), v.imag))
    return [[float(v.real), float(v.imag)] for v in ordered]


def _margins_dict(margins: LoopMargins) -> Dict[str, Any]:
    return {
        "crossover_rad_s": _json_float(margins.crossover_rad_s),
        "phase_margin_deg": _json_float(margins.phase_margin_deg),
        "gain_margin_db": _json_float(margins.gain_margin_db),
        "lower_gain_margin_db": _json_float(margins.lower_gain_margin_db),
        "phase_crossover_rad_s": _json_float(margins.phase_crossover_rad_s),
        "gain_crossovers_rad_s": [float(w) for w in margins.gain_crossovers_rad_s],
        "phase_crossovers_rad_s": [float(w) for w in margins.phase_crossovers_rad_s],
    }


@dataclass(frozen=True)
class DesignResult:
    """Everything a design produced.

    Attributes
    ----------
    spec : DesignSpec
        The inputs used.
    plant : StateSpace
        P (Eq. 2).
    weight : StateSpace
        W.
    synthesis : NcfSynthesis
        Shaped plant, X, Z, γ_min, γ, F, H, full-order C∞ (positive feedback).
    reduction : ReducedController
        Truncated C∞ (positive feedback) and Hankel singular values.
    controller_continuous : StateSpace
        ``C = W · (-C∞,r) · Q^½`` for negative feedback ``u = C (r - y)``; inputs
        ``[position_error_m, velocity_error_m_s]`` (or position only), output current [A].
    controller_discrete : StateSpace
        The published discrete controller (dt = T), including z⁻¹ when
        ``computation_delay = 'controller'``.
    sampled_plant : StateSpace
        ZOH-sampled P.
    ncf_margin : float
        ``b(Ps, C∞)`` of the full-order controller on the shaped loop (Eq. 7).
    ncf_margin_reduced : float
        ``b(Ps, C∞,r)`` of the reduced controller.
    continuous_margins, discrete_margins : LoopMargins
        Loop broken at the plant input; the discrete one includes the computation delay
        when modelled.
    continuous_closed_loop_poles : ndarray
        s-plane poles of (P, C).
    discrete_closed_loop_poles : ndarray
        z-plane poles of the sampled loop (Pd, Cd[, z⁻¹]).
    delay_samples_in_analysis : int
        Computation delay included in the discrete analysis (0 or 1).
    design_time_s : float
        Wall time of :func:`design`.
    """

    spec: DesignSpec
    plant: ct.StateSpace
    weight: ct.StateSpace
    synthesis: NcfSynthesis
    reduction: ReducedController
    controller_continuous: ct.StateSpace
    controller_discrete: ct.StateSpace
    sampled_plant: ct.StateSpace
    ncf_margin: float
    ncf_margin_reduced: float
    continuous_margins: LoopMargins
    discrete_margins: LoopMargins
    continuous_closed_loop_poles: np.ndarray
    discrete_closed_loop_poles: np.ndarray
    delay_samples_in_analysis: int
    design_time_s: float
    two_dof: Optional[TwoDofDesign] = None

    @property
    def gamma_min(self) -> float:
        """γ_min of the problem solved (the 2-DOF one when ``two_dof`` is set)."""
        return (self.two_dof.synthesis if self.two_dof else self.synthesis).gamma_min

    @property
    def gamma(self) -> float:
        return (self.two_dof.synthesis if self.two_dof else self.synthesis).gamma

    @property
    def feedback_continuous(self) -> ct.StateSpace:
        """The feedback part of C (inputs ``[e, e_vel]``): C itself for a 1-DOF design, its
        error columns for a 2-DOF one (the loop's stability and margins are its)."""
        return self.controller_continuous[:, :2] if self.two_dof else self.controller_continuous

    @property
    def feedback_discrete(self) -> ct.StateSpace:
        """:attr:`feedback_continuous` of the published discrete controller."""
        return self.controller_discrete[:, :2] if self.two_dof else self.controller_discrete

    @property
    def controller_poles(self) -> np.ndarray:
        """s-plane poles of the continuous final controller C."""
        return np.linalg.eigvals(np.asarray(self.controller_continuous.A))

    @property
    def max_abs_discrete_pole(self) -> float:
        return float(np.max(np.abs(self.discrete_closed_loop_poles)))

    @property
    def discrete_closed_loop_stable(self) -> bool:
        return self.max_abs_discrete_pole < 1.0

    @property
    def input_names(self) -> Tuple[str, ...]:
        """Controller inputs, in order."""
        errors = tuple(
            name.replace("position_m", "position_error_m").replace("velocity_m_s", "velocity_error_m_s")
            for name in output_names(self.spec.plant.outputs)
        )
        return errors + (("reference_change_m", "reference_velocity_m_s") if self.two_dof else ())

    def served_parameters(self) -> Dict[str, Any]:
        """The design node's read-only outputs except ``design_revision`` and ``design_json``.

        Matrices are row-major flattened lists; ``gain_margin_db`` may be +inf.
        """
        cd = self.controller_discrete
        flat = {
            key: np.asarray(getattr(cd, key.upper()), dtype=float).ravel(order="C").tolist()
            for key in ("a", "b", "c", "d")
        }
        margins = self.continuous_margins
        return {
            "controller.a": flat["a"],
            "controller.b": flat["b"],
            "controller.c": flat["c"],
            "controller.d": flat["d"],
            "controller.n_states": int(cd.nstates),
            "controller.n_inputs": int(cd.ninputs),
            "controller.n_outputs": int(cd.noutputs),
            "controller.sample_time": float(cd.dt),
            "analysis.gamma_min": float(self.gamma_min),
            "analysis.gamma": float(self.gamma),
            "analysis.ncf_margin": float(self.ncf_margin),
            "analysis.crossover_rad_s": float(margins.crossover_rad_s),
            "analysis.phase_margin_deg": float(margins.phase_margin_deg),
            "analysis.gain_margin_db": float(margins.gain_margin_db),
            "analysis.discrete_closed_loop_stable": bool(self.discrete_closed_loop_stable),
        }

    def to_dict(self) -> Dict[str, Any]:
        """JSON-serialisable summary: inputs, controllers as nested lists, analysis.

        Non-finite numbers (an infinite gain margin) are ``None``. Poles are ``[re, im]``
        pairs sorted by magnitude. ``controller_discrete`` holds ``a, b, c, d`` (nested
        lists) and ``dt`` [s].
        """
        syn = self.synthesis
        shaped = syn.shaped_plant
        residual_x, residual_z = syn.riccati_residuals()
        continuous = _margins_dict(self.continuous_margins)
        discrete = _margins_dict(self.discrete_margins)
        return {
            "schema": SCHEMA,
            "inputs": self.spec.to_params(),
            "plant": {
                **_matrices(self.plant),
                "outputs": list(output_names(self.spec.plant.outputs)),
                "force_per_ampere_n_per_a": self.spec.plant.force_per_ampere_n_per_a,
            },
            "weight": {
                "preset": self.spec.weight.preset,
                "numerator": list(self.spec.weight.numerator),
                "denominator": list(self.spec.weight.denominator),
            },
            "q_sqrt": self.spec.q_sqrt.tolist(),
            "shaped_plant": _matrices(shaped),
            "gamma_min": float(self.gamma_min),
            "gamma": float(self.gamma),
            "gamma_factor": float(syn.gamma_factor),
            "ncf_margin": float(self.ncf_margin),
            "ncf_margin_bound": 1.0 / float(self.gamma),
            "ncf_margin_reduced": float(self.ncf_margin_reduced),
            "riccati_residual_x": residual_x,
            "riccati_residual_z": residual_z,
            "state_feedback_f": syn.f.tolist(),
            "observer_gain_h": syn.h.tolist(),
            "controller_infinity": _matrices(syn.controller),
            "controller_infinity_reduced": _matrices(self.reduction.system),
            "hankel_singular_values": self.reduction.hankel_singular_values.tolist(),
            "full_order": int(self.reduction.full_order),
            "reduced_order": int(self.reduction.order),
            "reduction_error_bound": float(self.reduction.error_bound),
            "controller_continuous": {
                **_matrices(self.controller_continuous),
                "inputs": list(self.input_names),
                "outputs": ["current_a"],
            },
            "controller_discrete": {
                **_matrices(self.controller_discrete),
                "dt": float(self.controller_discrete.dt),
                "method": self.spec.discretisation,
                "computation_delay": self.spec.computation_delay,
                "inputs": list(self.input_names),
                "outputs": ["current_a"],
            },
            "controller_poles": _poles(self.controller_poles),
            "crossover_rad_s": continuous["crossover_rad_s"],
            "phase_margin_deg": continuous["phase_margin_deg"],
            "gain_margin_db": continuous["gain_margin_db"],
            "continuous_margins": continuous,
            "discrete_crossover_rad_s": discrete["crossover_rad_s"],
            "discrete_phase_margin_deg": discrete["phase_margin_deg"],
            "discrete_gain_margin_db": discrete["gain_margin_db"],
            "discrete_margins": discrete,
            "continuous_closed_loop_poles": _poles(self.continuous_closed_loop_poles),
            "discrete_closed_loop_poles": _poles(self.discrete_closed_loop_poles),
            "discrete_closed_loop_max_abs_pole": self.max_abs_discrete_pole,
            "discrete_closed_loop_stable": bool(self.discrete_closed_loop_stable),
            "delay_samples_in_analysis": int(self.delay_samples_in_analysis),
            "nyquist_rad_s": self.spec.nyquist_rad_s,
            "max_crossover_rad_s": self.spec.max_crossover_fraction * self.spec.nyquist_rad_s,
            "design_time_s": float(self.design_time_s),
            "two_dof": None
            if self.two_dof is None
            else {
                "rho": float(self.two_dof.synthesis.rho),
                "gamma_min": float(self.two_dof.synthesis.gamma_min),
                "gamma": float(self.two_dof.synthesis.gamma),
                "gamma_min_1dof": float(self.synthesis.gamma_min),
                "reference_model": _matrices(self.two_dof.synthesis.reference_model),
                "dc_scaling": np.asarray(self.two_dof.synthesis.dc_scaling).tolist(),
                "controller": _matrices(self.two_dof.synthesis.scaled_controller()),
                "controller_reduced": _matrices(self.two_dof.reduced),
                "model_matching_error_full": float(self.two_dof.model_matching_error_full),
                "model_matching_error": float(self.two_dof.model_matching_error),
            },
        }

    def to_json(self, **kwargs: Any) -> str:
        """:meth:`to_dict` as a JSON string (strict: no NaN/Infinity tokens)."""
        return json.dumps(self.to_dict(), allow_nan=False, **kwargs)


def final_controller(reduced: ct.StateSpace, weight: ct.StateSpace, q_sqrt: np.ndarray) -> ct.StateSpace:
    """``C = W · (-K) · Q^½`` (Eq. 20 with the sign flipped once for negative feedback).

    Parameters
    ----------
    reduced : StateSpace
        K, positive-feedback loop-shaping controller (m×p, order n_k).
    weight : StateSpace
        W (m×m, order n_w).
    q_sqrt : ndarray, shape (p, p)

    Returns
    -------
    StateSpace
        States ``[x_K; x_W]`` (block lower triangular A, so W's integrator stays exactly
        at s = 0), p inputs (errors), m outputs (current).
    """
    ak, bk, ck, dk = (np.asarray(m, dtype=float) for m in (reduced.A, reduced.B, reduced.C, reduced.D))
    aw, bw, cw, dw = (np.asarray(m, dtype=float) for m in (weight.A, weight.B, weight.C, weight.D))
    q = np.asarray(q_sqrt, dtype=float)
    nk, nw = ak.shape[0], aw.shape[0]
    a = np.block([[ak, np.zeros((nk, nw))], [-bw @ ck, aw]])
    b = np.vstack([bk @ q, -bw @ dk @ q])
    c = np.hstack([-dw @ ck, cw])
    d = -dw @ dk @ q
    return ct.ss(a, b, c, d, name="C")


def _format_poles(poles: np.ndarray) -> str:
    worst = sorted(poles, key=lambda v: -v.real)[:3]
    return ", ".join(f"{complex(v).real:.4g}{complex(v).imag:+.4g}j" for v in worst)


def design(spec: DesignSpec) -> DesignResult:
    """Run the whole design for validated inputs.

    Raises
    ------
    StabilisabilityError
        Shaped plant not stabilisable/detectable (names the weight or ``q_sqrt``).
    ReductionError
        ``reduced_order`` too large, or the truncation destabilises the loop (the message
        gives the closed-loop pole and the Hankel singular values).
    SampleRateError
        Crossover above ``max_crossover_fraction · π/T`` or unstable sampled loop (the
        message gives the crossover, the Nyquist frequency and max |z|).
    """
    started = time.perf_counter()
    plant = ballscrew_plant(spec.plant)
    weight = spec.weight.system()
    shaped = shaped_plant(plant, weight, spec.q_sqrt)
    synthesis = ncf_synthesis(
        shaped, spec.gamma_factor, input_parameter=spec.weight_parameter, output_parameter="q_sqrt"
    )
    margin_full = ncf_margin(shaped, synthesis.controller)

    two_dof = None
    if spec.two_dof is None:
        reduction = balanced_truncation(synthesis.controller, spec.reduced_order)
        shaped_feedback = reduction.system
        controller = final_controller(reduction.system, weight, spec.q_sqrt)
        feedback = controller
    else:
        two_dof, reduction, controller = _two_dof_design(spec, shaped, weight)
        margin_full = ncf_margin(shaped, two_dof.synthesis.feedback)
        # K2, the truncated controller's y_s columns, and the error-form feedback: the
        # loop's stability and margins are those of the feedback part alone.
        shaped_feedback = reduction.system[:, 1:]
        feedback = controller[:, :2]
    shaped_poles = closed_loop_poles(shaped, shaped_feedback, +1)
    continuous_poles = closed_loop_poles(plant, feedback, -1)
    worst = max(float(np.max(shaped_poles.real)), float(np.max(continuous_poles.real)))
    if worst >= 0.0:
        raise ReductionError(
            "reduced_order",
            f"balanced truncation of C∞ from order {reduction.full_order} to "
            f"{reduction.order} destabilises the closed loop (poles {_format_poles(continuous_poles)} "
            f"rad/s); the Hankel singular values are "
            f"{np.array2string(reduction.hankel_singular_values, precision=4)}: keep more states",
            {
                "max_real_closed_loop_pole": worst,
                "hankel_singular_values": reduction.hankel_singular_values.tolist(),
            },
        )
    margin_reduced = ncf_margin(shaped, shaped_feedback)
    continuous_margins = loop_margins(loop_gain_function(feedback, plant), frequency_grid(plant, feedback))

    discrete = discretise(controller, spec.sample_time, spec.discretisation)
    published = add_output_delay(discrete) if spec.computation_delay == "controller" else discrete
    delay_samples = 0 if spec.computation_delay == "none" else 1
    analysed = published if spec.computation_delay != "loop" else add_output_delay(discrete)
    if two_dof is not None:
        analysed = analysed[:, :2]
    sampled = sample_plant(plant, spec.sample_time)
    discrete_poles = closed_loop_poles(sampled, analysed, -1)
    discrete_margins = loop_margins(loop_gain_function(analysed, sampled), frequency_grid(sampled, analysed))
    _check_sample_rate(spec, continuous_margins, discrete_poles)

    return DesignResult(
        spec=spec,
        plant=plant,
        weight=weight,
        synthesis=synthesis,
        reduction=reduction,
        controller_continuous=controller,
        controller_discrete=published,
        sampled_plant=sampled,
        ncf_margin=margin_full,
        ncf_margin_reduced=margin_reduced,
        continuous_margins=continuous_margins,
        discrete_margins=discrete_margins,
        continuous_closed_loop_poles=continuous_poles,
        discrete_closed_loop_poles=discrete_poles,
        delay_samples_in_analysis=delay_samples,
        design_time_s=time.perf_counter() - started,
        two_dof=two_dof,
    )


def _two_dof_design(spec: DesignSpec, shaped: ct.StateSpace, weight: ct.StateSpace):
    """``(TwoDofDesign, ReducedController, final 4-input controller)`` of ``spec.two_dof``."""
    from .analysis import hinf_norm

    block = spec.two_dof
    assert block is not None, "called for a spec whose two_dof block is enabled"
    reference = block.model()
    synthesis = two_dof_synthesis(shaped, reference, block.rho, spec.gamma_factor, tracked_outputs=(0,))
    full = synthesis.scaled_controller()
    reduction = balanced_truncation(full, block.reduced_order, parameter="two_dof.reduced_order")
    error_full = hinf_norm(model_matching_error(shaped, full, reference))
    error = hinf_norm(model_matching_error(shaped, reduction.system, reference))
    if not math.isfinite(error):
        raise ReductionError(
            "two_dof.reduced_order",
            f"truncating the 2-DOF controller to {block.reduced_order} states "
            "destabilises the tracking loop; keep more states",
        )
    design = TwoDofDesign(synthesis, reduction.system, error_full, error)
    return design, reduction, two_dof_final_controller(reduction.system, weight, spec.q_sqrt)


def _check_sample_rate(spec: DesignSpec, margins: LoopMargins, discrete_poles: np.ndarray) -> None:
    nyquist = spec.nyquist_rad_s
    limit = spec.max_crossover_fraction * nyquist
    crossover = margins.crossover_rad_s
    max_abs = float(np.max(np.abs(discrete_poles)))
    too_fast = math.isfinite(crossover) and crossover > limit
    unstable = max_abs >= 1.0
    if not (too_fast or unstable):
        return
    reasons = []
    if too_fast:
        reasons.append(
            f"the loop crosses over at {crossover:.4g} rad/s, above "
            f"checks.max_crossover_fraction {spec.max_crossover_fraction:g} x Nyquist "
            f"{nyquist:.4g} rad/s = {limit:.4g} rad/s"
        )
    reasons.append(
        f"the sampled closed loop is {'UNSTABLE' if unstable else 'stable'} (max |z| = {max_abs:.6g})"
    )
    raise SampleRateError(
        "sample_time",
        f"{spec.sample_time:g} s is too long for this loop: "
        + "; ".join(reasons)
        + " - shorten sample_time or lower the crossover (weights)",
        {
            "sample_time": spec.sample_time,
            "crossover_rad_s": crossover,
            "nyquist_rad_s": nyquist,
            "max_crossover_rad_s": limit,
            "max_abs_discrete_pole": max_abs,
            "discrete_closed_loop_stable": not unstable,
        },
    )


def design_from_params(flat_params: Mapping[str, Any]) -> DesignResult:
    """Design from flat dotted parameters.

    Parameters
    ----------
    flat_params : mapping
        ``{'weight.preset': 'eq9', ...}``; names not given take the defaults of
        ``config/design_node.yaml`` and, for the plant, of the axis file ``axis_file``. Unknown names are rejected (typos would otherwise be
        silently ignored).

    Returns
    -------
    DesignResult

    Raises
    ------
    DesignError
        Any invalid or infeasible input, with ``.parameter`` naming it.
    """
    check_known(flat_params, PARAMETER_NAMES)
    params = default_params(axis_file=flat_params.get("axis_file"))
    params.update(flat_params)
    return design(DesignSpec.from_params(params))
