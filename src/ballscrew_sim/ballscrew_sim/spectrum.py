"""Spectrum of a recorded position signal (§2.4, Fig. 1–2 of the paper).

The paper extracts "some frequency that might explain the stick-slip motion" from the
spectrum of the table position. Here: linear detrend (so a steady drift does not swamp
the spectrum), FFT, single-sided amplitude, angular frequency in rad/s. Works on arrays;
``hls spectrum`` (:mod:`hls_tools.experiments`) feeds it from rosbag2 recordings of
``/ballscrew/true_state`` or ``/ballscrew/joint_states``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Tuple, Union

import numpy as np
from scipy.signal import detrend

from ballscrew_sim.errors import SpectrumError
from hls_common import topics

__all__ = ["position_spectrum", "dominant_frequency", "plot_spectrum", "DEFAULT_TOPIC", "POSITION_TOPICS"]

DEFAULT_TOPIC = topics.PLANT_STATE
POSITION_TOPICS = (topics.PLANT_STATE, topics.JOINT_STATES)
_UNIFORM_TOLERANCE = 1e-6  # relative spread of the sample steps still taken as uniform


def _uniform_signal(time_s, position_m) -> Tuple[np.ndarray, float]:
    """Position on a uniform grid and its step; resamples non-uniform stamps linearly."""
    t = np.asarray(time_s, dtype=np.float64)
    y = np.asarray(position_m, dtype=np.float64)
    if t.ndim != 1 or y.ndim != 1:
        raise SpectrumError(f"time_s and position_m must be 1-D, got shapes {t.shape} and {y.shape}")
    if t.size != y.size:
        raise SpectrumError(f"time_s and position_m must have equal lengths, got {t.size} and {y.size}")
    if t.size < 4:
        raise SpectrumError(f"need at least 4 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise SpectrumError("time_s contains NaN or inf")
    if not np.all(np.isfinite(y)):
        raise SpectrumError("position_m contains NaN or inf")
    steps = np.diff(t)
    if np.any(steps <= 0):
        raise SpectrumError("time_s must be strictly increasing")
    step = float(np.median(steps))
    if np.max(np.abs(steps - step)) <= _UNIFORM_TOLERANCE * step:
        return y, step
    n = int(math.floor((t[-1] - t[0]) / step)) + 1
    grid = t[0] + step * np.arange(n)
    return np.interp(grid, t, y), step


def position_spectrum(time_s: np.ndarray, position_m: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of the linearly detrended position.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Sample times [s], strictly increasing; non-uniform stamps are linearly resampled
        onto a uniform grid with the median step.
    position_m : ndarray, shape (N,)
        Position [m].

    Returns
    -------
    frequency_rad_s : ndarray, shape (N//2 + 1,)
        Angular frequencies ``2 pi k / (N dt)`` [rad/s], starting at 0.
    amplitude_m : ndarray, shape (N//2 + 1,)
        Amplitude of the sinusoid at each frequency [m] (a sine of amplitude A on a bin
        shows A).
    """
    y, step = _uniform_signal(time_s, position_m)
    residual = detrend(y, type="linear")
    n = residual.size
    amplitude = np.abs(np.fft.rfft(residual)) / n
    amplitude[1:] *= 2.0
    if n % 2 == 0:
        amplitude[-1] /= 2.0  # the Nyquist bin has no mirror image
    frequency = 2.0 * math.pi * np.fft.rfftfreq(n, d=step)
    return frequency, amplitude


def dominant_frequency(time_s: np.ndarray, position_m: np.ndarray, min_frequency_rad_s: float = 0.0) -> float:
    """Frequency of the largest spectral line, DC excluded [rad/s].

    Parameters
    ----------
    time_s, position_m : ndarray, shape (N,)
        As for :func:`position_spectrum`.
    min_frequency_rad_s : float
        Only lines strictly above this frequency are considered (>= 0).

    Returns
    -------
    float
        The frequency [rad/s]; NaN when the detrended signal has no spectral content
        above ``min_frequency_rad_s`` (e.g. a table that never moved). The resolution is
        one bin, ``2 pi / (N dt)``.
    """
    if isinstance(min_frequency_rad_s, bool) or not isinstance(min_frequency_rad_s, (int, float)):
        raise SpectrumError(f"min_frequency_rad_s must be a number, got {min_frequency_rad_s!r}")
    if not (math.isfinite(min_frequency_rad_s) and min_frequency_rad_s >= 0):
        raise SpectrumError(f"min_frequency_rad_s must be finite and >= 0, got {min_frequency_rad_s!r}")
    frequency, amplitude = position_spectrum(time_s, position_m)
    candidates = frequency > max(min_frequency_rad_s, 0.0)
    candidates[0] = False
    if not np.any(candidates):
        raise SpectrumError(
            f"min_frequency_rad_s = {min_frequency_rad_s!r} is at or above the "
            f"highest frequency of the record, {frequency[-1]:.6g} rad/s"
        )
    masked = np.where(candidates, amplitude, -1.0)
    best = int(np.argmax(masked))
    scale = max(float(np.max(np.abs(position_m))), 1e-300)
    if amplitude[best] <= 1e-12 * scale:
        return float("nan")
    return float(frequency[best])


def plot_spectrum(
    time_s: np.ndarray,
    position_m: np.ndarray,
    path: Union[str, Path],
    title: str = "",
    min_frequency_rad_s: float = 0.0,
    max_frequency_rad_s: float = 0.0,
) -> Path:
    """Write a PNG like the paper's Fig. 1–2: position vs time above, spectrum below.

    Parameters
    ----------
    time_s, position_m : ndarray, shape (N,)
        The record [s], [m].
    path : str or Path
        Output PNG.
    title : str
        Figure title.
    min_frequency_rad_s : float
        Passed to :func:`dominant_frequency` (marked on the plot).
    max_frequency_rad_s : float
        Upper end of the spectrum axis [rad/s]; 0 shows up to 1000 rad/s (or Nyquist).

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frequency, amplitude = position_spectrum(time_s, position_m)
    dominant = dominant_frequency(time_s, position_m, min_frequency_rad_s)
    t = np.asarray(time_s, dtype=np.float64)
    figure, (upper, lower) = plt.subplots(2, 1, figsize=(7.0, 6.0))
    upper.plot(t - t[0], 1e3 * np.asarray(position_m, dtype=np.float64), lw=0.8)
    upper.set_xlabel("time [s]")
    upper.set_ylabel("position [mm]")
    upper.grid(True, alpha=0.3)
    lower.semilogx(frequency[1:], 1e6 * amplitude[1:], lw=0.8)
    if math.isfinite(dominant):
        lower.axvline(dominant, color="C3", ls="--", lw=0.8, label=f"dominant {dominant:.3g} rad/s")
        lower.legend(loc="upper right")
    upper_limit = max_frequency_rad_s if max_frequency_rad_s > 0 else min(frequency[-1], 1e3)
    lower.set_xlim(frequency[1], max(upper_limit, 2 * frequency[1]))
    lower.set_xlabel("angular frequency [rad/s]")
    lower.set_ylabel("amplitude of detrended position [µm]")
    lower.grid(True, which="both", alpha=0.3)
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
