"""Stage 5: a design for the fitted plant, checked on the MEASURED frequency response.

The design is the design node's (:func:`hls_design.design.design_from_params`): the fitted
model (``plant.*``, and ``compliance.*`` for a two-mass one, whose controller is then kept
at its full order), the paper's weights of a preset, and ``q_sqrt`` scaled by one factor so
that the loop crosses over where it should on this plant. The
target crossover is the preset's on the suite's default axis (the paper's), unless
``commission.design.crossover_rad_s`` gives one.

On the measurement: with ``P^`` the measured response (position, and the encoder's
differenced velocity, which the controller's velocity input is), the loop broken at the
plant input ``L = C_d(e^{jwT}) P^`` gives the crossover, phase and gain margins; the shaped
plant ``Ps^ = Q^1/2 P^ W`` with the synthesised ``K`` (``C∞`` reduced, positive feedback)
gives the ncf margin at every measured line,

    b(w) = 1 / sigma_max([I; K] (I - Ps^ K)^-1 [I  Ps^]),

and the chordal distance of the design's model to the measurement, in the same shaped
coordinates (Vinnicombe),

    kappa(w) = sigma_max((I + Ps^ Ps^*)^-1/2 (Ps^ - Ps) (I + Ps^* Ps)^-1/2).

Its largest value over the measured lines estimates the ν-gap ``δ = δ_ν(Ps, Ps^)`` (the
winding-number condition cannot be checked on a measurement; the lines cover the band the
multisine excited). Vinnicombe's theorem: ``K`` stabilises every plant within ``δ_ν <
b(Ps, K)`` of the model. So a design is accepted only when ``b(Ps, K) > δ``; with the
automatic crossover, the crossover is lowered (by ``_LOWER``) until it is, down to
``commission.design.min_crossover_rad_s``, and otherwise the design is refused with the
reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from hls_design.analysis import LoopMargins, frequency_response, loop_margins
from hls_design.design import DesignResult, design_from_params
from hls_design.errors import DesignError

from .frf import FrfEstimate
from .model import ModelFit

__all__ = ["DesignCheck", "DesignRefused", "chordal_distances", "design_for_plant", "ncf_margins"]

_LOWER = 0.8  # each automatic retry lowers the crossover by this factor
_CROSSOVER_TOLERANCE = 0.03
_PLACEMENT_STEPS = 6
_TWO_MASS_ORDER = 6  # C∞ of a two-mass design: 4 plant + 2 weight states, untruncated


class DesignRefused(DesignError):
    """No design of the preset has ``b(P, K)`` above the ν-gap to the measurement."""


def chordal_distances(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Pointwise chordal distance of two frequency responses (module docstring).

    Parameters
    ----------
    p0, p1 : ndarray of complex, shape (L, p, m)

    Returns
    -------
    ndarray, shape (L,), in [0, 1]
    """

    def inverse_sqrt(h: np.ndarray) -> np.ndarray:
        values, vectors = np.linalg.eigh(h)
        return (vectors * (1.0 / np.sqrt(values))[:, None, :]) @ np.conj(np.swapaxes(vectors, 1, 2))

    p, m = p0.shape[1:]
    left = inverse_sqrt(np.eye(p) + p1 @ np.conj(np.swapaxes(p1, 1, 2)))
    right = inverse_sqrt(np.eye(m) + np.conj(np.swapaxes(p0, 1, 2)) @ p0)
    return np.linalg.svd(left @ (p1 - p0) @ right, compute_uv=False)[:, 0]


def ncf_margins(plant: np.ndarray, controller: np.ndarray) -> np.ndarray:
    """``b(w)`` of a positive-feedback loop from responses (module docstring).

    Parameters
    ----------
    plant : ndarray of complex, shape (L, p, m)
    controller : ndarray of complex, shape (L, m, p)
    """
    count, p, m = plant.shape
    eye_p = np.eye(p)
    inner = np.linalg.inv(eye_p - plant @ controller)
    left = np.concatenate([np.broadcast_to(eye_p, (count, p, p)), controller], axis=1)
    right = np.concatenate([np.broadcast_to(eye_p, (count, p, p)), plant], axis=2)
    return 1.0 / np.linalg.svd(left @ inner @ right, compute_uv=False)[:, 0]


def _measured_outputs(frf: FrfEstimate) -> np.ndarray:
    """``[P_y; P_v]`` of the measurement, shape (L, 2, 1)."""
    return np.stack([frf.position, frf.velocity], axis=1)[:, :, None]


def _interpolated(omega: np.ndarray, values: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A response between measured lines: log-magnitude and unwrapped phase, linear in log w."""
    log_w = np.log(omega)
    log_mag = np.log(np.abs(values))
    phase = np.unwrap(np.angle(values))

    def response(w: np.ndarray) -> np.ndarray:
        x = np.log(np.clip(np.atleast_1d(w), omega[0], omega[-1]))
        return np.exp(np.interp(x, log_w, log_mag) + 1j * np.interp(x, log_w, phase))

    return response


@dataclass(frozen=True)
class DesignCheck:
    """A design and what it does on the measurement.

    Attributes
    ----------
    parameters : dict
        The design node's parameters of the design (``design.yaml``).
    result : DesignResult
    crossover_target_rad_s : float
    measured_margins : LoopMargins
        Of ``C_d P^`` on the measured lines.
    ncf_margin_model : float
        ``b(Ps, K)`` of the design on its model (the reduced controller).
    ncf_margin_measured : float
        The smallest ``b(w)`` on the measured lines.
    nu_gap_design : float
        The ν-gap estimate of the design's model (rigid) to the measurement.
    nu_gap_fit : float
        The same for the fitted model (two-mass when the data show a resonance).
    peak_hz : float
        Where the design model's chordal distance peaks.
    accepted : bool
    reason : str
        Why it was refused ("" when accepted).
    attempts : list of dict
        Every crossover tried: crossover, b, δ.
    """

    parameters: Dict[str, Any]
    result: DesignResult
    crossover_target_rad_s: float
    measured_margins: LoopMargins
    ncf_margin_model: float
    ncf_margin_measured: float
    nu_gap_design: float
    nu_gap_fit: float
    peak_hz: float
    accepted: bool
    reason: str
    kappa_design: np.ndarray
    kappa_fit: np.ndarray
    ncf_measured: np.ndarray
    loop_measured: np.ndarray
    loop_model: np.ndarray
    attempts: List[Dict[str, float]] = field(default_factory=list)


def _shaped(result: DesignResult, outputs: np.ndarray, omega: np.ndarray) -> np.ndarray:
    weight = frequency_response(result.weight, omega)  # (L, 1, 1)
    q = np.asarray(result.spec.q_sqrt)
    return q[None, :, :] @ outputs @ weight


def _evaluate(result: DesignResult, frf: FrfEstimate, fit: ModelFit) -> Dict[str, Any]:
    omega = frf.omega_rad_s
    measured = _measured_outputs(frf)
    model = frequency_response(result.plant, omega)  # (L, 2, 1) the design's model
    fitted_position = fit.response_at(frf.frequency_hz, frf.period_s)
    z = np.exp(1j * omega * frf.period_s)
    fitted = np.stack([fitted_position, fitted_position * (1.0 - 1.0 / z) / frf.period_s], axis=1)[:, :, None]
    shaped_measured = _shaped(result, measured, omega)
    controller = frequency_response(result.reduction.system, omega)  # C∞ reduced, (L, 1, 2)
    kappa_design = chordal_distances(_shaped(result, model, omega), shaped_measured)
    kappa_fit = chordal_distances(_shaped(result, fitted, omega), shaped_measured)
    ncf = ncf_margins(shaped_measured, controller)
    discrete = frequency_response(result.feedback_discrete, omega)  # C_d (L, 1, 2)
    loop = (discrete @ measured)[:, 0, 0]
    loop_model = (discrete @ frequency_response(result.sampled_plant, omega))[:, 0, 0]
    margins = loop_margins(_interpolated(omega, loop), omega)
    peak = int(np.argmax(kappa_design))
    return {
        "kappa_design": kappa_design,
        "kappa_fit": kappa_fit,
        "ncf": ncf,
        "loop": loop,
        "loop_model": loop_model,
        "margins": margins,
        "nu_gap_design": float(kappa_design.max()),
        "nu_gap_fit": float(kappa_fit.max()),
        "peak_hz": float(frf.frequency_hz[peak]),
        "ncf_measured": float(ncf.min()),
        "ncf_model": float(result.ncf_margin_reduced),
    }


def _place(base: Dict[str, Any], target_rad_s: float, q0: np.ndarray) -> DesignResult:
    """The design whose crossover is ``target_rad_s`` (q_sqrt scaled; secant in log-log).

    The continuous crossover does not depend on the sample time, so the search runs at the
    design node's default one: at a long period the preset's own ``q_sqrt``, where the
    search starts, crosses over above what the node's checks allow there. Only the design
    found is made at ``base``'s sample time (its checks raise DesignError if that period
    cannot carry it).
    """
    search = {name: value for name, value in base.items() if name != "sample_time"}
    scale = 1.0
    points = []
    for _ in range(_PLACEMENT_STEPS):
        trial = design_from_params({**search, "q_sqrt": (q0 * scale).tolist()})
        crossover = trial.continuous_margins.crossover_rad_s
        points.append((math.log(scale), math.log(crossover)))
        if abs(crossover / target_rad_s - 1.0) < _CROSSOVER_TOLERANCE:
            break
        if len(points) >= 2 and points[-1][1] != points[-2][1]:
            slope = (points[-1][1] - points[-2][1]) / (points[-1][0] - points[-2][0])
        else:
            slope = 0.5
        slope = min(max(slope, 0.2), 2.0)
        scale *= math.exp((math.log(target_rad_s) - math.log(crossover)) / slope)
    return design_from_params({**base, "q_sqrt": (q0 * scale).tolist()})


def design_for_plant(
    fit: ModelFit,
    frf: FrfEstimate,
    force_constant: Dict[str, float],
    settings,
    period_s: float,
    progress: Optional[Callable[[str], None]] = None,
) -> DesignCheck:
    """The design of stage 5 (module docstring).

    Parameters
    ----------
    fit : ModelFit
    frf : FrfEstimate
    force_constant : dict
        ``plant.torque_constant_n_m_per_a`` and ``plant.screw_constant_m_per_rad`` (the axis's).
    settings : Settings
    period_s : float

    Raises
    ------
    DesignRefused
        No crossover down to the minimum gives ``b(P, K) > δ`` (or, with a crossover given,
        that one does not): the message says b, δ, where the distance peaks, the resonance.
    DesignError
        The design itself failed (named parameter).
    """
    preset = settings["design.preset"]
    base = {
        "weight.preset": preset,
        "sample_time": period_s,
        "plant.mass_kg": fit.values["plant.mass_kg"],
        "plant.viscous_friction_n_s_per_m": fit.values["plant.viscous_friction_n_s_per_m"],
        **force_constant,
        "compliance.enabled": fit.kind == "two_mass",
    }
    if fit.kind == "two_mass":
        # The design's model is the fitted two-mass table; its controller is kept whole
        # (truncating C∞ to 2 states would drop the resonance's modes it was made with).
        base.update(
            {
                name: fit.values[name]
                for name in (
                    "compliance.motor_mass_kg",
                    "compliance.stiffness_n_per_m",
                    "compliance.damping_n_s_per_m",
                )
            }
        )
        base["reduced_order"] = _TWO_MASS_ORDER
    q0 = np.asarray(design_from_params({"weight.preset": preset}).spec.q_sqrt).diagonal().copy()
    fixed = settings["design.crossover_rad_s"] > 0.0
    if fixed:
        target = settings["design.crossover_rad_s"]
    else:
        # The preset's crossover, but no higher than the design node's check allows at this
        # period (checks.max_crossover_fraction of Nyquist, less a tenth for the placement's
        # tolerance): a slow drive's loop starts where it can be designed.
        # (The continuous crossover is the preset's at any period; at a long one the preset
        # itself fails that check, so it is taken at the design node's default period.)
        preset_design = design_from_params({"weight.preset": preset})
        highest = 0.9 * preset_design.spec.max_crossover_fraction * math.pi / period_s
        target = min(preset_design.continuous_margins.crossover_rad_s, highest)
    floor = settings["design.min_crossover_rad_s"]
    attempts: List[Dict[str, float]] = []
    crossover = target
    while True:
        try:
            result = _place(base, crossover, q0)
        except DesignError as exc:
            if fixed or crossover * _LOWER < floor:
                raise
            attempts.append({"crossover_rad_s": crossover, "error": str(exc)})
            crossover *= _LOWER
            continue
        evaluation = _evaluate(result, frf, fit)
        attempts.append(
            {
                "crossover_rad_s": float(result.continuous_margins.crossover_rad_s),
                "ncf_margin": evaluation["ncf_model"],
                "nu_gap": evaluation["nu_gap_design"],
                "ncf_margin_measured": evaluation["ncf_measured"],
            }
        )
        if progress is not None:
            progress(
                f"crossover {result.continuous_margins.crossover_rad_s:.0f} rad/s: "
                f"b(P,K) {evaluation['ncf_model']:.3f}, nu-gap {evaluation['nu_gap_design']:.3f}"
            )
        margins = evaluation["margins"]
        robust = evaluation["ncf_model"] > evaluation["nu_gap_design"]
        short = [] if robust else ["nu-gap"]
        if not margins.phase_margin_deg >= settings["design.min_phase_margin_deg"]:
            short.append("phase margin")
        if not margins.gain_margin_db >= settings["design.min_gain_margin_db"]:
            short.append("gain margin")
        accepted = not short
        if accepted or fixed or crossover * _LOWER < floor:
            break
        crossover *= _LOWER
    reason = ""
    if accepted:
        pass
    elif robust:
        reason = (
            f"on the measured FRF the design at a crossover of "
            f"{result.continuous_margins.crossover_rad_s:.4g} rad/s has a phase margin of "
            f"{margins.phase_margin_deg:.1f} deg and a gain margin of "
            f"{margins.gain_margin_db:.1f} dB, below commission.design.min_phase_margin_deg "
            f"= {settings['design.min_phase_margin_deg']:g} deg / min_gain_margin_db = "
            f"{settings['design.min_gain_margin_db']:g} dB"
            + (
                ""
                if fixed
                else f" at every crossover down to commission.design.min_crossover_rad_s = {floor:g} rad/s"
            )
        )
    else:
        resonance = (
            f"; the fitted model has its first resonance at {fit.values['resonance_hz']:.4g} Hz"
            if fit.kind == "two_mass"
            else ""
        )
        reason = (
            f"b(P,K) = {evaluation['ncf_model']:.3f} of the design at a crossover of "
            f"{result.continuous_margins.crossover_rad_s:.4g} rad/s does not exceed the "
            f"nu-gap {evaluation['nu_gap_design']:.3f} between its model and the measured "
            f"FRF (largest at {evaluation['peak_hz']:.4g} Hz){resonance}: K is not "
            "guaranteed to stabilise the measured axis"
            + (
                ""
                if fixed
                else f", and no crossover down to commission.design.min_crossover_rad_s = {floor:g} rad/s is"
            )
        )
    parameters = {**base, "q_sqrt": [float(v) for v in np.asarray(result.spec.q_sqrt).diagonal()]}
    return DesignCheck(
        parameters,
        result,
        float(target),
        evaluation["margins"],
        evaluation["ncf_model"],
        evaluation["ncf_measured"],
        evaluation["nu_gap_design"],
        evaluation["nu_gap_fit"],
        evaluation["peak_hz"],
        accepted,
        reason,
        evaluation["kappa_design"],
        evaluation["kappa_fit"],
        evaluation["ncf"],
        evaluation["loop"],
        evaluation["loop_model"],
        attempts,
    )
