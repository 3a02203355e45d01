"""The excitation of the frequency-response stage: a periodic multisine.

``u(t) = A sum_l cos(2 pi f_l t + phi_l)`` over ``L`` lines on the DFT bins of one period of
``N`` samples (``f_l = k_l / (N T)``, integer ``k_l``, log-spaced between the band's ends, each
bin once). Periodic in ``N`` samples, so a whole number of periods has no leakage and the
response at each line is its DFT bin; random phases, the draw of the lowest crest factor of
``tries`` (Pintelon & Schoukens, *System Identification: A Frequency Domain Approach*, ch. 5),
keep the peak current near ``sqrt(2)`` to 2 times the rms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Multisine", "design_multisine"]


@dataclass(frozen=True)
class Multisine:
    """One period of a multisine.

    Attributes
    ----------
    bins : ndarray of int, shape (L,)
        The excited DFT bins of a period.
    signal_a : ndarray, shape (N,)
        One period [A], zero mean.
    period_s : float
        The sample period T [s].
    """

    bins: np.ndarray
    signal_a: np.ndarray
    period_s: float

    @property
    def samples(self) -> int:
        return int(self.signal_a.size)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.bins / (self.samples * self.period_s)

    @property
    def rms_a(self) -> float:
        return float(np.sqrt(np.mean(self.signal_a**2)))

    @property
    def crest_factor(self) -> float:
        return float(np.max(np.abs(self.signal_a)) / self.rms_a)

    def periods(self, count: int) -> np.ndarray:
        """``count`` periods back to back [A]."""
        return np.tile(self.signal_a, count)


def design_multisine(
    samples: int,
    period_s: float,
    lines: int,
    min_hz: float,
    max_hz: float,
    rms_a: float,
    seed: int = 0,
    tries: int = 32,
) -> Multisine:
    """A multisine of ``lines`` log-spaced lines in ``[min_hz, max_hz]`` with rms ``rms_a``.

    Raises
    ------
    ValueError
        The band holds fewer than two bins of a period, or is outside (0, Nyquist).
    """
    resolution = 1.0 / (samples * period_s)
    low, high = max(1, int(math.ceil(min_hz / resolution))), int(math.floor(max_hz / resolution))
    if high >= samples // 2 or high - low < 1:
        raise ValueError(
            f"the band [{min_hz:g}, {max_hz:g}] Hz holds no two bins of a "
            f"{samples}-sample period at {1.0 / period_s:g} Hz"
        )
    bins = np.unique(np.round(np.geomspace(low, high, lines)).astype(int))
    rng = np.random.default_rng(seed)
    n = np.arange(samples)
    best = None
    for _ in range(tries):
        phases = rng.uniform(0.0, 2.0 * math.pi, bins.size)
        signal = np.cos(2.0 * math.pi * np.outer(n, bins) / samples + phases).sum(axis=1)
        crest = np.max(np.abs(signal)) / np.sqrt(np.mean(signal**2))
        if best is None or crest < best[0]:
            best = (crest, signal)
    signal = best[1] * (rms_a / np.sqrt(np.mean(best[1] ** 2)))
    return Multisine(bins, signal, float(period_s))
