"""A describing-function screen for hunting: intuition, not a certificate.

The loop at rest seen from the friction: with the reference constant, the controller feeds
back the encoder position (and its differenced velocity), so the table's velocity ``v``
answers the friction force ``F_f`` through the linear part

    H(jω) = jω / (M (jω)² + Fv jω + (Kt/R) K(jω)),    v = -H F_f,

``K(jω) = C_e(e^{jωTs}) + C_v(e^{jωTs}) (1 - e^{-jωTs})/Ts`` the controller's response from the
position and velocity errors (a two-degree-of-freedom controller's reference inputs are
constant at rest). The friction's Coulomb/Stribeck part, a static function of ``v``
(:func:`hls_common.friction.stribeck_level` with its sign), is replaced by its describing
function ``N(A)`` for a sinusoidal velocity of amplitude ``A`` (python-control's
:func:`control.describing_function`); a solution of ``H(jω) N(A) = -1`` predicts a limit cycle
of velocity amplitude ``A`` at ``ω``. The friction is odd and single-valued, so ``N`` is real
and positive: a solution lies where ``H`` crosses the negative real axis, at the ``A`` with
``N(A) = -1/H(jω)``. (python-control's ``describing_function_response`` misses such crossings
when ``N``'s numerical imaginary part puts ``-1/N`` a hair off the axis, so they are found
here, crossing by crossing.)

This is a *screen*: a stick-slip cycle is not sinusoidal (its velocity rests at zero for most
of the period), and the describing function is known to be unreliable for it. It sees only a
linear controller, so it does not apply to the hybrid integrator. The friction box's
verdict (:mod:`hls_tools.sweep.friction_box`) checks it against simulation as a confusion
matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

__all__ = ["ScreenResult", "friction_loop_response", "hunting_screen"]

#: Velocity amplitudes the describing function is evaluated at [m/s].
AMPLITUDES_M_S = np.logspace(-7, -1, 120)


@dataclass(frozen=True)
class ScreenResult:
    """What the screen predicts for one plant.

    Attributes
    ----------
    predicted : bool
        A limit cycle is predicted (at least one intersection).
    intersections : list of (float, float)
        ``(velocity amplitude [m/s], frequency [rad/s])`` of each predicted cycle.
    """

    predicted: bool
    intersections: List[Tuple[float, float]]


def friction_loop_response(
    gains, mass_kg: float, viscous_n_s_per_m: float, force_per_ampere_n_per_a: float, omega_rad_s: np.ndarray
) -> np.ndarray:
    """``H(jω)`` of the module docstring, shape ``omega_rad_s.shape``.

    Parameters
    ----------
    gains : ControllerGains
        The discrete controller; its first input is the position error, its second (if any)
        the velocity error.
    mass_kg, viscous_n_s_per_m, force_per_ampere_n_per_a : float
        M, Fv and Kt/R of the plant.
    omega_rad_s : ndarray
        Frequencies [rad/s], below the Nyquist frequency.
    """
    ts = gains.sample_time_s
    n = gains.n_states
    out = np.empty(omega_rad_s.shape, dtype=complex)
    for i, w in enumerate(omega_rad_s):
        z = complex(math.cos(w * ts), math.sin(w * ts))
        response = gains.d[0].astype(complex)
        if n:
            response = response + gains.c[0] @ np.linalg.solve(z * np.eye(n) - gains.a, gains.b)
        k = response[0]
        if gains.n_inputs > 1:
            k = k + response[1] * (1.0 - 1.0 / z) / ts
        s = 1j * w
        out[i] = s / (mass_kg * s * s + viscous_n_s_per_m * s + force_per_ampere_n_per_a * k)
    return out


def hunting_screen(gains, plant) -> ScreenResult:
    """The describing-function screen of ``gains`` on ``plant`` (a
    :class:`ballscrew_sim.plant.PlantParameters`; its Coulomb/Stribeck friction)."""
    import control as ct

    from hls_common.friction import stribeck_level

    nyquist = math.pi / gains.sample_time_s
    omega = np.logspace(-1.0, math.log10(0.99 * nyquist), 1500)
    response = friction_loop_response(
        gains, plant.mass_kg, plant.viscous_friction_n_s_per_m, plant.force_per_ampere_n_per_a, omega
    )
    fs, fc, ws = (plant.static_friction_n, plant.coulomb_friction_n, plant.stribeck_velocity_m_s)

    def friction(v: float) -> float:
        if v == 0.0:
            return 0.0
        return math.copysign(float(stribeck_level(abs(v), fs, fc, ws)), v)

    gain = np.real(np.ravel(ct.describing_function(friction, AMPLITUDES_M_S)))
    intersections: List[Tuple[float, float]] = []
    imag = response.imag
    for i in np.flatnonzero((np.sign(imag[:-1]) != np.sign(imag[1:])) & (imag[:-1] != 0.0)):
        # The crossing by linear interpolation between the two frequencies around it.
        t = imag[i] / (imag[i] - imag[i + 1])
        real = response.real[i] + t * (response.real[i + 1] - response.real[i])
        if real >= 0.0:
            continue
        needed = -1.0 / real
        w = float(omega[i] + t * (omega[i + 1] - omega[i]))
        for j in np.flatnonzero((gain[:-1] - needed) * (gain[1:] - needed) <= 0.0):
            u = (needed - gain[j]) / (gain[j + 1] - gain[j]) if gain[j + 1] != gain[j] else 0.0
            amplitude = math.exp(
                math.log(AMPLITUDES_M_S[j]) + u * math.log(AMPLITUDES_M_S[j + 1] / AMPLITUDES_M_S[j])
            )
            intersections.append((amplitude, w))
    return ScreenResult(bool(intersections), intersections)
