"""Stage 4, the model: a rigid or a two-mass table fitted to the measured FRF, with uncertainties.

The motor force per ampere ``K = Kt/R`` is the axis file's (the motor's and the screw's
datasheets); the FRF fixes the rest. The rigid table (Eq. 1) has the gain ``K/M`` (mass and
force constant as one gain: what the FRF measures) and the pole ``Fv/M``::

    P(s) = K / (s (M s + Fv))

The two-mass table, the simulator's compliant mode: the motor side ``m1`` driven by the motor,
the table ``m2 = M - m1`` with the friction and the encoder, coupled by ``k`` and ``c``::

    x2/F = (c s + k) / (s [m1 m2 s^3 + (m1 Fv + c M) s^2 + (k M + c Fv) s + k Fv])

Both go through the drive's current loop (a first-order lag of the axis file's bandwidth; 1
when ideal), are sampled with a zero-order hold at the drive's period (the current is held
over a period, the position read at its start: exactly the loop's timing) and delayed by a
whole number ``d`` of periods (0 for the simulated drive; a drive that applies a command at
the next bus cycle shows 1), and are fitted by weighted least squares to the complex
logarithm of the measured response (log-magnitude and phase, each line weighted by its
standard error), ``scipy.optimize.least_squares`` over the logarithms of the physical
parameters. The delay is the best of ``0 .. max_delay_periods``. Confidence intervals (95 %)
are the linearised ones (``s² (JᵀJ)⁻¹``, Student's t), carried to derived quantities (the
resonance frequency) by their gradients.

The resonance (``resonance: auto``): where the rigid model leaves residuals well beyond the
lines' scatter (weighted rms above 2), a two-mass model is fitted; where it fits much better
(its residual below half the rigid one's) and its resonance lies inside the measured band,
the data show one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
from scipy import linalg, optimize, stats

from .frf import FrfEstimate

__all__ = ["ModelFit", "fit_model", "two_mass_matrices", "rigid_matrices", "resonance_hz", "model_response"]

_LOG_STD_FLOOR = 2e-3  # no line is trusted beyond 0.2 % in magnitude
#: A rigid fit whose weighted residual is below this explains the lines to their scatter:
#: no other model is tried (``resonance: auto``).
_RIGID_FITS = 2.0


def rigid_matrices(
    mass_kg: float, viscous_n_s_per_m: float, force_per_ampere: float
) -> Tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the rigid table, states ``[y, v]``, input the current [A]."""
    a = np.array([[0.0, 1.0], [0.0, -viscous_n_s_per_m / mass_kg]])
    b = np.array([[0.0], [force_per_ampere / mass_kg]])
    return a, b


def two_mass_matrices(
    mass_kg: float,
    viscous_n_s_per_m: float,
    motor_mass_kg: float,
    stiffness_n_per_m: float,
    damping_n_s_per_m: float,
    force_per_ampere: float,
) -> Tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the two-mass table, states ``[x1, v1, x2, v2]``, input the current [A]."""
    m1, m2 = motor_mass_kg, mass_kg - motor_mass_kg
    k, c, fv = stiffness_n_per_m, damping_n_s_per_m, viscous_n_s_per_m
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / m1, -c / m1, k / m1, c / m1],
            [0.0, 0.0, 0.0, 1.0],
            [k / m2, c / m2, -k / m2, -(c + fv) / m2],
        ]
    )
    b = np.array([[0.0], [force_per_ampere / m1], [0.0], [0.0]])
    return a, b


def resonance_hz(a: np.ndarray) -> float:
    """Natural frequency of the complex pole pair of ``A`` [Hz] (NaN without one)."""
    poles = np.linalg.eigvals(a)
    pair = poles[np.abs(poles.imag) > 1e-9 * np.abs(poles).max()]
    return float(np.abs(pair[0]) / (2.0 * math.pi)) if pair.size else math.nan


def _with_current_loop(a: np.ndarray, b: np.ndarray, bandwidth_hz: float):
    if bandwidth_hz <= 0.0:
        return a, b
    w = 2.0 * math.pi * bandwidth_hz
    n = a.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = a
    big[:n, n:] = b
    big[n, n] = -w
    drive = np.zeros((n + 1, 1))
    drive[n, 0] = w
    return big, drive


def model_response(
    a: np.ndarray,
    b: np.ndarray,
    position_index: int,
    frequency_hz: np.ndarray,
    period_s: float,
    delay_periods: int,
    bandwidth_hz: float = 0.0,
) -> np.ndarray:
    """``P(e^{jwT})`` of the sampled model: current loop, zero-order hold, ``d`` periods of delay.

    Returns
    -------
    ndarray of complex, shape (L,)  [m/A]
    """
    a, b = _with_current_loop(a, b, bandwidth_hz)
    n = a.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = a * period_s
    augmented[:n, n:] = b * period_s
    step = linalg.expm(augmented)
    phi, gamma = step[:n, :n], step[:n, n:]
    z = np.exp(2j * math.pi * frequency_hz * period_s)
    # The modes of Phi (distinct for these tables): C (zI - Phi)^-1 Gamma as a sum of
    # first-order terms, O(n) per frequency; the resolvent is solved where they are not.
    poles, modes = np.linalg.eig(phi)
    if np.linalg.cond(modes) < 1e8:
        residues = modes[position_index, :] * np.linalg.solve(modes, gamma)[:, 0]
        response = (residues[None, :] / (z[:, None] - poles[None, :])).sum(axis=1)
    else:
        resolvent = z[:, None, None] * np.eye(n) - phi
        response = np.linalg.solve(resolvent, np.broadcast_to(gamma, (z.size, n, 1)))[:, position_index, 0]
    return response * z ** (-delay_periods)


@dataclass(frozen=True)
class ModelFit:
    """The model fitted to the FRF.

    Attributes
    ----------
    kind : {'rigid', 'two_mass'}
    values : dict
        ``plant.mass_kg``, ``plant.viscous_friction_n_s_per_m``, and for a two-mass model
        ``compliance.motor_mass_kg``, ``compliance.stiffness_n_per_m``,
        ``compliance.damping_n_s_per_m``, ``resonance_hz``; always ``inertia_gain_m_s2_per_a``
        (``K/M``) and ``delay_periods``.
    interval : dict
        The same names -> (low, high), 95 %.
    residual : float
        Weighted rms of the log-residual (1: the lines' own scatter).
    response : ndarray of complex, shape (L,)
        The model at the measured lines [m/A].
    rigid : ModelFit or None
        The rigid fit a two-mass one was compared with.
    """

    kind: str
    values: Dict[str, float]
    interval: Dict[str, Tuple[float, float]]
    residual: float
    response: np.ndarray
    force_per_ampere_n_per_a: float
    current_loop_bandwidth_hz: float
    rigid: Optional["ModelFit"] = None
    notes: List[str] = field(default_factory=list)

    def matrices(self) -> Tuple[np.ndarray, np.ndarray, int]:
        """``(A, B, position index)`` of the continuous model (without the current loop)."""
        v = self.values
        if self.kind == "rigid":
            a, b = rigid_matrices(
                v["plant.mass_kg"], v["plant.viscous_friction_n_s_per_m"], self.force_per_ampere_n_per_a
            )
            return a, b, 0
        a, b = two_mass_matrices(
            v["plant.mass_kg"],
            v["plant.viscous_friction_n_s_per_m"],
            v["compliance.motor_mass_kg"],
            v["compliance.stiffness_n_per_m"],
            v["compliance.damping_n_s_per_m"],
            self.force_per_ampere_n_per_a,
        )
        return a, b, 2

    def response_at(self, frequency_hz: np.ndarray, period_s: float) -> np.ndarray:
        a, b, index = self.matrices()
        return model_response(
            a,
            b,
            index,
            frequency_hz,
            period_s,
            int(self.values["delay_periods"]),
            self.current_loop_bandwidth_hz,
        )


def _log_residual(model: np.ndarray, measured: np.ndarray) -> np.ndarray:
    ratio = model / measured
    return np.concatenate([np.log(np.abs(ratio)), np.angle(ratio)])


def _solve(
    unpack: Callable[[np.ndarray], Tuple[np.ndarray, np.ndarray, int]],
    theta0: np.ndarray,
    frf: FrfEstimate,
    weights: np.ndarray,
    delay: int,
    bandwidth_hz: float,
    spans: Optional[np.ndarray] = None,
):
    def residuals(theta: np.ndarray) -> np.ndarray:
        a, b, index = unpack(theta)
        model = model_response(a, b, index, frf.frequency_hz, frf.period_s, delay, bandwidth_hz)
        return _log_residual(model, frf.position) * np.concatenate([weights, weights])

    # Bounded (trust region): each logarithm stays within ``spans`` (default 6: a factor
    # e^6) of its start, where the exponentials cannot overflow.
    spans = np.full(theta0.size, 6.0) if spans is None else spans
    solution = optimize.least_squares(
        residuals, theta0, method="trf", x_scale="jac", bounds=(theta0 - spans, theta0 + spans)
    )
    return solution


def _covariance(solution) -> Tuple[np.ndarray, float, int]:
    jac = solution.jac
    dof = max(1, jac.shape[0] - jac.shape[1])
    s2 = float(np.sum(solution.fun**2)) / dof
    return np.linalg.pinv(jac.T @ jac) * s2, s2, dof


def _intervals(
    theta: np.ndarray, covariance: np.ndarray, dof: int, quantities: Dict[str, Callable[[np.ndarray], float]]
):
    t = stats.t.ppf(0.975, dof)
    values, interval = {}, {}
    for name, function in quantities.items():
        value = function(theta)
        gradient = np.zeros(theta.size)
        for i in range(theta.size):
            step = 1e-6 * max(1.0, abs(theta[i]))
            shifted = theta.copy()
            shifted[i] += step
            gradient[i] = (function(shifted) - value) / step
        half = t * math.sqrt(max(0.0, float(gradient @ covariance @ gradient)))
        values[name] = float(value)
        interval[name] = (float(value - half), float(value + half))
    return values, interval


def fit_model(
    frf: FrfEstimate,
    force_per_ampere: float,
    mass_guess_kg: float,
    viscous_guess_n_s_per_m: float,
    *,
    resonance: str = "auto",
    max_delay_periods: int = 2,
    current_loop_bandwidth_hz: float = 0.0,
) -> ModelFit:
    """Fit the rigid and (for ``auto``/``two_mass``) the two-mass model (module docstring)."""
    k_f = force_per_ampere
    log_std = np.maximum(frf.position_std / np.abs(frf.position), _LOG_STD_FLOOR)
    weights = 1.0 / log_std

    def rigid_unpack(theta):
        a, b = rigid_matrices(math.exp(theta[0]), math.exp(theta[1]), k_f)
        return a, b, 0

    best = None
    for delay in range(max_delay_periods + 1):
        solution = _solve(
            rigid_unpack,
            np.log([mass_guess_kg, viscous_guess_n_s_per_m]),
            frf,
            weights,
            delay,
            current_loop_bandwidth_hz,
        )
        if best is None or solution.cost < best[0].cost:
            best = (solution, delay)
    rigid_solution, delay = best
    covariance, s2, dof = _covariance(rigid_solution)
    quantities = {
        "plant.mass_kg": lambda th: math.exp(th[0]),
        "plant.viscous_friction_n_s_per_m": lambda th: math.exp(th[1]),
        "inertia_gain_m_s2_per_a": lambda th: k_f / math.exp(th[0]),
    }
    values, interval = _intervals(rigid_solution.x, covariance, dof, quantities)
    values["delay_periods"] = float(delay)
    interval["delay_periods"] = (float(delay), float(delay))
    a, b, _ = rigid_unpack(rigid_solution.x)
    rigid = ModelFit(
        "rigid",
        values,
        interval,
        math.sqrt(s2),
        model_response(a, b, 0, frf.frequency_hz, frf.period_s, delay, current_loop_bandwidth_hz),
        k_f,
        current_loop_bandwidth_hz,
    )
    if resonance == "rigid" or (resonance == "auto" and rigid.residual < _RIGID_FITS):
        return rigid
    two = _fit_two_mass(frf, rigid, weights, max_delay_periods, current_loop_bandwidth_hz, mass_guess_kg)
    if two is None:
        if resonance == "two_mass":
            raise ValueError("model: no two-mass model fits the measured FRF")
        return rigid
    band = (frf.frequency_hz[0], frf.frequency_hz[-1])
    shows = two.residual < 0.5 * rigid.residual and band[0] < two.values["resonance_hz"] < band[1]
    if resonance == "two_mass" or shows:
        return two
    rigid.notes.append(
        f"a two-mass model fitted with residual {two.residual:.3g} against the "
        f"rigid one's {rigid.residual:.3g} (resonance {two.values['resonance_hz']:.4g} "
        "Hz): not a resonance the data show"
    )
    return rigid


def _fit_two_mass(
    frf: FrfEstimate,
    rigid: ModelFit,
    weights: np.ndarray,
    max_delay: int,
    bandwidth_hz: float,
    mass_guess_kg: float,
) -> Optional[ModelFit]:
    k_f = rigid.force_per_ampere_n_per_a
    viscous = rigid.values["plant.viscous_friction_n_s_per_m"]

    def unpack(theta):
        m = math.exp(theta[0])
        share = 1.0 / (1.0 + math.exp(-theta[2]))
        a, b = two_mass_matrices(
            m, math.exp(theta[1]), share * m, math.exp(theta[3]), math.exp(theta[4]), k_f
        )
        return a, b, 2

    def rigid_unpack(theta):
        a, b = rigid_matrices(math.exp(theta[0]), math.exp(theta[1]), k_f)
        return a, b, 0

    # The resonance where the measurement stands furthest above the rigid model; the rigid
    # table again from the lines well below it (where the stiffness is rigid) gives the
    # delay and the start of the mass and the viscous term.
    ratio = np.abs(frf.position / rigid.response)
    peak_hz = float(frf.frequency_hz[int(np.argmax(ratio))])
    below = frf.frequency_hz < 0.5 * peak_hz
    best, best_delay = None, 0
    w = 2.0 * math.pi * peak_hz
    # At low frequencies a delay and the mass's lag look alike (both add phase in
    # proportion to the frequency): every delay is tried, each from the rigid table fitted
    # below the resonance with that delay, and the best fit over the whole band wins.
    for delay in range(max_delay + 1):
        mass, viscous_start = mass_guess_kg, viscous
        if np.count_nonzero(below) >= 8:
            solution = _solve(
                rigid_unpack,
                np.log([mass_guess_kg, viscous]),
                frf.subset(below),
                weights[below],
                delay,
                bandwidth_hz,
            )
            mass, viscous_start = (float(v) for v in np.exp(solution.x))
        for mass, viscous_start in ((mass, viscous_start),):
            for share in (0.25, 0.6):
                for zeta in (0.05,):
                    m1 = share * mass
                    k = m1 * w * w
                    c = 2.0 * zeta * math.sqrt(k * m1)
                    theta0 = np.array(
                        [
                            math.log(mass),
                            math.log(viscous_start),
                            math.log(share / (1.0 - share)),
                            math.log(k),
                            math.log(c),
                        ]
                    )
                    try:
                        solution = _solve(
                            unpack,
                            theta0,
                            frf,
                            weights,
                            delay,
                            bandwidth_hz,
                            spans=np.array([1.6, 1.1, 4.0, 6.0, 6.0]),
                        )
                    except (np.linalg.LinAlgError, ValueError, FloatingPointError, OverflowError):
                        continue
                    if np.all(np.isfinite(solution.fun)) and (best is None or solution.cost < best.cost):
                        best, best_delay = solution, delay
    delay = best_delay
    if best is None:
        return None
    covariance, s2, dof = _covariance(best)
    theta = best.x

    def motor_mass(th):
        return math.exp(th[0]) / (1.0 + math.exp(-th[2]))

    quantities = {
        "plant.mass_kg": lambda th: math.exp(th[0]),
        "plant.viscous_friction_n_s_per_m": lambda th: math.exp(th[1]),
        "compliance.motor_mass_kg": motor_mass,
        "compliance.stiffness_n_per_m": lambda th: math.exp(th[3]),
        "compliance.damping_n_s_per_m": lambda th: math.exp(th[4]),
        "resonance_hz": lambda th: resonance_hz(unpack(th)[0]),
        "inertia_gain_m_s2_per_a": lambda th: k_f / math.exp(th[0]),
    }
    values, interval = _intervals(theta, covariance, dof, quantities)
    values["delay_periods"] = float(delay)
    interval["delay_periods"] = (float(delay), float(delay))
    a, b, index = unpack(theta)
    return ModelFit(
        "two_mass",
        values,
        interval,
        math.sqrt(s2),
        model_response(a, b, index, frf.frequency_hz, frf.period_s, delay, bandwidth_hz),
        k_f,
        bandwidth_hz,
        rigid=rigid,
    )
