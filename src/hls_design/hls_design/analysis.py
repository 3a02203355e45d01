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
from typing import Callable, Tuple

import control as ct
import numpy as np
from scipy.optimize import brentq

__all__ = [
    "loop_interconnection",
    "closed_loop_poles",
    "hinf_norm",
    "ncf_margin",
    "frequency_response",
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
        raise ValueError(f"plant (dt={plant.dt}) and controller (dt={controller.dt}) "
                         "have different time bases")
    return bases.pop() if bases else 0


def loop_interconnection(plant: ct.StateSpace, controller: ct.StateSpace,
                         sign: int) -> ct.StateSpace:
    """Closed loop with disturbances at the plant output and input.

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
    StateSpace
        States ``[x_P; x_K]``, inputs ``[w1 (p), w2 (m)]``, outputs ``[v (p), u (m)]``.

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
    e_matrix = np.eye(m) - sign * dc @ dp
    if np.linalg.cond(e_matrix) > 1e12:
        raise ValueError("the feedback loop is ill-posed (I - sign·D_K D_P is singular)")
    e_inv = np.linalg.inv(e_matrix)
    u_x = e_inv @ np.hstack([sign * dc @ cp, cc])
    u_w = e_inv @ np.hstack([sign * dc, sign * dc @ dp])
    v_x = np.hstack([cp, np.zeros((p, n_c))]) + dp @ u_x
    v_w = np.hstack([np.eye(p), dp]) + dp @ u_w
    b_u = np.vstack([bp, np.zeros((n_c, m))])
    b_v = np.vstack([np.zeros((n_p, p)), sign * bc])
    a = np.block([[ap, np.zeros((n_p, n_c))], [np.zeros((n_c, n_p)), ac]]) + b_u @ u_x + b_v @ v_x
    b = np.vstack([np.hstack([np.zeros((n_p, p)), bp]), np.zeros((n_c, p + m))]) \
        + b_u @ u_w + b_v @ v_w
    c = np.vstack([v_x, u_x])
    d = np.vstack([v_w, u_w])
    return ct.ss(a, b, c, d, dt)


def closed_loop_poles(plant: ct.StateSpace, controller: ct.StateSpace, sign: int) -> np.ndarray:
    """Eigenvalues of the closed loop (s-plane or z-plane after the systems' time base)."""
    return np.linalg.eigvals(np.asarray(loop_interconnection(plant, controller, sign).A))


def _is_stable(poles: np.ndarray, discrete: bool) -> bool:
    if poles.size == 0:
        return True
    return bool(np.max(np.abs(poles)) < 1.0) if discrete else bool(np.max(poles.real) < 0.0)


def hinf_norm(system: ct.StateSpace) -> float:
    """H∞ norm (SLICOT AB13DD through python-control); ``inf`` if the system is unstable."""
    poles = np.linalg.eigvals(np.asarray(system.A)) if system.nstates else np.array([])
    if not _is_stable(poles, bool(system.dt)):
        return math.inf
    return float(ct.norm(system, p="inf", tol=1e-10, print_warning=False))


def ncf_margin(plant: ct.StateSpace, controller: ct.StateSpace) -> float:
    """Normalised coprime factor stability margin of a positive-feedback loop (Eq. 7).

    ``b(P, K) = 1 / ‖[I; K](I - P K)⁻¹ [I P]‖∞``, 0 when the loop is unstable. For the
    central McFarlane–Glover controller, ``1/γ <= b <= 1/γ_min``.
    """
    norm = hinf_norm(loop_interconnection(plant, controller, +1))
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


def loop_gain_function(controller: ct.StateSpace, plant: ct.StateSpace,
                       delay_samples: int = 0) -> Callable[[np.ndarray], np.ndarray]:
    """SISO loop gain ``L(ω) = C P`` (broken at the plant input), optionally delayed.

    Returns
    -------
    callable
        ``omega (k,) -> L (k,)`` complex.
    """
    if controller.noutputs != 1 or plant.ninputs != 1:
        raise ValueError("loop margins are defined here for a single plant input")
    dt = controller.dt or 0

    def gain(omega: np.ndarray) -> np.ndarray:
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        value = (frequency_response(controller, omega) @ frequency_response(plant, omega))[:, 0, 0]
        if delay_samples:
            value = value * np.exp(-1j * omega * dt * delay_samples)
        return value

    return gain


def frequency_grid(*systems: ct.StateSpace, points_per_decade: int = 60) -> np.ndarray:
    """Log grid [rad/s] for margin scans, ending exactly at the Nyquist frequency if discrete.

    Continuous: from 1e-3 x min(1, slowest non-zero pole) to 1e3 x max(1, fastest pole).
    Discrete: from 1e-3 rad/s to π/T.
    """
    magnitudes = np.concatenate([np.abs(np.linalg.eigvals(np.asarray(s.A)))
                                 for s in systems if s.nstates] or [np.array([1.0])])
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


def _refine(function: Callable[[float], float], lo: float, hi: float) -> float:
    """Root of ``function(log ω)`` bracketed by ``[lo, hi]`` (log ω), returned in rad/s.

    The grid found the sign change with a batched evaluation; re-evaluated one point at a
    time a value that is ~0 (Im L at the Nyquist frequency) may round to the other sign,
    so without a bracket the nearer end is the answer.
    """
    f_lo, f_hi = function(lo), function(hi)
    if f_lo == 0.0 or f_hi == 0.0 or (f_lo > 0) == (f_hi > 0):
        return math.exp(lo if abs(f_lo) <= abs(f_hi) else hi)
    return math.exp(brentq(function, lo, hi, xtol=1e-12, rtol=1e-12, maxiter=200))


def loop_margins(loop: Callable[[np.ndarray], np.ndarray], omega: np.ndarray) -> LoopMargins:
    """Gain/phase margins and crossover of ``L`` from a grid scan refined by root finding.

    Sign changes of ``log|L|`` (gain crossovers) and of ``Im L`` with ``Re L < 0`` (phase
    crossovers) are located on ``omega`` and refined with Brent's method. For a discrete
    loop whose grid ends at the Nyquist frequency, a negative real ``L`` there counts as a
    phase crossover.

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

    def log_gain(u: float) -> float:
        return float(np.log(np.abs(loop(np.array([math.exp(u)]))[0])))

    def imag_part(u: float) -> float:
        return float(loop(np.array([math.exp(u)]))[0].imag)

    gain_crossovers = []
    for k in np.flatnonzero(np.sign(log_mag[:-1]) * np.sign(log_mag[1:]) < 0):
        gain_crossovers.append(_refine(log_gain, log_omega[k], log_omega[k + 1]))
    phase_crossovers = []
    imag = values.imag
    for k in np.flatnonzero(np.sign(imag[:-1]) * np.sign(imag[1:]) < 0):
        if values[k].real < 0 or values[k + 1].real < 0:
            w = _refine(imag_part, log_omega[k], log_omega[k + 1])
            if loop(np.array([w]))[0].real < 0:
                phase_crossovers.append(w)
    end = values[-1]
    if end.real < 0 and abs(end.imag) <= 1e-9 * abs(end) and omega[-1] not in phase_crossovers:
        phase_crossovers.append(float(omega[-1]))

    phase_margins = []
    for w in gain_crossovers:
        angle = math.degrees(np.angle(loop(np.array([w]))[0]))
        phase_margins.append((angle % 360.0) - 180.0)
    upper, lower = [], []
    phase_crossover = math.nan
    for w in phase_crossovers:
        margin_db = -20.0 * math.log10(abs(loop(np.array([w]))[0]))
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


def disturbance_to_position_gain(plant: ct.StateSpace, controller: ct.StateSpace,
                                 omega: np.ndarray, force_per_ampere_n_per_a: float,
                                 delay_samples: int = 0) -> np.ndarray:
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


def ncf_margin_curve(plant: ct.StateSpace, controller: ct.StateSpace,
                     omega: np.ndarray) -> np.ndarray:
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


def sensitivity_functions(controller: ct.StateSpace, plant: ct.StateSpace, omega: np.ndarray,
                          delay_samples: int = 0) -> Tuple[np.ndarray, np.ndarray]:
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
