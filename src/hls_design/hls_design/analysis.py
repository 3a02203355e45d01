"""Loop analysis: interconnections, ncf stability margin (Eq. 7), crossover and margins.

Conventions
-----------
* ``sign = +1``: positive feedback ``u = K v`` (McFarlane–Glover's C∞ on the shaped plant).
* ``sign = -1``: negative feedback ``u = -C v`` (the final controller C on the plant).
* The loop is broken at the plant input: ``L = C P`` (m×m; SISO for the ball screw), so
  the characteristic equation is ``1 + L = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, List, Sequence, Tuple

import control as ct
import numpy as np

__all__ = [
    "loop_interconnection",
    "closed_loop_poles",
    "hinf_norm",
    "ncf_margin",
    "frequency_response",
    "margins_from_crossings",
    "siso_loop_sample_time",
    "LoopMargins",
    "loop_margins",
    "loop_gain_function",
    "frequency_grid",
    "disturbance_to_position_gain",
    "controller_gain",
    "ncf_margin_curve",
    "sensitivity_functions",
]


def _abcd(system):
    return tuple(np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))


def _timebase(plant: ct.StateSpace, controller: ct.StateSpace) -> float:
    """Common time base (0 = continuous); ``None`` (unspecified, static gains) matches any."""
    bases = {s.dt for s in (plant, controller) if s.dt is not None}
    if len(bases) > 1:
        raise ValueError(
            f"plant (dt={plant.dt}) and controller (dt={controller.dt}) have different time bases"
        )
    return bases.pop() if bases else 0


def _interconnection(plant: ct.StateSpace, controller: ct.StateSpace, sign: int):
    """Closed loop with disturbances at the plant output and input, as matrices.

    ``v = P (u + w2) + w1`` (measured), ``u = sign · K v``. For ``sign = +1`` the
    transfer ``[w1; w2] -> [v; u]`` is the four-block ``[I; K](I - P K)⁻¹ [I P]`` of Eq. 7.
    Direct feedthrough in both P and K is handled (algebraic loop solved exactly).

    Parameters
    ----------
    plant : StateSpace
        P, p outputs, m inputs.
    controller : StateSpace
        K, m outputs, p inputs; same time base as P.
    sign : {+1, -1}

    Returns
    -------
    (a, b, c, d, dt) : ndarray, shapes (n, n), (n, p+m), (p+m, n), (p+m, p+m); float
        States ``[x_P; x_K]`` (n = n_P + n_K), inputs ``[w1 (p), w2 (m)]``, outputs
        ``[v (p), u (m)]``; the common time base (0 continuous).

    Raises
    ------
    ValueError
        Mismatched sizes, time bases, or an ill-posed loop (``I - sign·D_K D_P`` singular).
    """
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign}")
    ap, bp, cp, dp = _abcd(plant)
    ac, bc, cc, dc = _abcd(controller)
    p, m = dp.shape
    if dc.shape != (m, p):
        raise ValueError(f"controller must be {m}x{p} for a {p}x{m} plant, got {dc.shape}")
    dt = _timebase(plant, controller)
    n_p, n_c = ap.shape[0], ac.shape[0]
    n = n_p + n_c
    e_matrix = np.eye(m) - sign * dc @ dp
    # cond of a 1x1 matrix is 1 unless it is 0 (or not finite): no SVD needed for it.
    ill_posed = (
        not (np.isfinite(e_matrix[0, 0]) and e_matrix[0, 0] != 0.0)
        if m == 1
        else np.linalg.cond(e_matrix) > 1e12
    )
    if ill_posed:
        raise ValueError("the feedback loop is ill-posed (I - sign·D_K D_P is singular)")
    e_inv = np.linalg.inv(e_matrix)

    def stacked(rows: int, cols: int, *blocks) -> np.ndarray:
        # np.block/hstack/vstack of (row, col, matrix) pieces into zeros: the same arrays,
        # assembled by slicing (the stacking functions cost more than the arithmetic here).
        out = np.zeros((rows, cols))
        for row, col, block in blocks:
            out[row : row + block.shape[0], col : col + block.shape[1]] = block
        return out

    u_x = e_inv @ stacked(m, n, (0, 0, sign * dc @ cp), (0, n_p, cc))
    u_w = e_inv @ stacked(m, p + m, (0, 0, sign * dc), (0, p, sign * dc @ dp))
    v_x = stacked(p, n, (0, 0, cp)) + dp @ u_x
    v_w = stacked(p, p + m, (0, 0, np.eye(p)), (0, p, dp)) + dp @ u_w
    b_u = stacked(n, m, (0, 0, bp))
    b_v = stacked(n, p, (n_p, 0, sign * bc))
    a = stacked(n, n, (0, 0, ap), (n_p, n_p, ac)) + b_u @ u_x + b_v @ v_x
    b = stacked(n, p + m, (0, p, bp)) + b_u @ u_w + b_v @ v_w
    c = stacked(p + m, n, (0, 0, v_x), (p, 0, u_x))
    d = stacked(p + m, p + m, (0, 0, v_w), (p, 0, u_w))
    return a, b, c, d, dt


def loop_interconnection(plant: ct.StateSpace, controller: ct.StateSpace, sign: int) -> ct.StateSpace:
    """:func:`_interconnection` as a ``StateSpace`` (see there for the loop and shapes)."""
    return ct.ss(*_interconnection(plant, controller, sign))


def closed_loop_poles(plant: ct.StateSpace, controller: ct.StateSpace, sign: int) -> np.ndarray:
    """Eigenvalues of the closed loop (s-plane or z-plane after the systems' time base)."""
    # The A matrix alone: building a StateSpace object costs more than its eigenvalues.
    return np.linalg.eigvals(_interconnection(plant, controller, sign)[0])


def _is_stable(poles: np.ndarray, discrete: bool) -> bool:
    if poles.size == 0:
        return True
    return bool(np.max(np.abs(poles)) < 1.0) if discrete else bool(np.max(poles.real) < 0.0)


def _hinf_norm_matrices(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, discrete: bool) -> float:
    """H∞ norm of ``(a, b, c, d)``, shapes (n, n), (n, m), (p, n), (p, m); ``inf`` if unstable.

    The same SLICOT AB13DD call (tolerance 1e-10) that ``control.norm(sys, 'inf')`` makes,
    with its checks, without building the StateSpace objects around it (which cost more
    than the norm for the ncf margins' small systems).
    """
    poles = np.linalg.eigvals(a) if a.shape[0] else np.array([])
    if not _is_stable(poles, discrete):
        return math.inf
    if a.shape[0] == 0:
        return float(np.linalg.svd(d, compute_uv=False)[0]) if d.size else 0.0
    # control.norm: a pole on (or numerically on) the stability boundary gives inf.
    if np.any(np.isclose(np.abs(poles), 1.0) if discrete else np.isclose(poles.real, 0.0)):
        return math.inf
    from slycot import ab13dd

    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    jobd = "Z" if not np.any(d) else "D"
    return float(ab13dd("D" if discrete else "C", "I", "S", jobd, n, m, p, a, np.eye(n), b, c, d, 1e-10)[0])


def hinf_norm(system: ct.StateSpace) -> float:
    """H∞ norm (SLICOT AB13DD, as python-control calls it); ``inf`` if the system is unstable."""
    a, b, c, d = _abcd(system)
    return _hinf_norm_matrices(a, b, c, d, bool(system.dt))


def ncf_margin(plant: ct.StateSpace, controller: ct.StateSpace) -> float:
    """Normalised coprime factor stability margin of a positive-feedback loop (Eq. 7).

    ``b(P, K) = 1 / ‖[I; K](I - P K)⁻¹ [I P]‖∞``, 0 when the loop is unstable. For the
    central McFarlane–Glover controller, ``1/γ <= b <= 1/γ_min``.
    """
    a, b, c, d, dt = _interconnection(plant, controller, +1)
    norm = _hinf_norm_matrices(a, b, c, d, bool(dt))
    return 0.0 if math.isinf(norm) else 1.0 / norm


def frequency_response(system: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """Complex frequency response at ``omega`` rad/s.

    Continuous systems at s = jω, discrete ones at z = exp(jωT).

    Returns
    -------
    ndarray, shape (len(omega), p, m)
    """
    a, b, c, d = _abcd(system)
    omega = np.asarray(omega, dtype=float).ravel()
    points = np.exp(1j * omega * system.dt) if system.dt else 1j * omega
    if a.shape[0] == 0:
        return np.broadcast_to(d.astype(complex), (omega.size,) + d.shape).copy()
    resolvent = points[:, None, None] * np.eye(a.shape[0]) - a
    return c @ np.linalg.solve(resolvent, np.broadcast_to(b, (omega.size,) + b.shape)) + d


#: Largest eigenvector-matrix condition number for which :func:`_response_evaluator` sums
#: the modes: the modal sum's relative error is about ``eps * cond(V)`` times the
#: cancellation between modes (< 1e3 on the margin grids), so below 1e3 it stays under
#: ~1e-10, far inside the margins' 1e-9. Above it, the resolvent is solved as in
#: :func:`frequency_response`.
_MODAL_CONDITION_LIMIT = 1e3


def _response_evaluator(system: ct.StateSpace) -> Callable[[np.ndarray], np.ndarray]:
    """``omega (k,) -> H (k, p, m)``, :func:`frequency_response` with the work done once.

    A diagonalisable, well-conditioned ``A = V diag(λ) V⁻¹`` (the controllers and plants
    of this project: cond(V) < 3) gives ``H = (C V) diag(1 / (p - λ)) (V⁻¹ B) + D``, a
    vectorised sum over the n modes instead of k n×n solves, about 10x less work on a margin
    grid and far less per call for the root refinement's few points. Otherwise the
    resolvent is solved per point, as :func:`frequency_response` does.
    """
    a, b, c, d = _abcd(system)
    dt = system.dt or 0
    n = a.shape[0]
    if n == 0:
        return lambda omega: np.broadcast_to(d.astype(complex), (omega.size,) + d.shape).copy()
    eigenvalues, vectors = np.linalg.eig(a)
    try:
        inverse_vectors = np.linalg.inv(vectors)
    except np.linalg.LinAlgError:
        inverse_vectors = None
    # 1-norm condition number from the inverse we need anyway (np.linalg.cond would take
    # an SVD, which costs more than the rest of the set-up).
    if (
        inverse_vectors is None
        or not np.all(np.isfinite(inverse_vectors))
        or np.abs(vectors).sum(axis=0).max() * np.abs(inverse_vectors).sum(axis=0).max()
        > _MODAL_CONDITION_LIMIT
    ):
        return lambda omega: frequency_response(system, omega)
    left = c @ vectors  # (p, n)
    right = inverse_vectors @ b  # (n, m)
    p, m = d.shape
    # Residues of the modes, R[i] = left[:, i] right[i, :], flattened to (n, p m): the
    # response at k points is then one (k, n) @ (n, p m) product.
    residues = (left.T[:, :, None] * right[:, None, :]).reshape(n, p * m)
    direct = d.astype(complex).reshape(1, p * m)

    def response(omega: np.ndarray) -> np.ndarray:
        points = np.exp(1j * omega * dt) if dt else 1j * omega
        inverse = 1.0 / (points[:, None] - eigenvalues[None, :])  # (k, n)
        return (inverse @ residues + direct).reshape(omega.size, p, m)

    return response


def siso_loop_sample_time(controller: ct.StateSpace, plant: ct.StateSpace) -> float:
    """The sample time of the loop ``C P`` broken at the single plant input (0: continuous).

    Raises
    ------
    ValueError
        The controller has several outputs or the plant several inputs.
    """
    if controller.noutputs != 1 or plant.ninputs != 1:
        raise ValueError("loop margins are defined here for a single plant input")
    return controller.dt or 0


def loop_gain_function(
    controller: ct.StateSpace, plant: ct.StateSpace, delay_samples: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """SISO loop gain ``L(ω) = C P`` (broken at the plant input), optionally delayed.

    The responses are evaluated by :func:`_response_evaluator` (modal sums for
    well-conditioned systems, prepared once per loop).

    Returns
    -------
    callable
        ``omega (k,) -> L (k,)`` complex.
    """
    dt = siso_loop_sample_time(controller, plant)
    controller_response = _response_evaluator(controller)
    plant_response = _response_evaluator(plant)

    def gain(omega: np.ndarray) -> np.ndarray:
        omega = np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
        # C is 1 x q and P is q x 1: L = sum_j C_j P_j (cheaper than batched 1 x 1 matmuls).
        value = (controller_response(omega)[:, 0, :] * plant_response(omega)[:, :, 0]).sum(axis=1)
        if delay_samples:
            value = value * np.exp(-1j * omega * dt * delay_samples)
        return value

    return gain


def frequency_grid(*systems: ct.StateSpace, points_per_decade: int = 60) -> np.ndarray:
    """Log grid [rad/s] for margin scans, ending exactly at the Nyquist frequency if discrete.

    Continuous: from 1e-3 x min(1, slowest non-zero pole) to 1e3 x max(1, fastest pole).
    Discrete: from 1e-3 rad/s to π/T.
    """
    magnitudes = np.concatenate(
        [np.abs(np.linalg.eigvals(np.asarray(s.A))) for s in systems if s.nstates] or [np.array([1.0])]
    )
    dt = next((s.dt for s in systems if s.dt), 0)
    nonzero = magnitudes[magnitudes > 1e-9]
    if dt:
        # z-plane pole magnitudes are not frequencies: start at 1e-3 rad/s.
        low = 1e-3
        high = math.pi / dt
    else:
        low = 1e-3 * min(1.0, float(nonzero.min()) if nonzero.size else 1.0)
        high = 1e3 * max(1.0, float(nonzero.max()) if nonzero.size else 1.0)
    decades = math.log10(high / low)
    grid = np.logspace(math.log10(low), math.log10(high), max(2, int(decades * points_per_decade)))
    if dt:
        grid[-1] = math.pi / dt
    return grid


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of a SISO negative-feedback loop L.

    Attributes
    ----------
    crossover_rad_s : float
        Highest gain-crossover frequency (|L| = 1), NaN if |L| never crosses 1.
    phase_margin_deg : float
        Smallest ``180° + ∠L`` over all gain crossovers (wrapped to (-180, 180]).
    gain_margin_db : float
        Smallest gain increase to instability, ``-20 log10 |L|`` at a phase crossover
        (∠L = -180°) with |L| < 1; +inf if there is none.
    lower_gain_margin_db : float
        Gain reduction to instability (negative dB) at phase crossovers with |L| > 1,
        the one closest to 0 dB; -inf if there is none (then any reduction is tolerated
        as far as phase crossovers go).
    gain_crossovers_rad_s, phase_crossovers_rad_s : tuple of float
    """

    crossover_rad_s: float
    phase_margin_deg: float
    gain_margin_db: float
    lower_gain_margin_db: float
    phase_crossover_rad_s: float
    gain_crossovers_rad_s: Tuple[float, ...] = field(default=())
    phase_crossovers_rad_s: Tuple[float, ...] = field(default=())


#: Root tolerance in log omega of the crossover refinement: ``XTOL + RTOL |log omega|`` (the
#: tolerances the former one-root-at-a-time Brent search used).
_XTOL = 1e-12
_RTOL = 1e-12
_MAX_ITERATIONS = 100


def _refine_batched(
    loop: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    is_gain: np.ndarray,
) -> np.ndarray:
    """Roots of ``log|L|`` or ``Im L`` (of ``u = log ω``) in brackets, all refined together.

    Anderson–Björck false position over all brackets at once: every iteration is one call
    of ``loop`` at one new point per unfinished bracket, so the cost is that of ~6 batched
    evaluations whatever the number of crossovers (the former search called ``loop`` ~10
    times per crossover, one point at a time). A bracket whose newest point has not
    halved ``|f|`` in two iterations in a row is bisected, which bounds the iterations as
    in Brent's method. The bookkeeping is scalar Python: a design has a handful of
    crossovers, for which NumPy calls would cost more than the arithmetic.

    Parameters
    ----------
    loop : callable
        ``omega (k,) -> L (k,)`` complex.
    lo, hi : ndarray, shape (r,)
        Bracket ends in ``u = log ω``; ``f`` changes sign between them.
    f_lo, f_hi : ndarray, shape (r,)
        The function at the ends (from the grid scan, so the sign change is the one found).
    is_gain : ndarray of bool, shape (r,)
        True: root of ``log|L|`` (gain crossover); False: of ``Im L`` (phase crossover).

    Returns
    -------
    ndarray, shape (r,)
        Roots in ``u``, within ``2 (_XTOL + _RTOL |u|)`` of a sign change of ``f``.
    """
    a, b = [float(x) for x in lo], [float(x) for x in hi]
    fa, fb = [float(x) for x in f_lo], [float(x) for x in f_hi]
    gain = [bool(x) for x in is_gain]
    root = [a[i] if abs(fa[i]) <= abs(fb[i]) else b[i] for i in range(len(a))]
    active = [i for i in range(len(a)) if fa[i] != 0.0 and fb[i] != 0.0]
    slow = [0] * len(a)  # iterations in a row that did not halve |f|
    for _ in range(_MAX_ITERATIONS):
        if not active:
            break
        points = []
        for i in active:
            ai, bi = a[i], b[i]
            tolerance = _XTOL + _RTOL * max(abs(ai), abs(bi))
            c = bi - fb[i] * (bi - ai) / (fb[i] - fa[i])
            # On an end counts as inside: the tolerance step below moves it off.
            if slow[i] >= 2 or not min(ai, bi) <= c <= max(ai, bi):
                c = 0.5 * (ai + bi)
            # At least one tolerance from either end (as Brent's method steps): near the
            # root the secant would otherwise creep towards it from one side and the
            # bracket, the convergence test, would not close.
            toward_a = 1.0 if ai > bi else -1.0
            if abs(c - bi) < tolerance:
                c = bi + toward_a * tolerance
            if abs(c - ai) < tolerance:
                c = ai - toward_a * tolerance
            points.append(c)
        values = loop(np.exp(np.array(points)))
        still = []
        for i, c, value in zip(active, points, values):
            fc = math.log(abs(value)) if gain[i] else float(value.imag)
            # The root lies between b and c when their signs differ (then a <- b), else
            # between a and c: keep a and shrink its value (Anderson-Björck) so that a
            # fixed end cannot stall the secant.
            if (fc > 0.0) != (fb[i] > 0.0):
                a[i], fa[i] = b[i], fb[i]
            else:
                m = 1.0 - fc / fb[i]
                fa[i] *= m if m > 0.0 else 0.5
            # Progress is |f| at the newest point: a converging secant keeps one end of
            # the bracket (the width says little), but |f| falls fast.
            slow[i] = slow[i] + 1 if abs(fc) > 0.5 * abs(fb[i]) else 0
            b[i], fb[i] = c, fc
            root[i] = c
            tolerance = _XTOL + _RTOL * abs(c)
            if fc != 0.0 and abs(c - a[i]) > 2.0 * tolerance:
                still.append(i)
        active = still
    return np.array(root, dtype=float)


def loop_margins(loop: Callable[[np.ndarray], np.ndarray], omega: np.ndarray) -> LoopMargins:
    """Gain/phase margins and crossover of ``L`` from a grid scan refined by root finding.

    Sign changes of ``log|L|`` (gain crossovers) and of ``Im L`` with ``Re L < 0`` (phase
    crossovers) are located on ``omega`` and refined together (:func:`_refine_batched`,
    to ``1e-12 (1 + |log ω|)`` in log ω). For a discrete loop whose grid ends at the
    Nyquist frequency, a negative real ``L`` there counts as a phase crossover, unless
    ``L`` is zero there up to rounding (the hold's zero at z = -1).

    Parameters
    ----------
    loop : callable
        ``omega (k,) -> L (k,)`` complex, e.g. from :func:`loop_gain_function`.
    omega : ndarray, shape (k,)
        Increasing grid [rad/s].
    """
    omega = np.asarray(omega, dtype=float)
    values = loop(omega)
    log_omega = np.log(omega)
    log_mag = np.log(np.abs(values))
    imag = values.imag

    gain_k = np.flatnonzero(np.sign(log_mag[:-1]) * np.sign(log_mag[1:]) < 0)
    phase_k = np.flatnonzero(np.sign(imag[:-1]) * np.sign(imag[1:]) < 0)
    phase_k = phase_k[(values[phase_k].real < 0) | (values[phase_k + 1].real < 0)]
    end = values[-1]
    # L at the end of the grid is zero up to rounding when the loop has a zero there (the
    # zero-order hold's at z = -1, i.e. the Nyquist frequency): its phase is noise, so it
    # is no phase crossover. (A response does not fall by 9 decades over one grid step of
    # 1/60 decade otherwise.)
    end_is_zero = abs(end) <= 1e-9 * abs(values[-2]) if omega.size > 1 else False
    end_is_real = abs(end.imag) <= 1e-9 * abs(end) and not end_is_zero
    if end_is_real or end_is_zero:
        # Im L is zero at the end only up to rounding (z = -1 for a discrete loop whose
        # grid ends at the Nyquist frequency): a sign change into it is no crossover inside
        # the last interval; the Nyquist rule below decides.
        phase_k = phase_k[phase_k + 1 < omega.size - 1]
    k = np.concatenate([gain_k, phase_k])
    is_gain = np.arange(k.size) < gain_k.size
    f = (
        np.where(
            is_gain[:, None],
            np.stack([log_mag[k], log_mag[k + 1]], axis=1),
            np.stack([imag[k], imag[k + 1]], axis=1),
        )
        if k.size
        else np.zeros((0, 2))
    )
    roots = (
        _refine_batched(loop, log_omega[k], log_omega[k + 1], f[:, 0], f[:, 1], is_gain)
        if k.size
        else np.zeros(0)
    )
    crossings = np.exp(roots)
    at_roots = loop(crossings) if k.size else np.zeros(0, dtype=complex)

    gain_crossovers = [float(w) for w in crossings[is_gain]]
    phase_crossovers = [
        float(w) for w, value in zip(crossings[~is_gain], at_roots[~is_gain]) if value.real < 0
    ]
    phase_values = [value for value in at_roots[~is_gain] if value.real < 0]
    if end.real < 0 and end_is_real and omega[-1] not in phase_crossovers:
        phase_crossovers.append(float(omega[-1]))
        phase_values.append(end)

    phase_margins = [(math.degrees(np.angle(value)) % 360.0) - 180.0 for value in at_roots[is_gain]]
    return margins_from_crossings(
        gain_crossovers, phase_margins, phase_crossovers, [abs(value) for value in phase_values]
    )


def margins_from_crossings(
    gain_crossovers: Sequence[float],
    phase_margins: Sequence[float],
    phase_crossovers: Sequence[float],
    phase_crossover_gains: Sequence[float],
) -> LoopMargins:
    """The margins of a loop from its crossings.

    Parameters
    ----------
    gain_crossovers : sequence of float
        Frequencies where ``|L| = 1`` [rad/s].
    phase_margins : sequence of float
        The phase margin at each of them [deg].
    phase_crossovers : sequence of float
        Frequencies where ``arg L = -180°`` [rad/s].
    phase_crossover_gains : sequence of float
        ``|L|`` there: above 1 a lower gain margin, below 1 an upper one.
    """
    upper: List[Tuple[float, float]] = []  # (margin [dB], frequency [rad/s])
    lower: List[Tuple[float, float]] = []
    phase_crossover = math.nan
    for w, gain in zip(phase_crossovers, phase_crossover_gains):
        margin_db = -20.0 * math.log10(gain)
        (upper if margin_db > 0 else lower).append((margin_db, w))
    gain_margin_db = math.inf
    if upper:
        gain_margin_db, phase_crossover = min(upper)
    lower_gain_margin_db = max(lower)[0] if lower else -math.inf
    return LoopMargins(
        crossover_rad_s=max(gain_crossovers) if gain_crossovers else math.nan,
        phase_margin_deg=min(phase_margins) if phase_margins else math.nan,
        gain_margin_db=gain_margin_db,
        lower_gain_margin_db=lower_gain_margin_db,
        phase_crossover_rad_s=phase_crossover,
        gain_crossovers_rad_s=tuple(gain_crossovers),
        phase_crossovers_rad_s=tuple(phase_crossovers),
    )


def disturbance_to_position_gain(
    plant: ct.StateSpace,
    controller: ct.StateSpace,
    omega: np.ndarray,
    force_per_ampere_n_per_a: float,
    delay_samples: int = 0,
) -> np.ndarray:
    """|y / F| [m/N] from a friction force F at the table to the position (Fig. 6).

    The friction force enters the plant input as the current ``-F / (Kt/R)``; the loop
    is ``u = -C y``. ``controller = None`` gives the open-loop plant.

    Parameters
    ----------
    plant : StateSpace
        P (continuous, or ZOH-sampled for a discrete controller); output 0 is position.
    controller : StateSpace or None
        C (same time base as ``plant``).
    omega : ndarray, shape (k,)
    force_per_ampere_n_per_a : float
        Kt/R.
    delay_samples : int
        Computation delay on the controller output (discrete only).

    Returns
    -------
    ndarray, shape (k,)
    """
    if controller is None:
        response = frequency_response(plant, omega)[:, 0, 0]
        return np.abs(response) / force_per_ampere_n_per_a
    loop = loop_interconnection(plant, _delayed(controller, delay_samples), -1)
    p = plant.noutputs
    response = frequency_response(loop, omega)[:, 0, p]  # w2 (input disturbance) -> v[0]
    return np.abs(response) / force_per_ampere_n_per_a


def _delayed(controller: ct.StateSpace, delay_samples: int) -> ct.StateSpace:
    if not delay_samples:
        return controller
    from .discretise import add_output_delay

    for _ in range(delay_samples):
        controller = add_output_delay(controller)
    return controller


def controller_gain(controller: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """|C_i(jω)| per controller input channel (Fig. 7).

    Returns
    -------
    ndarray, shape (k, p)
        Row k: gains from each input (position error [m], velocity error [m/s]) to the
        current [A].
    """
    return np.abs(frequency_response(controller, omega)[:, 0, :])


def ncf_margin_curve(plant: ct.StateSpace, controller: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """The ncf stability margin per frequency of a positive-feedback loop (Eq. 7).

    ``b(ω) = 1 / σ̄(G(jω))`` with ``G = [I; K](I - P K)⁻¹ [I P]`` the four-block transfer
    of :func:`loop_interconnection` (``sign = +1``, McFarlane–Glover's convention for
    ``C∞`` on the shaped plant). For a stabilising K its minimum over all ω is
    :func:`ncf_margin`, ``1 / ‖G‖∞``; the frequency of the minimum is where the loop is
    least robust to coprime-factor uncertainty.

    Parameters
    ----------
    plant : StateSpace
        P (e.g. the shaped plant Ps), p outputs, m inputs.
    controller : StateSpace
        K (e.g. C∞), m outputs, p inputs, positive feedback; same time base.
    omega : ndarray, shape (k,)
        Frequencies [rad/s].

    Returns
    -------
    ndarray, shape (k,)
        b(ω), dimensionless, in (0, 1].
    """
    response = frequency_response(loop_interconnection(plant, controller, +1), omega)
    largest = np.linalg.svd(response, compute_uv=False)[:, 0]
    return 1.0 / largest


def sensitivity_functions(
    controller: ct.StateSpace, plant: ct.StateSpace, omega: np.ndarray, delay_samples: int = 0
) -> Tuple[np.ndarray, np.ndarray]:
    """Sensitivity ``S = 1/(1 + L)`` and complementary sensitivity ``T = L/(1 + L)``.

    The loop is broken at the plant input, ``L = C P`` (:func:`loop_gain_function`, the
    negative-feedback final controller C), so S is the transfer from a disturbance at the
    plant input to the plant input and T its complement, ``S + T = 1``.

    Parameters
    ----------
    controller, plant : StateSpace
        C and P on one time base (discrete: z = exp(jωT)).
    omega : ndarray, shape (k,)
        Frequencies [rad/s].
    delay_samples : int
        Computation delay on the controller output (discrete only).

    Returns
    -------
    S, T : ndarray, shape (k,)
        Complex.
    """
    loop = loop_gain_function(controller, plant, delay_samples)(omega)
    sensitivity = 1.0 / (1.0 + loop)
    return sensitivity, loop * sensitivity
