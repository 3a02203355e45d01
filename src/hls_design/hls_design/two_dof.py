"""Two-degree-of-freedom H∞ loop-shaping design (Hoyle, Limebeer & Vinnicombe 1991).

Skogestad & Postlethwaite (S&P), *Multivariable Feedback Control*, 2nd ed., §9.4.3. The
1-DOF McFarlane–Glover controller (:mod:`hls_design.synthesis`) only robustly stabilises
the shaped plant; the reference enters as an error, so the step response is whatever the
loop gives. The 2-DOF controller ``K = [K1 K2]`` adds a prefilter K1, designed together
with the feedback K2, so that the closed loop from the reference follows a reference
model T_ref while the ncf robustness of the feedback loop is kept.

Signals (shaped-plant units: ``y_s = Q^½ y``, ``u = W u_s``)
------------------------------------------------------------
* ``Ps = {A, B, C, D}``: shaped plant, order n, p outputs, m inputs, with the normalised
  left coprime factorisation ``Ps = M̃⁻¹ Ñ``.
* ``S`` (p_r × p): the rows ``tracked_outputs`` of the identity (default: all outputs).
  The ball screw's shaped outputs are ``[q₁ y, q₂ y'] = [4000 y, 50 y']`` and only the
  position is tracked: ``tracked_outputs = [0]``, references in units of ``q₁ y``.
* ``T_ref = {A_r, B_r, C_r, D_r}``: stable, proper, p_r × p_r, order n_r.
* ``φ`` (p): the normalised coprime-factor disturbance, entering through ``M̃⁻¹``:
  ``y_s = Ps u_s + M̃⁻¹ φ``.
* ``ρ >= 0``: weight of model matching against robust stability.
* In the H∞ problem, r (p_r) is an exogenous input and the controller sees ``β = ρ r``
  and ``y_s``, acting by *positive* feedback as C∞ of the 1-DOF code:
  ``u_s = K1 β + K2 y_s``.
* **In operation the reference takes the place of β** (S&P Fig. 9.22): ``u_s = K1 W_i
  r + K2 y_s``, because the model matching below is between ``S (I - Ps K2)⁻¹ Ps K1`` —
  the map from β — and T_ref. The prefilter therefore does not contain ρ (with ρ the
  outputs would follow ρ·T_ref).

The generalised plant (S&P eq. 9.87–9.88, with the output selection S added)
---------------------------------------------------------------------------
With ``R = I + D Dᵀ`` and Z the stabilising solution of the NCF filter Riccati equation
(Eq. 5 of :mod:`hls_design.synthesis`), ``M̃⁻¹ = {A, B_φ, C, R^½}`` where
``B_φ = (B Dᵀ + Z Cᵀ) R^-½``. [Derivation: ``M̃ = {A + H C, H, R^-½ C, R^-½}`` with
``H = -(B Dᵀ + Z Cᵀ) R⁻¹``; inverting a system with invertible feedthrough gives
``{A + HC - H R^½ R^-½ C, H R^½, -R^½ R^-½ C, R^½} = {A, H R^½, -C, R^½}``, and the state
sign change ``x -> -x`` gives ``{A, -H R^½, C, R^½}``.] The outputs to be kept small are
``z = [u_s; y_s; e]`` with the model-matching error ``e = ρ (S y_s - T_ref β) =
ρ S y_s - ρ² T_ref r``::

    states  [x_s (n); x_r (n_r)]
    inputs  [r (p_r); φ (p); u_s (m)]              w = [r; φ], control u_s
    outputs [u_s (m); y_s (p); e (p_r); β (p_r); y_s (p)]   z = [u_s; y_s; e], meas. [β; y_s]

        | A     0        |  0         B_φ      B     |
        | 0     A_r      |  B_r       0        0     |
        |----------------+-------------------------- |
        | 0     0        |  0         0        I_m   |
    P = | C     0        |  0         R^½      D     |
        | ρSC   -ρ²C_r   |  -ρ²D_r    ρSR^½    ρSD   |
        |----------------+---------------------------|
        | 0     0        |  ρI        0        0     |
        | C     0        |  0         R^½      D     |

Closing ``u_s = K [β; y_s]`` gives (S&P eq. 9.86)::

    [u_s]   [ ρ (I - K2 Ps)⁻¹ K1                 K2 (I - Ps K2)⁻¹ M̃⁻¹ ] [r]
    [y_s] = [ ρ (I - Ps K2)⁻¹ Ps K1              (I - Ps K2)⁻¹ M̃⁻¹    ] [φ]
    [ e ]   [ ρ² (S (I - Ps K2)⁻¹ Ps K1 - T_ref)  ρ S (I - Ps K2)⁻¹ M̃⁻¹  ]

and K minimises ``γ >= ‖F_l(P, K)‖∞``. Consequences used by the tests:

* ``‖T_ry - T_ref‖∞ <= γ/ρ²`` for ``T_ry = S (I - Ps K2)⁻¹ Ps K1`` (before the dc
  scaling) — a real constraint only when ``γ/ρ² < 1`` (``K1 = 0`` gives ‖T_ref‖∞ = 1).
* The φ column without e is the 1-DOF problem:
  ``‖[K2; I](I - Ps K2)⁻¹ M̃⁻¹‖∞ = ‖[I; K2](I - Ps K2)⁻¹ [I Ps]‖∞ = 1/b(Ps, K2)``
  (``[M̃ Ñ]`` is co-inner), so ``b(Ps, K2) >= 1/‖F_l(P, K)‖∞ >= 1/γ`` and
  ``γ_min(2-DOF) >= γ_min(1-DOF)``. For ρ = 0, r reaches nothing, e = 0, and the problem
  *is* the 1-DOF one.
* The r column contains ``ρ y_s`` — for the ball screw also the shaped *velocity*
  ``q₂ y' = (q₂/q₁) s · (q₁ y)``. Matching a critically damped T_ref costs about
  ``(q₂/q₁) ωn/2 = 0.0125 ωn/2`` per unit β in that channel alone, against a budget of
  ``γ/ρ`` ≈ 1.5–2.1: for Case 2 a T_ref much faster than ωn ≈ 300 rad/s cannot be
  matched, whatever ρ (measured: ωn = 2000 rad/s, near the 2.2e3 rad/s crossover, leaves
  a model-matching error of 0.7 below crossover for ρ = 1 ... 3).

The same plant is in RobustAndOptimalControl.jl (``glover_mcfarlane_2dof``, read for
comparison; this is an independent implementation). Its ``ρ > 1`` requirement is not
made here: any ``ρ >= 0`` is a valid problem.

Solution: a disturbance-feedforward problem (one non-trivial Riccati equation)
-----------------------------------------------------------------------------
For ρ > 0, ``D21 = [[ρI, 0], [0, R^½]]`` is square and invertible and
``A - B1 D21⁻¹ C2 = diag(A - B_φ R^-½ C, A_r) = diag(A + HC, A_r)`` is stable: w can be
reconstructed from the measurements (``ŵ = D21⁻¹ (y - C2 x̂ - D22 u)``), the
"disturbance feedforward" case. In the general two-Riccati solution (Glover & Doyle
1988; Zhou, Doyle & Glover, *Robust and Optimal Control*, §17) with
``D•1 = [D11; D21]``, ``R̃ = D•1 D•1ᵀ - diag(γ² I, 0)``, the Y∞ equation
``AY + YAᵀ + B1B1ᵀ - (YCᵀ + B1D•1ᵀ) R̃⁻¹ (CY + D•1B1ᵀ) = 0`` is solved by **Y∞ = 0**:
``R̃ [0; D21⁻ᵀ] = D•1`` gives ``D•1ᵀ R̃⁻¹ D•1 = I``, so the constant term vanishes, and
the closed-loop matrix is ``(A - B1 D21⁻¹ C2)ᵀ``, stable. (SB10AD reports an rcond of 0
for its Y equation here.) The existence conditions reduce to

  (i)  ``γ > σ̄((I - D12 D12⁺) D11)`` (the D21 half is void, D21 being invertible);
  (ii) the Hamiltonian of ``AᵀX + XA + C1ᵀC1 - (XB + C1ᵀD1•) R⁻¹ (BᵀX + D1•ᵀC1) = 0``
       (``B = [B1 B2]``, ``D1• = [D11 D12]``, ``R = D1•ᵀD1• - diag(γ² I, 0)``) has no
       jω-axis eigenvalue, and its stabilising solution is ``X∞ >= 0``;
  (iii) ``ρ(X∞ Y∞) < γ²`` — trivially true.

``γ_min`` is found by bisection on (i)–(ii) between ``max(γ_min(1-DOF), bound (i))`` and
the norm achieved by ``[0, C∞(1-DOF)]``, to a relative width of 1e-10. (ii) is decided
from the Hamiltonian's eigenvalues (``|Re λ| <= 1e-8 |λ|`` counts as on the axis), then X∞
from scipy's CARE, checked for stabilisation, ``X∞ >= 0`` and residual. The states are
first scaled by a diagonal power-of-2 balancing of A.

The central controller: with ``F = -R⁻¹ (BᵀX∞ + D1•ᵀC1) = [F1; F2]`` and
``v = [w; u]``, ``d/dt(xᵀX∞x) + |z|² - γ²|w|² = (v - Fx)ᵀ R (v - Fx)``; factoring R
(``R22 = D12ᵀD12 > 0``, ``∇ = R11 - R12 R22⁻¹ R21 < 0`` by (i)) shows that
``u = (F2 + R22⁻¹R21F1) x - R22⁻¹R21 w`` (the central full-information controller)
gives ``‖z‖² <= γ²‖w‖² - ‖(-∇)^½ (w - F1x)‖²``. Output feedback runs it on
``x̂' = A x̂ + B1 ŵ + B2 u``, ``ŵ = D21⁻¹ (y - C2 x̂ - D22 u)``; the estimation error obeys
``ε' = (A - B1 D21⁻¹ C2) ε`` and is zero, so x̂ = x and ŵ = w exactly. K has order
n + n_r and its state is the estimate of ``[x_s; x_r]``. Every synthesis is verified:
``F_l(P, K)`` stable with ``‖F_l(P, K)‖∞ <= γ (1 + 1e-6)``, else DesignError. For ρ = 0
(``β = 0``: D21 loses rank) the synthesis drops r, e, β and x_r, which reach nothing,
and solves the remaining (1-DOF, again feedforward) problem; K1 = 0. Its central
controller equals the 1-DOF C∞ of Eq. 6 (1e-12 relative in frequency response).

Steady-state matching (S&P's W_i, optional ``match_dc``)
--------------------------------------------------------
``W_i = [T_ry(0)]⁻¹ T_ref(0)`` (p_r × p_r), applied to the reference before K1: the
implemented prefilter is ``K1 W_i``, and the tracked outputs settle exactly on
``T_ref(0) r``. T_ry(0) is taken from the stable closed loop, so the integrators of Ps
are no problem. With ρ = 0 there is no prefilter (K1 = 0) and ``W_i = I``. W_i far from
I says that the H∞ design itself did not reach the step (for Case 2 with ρ = 1 it
only gets to 0.26 of the step at ωn = 300 rad/s: ``γ/ρ² = 2.1``, no matching
enforced).

How python-control's ``hinfsyn`` (SLICOT SB10AD) was checked, and why it is not used
--------------------------------------------------------------------------------------
(python-control 0.10.2, slycot 0.7.1; read ``inspect.getsource(ct.hinfsyn)`` and the
``slycot.sb10ad`` docstring, then ran it on this plant.)

* ``ct.hinfsyn(P, nmeas, ncon)`` calls ``sb10ad(..., gamma=1e100)`` with the default
  ``job = 3`` (bisection then scan) and returns the controller *at its estimate of the
  optimal γ*: it cannot be asked for γ = gamma_factor · γ_min. ``slycot.sb10ad`` with
  ``job = 4`` can.
* Partition: the *last* ``ncon`` inputs of P are controls, the *last* ``nmeas`` outputs
  measurements; SB10AD needs ``m1 >= p2`` and ``p1 >= m2`` (here ``p_r + p >= p_r + p``,
  ``m + p + p_r >= m``) and assumes (A1) stabilisable/detectable — true, x_r being
  stable —, (A2) D12 full column rank — true, ``I_m`` — and D21 full row rank — false
  for ρ = 0 (info = 4), (A3)/(A4) no jω-axis zeros — true since ``D12 ⊃ I_m``, and the
  poles of M̃ and of T_ref are stable.
* Sign: the returned K is for ``u = K y`` (positive feedback). Checked by closing
  ``StateSpace.lft`` (which solves ``[I -D22; -DK I][y; u]``, i.e. ``u = K y``) with K:
  the result equals SB10AD's own closed loop ``(Ac, Bc, Cc, Dc)`` exactly and is
  stable; with -K the loop is unstable.
* γ: it returns its γ estimate first (for job = 4 the γ passed in). At ρ ≤ 2 its
  estimate agrees with the bisection here (ρ = 1, ωn = 2000: 1.9318080 both; ρ = 2,
  ωn = 300: 2.826619 vs 2.826600) and at the same γ its job = 4 controller equals ours
  (1e-7 ... 1e-11 relative in frequency response). But for ρ >= 3 with ωn = 300 its
  estimate is *below* the optimum (ρ = 3: 3.927 vs 4.586; ρ = 10: 10.43 vs 18.72), and
  its job = 1 and job = 3 estimates differ (ρ = 5: 7.13 / 5.63): at 1.1× its estimate
  the job = 4 controller either fails (info = 12) or gives ``‖F_l(P, K)‖∞ = 1.06 γ`` —
  not a γ-suboptimal controller. The cause is the one scipy's CARE showed too: between
  γ = 4.578 and 4.586 (ρ = 3) the X Hamiltonian has eigenvalues ±190j, ±200j whose
  real parts are 1e-13 of their size, which a tolerance relative to ‖H‖ ≈ 3e8 does not
  see; the "solution" is then not stabilising in truth and its controller breaks the
  bound. Hence the explicit eigenvalue test and the controller of our own above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import control as ct
import numpy as np
import scipy.linalg as sla

from .errors import DesignError
from .params import is_real_number
from .synthesis import ncf_synthesis

__all__ = [
    "TwoDofSynthesis",
    "reference_model",
    "two_dof_generalised_plant",
    "two_dof_synthesis",
]

#: Relative width at which the γ bisection stops.
_GAMMA_RTOL = 1e-10
#: A Hamiltonian eigenvalue with |Re λ| <= this · |λ| is taken to be on the jω axis.
_AXIS_RTOL = 1e-8
#: X∞ >= 0 test: smallest eigenvalue >= -this · largest.
_PSD_RTOL = 1e-9
#: Largest accepted relative CARE residual. Near γ_opt, X∞ is ill-conditioned and scipy's
#: residual reaches 5e-8 on Case 2 (a 1e-8 limit made the bisection stop 2e-5 high).
_RESIDUAL_RTOL = 1e-6
#: Relative slack when checking the achieved closed-loop norm against γ.
_NORM_RTOL = 1e-6


def _abcd(system):
    return tuple(np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))


def _positive_number(value, parameter: str) -> float:
    if not is_real_number(value) or not math.isfinite(value) or value <= 0.0:
        raise DesignError(parameter, f"must be a finite number > 0, got {value!r}")
    return float(value)


def reference_model(
    natural_frequency_rad_s: Optional[float] = None,
    damping: float = 1.0,
    time_constant_s: Optional[float] = None,
) -> ct.StateSpace:
    """Reference model T_ref: ``ωn²/(s² + 2ζωn s + ωn²)`` or ``1/(τ s + 1)``.

    Give exactly one of ``natural_frequency_rad_s`` and ``time_constant_s``.

    Parameters
    ----------
    natural_frequency_rad_s : float, optional
        ωn > 0 of the second-order model.
    damping : float
        ζ > 0 of the second-order model (1: critically damped, no overshoot). Only
        allowed to differ from 1 with ``natural_frequency_rad_s``.
    time_constant_s : float, optional
        τ > 0 of the first-order model.

    Returns
    -------
    StateSpace
        SISO, unit dc gain. Second order in the scaled form ``x = [y_r, y_r'/ωn]``
        (``A = [[0, ωn], [-ωn, -2ζωn]]``, ``B = [0; ωn]``, ``C = [1, 0]``), which keeps
        the entries of the order of ωn.

    Raises
    ------
    DesignError
        ``two_dof.natural_frequency_rad_s``, ``two_dof.damping`` or
        ``two_dof.time_constant_s``: not a finite number > 0, neither or both of the two
        models asked for.
    """
    if natural_frequency_rad_s is None and time_constant_s is None:
        raise DesignError(
            "two_dof.natural_frequency_rad_s",
            "give natural_frequency_rad_s (second-order model) or time_constant_s (first-order model)",
        )
    if natural_frequency_rad_s is not None and time_constant_s is not None:
        raise DesignError(
            "two_dof.time_constant_s", "give either natural_frequency_rad_s or time_constant_s, not both"
        )
    zeta = _positive_number(damping, "two_dof.damping")
    if time_constant_s is not None:
        tau = _positive_number(time_constant_s, "two_dof.time_constant_s")
        if zeta != 1.0:
            raise DesignError(
                "two_dof.damping",
                f"applies to the second-order model only (got {damping!r} with time_constant_s)",
            )
        return ct.ss([[-1.0 / tau]], [[1.0 / tau]], [[1.0]], [[0.0]], name="T_ref")
    wn = _positive_number(natural_frequency_rad_s, "two_dof.natural_frequency_rad_s")
    return ct.ss([[0.0, wn], [-wn, -2.0 * zeta * wn]], [[0.0], [wn]], [[1.0, 0.0]], [[0.0]], name="T_ref")


def _check_rho(rho) -> float:
    if not is_real_number(rho) or not math.isfinite(rho) or rho < 0.0:
        raise DesignError("two_dof.rho", f"must be a finite number >= 0, got {rho!r}")
    return float(rho)


def _check_shaped_plant(system) -> ct.StateSpace:
    if not isinstance(system, ct.StateSpace):
        raise DesignError(
            "two_dof.shaped_plant", f"must be a control.StateSpace, got {type(system).__name__}"
        )
    if system.dt not in (0, None):
        raise DesignError("two_dof.shaped_plant", f"must be continuous-time, got dt={system.dt}")
    if system.nstates == 0:
        raise DesignError("two_dof.shaped_plant", "has no states")
    return system


def _check_tracked(tracked_outputs, p: int) -> Tuple[int, ...]:
    if tracked_outputs is None:
        return tuple(range(p))
    try:
        values = list(tracked_outputs)
    except TypeError:
        raise DesignError(
            "two_dof.tracked_outputs", f"must be a sequence of output indices, got {tracked_outputs!r}"
        ) from None
    if not values:
        raise DesignError("two_dof.tracked_outputs", "is empty: track at least one output")
    indices = []
    for value in values:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise DesignError(
                "two_dof.tracked_outputs", f"entries must be integer output indices, got {value!r}"
            )
        if not 0 <= int(value) < p:
            raise DesignError(
                "two_dof.tracked_outputs",
                f"index {int(value)} is out of range for a shaped plant with {p} outputs (0 ... {p - 1})",
            )
        indices.append(int(value))
    if len(set(indices)) != len(indices):
        raise DesignError("two_dof.tracked_outputs", f"has repeated indices {indices}")
    return tuple(indices)


def _check_reference(reference, p_r: int) -> ct.StateSpace:
    parameter = "two_dof.reference_model"
    if isinstance(reference, ct.TransferFunction):
        if reference.dt not in (0, None):
            raise DesignError(parameter, f"must be continuous-time, got dt={reference.dt}")
        for i in range(reference.noutputs):
            for j in range(reference.ninputs):
                num = np.trim_zeros(np.atleast_1d(reference.num[i][j]), "f")
                den = np.trim_zeros(np.atleast_1d(reference.den[i][j]), "f")
                if num.size > den.size:
                    raise DesignError(
                        parameter,
                        f"entry ({i}, {j}) is improper (numerator "
                        f"degree {num.size - 1} > denominator degree "
                        f"{den.size - 1}): T_ref must be proper",
                    )
        reference = ct.ss(reference)
    if not isinstance(reference, ct.StateSpace):
        raise DesignError(
            parameter, f"must be a control.StateSpace or TransferFunction, got {type(reference).__name__}"
        )
    if reference.dt not in (0, None):
        raise DesignError(parameter, f"must be continuous-time, got dt={reference.dt}")
    if (reference.noutputs, reference.ninputs) != (p_r, p_r):
        raise DesignError(
            parameter,
            f"must be {p_r}x{p_r} (references -> tracked outputs), "
            f"got {reference.noutputs}x{reference.ninputs}",
        )
    a = np.asarray(reference.A, dtype=float)
    if a.size and not np.all(np.isfinite(a)):
        raise DesignError(parameter, "has non-finite entries")
    poles = np.linalg.eigvals(a) if a.size else np.array([])
    if poles.size and np.max(poles.real) >= 0.0:
        worst = poles[np.argmax(poles.real)]
        raise DesignError(
            parameter,
            f"is not stable (pole s = {complex(worst):.6g}): T_ref must be stable",
            {"max_real_pole": float(np.max(poles.real))},
        )
    return reference


def _coprime_input(shaped: ct.StateSpace) -> Tuple[np.ndarray, np.ndarray]:
    """``B_φ = (B Dᵀ + Z Cᵀ) R^-½`` and ``R^½`` of ``M̃⁻¹ = {A, B_φ, C, R^½}``."""
    _, b, c, d = _abcd(shaped)
    z = ncf_synthesis(
        shaped, 1.1, input_parameter="two_dof.shaped_plant", output_parameter="two_dof.shaped_plant"
    ).z
    eigenvalues, vectors = np.linalg.eigh(np.eye(d.shape[0]) + d @ d.T)
    r_half = (vectors * np.sqrt(eigenvalues)) @ vectors.T
    r_half_inv = (vectors / np.sqrt(eigenvalues)) @ vectors.T
    return (b @ d.T + z @ c.T) @ r_half_inv, r_half


def _build_plant(
    shaped: ct.StateSpace, reference: ct.StateSpace, rho: float, tracked: Tuple[int, ...]
) -> ct.StateSpace:
    a, b, c, d = _abcd(shaped)
    ar, br, cr, dr = _abcd(reference)
    n, nr = a.shape[0], ar.shape[0]
    p, m = d.shape
    pr = len(tracked)
    sel = np.eye(p)[list(tracked)]
    b_phi, r_half = _coprime_input(shaped)
    z_np, z_rp, z_pm = np.zeros((n, pr)), np.zeros((nr, p)), np.zeros((nr, m))
    big_a = np.block([[a, np.zeros((n, nr))], [np.zeros((nr, n)), ar]])
    big_b = np.block([[z_np, b_phi, b], [br, z_rp, z_pm]])
    big_c = np.block(
        [
            [np.zeros((m, n + nr))],
            [c, np.zeros((p, nr))],
            [rho * sel @ c, -(rho**2) * cr],
            [np.zeros((pr, n + nr))],
            [c, np.zeros((p, nr))],
        ]
    )
    big_d = np.block(
        [
            [np.zeros((m, pr)), np.zeros((m, p)), np.eye(m)],
            [np.zeros((p, pr)), r_half, d],
            [-(rho**2) * dr, rho * sel @ r_half, rho * sel @ d],
            [rho * np.eye(pr), np.zeros((pr, p)), np.zeros((pr, m))],
            [np.zeros((p, pr)), r_half, d],
        ]
    )
    inputs = (
        [f"r[{i}]" for i in range(pr)] + [f"phi[{i}]" for i in range(p)] + [f"u_s[{i}]" for i in range(m)]
    )
    outputs = (
        [f"z_u[{i}]" for i in range(m)]
        + [f"z_y[{i}]" for i in range(p)]
        + [f"e[{i}]" for i in range(pr)]
        + [f"beta[{i}]" for i in range(pr)]
        + [f"y_s[{i}]" for i in range(p)]
    )
    states = [f"x_s[{i}]" for i in range(n)] + [f"x_r[{i}]" for i in range(nr)]
    return ct.ss(big_a, big_b, big_c, big_d, inputs=inputs, outputs=outputs, states=states, name="P_2dof")


def two_dof_generalised_plant(
    shaped_plant: ct.StateSpace,
    reference_model: ct.StateSpace,
    rho: float,
    tracked_outputs: Optional[Sequence[int]] = None,
) -> ct.StateSpace:
    """The generalised plant P of the 2-DOF problem (module docstring; S&P eq. 9.87).

    Parameters
    ----------
    shaped_plant : StateSpace
        Ps (order n, p outputs, m inputs), continuous, stabilisable and detectable.
    reference_model : StateSpace or TransferFunction
        T_ref, stable and proper, p_r × p_r.
    rho : float
        ρ >= 0.
    tracked_outputs : sequence of int, optional
        Indices of the outputs of Ps that follow the reference (default: all).

    Returns
    -------
    StateSpace
        States ``[x_s (n); x_r (n_r)]``; inputs ``[r (p_r); φ (p); u_s (m)]``; outputs
        ``[u_s (m); y_s (p); e (p_r); β = ρ r (p_r); y_s (p)]``. The control input is the
        last m inputs, the measurements the last ``p_r + p`` outputs
        (``ncon = m``, ``nmeas = p_r + p`` for SB10AD). For ρ = 0 the β rows of D21
        are zero (D21 singular): neither SB10AD nor the feedforward solution takes this
        P as it stands; :func:`two_dof_synthesis` solves the reduced problem.

    Raises
    ------
    DesignError
        ``two_dof.rho``, ``two_dof.tracked_outputs``, ``two_dof.reference_model`` (not
        p_r × p_r, unstable, improper, discrete), ``two_dof.shaped_plant``.
    """
    rho = _check_rho(rho)
    shaped = _check_shaped_plant(shaped_plant)
    tracked = _check_tracked(tracked_outputs, shaped.noutputs)
    reference = _check_reference(reference_model, len(tracked))
    return _build_plant(shaped, reference, rho, tracked)


@dataclass(frozen=True)
class TwoDofSynthesis:
    """Result of :func:`two_dof_synthesis`.

    Attributes
    ----------
    shaped_plant : StateSpace
        Ps.
    reference_model : StateSpace
        T_ref (p_r × p_r).
    rho : float
    gamma : float
        The design level ``γ = gamma_factor · γ_min``; the controller guarantees
        ``‖F_l(P, K)‖∞ <= γ`` (checked after the synthesis; the actual norm is
        :meth:`closed_loop_norm`), as γ of the 1-DOF code.
    gamma_min : float
        Optimal γ of the 2-DOF problem, by bisection on the Riccati existence
        conditions (module docstring) to 1e-10 relative. ``γ_min >= γ_min(1-DOF)``,
        equal for ρ = 0.
    controller : StateSpace
        ``K = [K1 K2]`` as synthesised (no dc scaling): inputs ``[β = ρ r (p_r); y_s (p)]``,
        output u_s (m), positive feedback on y_s. Order n + n_r.
    prefilter : StateSpace
        ``K1 · W_i``, input the reference r (p_r), output u_s (m). Without ρ: the
        reference in operation takes the place of β = ρ r of the H∞ problem (S&P
        Fig. 9.22), so that ``S (I - Ps K2)⁻¹ Ps K1 ≈ T_ref`` is the tracking loop.
    feedback : StateSpace
        K2, input y_s (p), output u_s (m); ``u_s = K2 y_s`` (positive feedback).
    dc_scaling : ndarray, shape (p_r, p_r)
        ``W_i``; identity when ``match_dc`` is False or ρ = 0.
    tracked_outputs : tuple of int
        Indices of the outputs of Ps that follow the reference (an addition to the
        fields above; ``None`` means all).

    Notes
    -----
    ``prefilter`` and ``feedback`` are the columns of one controller and each carries its
    full state: implement them together, as :meth:`scaled_controller` (inputs
    ``[r; y_s]``, one state vector), never as two separate systems (a separately run
    prefilter would duplicate K's states and be unstable whenever K is).
    """

    shaped_plant: ct.StateSpace
    reference_model: ct.StateSpace
    rho: float
    gamma: float
    gamma_min: float
    controller: ct.StateSpace
    prefilter: ct.StateSpace
    feedback: ct.StateSpace
    dc_scaling: np.ndarray
    tracked_outputs: Optional[Tuple[int, ...]] = None

    @property
    def _tracked(self) -> Tuple[int, ...]:
        return _check_tracked(self.tracked_outputs, self.shaped_plant.noutputs)

    def generalised_plant(self) -> ct.StateSpace:
        """P of :func:`two_dof_generalised_plant` for this design."""
        return _build_plant(self.shaped_plant, self.reference_model, self.rho, self._tracked)

    def closed_loop(self) -> ct.StateSpace:
        """``F_l(P, K)``: ``[r; φ] -> [u_s; y_s; e]`` with the synthesised (unscaled) K."""
        return _lower_lft(
            self.generalised_plant(),
            self.controller,
            nmeas=len(self._tracked) + self.shaped_plant.noutputs,
            ncon=self.shaped_plant.ninputs,
        )

    def closed_loop_norm(self) -> float:
        """``‖F_l(P, K)‖∞`` (SLICOT AB13DD); <= γ."""
        from .analysis import hinf_norm

        return hinf_norm(self.closed_loop())

    def scaled_controller(self) -> ct.StateSpace:
        """The implementation ``u_s = K1 W_i r + K2 y_s`` (S&P Fig. 9.22): inputs ``[r; y_s]``."""
        ak, bk, ck, dk = _abcd(self.controller)
        pr = len(self._tracked)
        scale = np.asarray(self.dc_scaling, dtype=float)
        b = np.hstack([bk[:, :pr] @ scale, bk[:, pr:]])
        d = np.hstack([dk[:, :pr] @ scale, dk[:, pr:]])
        return ct.ss(ak, b, ck, d, name="K_2dof")

    def reference_response(self) -> ct.StateSpace:
        """Closed loop of Ps with :meth:`scaled_controller`: ``r -> [y_s (p); u_s (m)]``."""
        return _tracking_loop(self.shaped_plant, self.scaled_controller(), len(self._tracked))

    def model_matching_error(self) -> ct.StateSpace:
        """``r -> S y_s - T_ref r`` (p_r × p_r) with the prefilter as implemented."""
        response = self.reference_response()[list(self._tracked), :]
        return _difference(response, self.reference_model)


def _lower_lft(plant: ct.StateSpace, controller: ct.StateSpace, nmeas: int, ncon: int) -> ct.StateSpace:
    """``F_l(P, K)`` for ``u = K y`` (positive feedback; the last inputs/outputs of P)."""
    a, b, c, d = _abcd(plant)
    ak, bk, ck, dk = _abcd(controller)
    n, nk = a.shape[0], ak.shape[0]
    nw, nz = b.shape[1] - ncon, c.shape[0] - nmeas
    b1, b2 = b[:, :nw], b[:, nw:]
    c1, c2 = c[:nz], c[nz:]
    d11, d12, d21, d22 = d[:nz, :nw], d[:nz, nw:], d[nz:, :nw], d[nz:, nw:]
    # y = C2 x + D21 w + D22 u, u = Ck xk + Dk y  =>  (I - Dk D22) u = Dk C2 x + Ck xk + Dk D21 w
    e_inv = np.linalg.inv(np.eye(ncon) - dk @ d22)
    u_x = e_inv @ np.hstack([dk @ c2, ck])
    u_w = e_inv @ dk @ d21
    y_x = np.hstack([c2, np.zeros((nmeas, nk))]) + d22 @ u_x
    y_w = d21 + d22 @ u_w
    big_a = (
        np.block([[a, np.zeros((n, nk))], [np.zeros((nk, n)), ak]])
        + np.vstack([b2, np.zeros((nk, ncon))]) @ u_x
        + np.vstack([np.zeros((n, nmeas)), bk]) @ y_x
    )
    big_b = (
        np.vstack([b1, np.zeros((nk, nw))])
        + np.vstack([b2, np.zeros((nk, ncon))]) @ u_w
        + np.vstack([np.zeros((n, nmeas)), bk]) @ y_w
    )
    big_c = np.hstack([c1, np.zeros((nz, nk))]) + d12 @ u_x
    big_d = d11 + d12 @ u_w
    return ct.ss(big_a, big_b, big_c, big_d)


def _tracking_loop(shaped: ct.StateSpace, scaled: ct.StateSpace, pr: int) -> ct.StateSpace:
    """``r -> [y_s; u_s]`` for ``u_s = K [r; y_s]`` (positive feedback on y_s)."""
    a, b, c, d = _abcd(shaped)
    n = a.shape[0]
    p, m = d.shape
    # Generalised plant with inputs [r; u_s], outputs [y_s; u_s; r; y_s].
    plant = ct.ss(
        a,
        np.hstack([np.zeros((n, pr)), b]),
        np.vstack([c, np.zeros((m, n)), np.zeros((pr, n)), c]),
        np.block(
            [
                [np.zeros((p, pr)), d],
                [np.zeros((m, pr)), np.eye(m)],
                [np.eye(pr), np.zeros((pr, m))],
                [np.zeros((p, pr)), d],
            ]
        ),
    )
    return _lower_lft(plant, scaled, nmeas=pr + p, ncon=m)


def _difference(first: ct.StateSpace, second: ct.StateSpace) -> ct.StateSpace:
    a1, b1, c1, d1 = _abcd(first)
    a2, b2, c2, d2 = _abcd(second)
    a = np.block([[a1, np.zeros((a1.shape[0], a2.shape[0]))], [np.zeros((a2.shape[0], a1.shape[0])), a2]])
    return ct.ss(a, np.vstack([b1, b2]), np.hstack([c1, -c2]), d1 - d2)


def _dc_gain(system: ct.StateSpace) -> np.ndarray:
    """``D - C A⁻¹ B`` of a stable system."""
    a, b, c, d = _abcd(system)
    return d - c @ np.linalg.solve(a, b) if a.size else d


@dataclass(frozen=True)
class _Problem:
    """Partitioned generalised plant, states scaled by ``scale`` (x = diag(scale) x_b)."""

    a: np.ndarray
    b1: np.ndarray
    b2: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    d11: np.ndarray
    d12: np.ndarray
    d21: np.ndarray
    d22: np.ndarray
    scale: np.ndarray

    @classmethod
    def from_plant(cls, plant: ct.StateSpace, nmeas: int, ncon: int) -> "_Problem":
        a, b, c, d = _abcd(plant)
        # Diagonal similarity (powers of 2, exact) evens out the 1e6 entries of Ps.
        _, (scale, _) = sla.matrix_balance(a, permute=False, separate=True)
        a = a * (1.0 / scale)[:, None] * scale[None, :]
        b = b / scale[:, None]
        c = c * scale[None, :]
        nw, nz = b.shape[1] - ncon, c.shape[0] - nmeas
        return cls(
            a, b[:, :nw], b[:, nw:], c[:nz], c[nz:], d[:nz, :nw], d[:nz, nw:], d[nz:, :nw], d[nz:, nw:], scale
        )

    @property
    def d11_bound(self) -> float:
        """``σ̄((I - D12 D12⁺) D11)``: condition (i) asks γ above it (D21 is invertible)."""
        complement = sla.null_space(self.d12.T)
        return float(np.linalg.norm(complement.T @ self.d11, 2)) if complement.size else 0.0


def _x_riccati(problem: _Problem, gamma: float):
    """Stabilising ``X∞ >= 0`` and ``F = -R⁻¹(BᵀX∞ + D1•ᵀC1)`` at γ, or ``(None, why)``."""
    pb = problem
    if not gamma > pb.d11_bound * (1.0 + 1e-12):
        return None, f"gamma <= sigma_max of the uncontrollable part of D11 ({pb.d11_bound:.6g})"
    nw = pb.b1.shape[1]
    b = np.hstack([pb.b1, pb.b2])
    d1 = np.hstack([pb.d11, pb.d12])
    r = d1.T @ d1
    r[:nw, :nw] -= gamma**2 * np.eye(nw)
    s = pb.c1.T @ d1
    q = pb.c1.T @ pb.c1
    r_inv = np.linalg.inv(r)
    a_hat = pb.a - b @ r_inv @ s.T
    hamiltonian = np.block([[a_hat, -b @ r_inv @ b.T], [-(q - s @ r_inv @ s.T), -a_hat.T]])
    eigenvalues = np.linalg.eigvals(hamiltonian)
    # scipy's CARE does not notice Hamiltonian eigenvalues *on* the jω axis when the
    # matrix is large (‖H‖ ~ 3e8 here): it returned an X >= 0 whose controller broke
    # the bound. On the axis the real parts are ~1e-13 |λ|; just above γ_opt they grow
    # like √(γ - γ_opt), so 1e-8 |λ| costs a negligible 1e-16-ish relative error in γ.
    if np.any(np.abs(eigenvalues.real) <= _AXIS_RTOL * np.abs(eigenvalues)):
        return None, "the X Hamiltonian has eigenvalues on the imaginary axis"
    try:
        x = sla.solve_continuous_are(pb.a, b, q, r, s=s)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return None, f"no stabilising X (scipy: {exc})"
    x = 0.5 * (x + x.T)
    f = -r_inv @ (b.T @ x + s.T)
    if np.max(np.linalg.eigvals(pb.a + b @ f).real) >= 0.0:
        return None, "X is not stabilising"
    eig_x = np.linalg.eigvalsh(x)
    if eig_x[0] < -_PSD_RTOL * max(abs(eig_x[-1]), np.finfo(float).tiny):
        return None, f"X is not positive semi-definite (eigenvalue {eig_x[0]:.3g})"
    terms = [pb.a.T @ x, x @ pb.a, q, -(x @ b + s) @ r_inv @ (b.T @ x + s.T)]
    residual = np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms)
    if residual > _RESIDUAL_RTOL:
        return None, f"X is inaccurate (relative residual {residual:.2g})"
    return (x, f, r), "ok"


def _optimal_gamma(problem: _Problem, lower: float, upper: float) -> float:
    """Bisection on the existence conditions of :func:`_x_riccati` to ``_GAMMA_RTOL``."""
    for _ in range(60):
        if _x_riccati(problem, upper)[0] is not None:
            break
        upper *= 2.0
    else:  # pragma: no cover - an achieved norm is always feasible
        raise DesignError("gamma_factor", "no feasible gamma found for the 2-DOF problem")
    lower = min(lower, upper)
    while upper - lower > _GAMMA_RTOL * upper:
        middle = 0.5 * (lower + upper)
        if _x_riccati(problem, middle)[0] is not None:
            upper = middle
        else:
            lower = middle
    return upper


def _central_controller(problem: _Problem, gamma: float) -> ct.StateSpace:
    """Central controller of the disturbance-feedforward problem (module docstring)."""
    pb = problem
    solution, why = _x_riccati(pb, gamma)
    if solution is None:
        raise DesignError("gamma_factor", f"no controller at gamma = {gamma:.6g}: {why}")
    _, f, r = solution
    nw, ncon, nmeas = pb.b1.shape[1], pb.b2.shape[1], pb.c2.shape[0]
    f1, f2 = f[:nw], f[nw:]
    feedthrough = -np.linalg.solve(r[nw:, nw:], r[nw:, :nw])  # L = -R22⁻¹ R21
    gain = f2 - feedthrough @ f1  # G = F2 + R22⁻¹ R21 F1
    d21_inv = np.linalg.inv(pb.d21)
    # u = G x̂ + L ŵ,  ŵ = D21⁻¹ (y - C2 x̂ - D22 u)
    loop = np.eye(ncon) + feedthrough @ d21_inv @ pb.d22
    c_u = np.linalg.solve(loop, gain - feedthrough @ d21_inv @ pb.c2)
    d_u = np.linalg.solve(loop, feedthrough @ d21_inv)
    c_w = -d21_inv @ (pb.c2 + pb.d22 @ c_u)
    d_w = d21_inv @ (np.eye(nmeas) - pb.d22 @ d_u)
    a_k = pb.a + pb.b1 @ c_w + pb.b2 @ c_u
    b_k = pb.b1 @ d_w + pb.b2 @ d_u
    # Back to the unscaled coordinates: x̂ estimates the generalised plant's state.
    scale = pb.scale
    return ct.ss(
        a_k * scale[:, None] * (1.0 / scale)[None, :], b_k * scale[:, None], c_u * (1.0 / scale)[None, :], d_u
    )


def two_dof_synthesis(
    shaped_plant: ct.StateSpace,
    reference_model: ct.StateSpace,
    rho: float = 1.0,
    gamma_factor: float = 1.1,
    tracked_outputs: Optional[Sequence[int]] = None,
    match_dc: bool = True,
) -> TwoDofSynthesis:
    """2-DOF H∞ loop-shaping controller (S&P §9.4.3) at ``γ = gamma_factor · γ_min``.

    Parameters
    ----------
    shaped_plant : StateSpace
        Ps = Q^½ P W (e.g. ``NcfSynthesis.shaped_plant``).
    reference_model : StateSpace or TransferFunction
        T_ref, stable, proper, p_r × p_r (see :func:`reference_model`).
    rho : float
        ρ >= 0; 0 gives the 1-DOF controller (K1 = 0).
    gamma_factor : float
        γ/γ_min > 1 (at γ_min itself the central controller does not exist).
    tracked_outputs : sequence of int, optional
        Outputs of Ps that follow r (default: all); ``[0]`` for the ball-screw position.
    match_dc : bool
        Scale the reference by ``W_i = T_ry(0)⁻¹ T_ref(0)`` so that the tracked outputs
        settle on ``T_ref(0) r``. Has no effect for ρ = 0.

    Returns
    -------
    TwoDofSynthesis

    Raises
    ------
    DesignError
        Invalid input, naming it (``two_dof.rho``, ``gamma_factor``,
        ``two_dof.tracked_outputs``, ``two_dof.reference_model``, ``two_dof.match_dc``,
        ``two_dof.shaped_plant``); a controller that fails the closed-loop check
        (``gamma_factor``); a singular T_ry(0) for ``match_dc``
        (``two_dof.match_dc``).
    """
    from .analysis import hinf_norm

    rho = _check_rho(rho)
    if not is_real_number(gamma_factor) or not math.isfinite(gamma_factor) or gamma_factor <= 1.0:
        raise DesignError("gamma_factor", f"must be a finite number > 1, got {gamma_factor!r}")
    if not isinstance(match_dc, (bool, np.bool_)):
        raise DesignError("two_dof.match_dc", f"must be a bool, got {match_dc!r}")
    shaped = _check_shaped_plant(shaped_plant)
    tracked = _check_tracked(tracked_outputs, shaped.noutputs)
    reference = _check_reference(reference_model, len(tracked))
    full = _build_plant(shaped, reference, rho, tracked)
    p, m = shaped.noutputs, shaped.ninputs
    pr = len(tracked)
    n_x = shaped.nstates

    if rho > 0.0:
        plant, nmeas = full, pr + p
    else:
        # β = 0 makes D21 singular; r, e, β and x_r drop out (module docstring).
        keep_in = list(range(pr, pr + p + m))
        keep_out = list(range(m + p)) + list(range(m + p + 2 * pr, m + 2 * p + 2 * pr))
        a, b, c, d = _abcd(full)
        plant = ct.ss(a[:n_x, :n_x], b[:n_x][:, keep_in], c[keep_out][:, :n_x], d[keep_out][:, keep_in])
        nmeas = p
    problem = _Problem.from_plant(plant, nmeas, m)

    # Bracket: the 1-DOF optimum is a lower bound (the φ column alone is the 1-DOF
    # problem); the norm achieved by [K1 K2] = [0 C∞(1-DOF)] is an upper one.
    one_dof = ncf_synthesis(
        shaped, 1.1, input_parameter="two_dof.shaped_plant", output_parameter="two_dof.shaped_plant"
    )
    c_inf = one_dof.controller
    k_one = ct.ss(
        c_inf.A,
        np.hstack([np.zeros((c_inf.nstates, nmeas - p)), c_inf.B]),
        c_inf.C,
        np.hstack([np.zeros((m, nmeas - p)), c_inf.D]),
    )
    upper = 1.01 * hinf_norm(_lower_lft(plant, k_one, nmeas, m))
    lower = max(one_dof.gamma_min, problem.d11_bound)
    gamma_min = _optimal_gamma(problem, lower, upper)
    gamma = float(gamma_factor) * gamma_min
    k = _central_controller(problem, gamma)
    ak, bk, ck, dk = _abcd(k)
    if rho == 0.0:
        # K1 = 0 (zero columns for β); x_r is not estimated (it affects nothing).
        bk = np.hstack([np.zeros((ak.shape[0], pr)), bk])
        dk = np.hstack([np.zeros((m, pr)), dk])
    controller = ct.ss(
        ak,
        bk,
        ck,
        dk,
        inputs=[f"beta[{i}]" for i in range(pr)] + [f"y_s[{i}]" for i in range(p)],
        outputs=[f"u_s[{i}]" for i in range(m)],
        name="K",
    )
    achieved = hinf_norm(_lower_lft(full, controller, pr + p, m))
    if not achieved <= gamma * (1.0 + _NORM_RTOL):
        raise DesignError(
            "gamma_factor",
            f"the central controller at gamma = {gamma:.6g} gives a closed loop "
            f"with H-infinity norm {achieved:.6g} (inf = unstable)",
            {"gamma": gamma, "closed_loop_norm": _finite_or_none(achieved)},
        )

    dc_scaling = np.eye(pr)
    if match_dc and rho > 0.0:
        # The reference drives K1 directly (it plays the part of β, module docstring).
        t_ry0 = _dc_gain(_tracking_loop(shaped, controller, pr))[list(tracked), :]
        if np.linalg.cond(t_ry0) > 1e10:
            raise DesignError(
                "two_dof.match_dc",
                f"the closed loop from r to the tracked outputs has a singular "
                f"steady-state gain {np.array2string(t_ry0, precision=4)}: "
                "cannot match T_ref(0); set match_dc false",
            )
        dc_scaling = np.linalg.solve(t_ry0, _dc_gain(reference))
    prefilter = ct.ss(
        ak,
        bk[:, :pr] @ dc_scaling,
        ck,
        dk[:, :pr] @ dc_scaling,
        inputs=[f"r[{i}]" for i in range(pr)],
        outputs=[f"u_s[{i}]" for i in range(m)],
        name="K1",
    )
    feedback = ct.ss(
        ak,
        bk[:, pr:],
        ck,
        dk[:, pr:],
        inputs=[f"y_s[{i}]" for i in range(p)],
        outputs=[f"u_s[{i}]" for i in range(m)],
        name="K2",
    )
    return TwoDofSynthesis(
        shaped_plant=shaped,
        reference_model=reference,
        rho=rho,
        gamma=gamma,
        gamma_min=gamma_min,
        controller=controller,
        prefilter=prefilter,
        feedback=feedback,
        dc_scaling=dc_scaling,
        tracked_outputs=tracked,
    )


def _finite_or_none(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


# -- the design pipeline's side ------------------------------------------------------------


@dataclass(frozen=True)
class TwoDofSpec:
    """The ``two_dof`` block of the design parameters (``config/design_node.yaml``).

    Attributes
    ----------
    enabled : bool
        False: the paper's 1-DOF design, the rest of the block unused.
    rho : float
        ρ >= 0, weight of model matching against robust stability.
    natural_frequency_rad_s, damping : float
        Second-order reference model ``ωn²/(s² + 2ζωn s + ωn²)``.
    time_constant_s : float
        > 0: the first-order model ``1/(τ s + 1)`` instead (0: the second-order one).
    reduced_order : int
        Order of the truncated ``K = [K1 K2]``.
    """

    enabled: bool = False
    rho: float = 2.0
    natural_frequency_rad_s: float = 300.0
    damping: float = 1.0
    time_constant_s: float = 0.0
    reduced_order: int = 6

    @classmethod
    def from_params(cls, params) -> "TwoDofSpec":
        """The block from flat parameters, validated whether enabled or not.

        Raises
        ------
        DesignError
            Naming the parameter.
        """
        from .params import require_float, require_int

        enabled = params.get("two_dof.enabled", False)
        if not isinstance(enabled, bool):
            raise DesignError("two_dof.enabled", f"must be true or false, got {enabled!r}")
        return cls(
            enabled=enabled,
            rho=require_float(params, "two_dof.rho", lower=0.0, lower_inclusive=True),
            natural_frequency_rad_s=require_float(
                params, "two_dof.reference_model.natural_frequency_rad_s", lower=0.0
            ),
            damping=require_float(params, "two_dof.reference_model.damping", lower=0.0),
            time_constant_s=require_float(
                params, "two_dof.reference_model.time_constant_s", lower=0.0, lower_inclusive=True
            ),
            reduced_order=require_int(params, "two_dof.reduced_order", lower=1),
        )

    def to_params(self) -> dict:
        return {
            "two_dof.enabled": self.enabled,
            "two_dof.rho": self.rho,
            "two_dof.reference_model.natural_frequency_rad_s": self.natural_frequency_rad_s,
            "two_dof.reference_model.damping": self.damping,
            "two_dof.reference_model.time_constant_s": self.time_constant_s,
            "two_dof.reduced_order": self.reduced_order,
        }

    def model(self) -> ct.StateSpace:
        """T_ref of :func:`reference_model`."""
        if self.time_constant_s > 0.0:
            return reference_model(time_constant_s=self.time_constant_s)
        return reference_model(natural_frequency_rad_s=self.natural_frequency_rad_s, damping=self.damping)


def two_dof_final_controller(
    controller: ct.StateSpace,
    weight: ct.StateSpace,
    q_sqrt: np.ndarray,
    tracked_outputs: Sequence[int] = (0,),
) -> ct.StateSpace:
    """The controller the runtime runs: ``u = W K(M [e; e_vel; r; r_vel])``.

    ``K`` (inputs ``[r_s (p_r); y_s (p)]``, positive feedback on ``y_s``, the output of
    :meth:`TwoDofSynthesis.scaled_controller` or its truncation) sees the shaped reference
    ``r_s = S Q^½ [r; r_vel]`` and the shaped outputs ``y_s = Q^½ y`` with
    ``y = [r - e; r_vel - e_vel]``, so ``M = [[0, S Q^½], [-Q^½, Q^½]]``. The result has the
    input layout ``[position_error_m, velocity_error_m_s, reference_change_m,
    reference_velocity_m_s]`` (hls_controller.gains.INPUT_LAYOUTS) and, with the reference
    inputs at zero, is the feedback ``-W K2 Q^½`` of the error form.

    Parameters
    ----------
    controller : StateSpace
        K, m × (p_r + p), order n_k.
    weight : StateSpace
        W, m × m.
    q_sqrt : ndarray, shape (p, p)
        p = 2 (outputs ``[y, y']``).
    tracked_outputs : sequence of int

    Returns
    -------
    StateSpace
        4 inputs, m outputs, states ``[x_K; x_W]``.
    """
    q = np.asarray(q_sqrt, dtype=float)
    p = q.shape[0]
    if p != 2:
        raise DesignError(
            "plant.outputs", "a two-degree-of-freedom design needs the outputs [y, y'] (plant.outputs: both)"
        )
    selection = np.eye(p)[list(tracked_outputs)]
    m_in = np.block([[np.zeros((len(tracked_outputs), p)), selection @ q], [-q, q]])
    ak, bk, ck, dk = _abcd(controller)
    aw, bw, cw, dw = _abcd(weight)
    bk, dk = bk @ m_in, dk @ m_in
    nk, nw = ak.shape[0], aw.shape[0]
    a = np.block([[ak, np.zeros((nk, nw))], [bw @ ck, aw]])
    b = np.vstack([bk, bw @ dk])
    c = np.hstack([dw @ ck, cw])
    d = dw @ dk
    return ct.ss(a, b, c, d, name="C_2dof")


def model_matching_error(
    shaped_plant: ct.StateSpace,
    scaled_controller: ct.StateSpace,
    reference_model: ct.StateSpace,
    tracked_outputs: Sequence[int] = (0,),
) -> ct.StateSpace:
    """``r -> S y_s - T_ref r`` of the loop of ``shaped_plant`` with an implemented controller
    (inputs ``[r; y_s]``, e.g. the truncated :meth:`TwoDofSynthesis.scaled_controller`)."""
    tracked = list(tracked_outputs)
    response = _tracking_loop(shaped_plant, scaled_controller, len(tracked))[tracked, :]
    return _difference(response, reference_model)


@dataclass(frozen=True)
class TwoDofDesign:
    """What the design pipeline keeps of a 2-DOF design.

    Attributes
    ----------
    synthesis : TwoDofSynthesis
    reduced : StateSpace
        The truncated ``K`` (inputs ``[r_s; y_s]``) the final controller is made from.
    model_matching_error_full, model_matching_error : float
        ``‖S T_ry - T_ref‖∞`` of the full and of the truncated controller.
    """

    synthesis: TwoDofSynthesis
    reduced: ct.StateSpace
    model_matching_error_full: float
    model_matching_error: float


#: Design presets beyond the weight presets (``hls design --preset``, the graph's cases):
#: Case 2's W and Q^½ with the 2-DOF block's defaults, a critically damped reference model
#: at 300 rad/s (a 1 mm step in about 20 ms to 2 %, without overshoot, within 1.2 A).
DESIGN_PRESETS = {
    "case2_2dof": {"weight.preset": "case2", "two_dof.enabled": True},
    # The design of the graph's `robust` case: the 2-DOF Case 2, which the
    # controller runs with its hybrid integrator (hls_controller.hybrid_integrator).
    "robust": {"weight.preset": "case2", "two_dof.enabled": True},
}
