"""Readable summaries of a design and its comparison with the paper's printed Eq. 18–20."""

from __future__ import annotations

import math
from typing import Iterable, List, Sequence, Tuple

import control as ct
import numpy as np

from .design import DesignResult

__all__ = [
    "PAPER_EQ18",
    "PAPER_EQ19",
    "PAPER_EQ20",
    "transfer_coefficients",
    "monic_transfer_coefficients",
    "format_polynomial",
    "compare_coefficients",
    "format_summary",
]

# The paper's printed controllers (two significant digits), descending powers of s, one
# numerator per controller input (position, velocity) over a common denominator. Eq. 18
# and 19 are the sign of the negative-feedback controller (-C∞ in Eq. 6's convention).
PAPER_EQ18 = {
    "numerators": ((2.7e3, 2.9e7, 2.2e10, 5.6e10), (9.2e3, 9.7e7, 2.9e10, 7.3e10)),
    "denominator": (1.0, 1.9e4, 1.0e8, 1.4e10, 3.5e10),
}
PAPER_EQ19 = {"numerators": ((2.9e2, 2.0e6), (9.5e2, 2.6e6)), "denominator": (1.0, 1.0e4, 1.2e6)}
PAPER_EQ20 = {
    "numerators": ((1.0e8, 7.2e10, 7.2e10), (5.5e6, 1.2e9, 1.2e9)),
    "denominator": (5.0e-2, 5.5e2, 5.9e4, 9.7e5, 0.0),
}


def transfer_coefficients(system: ct.StateSpace, output: int = 0) -> Tuple[List[np.ndarray], np.ndarray]:
    """Numerators (one per input) over the common denominator det(sI - A).

    Uses ``C (sI - A)⁻¹ B = [det(sI - A + B C) - det(sI - A)] / det(sI - A)`` per channel,
    which is exact for the small orders here and avoids a polynomial-matrix conversion.

    Returns
    -------
    numerators : list of ndarray, each shape (n + 1,)
        Descending powers of s (leading entries may be ~0).
    denominator : ndarray, shape (n + 1,)
        Monic characteristic polynomial.
    """
    a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
    denominator = np.poly(a) if a.size else np.array([1.0])
    numerators = []
    for j in range(b.shape[1]):
        bj, ci = b[:, [j]], c[[output], :]
        coupled = np.poly(a - bj @ ci) if a.size else np.array([1.0])
        numerators.append(coupled - denominator + d[output, j] * denominator)
    return numerators, denominator


def monic_transfer_coefficients(
    system: ct.StateSpace, output: int = 0, rtol: float = 1e-9
) -> Tuple[List[np.ndarray], np.ndarray]:
    """:func:`transfer_coefficients` with numerically-zero leading numerator terms dropped."""
    numerators, denominator = transfer_coefficients(system, output)
    trimmed = []
    for numerator in numerators:
        scale = np.max(np.abs(numerator)) if numerator.size else 0.0
        keep = np.flatnonzero(np.abs(numerator) > rtol * scale)
        trimmed.append(numerator[keep[0] :] if keep.size else numerator[-1:])
    return trimmed, denominator


def format_polynomial(coefficients: Iterable[float], variable: str = "s") -> str:
    """``[1, 2e4, 3]`` -> ``'s^2 + 2e+04 s + 3'`` (4 significant digits)."""
    coefficients = list(coefficients)
    degree = len(coefficients) - 1
    terms = []
    for index, value in enumerate(coefficients):
        power = degree - index
        if value == 0.0:
            continue
        magnitude = f"{abs(value):.4g}"
        if power and magnitude == "1":
            magnitude = ""
        monomial = "" if power == 0 else (variable if power == 1 else f"{variable}^{power}")
        body = " ".join(part for part in (magnitude, monomial) if part)
        terms.append(("-" if value < 0 else "+", body))
    if not terms:
        return "0"
    text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    for sign, body in terms[1:]:
        text += f" {sign} {body}"
    return text


def compare_coefficients(ours: Sequence[float], paper: Sequence[float]) -> List[float]:
    """``log10(|ours| / |paper|)`` per coefficient (aligned from the constant term).

    Zero printed coefficients are skipped (NaN).
    """
    ours = list(ours)[::-1]
    paper = list(paper)[::-1]
    out = []
    for index, printed in enumerate(paper):
        value = ours[index] if index < len(ours) else 0.0
        if printed == 0.0 or value == 0.0:
            out.append(math.nan)
        else:
            out.append(math.log10(abs(value) / abs(printed)))
    return out[::-1]


def _two_dof_lines(result) -> List[str]:
    block = result.spec.two_dof
    syn = result.two_dof.synthesis
    model = (
        f"1/({block.time_constant_s:g} s + 1)"
        if block.time_constant_s > 0.0
        else f"wn {block.natural_frequency_rad_s:g} rad/s, damping {block.damping:g}"
    )
    return [
        f"2-DOF     (Hoyle, Limebeer & Vinnicombe; S&P 9.4.3) rho = {syn.rho:g}, T_ref: {model}; "
        f"gamma_min = {syn.gamma_min:.5g}, gamma = {syn.gamma:.5g} (1-DOF gamma_min "
        f"{result.synthesis.gamma_min:.5g})",
        f"          ncf margin of the feedback b(Ps, K2) = {result.ncf_margin:.4f} (truncated: "
        f"{result.ncf_margin_reduced:.4f}); model matching ||T_ry - T_ref||inf = "
        f"{result.two_dof.model_matching_error_full:.4f} (truncated to {result.reduction.order} "
        f"states: {result.two_dof.model_matching_error:.4f}); dc scaling "
        f"{np.asarray(syn.dc_scaling).ravel()[0]:.4g}",
    ]


def _negative_feedback_c_inf(result: DesignResult, reduced: bool) -> ct.StateSpace:
    system = result.reduction.system if reduced else result.synthesis.controller
    return -system


def format_summary(result: DesignResult) -> str:
    """Multi-line human-readable summary (what ``hls design`` prints)."""
    spec = result.spec
    plant = spec.plant
    syn = result.synthesis
    residual_x, residual_z = syn.riccati_residuals()
    cm, dm = result.continuous_margins, result.discrete_margins
    q = spec.q_sqrt
    q_text = (
        f"diag({', '.join(f'{v:g}' for v in np.diag(q))})"
        if np.count_nonzero(q - np.diag(np.diag(q))) == 0
        else np.array2string(q)
    )
    lines = [
        "H-infinity loop-shaping design (McFarlane-Glover, normalised coprime factors)",
        f"Plant     Kt {plant.torque_constant_n_m_per_a:g} N·m/A, Fv {plant.viscous_friction_n_s_per_m:g} N·s/m, "
        f"M {plant.mass_kg:g} kg, R {plant.screw_constant_m_per_rad:g} m/rad  (Kt/R = "
        f"{plant.force_per_ampere_n_per_a:.4g} N/A); measured: {', '.join(result.input_names)}",
        f"Weights   W(s) [{spec.weight.preset}] = ({format_polynomial(spec.weight.numerator)}) / "
        f"({format_polynomial(spec.weight.denominator)});  Q^1/2 = {q_text}",
        f"Synthesis shaped plant order {syn.shaped_plant.nstates}; gamma_min = {syn.gamma_min:.5g}, "
        f"gamma = {syn.gamma:.5g} ({syn.gamma_factor:g} x gamma_min)",
        f"          ncf margin b(Ps, C_inf) = {result.ncf_margin:.4f}  (1/gamma = {1 / syn.gamma:.4f}, "
        f"1/gamma_min = {1 / syn.gamma_min:.4f}); reduced C_inf: {result.ncf_margin_reduced:.4f}",
        f"          Riccati relative residuals: X {residual_x:.1e}, Z {residual_z:.1e}",
    ]
    if result.two_dof is not None:
        lines += _two_dof_lines(result)
        final_label = (
            f"C = W·K_r(M [e; e_vel; r - r0; r_vel]) (2-DOF, order "
            f"{result.controller_continuous.nstates}), current [A]:"
        )
    else:
        for label, reduced in (
            ("C_inf   (Eq. 18 form, -C_inf, order {n})", False),
            ("C_inf,r (Eq. 19 form, balanced truncation to order {n})", True),
        ):
            system = _negative_feedback_c_inf(result, reduced)
            numerators, denominator = monic_transfer_coefficients(system)
            lines.append(label.format(n=system.nstates) + ":")
            for name, numerator in zip(result.input_names, numerators):
                lines.append(
                    f"    {name:>20}: ({format_polynomial(numerator)}) / ({format_polynomial(denominator)})"
                )
        final_label = (
            f"C = W·(-C_inf,r)·Q^1/2 (Eq. 20 form, order "
            f"{result.controller_continuous.nstates}), negative feedback u = C (r - y), "
            "current [A]:"
        )
    lines.append(
        f"          Hankel singular values of {'K' if result.two_dof else 'C_inf'}: "
        f"{np.array2string(result.reduction.hankel_singular_values, precision=4)}; "
        f"truncation bound 2·sum(discarded) = {result.reduction.error_bound:.3g}"
    )
    numerators, denominator = monic_transfer_coefficients(result.controller_continuous)
    lines.append(final_label)
    for name, numerator in zip(result.input_names, numerators):
        lines.append(f"    {name:>20}: ({format_polynomial(numerator)}) / ({format_polynomial(denominator)})")
    poles = ", ".join(
        f"{v.real:.4g}" + (f"{v.imag:+.4g}j" if abs(v.imag) > 0 else "")
        for v in sorted(result.controller_poles, key=abs)
    )
    lines.append(f"    poles: {poles}")
    lines += [
        "Loop      broken at the plant input, L = C P:",
        f"          continuous: crossover {cm.crossover_rad_s:.4g} rad/s, phase margin "
        f"{cm.phase_margin_deg:.3g} deg, gain margin {cm.gain_margin_db:.3g} dB",
        f"          sampled ({spec.discretisation}, T = {spec.sample_time:g} s, delay "
        f"{spec.computation_delay}): crossover {dm.crossover_rad_s:.4g} rad/s, phase margin "
        f"{dm.phase_margin_deg:.3g} deg, gain margin {dm.gain_margin_db:.3g} dB",
        f"          sampled closed loop max |z| = {result.max_abs_discrete_pole:.6f} -> "
        f"{'stable' if result.discrete_closed_loop_stable else 'UNSTABLE'}; Nyquist "
        f"{spec.nyquist_rad_s:.5g} rad/s, crossover limit "
        f"{spec.max_crossover_fraction * spec.nyquist_rad_s:.4g} rad/s "
        f"({spec.max_crossover_fraction:g} x Nyquist)",
        f"Published discrete controller: {result.controller_discrete.nstates} states, "
        f"{result.controller_discrete.ninputs} inputs, {result.controller_discrete.noutputs} output; "
        f"design time {result.design_time_s * 1e3:.1f} ms",
    ]
    return "\n".join(lines)
