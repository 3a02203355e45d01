"""McFarlane–Glover normalised coprime factor synthesis (Eq. 4–6, 10–13 of the paper).

For a shaped plant ``Ps = {A, B, C, D}`` with p outputs and m inputs::

    R = I + D Dᵀ,  S = I + Dᵀ D,  Ar = A - B S⁻¹ Dᵀ C
    Arᵀ X + X Ar - X B S⁻¹ Bᵀ X + Cᵀ R⁻¹ C = 0            (Eq. 4; Eq. 10 for D = 0)
    Ar Z + Z Arᵀ - Z Cᵀ R⁻¹ C Z + B S⁻¹ Bᵀ = 0            (Eq. 5; Eq. 11 for D = 0)
    γ_min = √(1 + λmax(X Z)),  γ = gamma_factor · γ_min
    F = -S⁻¹ (Dᵀ C + Bᵀ X),  L = (1 - γ²) I + X Z,  H = γ² L⁻ᵀ Z Cᵀ
    C∞ = [ A + B F + H (C + D F) | H ;  Bᵀ X | -Dᵀ ]       (Eq. 6)

``C∞`` is a *positive*-feedback controller (u = C∞ y) for Ps. It guarantees
``‖[I; C∞](I - Ps C∞)⁻¹ [I Ps]‖∞ <= γ`` (see :mod:`hls_design.analysis`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

import control as ct
import numpy as np
import scipy.linalg as sla

from .errors import DesignError, StabilisabilityError
from .params import is_real_number

__all__ = [
    "shaped_plant",
    "check_stabilisable_detectable",
    "NcfSynthesis",
    "ncf_synthesis",
    "riccati_residual_x",
    "riccati_residual_z",
]

# A mode is uncontrollable/unobservable when the PBH matrix loses rank to this relative
# precision; loose enough for the 1e4-scaled ball-screw model, tight enough not to flag
# weakly controllable modes.
_PBH_RTOL = 1e-9


def shaped_plant(plant: ct.StateSpace, weight: ct.StateSpace, q_sqrt: np.ndarray) -> ct.StateSpace:
    """Shaped plant ``Ps = Q^½ · P · W`` (W acts first, on the plant input).

    Parameters
    ----------
    plant : StateSpace
        P, p outputs, m inputs, order n.
    weight : StateSpace
        W, m×m, order n_w.
    q_sqrt : ndarray, shape (p, p)
        Output weight Q^½.

    Returns
    -------
    StateSpace
        States ``[x_P; x_W]`` (order n + n_w), p outputs, m inputs.
    """
    ap, bp, cp, dp = (np.asarray(m, dtype=float) for m in (plant.A, plant.B, plant.C, plant.D))
    aw, bw, cw, dw = (np.asarray(m, dtype=float) for m in (weight.A, weight.B, weight.C, weight.D))
    q = np.asarray(q_sqrt, dtype=float)
    n, nw = ap.shape[0], aw.shape[0]
    a = np.block([[ap, bp @ cw], [np.zeros((nw, n)), aw]])
    b = np.vstack([bp @ dw, bw])
    c = np.hstack([q @ cp, q @ dp @ cw])
    d = q @ dp @ dw
    return ct.ss(a, b, c, d, name="shaped_plant")


def _uncovered_modes(a: np.ndarray, gain: np.ndarray, side: str) -> list:
    """Eigenvalues with Re >= 0 that ``gain`` (B for 'input', C for 'output') cannot reach.

    The PBH rank test is made on a diagonally balanced realisation (``T^-1 A T``,
    ``T^-1 B``, T from :func:`scipy.linalg.matrix_balance`): reachability does not depend
    on the state's scaling, but an absolute tolerance does. Unbalanced, the shaped plant
    of a W with a fast roll-off (τ = 3 ms) failed the test with its integrators reachable.
    """
    n = a.shape[0]
    _, (state_scale, _) = sla.matrix_balance(a, permute=False, separate=True)
    a = a / state_scale[:, None] * state_scale[None, :]
    gain = gain / state_scale[:, None] if side == "input" else gain * state_scale[None, :]
    scale = max(1.0, float(np.linalg.norm(a, 2)), float(np.linalg.norm(gain, 2)))
    modes: List[complex] = []
    for eigenvalue in np.linalg.eigvals(a):
        if eigenvalue.real < -_PBH_RTOL * max(1.0, abs(eigenvalue)):
            continue
        shifted = a - eigenvalue * np.eye(n)
        pbh = np.hstack([shifted, gain]) if side == "input" else np.vstack([shifted, gain])
        if np.linalg.svd(pbh, compute_uv=False)[-1] <= _PBH_RTOL * scale:
            if not any(abs(eigenvalue - m) <= 1e-6 * max(1.0, abs(m)) for m in modes):
                modes.append(eigenvalue)
    return modes


def _format_modes(modes) -> str:
    return ", ".join(
        f"s = {complex(m).real:.4g}{complex(m).imag:+.4g}j"
        if abs(complex(m).imag) > 0
        else f"s = {complex(m).real:.4g}"
        for m in modes
    )


def check_stabilisable_detectable(
    system: ct.StateSpace, input_parameter: str = "weight", output_parameter: str = "q_sqrt"
) -> None:
    """PBH test of (A, B) stabilisable and (C, A) detectable, including the jω axis.

    The Riccati equations of the synthesis have stabilising solutions only then.

    Parameters
    ----------
    system : StateSpace
        The shaped plant.
    input_parameter, output_parameter : str
        Parameter names to blame: an uncontrollable mode comes from the input side
        (a W zero cancelling a plant pole), an unobservable one from the output side
        (Q^½ hiding a measured channel).

    Raises
    ------
    StabilisabilityError
        Naming the parameter and the offending modes.
    """
    a, b, c = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C))
    # Detectability of (A, C) is stabilisability of the dual (A^T, C^T).
    checks = (
        (
            a,
            b,
            input_parameter,
            "stabilisable",
            "cannot be reached from the input (does W have a zero on a plant pole, e.g. a zero at s = 0?)",
            "uncontrollable_modes",
        ),
        (
            a.T,
            c.T,
            output_parameter,
            "detectable",
            "do not reach the weighted outputs (is a Q^½ row or the position channel zero?)",
            "unobservable_modes",
        ),
    )
    for matrix, gain, parameter, property_, why, key in checks:
        modes = _uncovered_modes(matrix, gain, "input")
        if modes:
            raise StabilisabilityError(
                parameter,
                f"the shaped plant Q^½ P W is not {property_}: mode(s) {_format_modes(modes)} {why}",
                {key: [[complex(m).real, complex(m).imag] for m in modes]},
            )


def riccati_residual_x(system: ct.StateSpace, x: np.ndarray) -> float:
    """Relative residual of the control Riccati equation (Eq. 4 / 10).

    Returns
    -------
    float
        ``‖lhs‖_F / (sum of the Frobenius norms of its four terms)``; about 1e-12 for an
        accurate solution.
    """
    a, b, c, d = _abcd(system)
    r_inv, s_inv, ar = _normalising(a, b, c, d)
    terms = [ar.T @ x, x @ ar, -x @ b @ s_inv @ b.T @ x, c.T @ r_inv @ c]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def riccati_residual_z(system: ct.StateSpace, z: np.ndarray) -> float:
    """Relative residual of the filter Riccati equation (Eq. 5 / 11); see riccati_residual_x."""
    a, b, c, d = _abcd(system)
    r_inv, s_inv, ar = _normalising(a, b, c, d)
    terms = [ar @ z, z @ ar.T, -z @ c.T @ r_inv @ c @ z, b @ s_inv @ b.T]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def _abcd(system: ct.StateSpace) -> Tuple[np.ndarray, ...]:
    return tuple(np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))


def _normalising(a, b, c, d):
    """R⁻¹, S⁻¹ and Ar = A - B S⁻¹ Dᵀ C of the normalised coprime factorisation."""
    p, m = d.shape
    r = np.eye(p) + d @ d.T
    s = np.eye(m) + d.T @ d
    s_inv = np.linalg.inv(s)
    return np.linalg.inv(r), s_inv, a - b @ s_inv @ d.T @ c


@dataclass(frozen=True)
class NcfSynthesis:
    """Result of :func:`ncf_synthesis`.

    Attributes
    ----------
    shaped_plant : StateSpace
        Ps (order n, p outputs, m inputs).
    x, z : ndarray, shape (n, n)
        Stabilising solutions of the control and filter Riccati equations.
    gamma_min : float
        √(1 + λmax(XZ)); 1/gamma_min is the largest achievable ncf stability margin.
    gamma : float
        gamma_factor · gamma_min.
    gamma_factor : float
    f : ndarray, shape (m, n)
        State feedback ``-S⁻¹(DᵀC + BᵀX)``; the LQ gain for ``Q = CᵀC`` when D = 0.
    h : ndarray, shape (n, p)
        ``γ² L⁻ᵀ Z Cᵀ`` with ``L = (1 - γ²)I + XZ``.
    controller : StateSpace
        C∞ of Eq. 6, positive feedback (u = C∞ y), order n, m outputs, p inputs.
    """

    shaped_plant: ct.StateSpace
    x: np.ndarray
    z: np.ndarray
    gamma_min: float
    gamma: float
    gamma_factor: float
    f: np.ndarray
    h: np.ndarray
    controller: ct.StateSpace

    def riccati_residuals(self) -> Tuple[float, float]:
        """Relative residuals of the X and Z equations."""
        return (riccati_residual_x(self.shaped_plant, self.x), riccati_residual_z(self.shaped_plant, self.z))

    def observer_form(self) -> ct.StateSpace:
        """Eq. 12–13: ``x_k' = (A + BF + HC) x_k + H y_k``, ``u_k = F x_k``.

        x_k estimates the shaped plant's state and ``u = F x_k`` is LQ state feedback.
        Here ``y_k`` is the *negated* shaped output (the error for r = 0), so this system
        equals ``-C∞``: the negative-feedback form of the same controller.

        Raises
        ------
        ValueError
            If the shaped plant has D ≠ 0 (the paper gives this form for D = 0 only).
        """
        a, b, c, d = _abcd(self.shaped_plant)
        if np.any(d != 0.0):
            raise ValueError("the observer form of Eq. 12-13 holds for D = 0 only")
        return ct.ss(a + b @ self.f + self.h @ c, self.h, self.f, np.zeros(d.T.shape), name="observer_form")


#: Largest gamma_factor taken: beyond it γ² overflows float64 (a fuzz test found 8e153), and
#: a controller that far from optimal has no use.
MAX_GAMMA_FACTOR = 1.0e6


def ncf_synthesis(
    system: ct.StateSpace,
    gamma_factor: float = 1.1,
    *,
    input_parameter: str = "weight",
    output_parameter: str = "q_sqrt",
) -> NcfSynthesis:
    """McFarlane–Glover loop-shaping controller for a shaped plant.

    Parameters
    ----------
    system : StateSpace
        Shaped plant Ps = {A, B, C, D}; D may be non-zero (general form, Eq. 4–6).
    gamma_factor : float
        γ/γ_min, must be > 1 (at γ_min itself L is singular). MATLAB's legacy ``ncfsyn``
        used 1.1.
    input_parameter, output_parameter : str
        Parameter names to blame if Ps is not stabilisable / detectable.

    Returns
    -------
    NcfSynthesis

    Raises
    ------
    DesignError
        ``gamma_factor`` not a finite number > 1.
    StabilisabilityError
        Ps not stabilisable or not detectable, or a Riccati equation has no stabilising
        solution.
    """
    if (
        not is_real_number(gamma_factor)
        or not math.isfinite(gamma_factor)
        or not 1.0 < gamma_factor <= MAX_GAMMA_FACTOR
    ):
        raise DesignError(
            "gamma_factor", f"must be a number in (1, {MAX_GAMMA_FACTOR:g}], got {gamma_factor!r}"
        )
    check_stabilisable_detectable(system, input_parameter, output_parameter)
    a, b, c, d = _abcd(system)
    n = a.shape[0]
    p, m = d.shape
    r_inv, s_inv, ar = _normalising(a, b, c, d)
    try:
        x = sla.solve_continuous_are(ar, b, c.T @ r_inv @ c, np.linalg.inv(s_inv))
        z = sla.solve_continuous_are(ar.T, c.T, b @ s_inv @ b.T, np.linalg.inv(r_inv))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise StabilisabilityError(
            input_parameter, f"the Riccati equations of the shaped plant have no stabilising solution ({exc})"
        ) from exc
    x = 0.5 * (x + x.T)
    z = 0.5 * (z + z.T)
    _check_stabilising(ar - b @ s_inv @ b.T @ x, "control (X)", input_parameter)
    _check_stabilising(ar - z @ c.T @ r_inv @ c, "filter (Z)", output_parameter)

    # XZ is similar to Z^½ X Z^½ >= 0, so its eigenvalues are real and non-negative.
    lambda_max = float(np.max(np.linalg.eigvals(x @ z).real))
    gamma_min = float(np.sqrt(1.0 + max(lambda_max, 0.0)))
    gamma = float(gamma_factor) * gamma_min
    f = -s_inv @ (d.T @ c + b.T @ x)
    l_matrix = (1.0 - gamma**2) * np.eye(n) + x @ z
    h = gamma**2 * np.linalg.solve(l_matrix.T, z @ c.T)
    controller = ct.ss(a + b @ f + h @ (c + d @ f), h, b.T @ x, -d.T, name="C_inf")
    return NcfSynthesis(system, x, z, gamma_min, gamma, float(gamma_factor), f, h, controller)


def _check_stabilising(closed: np.ndarray, which: str, parameter: str) -> None:
    worst = float(np.max(np.linalg.eigvals(closed).real)) if closed.size else -1.0
    if worst >= 0.0:
        raise StabilisabilityError(
            parameter,
            f"the {which} Riccati solution is not stabilising "
            f"(closed-loop eigenvalue with real part {worst:.3g})",
        )
