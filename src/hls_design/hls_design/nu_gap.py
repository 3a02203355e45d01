r"""Vinnicombe's ν-gap metric between two continuous-time LTI plants.

Definitions
-----------
Let ``P`` be a real-rational proper plant with p outputs and m inputs and realisation
``{A, B, C, D}`` that is stabilisable and detectable. With

    R = I_m + Dᵀ D,   R̃ = I_p + D Dᵀ,   A_r = A - B R⁻¹ Dᵀ C

the stabilising solutions X, Z >= 0 of

    A_rᵀ X + X A_r - X B R⁻¹ Bᵀ X + Cᵀ R̃⁻¹ C = 0,      F = -R⁻¹ (Bᵀ X + Dᵀ C)
    A_r Z + Z A_rᵀ - Z Cᵀ R̃⁻¹ C Z + B R⁻¹ Bᵀ = 0,      H = -(Z Cᵀ + B Dᵀ) R̃⁻¹

give the normalised right and left coprime factorisations ``P = N M⁻¹ = M̃⁻¹ Ñ``
(Zhou, Doyle & Glover, *Robust and Optimal Control*, Prentice Hall, 1996):

    [N; M] = [ A + BF | B R^-½ ;  C + DF | D R^-½ ;  F | R^-½ ]
    [M̃, Ñ] = [ A + HC | H, B + HD ;  R̃^-½ C | R̃^-½, R̃^-½ D ]

The *graph symbol* ``G = [N; M]`` ((p+m)×m) is stable and inner, ``G^* G = I``; the *left
graph symbol* ``G̃ = [-M̃, Ñ]`` (p×(p+m)) is stable and co-inner, ``G̃ G̃^* = I``, and
``G̃ G = 0``. ``[G, G̃^*]`` is square and unitary on the imaginary axis.

The pointwise *chordal distance* between ``P0(jω)`` and ``P1(jω)`` is

    κ(P0, P1)(jω) = σ_max(G̃1 G0)(jω)
                  = σ_max((I + P1 P1^H)^-½ (P1 - P0) (I + P0^H P0)^-½)

(the second form only where neither plant has a pole). The ν-gap is

    δ_ν(P0, P1) = sup_ω κ(P0, P1)(jω)   if det(G1^* G0)(jω) ≠ 0 for all ω ∈ [-∞, ∞]
                                          and wno det(G1^* G0) = 0,
                = 1                      otherwise,

with ``G1^*(jω) = G1(jω)^H`` on the axis (G. Vinnicombe, *Uncertainty and Feedback: H∞
loop-shaping and the ν-gap metric*, Imperial College Press, 2001; first in "Frequency
domain uncertainty and the graph topology", IEEE Trans. Automat. Control 38(9), 1993;
S. Skogestad & I. Postlethwaite, *Multivariable Feedback Control*, 2nd ed., Wiley, 2005,
for the coprime-factor uncertainty and H∞ loop-shaping setting in which it is used here).
δ_ν is a metric with values in [0, 1], and symmetric.

The winding-number condition
----------------------------
``wno g`` is the net number of counter-clockwise encirclements of the origin by ``g(jω)``
as ω runs from -∞ to +∞. Because G0 and G1 are *stable* and proper, ``det(G1^~ G0)(s)``
has no poles on the imaginary axis even when P0 or P1 do (the ball-screw plant has a pole
at s = 0), so no indentation of the contour is needed, and its value on the infinite
semicircle is the constant ``det(D_G1ᵀ D_G0)``. For real plants ``g(-jω) = conj g(jω)``
and g(0), g(j∞) are real, so ``wno g = (arg g(j∞) - arg g(0)) / π`` with the phase
followed continuously over ω ∈ [0, ∞]. Since ``|det(G1^* G0)|`` vanishes exactly where
κ = 1 (``G1^* G0`` and ``G̃1 G0`` are the two blocks of the unitary ``[G1, G̃1^*]^* G0``),
the non-singularity half of the condition is ``sup κ < 1``.

In terms of the plants (no imaginary-axis poles), the condition reads
``wno det(I + P1^* P0) + η(P1) - η(P0) = 0``, η = number of open right-half-plane poles:
it is what lets a stable and an unstable plant be close (``1/(s+ε)`` and ``1/(s-ε)`` are
``2ε/(1+ε²)`` apart), and what keeps ``0.5`` and ``1/(s-1)`` at distance 1 although their
chordal distance never exceeds 0.95.

Robust stability
----------------
For the stability margin ``b(P, K) = ‖[I; K](I - P K)⁻¹ [I, P]‖∞⁻¹`` of a positive-feedback
loop (:func:`hls_design.analysis.ncf_margin`; 0 if unstable), Vinnicombe (2001):

    δ_ν(P0, P1) < b(P0, K)   =>   [P1, K] is stable, and
    arcsin b(P1, K) >= arcsin b(P0, K) - arcsin δ_ν(P0, P1).

So every plant within ν-gap ``b(Ps0, K)`` of the nominal shaped plant is stabilised by K.

Computation
-----------
The realisation is first state-scaled (SLICOT TB01ID; the factors' transfer functions do
not depend on the state coordinates) and the Riccati equations are solved through the
ordered real Schur form of their Hamiltonians. κ and ``det(G1^H G0)`` are evaluated on a
logarithmic grid spanning the magnitudes of all poles of the plants and of the factors and
of the zeros of ``det(G1^~ G0)`` ± 3 decades, plus those frequencies themselves, ω = 0 and
ω = ∞; segments where the phase of the determinant moves by more than 0.5 rad or κ by
more than 0.05 are bisected until none does. The supremum is then refined with a bounded
scalar search in log ω around the best grid point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import control as ct
import numpy as np
from scipy.linalg import lapack
from scipy.optimize import minimize_scalar
from slycot import tb01id

from .errors import DesignError

__all__ = ["NuGap", "nu_gap", "chordal_distance"]

# Grid density of the initial scan, per decade of frequency.
_POINTS_PER_DECADE = 10
# Decades added below the slowest and above the fastest characteristic frequency: beyond
# them the factors' responses are within ~1e-3 of their limits at 0 and ∞.
_MARGIN_DECADES = 3.0
# A segment is bisected while the phase of det(G1^H G0) changes by more than this [rad]
# (well below π, so that the unwrapped phase cannot alias) ...
_MAX_PHASE_STEP = 0.5
# ... or κ changes by more than this, so that narrow peaks are not stepped over.
_MAX_KAPPA_STEP = 0.05
_MAX_REFINEMENTS = 40
_MAX_POINTS = 20000
# σ_min(G1^H G0) below this counts as a zero of the determinant on the axis. It equals
# √(1 - κ²), but computed from G1^H G0 directly it keeps ~1e-16 absolute accuracy near a
# zero, where √(1 - κ²) from κ ≈ 1 would only give ~1e-8.
_SINGULAR_TOL = 1e-8
# Bounded search in log ω: the value at a smooth maximum is then exact to ~κ" · 1e-12.
_LOG_OMEGA_XTOL = 1e-6


@dataclass(frozen=True)
class NuGap:
    """Result of :func:`nu_gap`.

    Attributes
    ----------
    value : float
        δ_ν(P0, P1) in [0, 1]: ``chordal_peak`` if ``winding_condition_met`` else 1.
    chordal_peak : float
        ``sup_ω κ(P0(jω), P1(jω))`` in [0, 1].
    peak_frequency_rad_s : float
        ω >= 0 where the supremum is attained; 0 or ``inf`` when at an end of the axis.
    winding_number : int
        ``wno det(G1^* G0)``: counter-clockwise encirclements of the origin as ω runs
        from -∞ to +∞ (undefined, and then not to be relied on, when the determinant
        vanishes on the axis, i.e. when ``chordal_peak`` = 1).
    winding_condition_met : bool
        ``det(G1^* G0)(jω) ≠ 0`` for all ω (i.e. ``chordal_peak < 1``) and
        ``winding_number == 0``.
    """

    value: float
    chordal_peak: float
    peak_frequency_rad_s: float
    winding_number: int
    winding_condition_met: bool


def _no_sort(_eigenvalue) -> int:
    return 0


def _is_stable_eigenvalue(real: float, _imag: float) -> int:
    return int(real < 0.0)


class _StableSystem:
    """A stable realisation prepared for fast batched frequency responses.

    With the complex Schur form ``A = U T U^H`` the resolvent solve at each frequency is a
    back substitution with the triangular T, vectorised over the frequencies: backward
    stable whatever the conditioning of A's eigenvectors, and ~10x cheaper than batched
    LU solves for the orders here.

    Attributes
    ----------
    a, b, c, d : ndarray
        The realisation: (n, n), (n, k), (q, n), (q, k).
    poles : ndarray, shape (n,)
        Eigenvalues of A (the diagonal of T).
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> None:
        self.a, self.b, self.c, self.d = a, b, c, d
        if a.shape[0]:
            # LAPACK directly: scipy.linalg.schur's checks cost 4x the factorisation here.
            t, _, _, u, _, info = lapack.zgees(_no_sort, a.astype(complex))
            if info != 0:
                raise np.linalg.LinAlgError(f"complex Schur form failed (zgees info {info})")
        else:
            t, u = np.zeros((0, 0), dtype=complex), np.zeros((0, 0), dtype=complex)
        self._t = t
        self._ub = u.conj().T @ b
        self._cu = c @ u
        self.poles = np.diag(t).copy()

    def response(self, omega: np.ndarray) -> np.ndarray:
        """Frequency response at s = jω.

        Parameters
        ----------
        omega : ndarray, shape (w,)
            Frequencies [rad/s]; ±inf gives D.

        Returns
        -------
        ndarray, shape (w, q, k), complex
        """
        q, k = self.d.shape
        n, w = self._t.shape[0], omega.size
        out = np.empty((w, q, k), dtype=complex)
        out[...] = self.d
        finite = np.isfinite(omega)
        if n == 0 or not finite.any():
            return out
        s = 1j * omega[finite]
        count = s.size
        x = np.empty((n, k, count), dtype=complex)
        flat = x.reshape(n, k * count)
        t = self._t
        for i in range(n - 1, -1, -1):
            rhs = self._ub[i][:, None]
            if i < n - 1:
                rhs = rhs + (t[i, i + 1 :] @ flat[i + 1 :]).reshape(k, count)
            x[i] = rhs / (s - t[i, i])
        out[finite] += np.moveaxis((self._cu @ flat).reshape(q, k, count), 2, 0)
        return out


def _series(first: _StableSystem, second: _StableSystem) -> Tuple[np.ndarray, ...]:
    """(A, B, C, D) of ``second · first`` (first acts first), states [x_first; x_second]."""
    n1, n2 = first.a.shape[0], second.a.shape[0]
    a = np.block([[first.a, np.zeros((n1, n2))], [second.b @ first.c, second.a]])
    b = np.vstack([first.b, second.b @ first.d])
    c = np.hstack([second.d @ first.c, second.c])
    return a, b, c, second.d @ first.d


@dataclass(frozen=True)
class _Factors:
    """Graph symbols of one plant (p outputs, m inputs, order n).

    Attributes
    ----------
    right : _StableSystem
        ``G = [N; M]``: A (n, n), B (n, m), C (p+m, n), D (p+m, m); N is rows 0..p-1.
    left : _StableSystem
        ``G̃ = [-M̃, Ñ]``: A (n, n), B (n, p+m), C (p, n), D (p, p+m); -M̃ is columns
        0..p-1.
    plant_poles : ndarray, shape (n,)
        Eigenvalues of the plant's A.
    """

    right: _StableSystem
    left: _StableSystem
    plant_poles: np.ndarray


def _as_plant(system, name: str) -> ct.StateSpace:
    """Validated continuous-time StateSpace with finite matrices and p, m >= 1."""
    if isinstance(system, ct.TransferFunction):
        if system.dt not in (0, None):
            raise DesignError(name, f"must be a continuous-time system, got dt = {system.dt!r}")
        try:
            system = ct.ss(system)
        except Exception as exc:  # python-control raises several types for unrealisable TFs
            raise DesignError(name, f"the transfer function has no state-space realisation ({exc})") from exc
    if not isinstance(system, ct.StateSpace):
        raise DesignError(
            name, f"must be a control.StateSpace or control.TransferFunction, got {type(system).__name__}"
        )
    # dt = None is python-control's "unspecified" time base (static gains), usable as
    # continuous; any other non-zero dt is a sampled system, whose ν-gap lives on the
    # unit circle instead.
    if system.dt not in (0, None):
        raise DesignError(name, f"must be a continuous-time system, got dt = {system.dt!r}")
    if system.ninputs < 1 or system.noutputs < 1:
        raise DesignError(
            name, f"needs at least one input and one output, got {system.noutputs}x{system.ninputs}"
        )
    for key in ("A", "B", "C", "D"):
        matrix = np.asarray(getattr(system, key), dtype=float)
        if not np.all(np.isfinite(matrix)):
            raise DesignError(name, f"matrix {key} has non-finite entries")
    return system


def _check_dimensions(p0: ct.StateSpace, p1: ct.StateSpace) -> None:
    if (p0.noutputs, p0.ninputs) != (p1.noutputs, p1.ninputs):
        raise DesignError(
            "p1",
            f"must have the dimensions of p0 ({p0.noutputs} outputs x "
            f"{p0.ninputs} inputs), got {p1.noutputs} outputs x "
            f"{p1.ninputs} inputs",
        )


def _inverse_sqrt(matrix: np.ndarray) -> np.ndarray:
    """``S^-½`` of a symmetric positive-definite matrix (symmetric square root)."""
    values, vectors = np.linalg.eigh(matrix)
    return (vectors / np.sqrt(values)) @ vectors.T


def _stabilising_care(a: np.ndarray, g: np.ndarray, q: np.ndarray, name: str, what: str) -> np.ndarray:
    """X with ``aᵀX + Xa - XgX + q = 0`` and ``a - gX`` stable (Schur method).

    An order of magnitude cheaper than scipy's solve_continuous_are at these orders
    (~0.05 ms instead of ~0.7 ms at n = 4, mostly its input checks and balancing); the
    caller has state-scaled the realisation, which is what makes the unbalanced
    Hamiltonian accurate (relative residual ~1e-14 on the shaped ball-screw plant). The
    residual is checked, so an inaccurate solution raises instead of skewing κ.
    """
    n = a.shape[0]
    hamiltonian = np.block([[a, -g], [-q, -a.T]])
    _, stable, _, _, vectors, _, info = lapack.dgees(
        _is_stable_eigenvalue, hamiltonian, compute_v=1, sort_t=1
    )
    failure = None
    if info != 0 or stable != n:
        failure = "its Hamiltonian has eigenvalues on the imaginary axis"
    else:
        try:
            x = np.linalg.solve(vectors[:n, :n].T, vectors[n:, :n].T).T
        except np.linalg.LinAlgError:
            failure = "the stable invariant subspace of its Hamiltonian is not a graph"
        else:
            x = 0.5 * (x + x.T)
            terms = (a.T @ x, x @ a, -(x @ g @ x), q)
            residual = np.linalg.norm(sum(terms)) / max(
                sum(np.linalg.norm(t) for t in terms), np.finfo(float).tiny
            )
            if not residual < 1e-8:
                failure = f"the solution is inaccurate (relative residual {residual:.1e})"
    if failure:
        raise DesignError(
            name,
            f"the realisation is not {what}: the Riccati equation of its "
            f"normalised coprime factorisation has no stabilising solution "
            f"({failure}; remove uncontrollable or unobservable modes on "
            f"or right of the imaginary axis, e.g. with control.minreal)",
        )
    return x


def _check_stable(system: _StableSystem, scale: float, name: str, what: str) -> None:
    # The Schur ordering counts a Hamiltonian eigenvalue of -1e-16 as stable; an
    # uncontrollable mode on the imaginary axis then leaves a closed-loop pole at ~0.
    worst = float(np.max(system.poles.real))
    if worst >= -1e-12 * scale:
        raise DesignError(
            name,
            f"the realisation is not {what}: a mode at Re s = {worst:.3g} "
            f"stays on or right of the imaginary axis under every feedback "
            f"(remove hidden modes, e.g. with control.minreal)",
        )


def _factors(plant: ct.StateSpace, name: str) -> _Factors:
    """Normalised right and left graph symbols of a validated plant."""
    a, b, c, d = (np.asarray(getattr(plant, k), dtype=float) for k in ("A", "B", "C", "D"))
    p, m = d.shape
    n = a.shape[0]
    if d.any():
        r_half = _inverse_sqrt(np.eye(m) + d.T @ d)
        rt_half = _inverse_sqrt(np.eye(p) + d @ d.T)
    else:  # strictly proper, as the ball-screw plants are
        r_half, rt_half = np.eye(m), np.eye(p)
    d_right = np.vstack([d @ r_half, r_half])
    d_left = np.hstack([-rt_half, rt_half @ d])
    if n == 0:
        right = _StableSystem(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p + m, 0)), d_right)
        left = _StableSystem(np.zeros((0, 0)), np.zeros((0, p + m)), np.zeros((p, 0)), d_left)
        return _Factors(right, left, np.zeros(0, dtype=complex))
    poles = np.linalg.eigvals(a)
    # The factors' transfer functions do not depend on the state coordinates; scaling them
    # first keeps the Hamiltonian of the ball-screw model (entries from 1 to 1e6) accurate.
    _, a, b, c, _ = tb01id(n, m, p, 0.0, a.copy(), b.copy(), c.copy(), job="A")
    r_inv = r_half @ r_half
    rt_inv = rt_half @ rt_half
    a_r = a - b @ r_inv @ d.T @ c
    g_control = b @ r_inv @ b.T
    g_filter = c.T @ rt_inv @ c
    x = _stabilising_care(a_r, g_control, g_filter, name, "stabilisable")
    z = _stabilising_care(a_r.T, g_filter, g_control, name, "detectable")
    f = -r_inv @ (b.T @ x + d.T @ c)
    h = -(z @ c.T + b @ d.T) @ rt_inv
    right = _StableSystem(a + b @ f, b @ r_half, np.vstack([c + d @ f, f]), d_right)
    left = _StableSystem(a + h @ c, np.hstack([-h, b + h @ d]), rt_half @ c, d_left)
    scale = max(1.0, float(np.max(np.abs(poles))))
    _check_stable(right, scale, name, "stabilisable")
    _check_stable(left, scale, name, "detectable")
    return _Factors(right, left, poles)


def _largest_singular_value(matrices: np.ndarray) -> np.ndarray:
    """σ_max of each matrix of a (w, q, k) stack."""
    if matrices.shape[2] == 1:
        return np.linalg.norm(matrices[:, :, 0], axis=1)
    if matrices.shape[1] == 1:
        return np.linalg.norm(matrices[:, 0, :], axis=1)
    return np.linalg.svd(matrices, compute_uv=False)[:, 0]


def _kappa(f0: _Factors, f1: _Factors, omega: np.ndarray) -> np.ndarray:
    """κ = σ_max(G̃1 G0) on a grid, shape (w,)."""
    psi = f1.left.response(omega) @ f0.right.response(omega)
    return np.minimum(_largest_singular_value(psi), 1.0)


def _evaluate(f0: _Factors, f1: _Factors, omega: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """κ, det(G1^H G0) and σ_min(G1^H G0) on a grid.

    Returns
    -------
    kappa : ndarray, shape (w,)
    determinant : ndarray, shape (w,), complex
    sigma_min : ndarray, shape (w,)
    """
    g0 = f0.right.response(omega)
    kappa = np.minimum(_largest_singular_value(f1.left.response(omega) @ g0), 1.0)
    gram = np.conj(np.swapaxes(f1.right.response(omega), 1, 2)) @ g0
    if gram.shape[1] == 1:
        determinant = gram[:, 0, 0]
        sigma_min = np.abs(determinant)
    else:
        determinant = np.linalg.det(gram)
        sigma_min = np.linalg.svd(gram, compute_uv=False)[:, -1]
    return kappa, determinant, sigma_min


def _determinant_zeros(f0: _Factors, f1: _Factors) -> np.ndarray:
    """Zeros of det(G1^~ G0)(s), where G1^~(s) = G1(-s)ᵀ; empty if D is singular."""
    g0, g1 = f0.right, f1.right
    # G1^~ = [-A1ᵀ, -C1ᵀ; B1ᵀ, D1ᵀ] in series after G0, states [x0; x1].
    n0, n1 = g0.a.shape[0], g1.a.shape[0]
    a = np.block([[g0.a, np.zeros((n0, n1))], [-g1.c.T @ g0.c, -g1.a.T]])
    b = np.vstack([g0.b, -g1.c.T @ g0.d])
    c = np.hstack([g1.d.T @ g0.c, g1.b.T])
    d = g1.d.T @ g0.d
    if not a.size or np.linalg.cond(d) > 1e10:
        return np.zeros(0, dtype=complex)
    # det(D + C(sI - A)⁻¹B) = det D · det(sI - A + B D⁻¹ C) / det(sI - A).
    return np.linalg.eigvals(a - b @ np.linalg.solve(d, c))


def _characteristic_frequencies(f0: _Factors, f1: _Factors) -> np.ndarray:
    """|λ| and |Im λ| of the plants' and factors' poles and of the zeros of det(G1^~ G0).

    ``det(G1^~ G0)`` and ``G̃1 G0`` can only change quickly near these frequencies: their
    poles are the factors' poles, and the zeros of the determinant are where κ nears 1.
    """
    roots = np.concatenate(
        [
            f0.plant_poles,
            f1.plant_poles,
            f0.right.poles,
            f0.left.poles,
            f1.right.poles,
            f1.left.poles,
            _determinant_zeros(f0, f1),
        ]
    )
    roots = roots[np.isfinite(roots)]
    return np.concatenate([np.abs(roots), np.abs(roots.imag)])


def _initial_grid(f0: _Factors, f1: _Factors) -> np.ndarray:
    frequencies = _characteristic_frequencies(f0, f1)
    scale = np.max(np.abs(np.concatenate([f0.plant_poles, f1.plant_poles, [1.0]])))
    # Magnitudes tiny against the plant's own scale are integrators or their rounding.
    nonzero = frequencies[frequencies > 1e-12 * scale]
    low, high = (float(nonzero.min()), float(nonzero.max())) if nonzero.size else (1.0, 1.0)
    low_exp = math.log10(low) - _MARGIN_DECADES
    high_exp = math.log10(high) + _MARGIN_DECADES
    count = max(2, int(math.ceil((high_exp - low_exp) * _POINTS_PER_DECADE)) + 1)
    return np.concatenate([[0.0], np.logspace(low_exp, high_exp, count), nonzero, [math.inf]])


def _midpoints(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Geometric midpoints; towards 0 and ∞ a decade at a time ([0, ∞] splits at 1)."""
    infinite = np.isinf(right)
    mid = np.sqrt(left * np.where(infinite, 1.0, right))
    mid = np.where(left == 0.0, right / 10.0, mid)
    mid = np.where(infinite, left * 10.0, mid)
    return np.where((left == 0.0) & infinite, 1.0, mid)


def _phase_steps(determinant: np.ndarray) -> np.ndarray:
    return np.angle(determinant[1:] * np.conj(determinant[:-1]))


def _refined_scan(f0: _Factors, f1: _Factors, omega: np.ndarray):
    """Evaluate on ``omega`` and bisect segments until det's phase and κ move slowly.

    Returns
    -------
    omega, kappa, determinant, sigma_min : ndarray, shape (w,)
        Sorted by ω, from 0 to ∞.
    converged : bool
        False if some segment could not be resolved (a zero of det on the axis).
    """
    omega = np.unique(omega)
    kappa, determinant, sigma_min = _evaluate(f0, f1, omega)
    resolved = True
    for _ in range(_MAX_REFINEMENTS):
        coarse = (np.abs(_phase_steps(determinant)) > _MAX_PHASE_STEP) | (
            np.abs(np.diff(kappa)) > _MAX_KAPPA_STEP
        )
        left, right = omega[:-1][coarse], omega[1:][coarse]
        # A segment already at rounding width cannot be split: its jump is a true one (det
        # crosses zero on the axis), so the phase there is undefined.
        splittable = (left == 0.0) | np.isinf(right) | (right > left * (1.0 + 1e-12))
        resolved = resolved and bool(splittable.all())
        left, right = left[splittable], right[splittable]
        if left.size == 0:
            return omega, kappa, determinant, sigma_min, resolved
        if omega.size + left.size > _MAX_POINTS:
            break
        new = _midpoints(left, right)
        new_kappa, new_det, new_sigma = _evaluate(f0, f1, new)
        omega = np.concatenate([omega, new])
        order = np.argsort(omega, kind="stable")
        omega = omega[order]
        kappa = np.concatenate([kappa, new_kappa])[order]
        determinant = np.concatenate([determinant, new_det])[order]
        sigma_min = np.concatenate([sigma_min, new_sigma])[order]
    return omega, kappa, determinant, sigma_min, False


def _refine_peak(f0: _Factors, f1: _Factors, omega: np.ndarray, kappa: np.ndarray) -> Tuple[float, float]:
    """Local maximisation of κ in log ω around the best grid point: (κ_peak, ω_peak)."""
    best = int(np.argmax(kappa))
    peak, where = float(kappa[best]), float(omega[best])
    if best == 0 or best == omega.size - 1:
        # The supremum is the end value: ω = 0 is a stationary point of the even function
        # κ(ω), and the automatic grid's finite ends lie 3 decades beyond every pole and
        # zero, where κ has settled to its limits at 0 and ∞.
        return peak, where
    log_mid = math.log(omega[best])
    log_lo = math.log(omega[best - 1]) if omega[best - 1] > 0.0 else None
    log_hi = math.log(omega[best + 1]) if math.isfinite(omega[best + 1]) else None
    # A missing neighbour mirrors the other one; a one-point grid from the caller (both
    # missing) gets a decade either side.
    if log_lo is None:
        log_lo = log_mid - math.log(10.0) if log_hi is None else 2.0 * log_mid - log_hi
    if log_hi is None:
        log_hi = 2.0 * log_mid - log_lo

    # One dense solve per point: a scalar search is dominated by per-call overhead.
    a, b, c, d = _series(f0.right, f1.left)
    identity = np.eye(a.shape[0])

    def negative_kappa(log_omega: float) -> float:
        psi = c @ np.linalg.solve(1j * math.exp(log_omega) * identity - a, b) + d
        return -min(float(np.linalg.norm(psi, 2)), 1.0)

    result = minimize_scalar(
        negative_kappa, bounds=(log_lo, log_hi), method="bounded", options={"xatol": _LOG_OMEGA_XTOL}
    )
    if -result.fun > peak:
        peak, where = float(-result.fun), float(math.exp(result.x))
    return peak, where


def _validated_grid(omega, name: str, nonnegative: bool) -> np.ndarray:
    try:
        values = np.asarray(omega, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError(name, f"must be an array of frequencies [rad/s] ({exc})") from exc
    if values.ndim > 1:
        raise DesignError(name, f"must be one-dimensional, got shape {values.shape}")
    values = np.atleast_1d(values)
    if values.size == 0:
        raise DesignError(name, "must hold at least one frequency")
    if np.any(np.isnan(values)):
        raise DesignError(name, "contains NaN")
    if nonnegative and np.any(values < 0.0):
        raise DesignError(
            name,
            f"must be >= 0 (the response at -ω is the conjugate of that at ω), got {float(values.min()):g}",
        )
    return values


def chordal_distance(p0, p1, omega) -> np.ndarray:
    """Pointwise chordal distance ``κ(P0(jω), P1(jω)) = σ_max(G̃1 G0)(jω)``.

    Computed from the normalised coprime factors, so it is finite and well defined at
    poles of the plants on the imaginary axis (s = 0 for the ball screw).

    Parameters
    ----------
    p0, p1 : StateSpace or TransferFunction
        Continuous-time plants, both p outputs x m inputs, stabilisable and detectable.
    omega : array_like, shape (w,)
        Frequencies [rad/s]; ±inf allowed (the limit at infinite frequency).

    Returns
    -------
    ndarray, shape (w,)
        Values in [0, 1].

    Raises
    ------
    DesignError
        Naming ``p0``, ``p1`` or ``omega``: not continuous-time, non-finite matrices,
        mismatched dimensions, hidden unstable modes, or a NaN frequency.
    """
    s0, s1 = _as_plant(p0, "p0"), _as_plant(p1, "p1")
    _check_dimensions(s0, s1)
    grid = _validated_grid(omega, "omega", nonnegative=False)
    f0, f1 = _factors(s0, "p0"), _factors(s1, "p1")
    return _kappa(f0, f1, np.abs(grid))


def nu_gap(p0, p1, omega: Optional[np.ndarray] = None) -> NuGap:
    """Vinnicombe's ν-gap ``δ_ν(P0, P1)`` with its winding-number condition.

    Parameters
    ----------
    p0, p1 : StateSpace or TransferFunction
        Continuous-time plants, both p outputs x m inputs, stabilisable and detectable
        realisations (poles on the imaginary axis are fine).
    omega : ndarray, shape (w,), optional
        Initial frequency grid [rad/s], >= 0, inf allowed, replacing the automatic one;
        ω = 0 and ω = ∞ are always added and the grid is refined adaptively either way.

    Returns
    -------
    NuGap

    Raises
    ------
    DesignError
        Naming ``p0``, ``p1`` or ``omega``: not continuous-time, non-finite matrices,
        mismatched dimensions, hidden unstable modes, or a negative/NaN frequency.
    """
    s0, s1 = _as_plant(p0, "p0"), _as_plant(p1, "p1")
    _check_dimensions(s0, s1)
    f0, f1 = _factors(s0, "p0"), _factors(s1, "p1")
    if omega is None:
        grid = _initial_grid(f0, f1)
    else:
        grid = np.concatenate([[0.0], _validated_grid(omega, "omega", nonnegative=True), [math.inf]])
    grid, kappa, determinant, sigma_min, converged = _refined_scan(f0, f1, grid)
    peak, where = _refine_peak(f0, f1, grid, kappa)
    # σ_min(G1^H G0)² = 1 - κ² at every ω, so only a peak near 1 needs the direct value.
    sigma_at_peak = (
        float(_evaluate(f0, f1, np.array([where]))[2][0]) if peak > 0.999 else math.sqrt(1.0 - peak**2)
    )
    phase = float(np.sum(_phase_steps(determinant)))
    winding = int(round(phase / math.pi))
    nonsingular = converged and peak < 1.0 and min(float(sigma_min.min()), sigma_at_peak) > _SINGULAR_TOL
    met = nonsingular and winding == 0
    return NuGap(
        value=peak if met else 1.0,
        chordal_peak=peak,
        peak_frequency_rad_s=where,
        winding_number=winding,
        winding_condition_met=met,
    )
