"""Signal comparison: a candidate's traces against its baseline's, within a band.

The traces are the report's (:class:`hls_tools.report.RunSignals`): the position, velocity
and reference on the position stamps, the current on its own stamps. They are aligned by
stamp:

* ``stamp``: the runs share stamps (sim time: the lockstep simulator stamps sample k at
  ``k·Ts`` exactly, so two runs of a scenario have the same stamps). Samples with the same
  stamp (to the nanosecond) are compared; nothing is interpolated. Used when at least 99 %
  of the shorter run's stamps are also the other's.
* ``interpolated``: the stamps overlap but differ (a real-time run on the wall clock is
  never stamped twice alike): the candidate is interpolated linearly onto the baseline's
  stamps within the overlap.
* ``motion start``: the stamps do not overlap at all (two real-time runs at different times
  of day): each run's time is taken from its motion start (the step, or the start of the
  moving reference), then as ``interpolated``.

The verdict is the largest absolute difference against the band's ``abs``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .tolerances import SignalBand

__all__ = ["SignalComparison", "compare_signal", "signal_arrays"]

#: Share of the shorter run's stamps the other must have for an alignment by stamp.
EXACT_SHARE = 0.99


@dataclass(frozen=True)
class SignalComparison:
    """One signal of one run, compared.

    Attributes
    ----------
    name : str
        ``position_m``, ``velocity_m_s``, ``reference_m`` or ``current_a``.
    alignment : str
        ``stamp``, ``interpolated`` or ``motion start`` (module docstring).
    samples : int
        Samples compared.
    max_abs_difference : float
        ``max |candidate - baseline|`` over them (NaN with no sample).
    at_s : float
        Baseline stamp of that difference [s] (from its first sample).
    rms_difference : float
    outside : int
        Samples outside the band.
    band : SignalBand
    failed : bool
        More than ``band.abs`` anywhere, or nothing to compare.
    reason : str
    """

    name: str
    alignment: str
    samples: int
    max_abs_difference: float
    at_s: float
    rms_difference: float
    outside: int
    band: SignalBand
    failed: bool
    reason: str = ""


def signal_arrays(run, name: str) -> Tuple[np.ndarray, np.ndarray]:
    """``(stamps [s], values)`` of signal ``name`` of a :class:`~hls_tools.report.RunSignals`."""
    if name == "current_a":
        return run.current_time_s, run.current_a
    return run.time_s, getattr(run, name)


def _ns(t: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def compare_signal(
    name: str,
    baseline: Tuple[np.ndarray, np.ndarray],
    candidate: Tuple[np.ndarray, np.ndarray],
    band: SignalBand,
    motion_start_s: Tuple[Optional[float], Optional[float]] = (None, None),
) -> SignalComparison:
    """Compare one signal of two runs (see the module docstring).

    Parameters
    ----------
    name : str
    baseline, candidate : (ndarray, ndarray), shapes (N,), (N,) and (M,), (M,)
        Stamps [s] (non-decreasing) and values of each run.
    band : SignalBand
    motion_start_s : (float or None, float or None)
        Each run's motion start [s], for runs whose stamps do not overlap.
    """
    (tb, yb), (tc, yc) = baseline, candidate
    if tb.size == 0 or tc.size == 0:
        side = "baseline" if tb.size == 0 else "candidate"
        return SignalComparison(
            name,
            "none",
            0,
            float("nan"),
            float("nan"),
            float("nan"),
            0,
            band,
            True,
            f"the {side} has no {name}",
        )
    nb, nc = _ns(tb), _ns(tc)
    common, ib, ic = np.intersect1d(nb, nc, assume_unique=False, return_indices=True)
    if common.size >= EXACT_SHARE * min(nb.size, nc.size):
        alignment, t_ref, diff = "stamp", tb[ib], yc[ic] - yb[ib]
    else:
        shift_b = shift_c = 0.0
        alignment = "interpolated"
        if tc[-1] < tb[0] or tb[-1] < tc[0]:
            start_b, start_c = motion_start_s
            if start_b is None or start_c is None:
                return SignalComparison(
                    name,
                    "none",
                    0,
                    float("nan"),
                    float("nan"),
                    float("nan"),
                    0,
                    band,
                    True,
                    "the runs' stamps do not overlap and a run has no motion start to align on",
                )
            alignment, shift_b, shift_c = "motion start", start_b, start_c
        sb, sc = tb - shift_b, tc - shift_c
        inside = (sb >= sc[0]) & (sb <= sc[-1])
        t_ref = tb[inside]
        diff = np.interp(sb[inside], sc, yc) - yb[inside]
    if diff.size == 0:
        return SignalComparison(
            name,
            alignment,
            0,
            float("nan"),
            float("nan"),
            float("nan"),
            0,
            band,
            True,
            "no sample of the two runs overlaps",
        )
    magnitude = np.abs(diff)
    worst = int(np.argmax(magnitude))
    outside = int(np.count_nonzero(magnitude > band.abs))
    largest = float(magnitude[worst])
    failed = outside > 0
    reason = (
        (
            f"{outside} of {diff.size} samples differ by more than {band.abs:g} "
            f"(largest {largest:.4g} at {float(t_ref[worst] - tb[0]):.6g} s)"
        )
        if failed
        else ""
    )
    return SignalComparison(
        name,
        alignment,
        int(diff.size),
        largest,
        float(t_ref[worst] - tb[0]),
        float(np.sqrt(np.mean(diff**2))),
        outside,
        band,
        failed,
        reason,
    )
