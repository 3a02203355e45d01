"""PID baseline tuned by a stated rule to the H∞ design's crossover.

Plant and loop
--------------
``P(s) = b / (s (s + a))`` from Eq. 1: ``b = Kt/(R M)`` [m/(s²·A)], ``a = Fv/M`` [1/s].
The PID acts on the position error with its derivative taken from the velocity error,
the second controller input, through a first-order filter (or, for a position-only design,
from a filtered derivative of the position error)::

    u = Kp e + Ki ∫e dt + Kd ωf/(s + ωf) e_vel          (e_vel = r_vel - y_vel)

so that with ``e_vel = s e`` the loop is the textbook PID with filtered derivative,
``L(s) = (Kp + Ki/s + Kd s ωf/(s + ωf)) P(s)``.

Tuning rule
-----------
Given the crossover ``ωc`` (the H∞ design's ``analysis.crossover_rad_s``) and a phase
margin ``φm`` (default 65°):

* integral corner ``ωi = Ki/Kp = integral_ratio·ωc`` (default 0.2: the PI lag costs
  atan(0.2) ≈ 11° at crossover);
* derivative filter ``ωf = filter_ratio·ωc`` (default 5);
* ``Kp`` and ``Kd`` solve the one complex equation ``L(jωc) = exp(j(φm - 180°))`` —
  gain 1 and the phase margin exactly at ``ωc`` — with the half-sample delay
  ``exp(-jωc dt/2)`` of the sampled loop included in ``P`` (default on).
* When the plant alone leaves more phase than ``φm`` plus the PI lag (the solution would
  need ``Kd < 0``, e.g. for a crossover far below ``a`` where P is close to ``b/(a s)``),
  the derivative is dropped (``Kd = 0``) and the
  integral corner is raised until the PI lag uses the surplus: a PI with the same
  crossover and margin. A target that would need more phase than a PID can give with
  ``Kd >= 0`` is refused (:class:`PidTuningError`).

The controller is discretised by Tustin at the design's sample time and run by the same
kernel as the H∞ controller, with the same observer anti-windup; for the PID that rule
moves the integrator mode to ``-anti_windup_bandwidth_rad_s``, i.e. back-calculation with
tracking time ``Tt = 1/bandwidth``.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from hls_common import plant_constants

from .errors import PidTuningError
from .gains import ControllerGains
from .validation import finite_float, positive_float

__all__ = [
    "PidRule",
    "PidGains",
    "plant_coefficients",
    "tune_pid",
    "pid_state_space",
    "pid_controller",
    "pid_frequency_response",
    "plant_frequency_response",
]


@dataclass(frozen=True)
class PidRule:
    """Targets of the tuning rule (see the module docstring).

    Parameters
    ----------
    phase_margin_deg : float
        φm, in (0, 90) [deg].
    integral_ratio : float
        ωi/ωc, in (0, 1).
    filter_ratio : float
        ωf/ωc, > 1.
    include_sample_delay : bool
        Include the half-sample delay of the sampled loop in the phase balance.
    """

    phase_margin_deg: float = 65.0
    integral_ratio: float = 0.2
    filter_ratio: float = 5.0
    include_sample_delay: bool = True

    def __post_init__(self) -> None:
        finite_float(
            "pid.phase_margin_deg", self.phase_margin_deg, minimum=1.0, maximum=89.0, error=PidTuningError
        )
        finite_float(
            "pid.integral_ratio", self.integral_ratio, minimum=1e-4, maximum=0.99, error=PidTuningError
        )
        finite_float("pid.filter_ratio", self.filter_ratio, minimum=1.01, error=PidTuningError)


@dataclass(frozen=True)
class PidGains:
    """Continuous PID gains.

    Attributes
    ----------
    kp : float
        [A/m]
    ki : float
        [A/(m·s)]
    kd : float
        [A·s/m]
    filter_rad_s : float
        ωf of the derivative filter [rad/s].
    crossover_rad_s : float
        ωc the rule was solved for [rad/s].
    """

    kp: float
    ki: float
    kd: float
    filter_rad_s: float
    crossover_rad_s: float


def plant_coefficients(
    mass_kg: float,
    viscous_friction_n_s_per_m: float,
    torque_constant_n_m_per_a: float,
    screw_constant_m_per_rad: float,
) -> Tuple[float, float]:
    """``(b, a)`` of ``P(s) = b/(s(s+a))``: ``b = Kt/(R M)`` [m/(s²A)], ``a = Fv/M`` [1/s]."""
    m = positive_float(plant_constants.MASS, mass_kg, error=PidTuningError)
    fv = finite_float(
        plant_constants.VISCOUS_FRICTION, viscous_friction_n_s_per_m, minimum=0.0, error=PidTuningError
    )
    kt = positive_float(plant_constants.TORQUE_CONSTANT, torque_constant_n_m_per_a, error=PidTuningError)
    r = positive_float(plant_constants.SCREW_CONSTANT, screw_constant_m_per_rad, error=PidTuningError)
    return kt / (r * m), fv / m


def plant_frequency_response(omega_rad_s: float, b: float, a: float, delay_s: float = 0.0) -> complex:
    """``P(jω) exp(-jω delay)`` [m/A]."""
    s = 1j * omega_rad_s
    return b / (s * (s + a)) * cmath.exp(-s * delay_s)


def pid_frequency_response(gains: PidGains, omega_rad_s: float) -> complex:
    """``C(jω)`` of the PID on the position error (derivative ``e_vel = s e``) [A/m]."""
    s = 1j * omega_rad_s
    return gains.kp + gains.ki / s + gains.kd * s * gains.filter_rad_s / (s + gains.filter_rad_s)


def tune_pid(
    b: float, a: float, crossover_rad_s: float, sample_time_s: float, rule: PidRule = PidRule()
) -> PidGains:
    """Solve the tuning rule for ``P(s) = b/(s(s+a))``.

    Parameters
    ----------
    b : float
        [m/(s²·A)]
    a : float
        [1/s], >= 0.
    crossover_rad_s : float
        Target crossover ωc [rad/s], below the Nyquist frequency.
    sample_time_s : float
        [s]
    rule : PidRule

    Returns
    -------
    PidGains

    Raises
    ------
    PidTuningError
        If an input is invalid or the rule needs ``Kp <= 0`` or ``Kd < 0``.
    """
    positive_float("plant gain b", b, error=PidTuningError)
    finite_float("plant pole a", a, minimum=0.0, error=PidTuningError)
    wc = positive_float("pid.crossover_rad_s", crossover_rad_s, error=PidTuningError)
    dt = positive_float("controller.sample_time", sample_time_s, error=PidTuningError)
    if wc * dt >= math.pi:
        raise PidTuningError(
            f"pid.crossover_rad_s = {wc:g} is above the Nyquist frequency "
            f"{math.pi / dt:g} rad/s of sample time {dt:g} s"
        )
    wi = rule.integral_ratio * wc
    wf = rule.filter_ratio * wc
    delay = 0.5 * dt if rule.include_sample_delay else 0.0
    plant = plant_frequency_response(wc, b, a, delay)
    target = cmath.exp(1j * math.radians(rule.phase_margin_deg - 180.0)) / plant
    s = 1j * wc
    p_part = 1.0 + wi / s
    d_part = s * wf / (s + wf)
    matrix = np.array([[p_part.real, d_part.real], [p_part.imag, d_part.imag]])
    kp, kd = np.linalg.solve(matrix, np.array([target.real, target.imag]))
    if kd < 0.0 and target.real > 0.0 and target.imag < 0.0:
        # The plant leaves more phase than asked for: no derivative action, and the PI
        # corner moves up until its lag uses the surplus (C = Kp (1 - j wi/wc) = target).
        kp, kd = target.real, 0.0
        wi = -target.imag / target.real * wc
    if kp <= 0.0 or kd < 0.0:
        raise PidTuningError(
            f"PID rule gives Kp = {kp:.4g}, Kd = {kd:.4g} for crossover {wc:g} rad/s: "
            f"pid.phase_margin_deg = {rule.phase_margin_deg:g} is not reachable with "
            f"pid.integral_ratio = {rule.integral_ratio:g} and Kd >= 0"
        )
    return PidGains(kp=float(kp), ki=float(kp * wi), kd=float(kd), filter_rad_s=wf, crossover_rad_s=wc)


def pid_state_space(
    gains: PidGains, velocity_input: bool = True
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The continuous PID ``(A, B, C, D)`` acting on the errors, ``u = C(s) e``.

    Parameters
    ----------
    gains : PidGains
    velocity_input : bool
        True: inputs ``[position_error_m, velocity_error_m_s]``, derivative from the
        velocity error. False: input ``[position_error_m]``, filtered derivative of it.

    Returns
    -------
    A : ndarray, shape (2, 2)
    B : ndarray, shape (2, m)
    C : ndarray, shape (1, 2)
    D : ndarray, shape (1, m)
        States ``[integral of e (m·s), filtered derivative state]``; m = 2 or 1.
    """
    wf = gains.filter_rad_s
    a = np.array([[0.0, 0.0], [0.0, -wf]])
    if velocity_input:
        b = np.array([[1.0, 0.0], [0.0, wf]])
        c = np.array([[gains.ki, gains.kd]])
        d = np.array([[gains.kp, 0.0]])
    else:
        # Kd s wf/(s+wf) = Kd wf - Kd wf^2/(s+wf)
        b = np.array([[1.0], [1.0]])
        c = np.array([[gains.ki, -gains.kd * wf * wf]])
        d = np.array([[gains.kp + gains.kd * wf]])
    return a, b, c, d


def pid_controller(
    gains: PidGains, sample_time_s: float, velocity_input: bool = True, revision: int = 0, source: str = "pid"
) -> ControllerGains:
    """The PID as a Tustin-discretised state-space controller for the shared kernel.

    Parameters
    ----------
    gains : PidGains
    sample_time_s : float
        [s]
    velocity_input : bool
        See :func:`pid_state_space`.

    Returns
    -------
    ControllerGains
        :func:`pid_state_space` by Tustin at ``sample_time_s``.
    """
    dt = positive_float("controller.sample_time", sample_time_s, error=PidTuningError)
    a, b, c, d = pid_state_space(gains, velocity_input)
    # scipy.signal costs ~0.7 s to import: loaded only when a PID is made, not with the node.
    from scipy.signal import cont2discrete

    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), dt, method="bilinear")
    return ControllerGains(a=ad, b=bd, c=cd, d=dd, sample_time_s=dt, revision=revision, source=source)
