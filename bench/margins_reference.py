"""The margin scan of ``hls_design.analysis`` before the batched refinement: a reference.

``loop_margins`` and ``loop_gain_function`` here are what the project used up to the
``perf`` branch, kept verbatim: one Brent root search per crossover (``xtol = rtol = 1e-12``
in log omega), every refinement point and every margin evaluated by its own call of the
loop, and the loop evaluated by solving the resolvent at every point
(:func:`hls_design.analysis.frequency_response`). The benchmark
(``bench design``) times it next to the current :func:`hls_design.analysis.loop_margins`,
and ``tests/hls_design/test_margins.py`` checks that both give the same margins.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.optimize import brentq

import control as ct

from hls_design.analysis import LoopMargins, frequency_response, margins_from_crossings, siso_loop_sample_time

__all__ = ["loop_margins", "loop_gain_function"]


def loop_gain_function(
    controller: ct.StateSpace, plant: ct.StateSpace, delay_samples: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """SISO loop gain ``L(ω) = C P`` (broken at the plant input), optionally delayed.

    Returns
    -------
    callable
        ``omega (k,) -> L (k,)`` complex.
    """
    dt = siso_loop_sample_time(controller, plant)

    def gain(omega: np.ndarray) -> np.ndarray:
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        value = (frequency_response(controller, omega) @ frequency_response(plant, omega))[:, 0, 0]
        if delay_samples:
            value = value * np.exp(-1j * omega * dt * delay_samples)
        return value

    return gain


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
    """The former :func:`hls_design.analysis.loop_margins` (same parameters and result):
    each crossing of the grid scan refined on its own with Brent's method."""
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
    return margins_from_crossings(
        gain_crossovers,
        phase_margins,
        phase_crossovers,
        [abs(loop(np.array([w]))[0]) for w in phase_crossovers],
    )
