"""Step, ramp, current and stick-slip metrics of a positioning run: pure functions on arrays.

All inputs are 1-D float arrays on one time base (use :func:`zero_order_hold` to bring a
reference or a current sampled elsewhere onto the position stamps). Units: s, m, m/s, A.
The definitions (also in src/hls_controller/README.md, "Recording and reports"):

Step (relative to the first step of the reference: start ``t0``, from ``r0`` to ``r_f``,
size ``Δr = r_f - r0``; the window runs from ``t0`` to the next change of the reference or
the end of the record)

- overshoot_pct: ``100 · max(0, max_t sgn(Δr)·(y - r_f)) / |Δr|``; relative to the commanded
  final value, so a response that stops short has 0 % overshoot and a steady-state error.
- settling_time_s: time from ``t0`` to the first sample after which ``|y - r_f|`` stays
  within ``settling_band · |Δr|`` (default 2 %) to the end of the window; NaN if the last
  sample is outside.
- time_within_tolerance_s: the same with an absolute band ``tolerance_m`` (default 1 µm).
- rise_time_s: 10 % to 90 % of ``Δr`` (first crossings); NaN if 90 % is never reached.
- steady_state_error_m: ``r_f - mean(y)`` over the last ``steady_state_window_s`` of the window
  (default: the last 10 % of the window).
- iae: ``∫ |r - y| dt`` from ``t0`` to the end of the window [m·s] (trapezoidal rule).

Tracking (ramp or any moving reference; the reference moves from ``t_start`` to ``t_end``)

- tracking error ``e = r - y`` over ``[t_start + transient_s, t_end]``;
  tracking_error_p2p_m = ``max e - min e``, plus rms, mean and max |e|.
- stick-slip events: runs of samples with ``|v| <= stop_velocity_m_s`` (the true velocity
  is exactly 0 while the table sticks) that last at least ``min_dwell_s`` (default 2 ms),
  start at or after ``t_start`` and end with a breakaway (|v| above the threshold again) at
  or before ``t_end``. The table at rest before the reference starts is not an event.
- dominant frequency: ``ballscrew_sim.spectrum.dominant_frequency`` of the tracking error
  over the analysis window [rad/s].

Current (after ``t0``)

- peak_current_a: the signed value of largest magnitude;
- breakaway_peak_current_a: the same within ``breakaway_window_s`` after ``t0`` (the
  pulse that breaks static friction away at the rising moment, Fig. 9/13 of the paper).

Hold (the final stretch at a constant reference: from the last change of the reference,
``t_last``, to the last position sample, ``t_N``; a step's hold starts at the step)

- hold window: ``[t_N - hold_window_s, t_N]``, by default the second half of the hold,
  ``[t_last + (t_N - t_last) / 2, t_N]``, so that the transient after the last change is
  left out; none (the metric is NaN/null) when the reference moves up to the end, as a
  ramp recorded to its end does, or when the window holds fewer than 2 current samples.
- hold_current_p2p_a: ``max i - min i`` of the motor current over the hold window [A]: the
  current a controller spends holding still. A loop that hunts (an integrator against
  static friction: stick, wind up, slip past the target, stick again) shows a sawtooth
  here whose peak-to-peak value this is; a settled loop holds a constant current (p2p ≈ 0).

Positioning at rest (the final hold, from the last change of the reference ``t_last`` to the
end; the reference must rest there)

- settled: the table ends inside ``±tolerance_m`` and stays there from some instant on
  (``time_within_tolerance_s`` of that hold is finite).
- stick phases: runs of ``|v| <= stop_velocity_m_s`` of at least ``min_dwell_s`` after
  ``t_last``; each has the error ``e_j = r - y`` at its start (the table rests).
- reversals: consecutive stick phases whose errors have opposite signs, counted from the
  first entry into the band (the first sample with ``|e| <= tolerance_m`` after ``t_last``;
  from ``t_last`` if there is none). A stick-slip limit cycle of integral action against
  stiction (hunting) sticks on alternate sides of the target: slip past it, stick, wind up,
  slip back.
- hunting: at least ``min_reversals`` (2) reversals, and one of them inside the hold window
  (the second half of the hold), so that a loop that converged by a few reversals early and
  rests since is not hunting. Its amplitude is half the peak-to-peak of the reversing
  phases' errors; its period twice the median time between reversals (one cycle has two).
- positioning_state: ``hunting`` if it hunts, else ``settled`` if settled, else ``stuck``
  (it rests outside the band: the residual error ``final_error_m``).
- hold_error_max_abs_m: ``max |r - y|`` over the hold window, which a mean over the tail
  (``steady_state_error_m``) averages away for a hunting run.

Over many runs (a sweep's plants), :func:`settling_statistics` gives the fraction that
settle and stay, and the median, 95th percentile and worst of their settled times, a run
that never settles counting as the worst (infinite).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from hls_common.errors import HlsError
from hls_common.validation import positive_real

__all__ = [
    "MetricError",
    "StepEvent",
    "StepMetrics",
    "TrackingMetrics",
    "StickSlipEvent",
    "CurrentMetrics",
    "zero_order_hold",
    "classify_reference",
    "detect_step",
    "reference_motion_interval",
    "step_metrics",
    "tracking_metrics",
    "stick_slip_events",
    "tracking_error_frequency",
    "current_metrics",
    "residual_error_counts",
    "iae",
    "final_hold_window",
    "hold_current_p2p",
    "PositioningMetrics",
    "positioning_metrics",
    "POSITIONING_STATES",
    "settling_statistics",
    "SettlingStatistics",
    "DEFAULT_REFERENCE_TOLERANCE_M",
]

#: Values of :attr:`PositioningMetrics.positioning_state`.
POSITIONING_STATES = ("settled", "stuck", "hunting")

#: Changes of the reference below this are numerical noise, not motion [m].
DEFAULT_REFERENCE_TOLERANCE_M = 1e-12


class MetricError(HlsError):
    """Invalid input to a metric; the message names the argument."""


class _Record:
    """What every metrics record gives: its fields as a dict (``metrics.json``)."""

    def as_dict(self) -> Dict[str, Any]:
        return asdict(self)


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


def _series(name: str, values: Any, length: Optional[int] = None) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise MetricError(f"{name} must be 1-D, got shape {array.shape}")
    if length is not None and array.size != length:
        raise MetricError(f"{name} must have {length} samples like time_s, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise MetricError(f"{name} contains NaN or inf")
    return array


def _time(time_s: Any, minimum: int = 2) -> np.ndarray:
    t = _series("time_s", time_s)
    if t.size < minimum:
        raise MetricError(f"time_s needs at least {minimum} samples, got {t.size}")
    if np.any(np.diff(t) < 0):
        raise MetricError("time_s must be non-decreasing")
    return t


def _metric_error(name: str, message: str) -> MetricError:
    return MetricError(f"{name} {message}")


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    return positive_real(name, value, allow_zero=allow_zero, error=_metric_error)


# --------------------------------------------------------------------------------------
# Resampling and reference analysis
# --------------------------------------------------------------------------------------


def zero_order_hold(sample_time_s: Any, time_s: Any, values: Any) -> np.ndarray:
    """Values of a piecewise-constant signal at other times.

    Parameters
    ----------
    sample_time_s : ndarray, shape (M,)
        Times at which the signal took ``values`` [s], non-decreasing.
    time_s : ndarray, shape (N,)
        Times to evaluate at [s].
    values : ndarray, shape (M,)

    Returns
    -------
    ndarray, shape (N,)
        The latest value with ``sample_time_s <= t``; before the first sample, the first
        value (a reference is taken to hold its first value back to the start).
    """
    ts = _series("sample_time_s", sample_time_s)
    v = _series("values", values, ts.size)
    t = _series("time_s", time_s)
    if ts.size == 0:
        raise MetricError("sample_time_s is empty")
    if np.any(np.diff(ts) < 0):
        raise MetricError("sample_time_s must be non-decreasing")
    index = np.searchsorted(ts, t, side="right") - 1
    return v[np.clip(index, 0, ts.size - 1)]


def _moving(reference: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Per interval k (between samples k and k+1): does the reference change?"""
    return np.abs(np.diff(reference)) > tolerance_m


def classify_reference(
    time_s: Any, reference_m: Any, tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M
) -> str:
    """``'constant'``, ``'step'``, ``'ramp'`` or ``'other'`` (e.g. a sine).

    A step: one jump carries at least half of the reference's total variation. A ramp:
    monotonic and gradual. Anything else moving: ``'other'``.
    """
    t = _time(time_s)
    r = _series("reference_m", reference_m, t.size)
    tolerance_m = _positive("tolerance_m", tolerance_m, allow_zero=True)
    steps = np.diff(r)
    variation = float(np.sum(np.abs(steps)))
    if variation <= tolerance_m:
        return "constant"
    if float(np.max(np.abs(steps))) >= 0.5 * variation:
        return "step"
    significant = steps[np.abs(steps) > tolerance_m]
    if np.all(significant > 0) or np.all(significant < 0):
        return "ramp"
    return "other"


@dataclass(frozen=True)
class StepEvent:
    """The first step of a reference: at ``start_time_s`` from ``initial_m`` to ``final_m``.

    ``start_index`` is the first sample at the new value; ``end_index`` the first sample
    after it where the reference changes again (or N).
    """

    start_time_s: float
    initial_m: float
    final_m: float
    start_index: int
    end_index: int

    @property
    def size_m(self) -> float:
        return self.final_m - self.initial_m


def detect_step(
    time_s: Any, reference_m: Any, tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M
) -> StepEvent:
    """Locate the first step of ``reference_m``.

    Raises
    ------
    MetricError
        The reference never changes by more than ``tolerance_m``.
    """
    t = _time(time_s)
    r = _series("reference_m", reference_m, t.size)
    tolerance_m = _positive("tolerance_m", tolerance_m, allow_zero=True)
    departed = np.flatnonzero(np.abs(r - r[0]) > tolerance_m)
    if departed.size == 0:
        raise MetricError(f"reference_m has no step: it stays within {tolerance_m:g} m of {r[0]:g} m")
    start = int(departed[0])
    final = float(r[start])
    changed = np.flatnonzero(np.abs(r[start:] - final) > tolerance_m)
    end = start + int(changed[0]) if changed.size else t.size
    return StepEvent(float(t[start]), float(r[0]), final, start, end)


def reference_motion_interval(
    time_s: Any, reference_m: Any, tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M
) -> Tuple[float, float]:
    """``(t_start, t_end)``: first and last sample times around reference changes.

    ``t_start`` is the last sample before the first change (the reference starts moving
    right after it) and ``t_end`` the first sample after the last change.
    """
    t = _time(time_s)
    r = _series("reference_m", reference_m, t.size)
    moving = np.flatnonzero(_moving(r, _positive("tolerance_m", tolerance_m, allow_zero=True)))
    if moving.size == 0:
        raise MetricError("reference_m never moves")
    return float(t[moving[0]]), float(t[moving[-1] + 1])


def iae(time_s: Any, error: Any) -> float:
    """Integral of the absolute error ``∫ |e| dt`` (trapezoidal rule) [unit of e · s]."""
    t = _time(time_s)
    e = np.abs(_series("error", error, t.size))
    return float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)))


# --------------------------------------------------------------------------------------
# Step response
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepMetrics(_Record):
    """Step-response metrics (see the module docstring for the definitions)."""

    step_start_s: float
    step_size_m: float
    final_reference_m: float
    overshoot_pct: float
    overshoot_m: float
    settling_time_s: float
    settling_band: float
    rise_time_s: float
    time_within_tolerance_s: float
    tolerance_m: float
    steady_state_error_m: float
    iae: float
    final_position_m: float


def _settle_time(t: np.ndarray, outside: np.ndarray, t0: float) -> float:
    """Time from t0 to the first sample after the last one outside the band; NaN if the
    record ends outside."""
    if not outside.any():
        return float(t[0] - t0)
    last = int(np.flatnonzero(outside)[-1])
    if last == outside.size - 1:
        return math.nan
    return float(t[last + 1] - t0)


def _first_crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    hit = np.flatnonzero(progress >= level)
    return float(t[hit[0]]) if hit.size else math.nan


def step_metrics(
    time_s: Any,
    position_m: Any,
    reference_m: Any,
    *,
    settling_band: float = 0.02,
    tolerance_m: float = 1e-6,
    steady_state_window_s: Optional[float] = None,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
) -> StepMetrics:
    """Metrics of the response ``position_m`` to the first step of ``reference_m``.

    Parameters
    ----------
    time_s, position_m, reference_m : ndarray, shape (N,)
        Sample times [s], position [m] and the reference on the same times [m].
    settling_band : float
        Relative band for the settling time (0.02 = ±2 % of the step size).
    tolerance_m : float
        Absolute band for ``time_within_tolerance_s`` [m] (default 1 µm).
    steady_state_window_s : float, optional
        Length of the averaging window at the end [s]; default 10 % of the step window.
    reference_tolerance_m : float
        Reference changes below this are ignored [m].

    Raises
    ------
    MetricError
        Bad arrays or parameters; a reference without a step.
    """
    t = _time(time_s)
    y = _series("position_m", position_m, t.size)
    r = _series("reference_m", reference_m, t.size)
    band = _positive("settling_band", settling_band)
    tolerance_m = _positive("tolerance_m", tolerance_m)
    event = detect_step(t, r, reference_tolerance_m)
    window = slice(event.start_index, event.end_index)
    tw, yw, rw = t[window], y[window], r[window]
    size = event.size_m
    direction = math.copysign(1.0, size)
    excess = direction * (yw - event.final_m)
    overshoot_m = max(0.0, float(np.max(excess)))
    span = float(tw[-1] - tw[0])
    if steady_state_window_s is None:
        steady_window = 0.1 * span
    else:
        steady_window = _positive("steady_state_window_s", steady_state_window_s)
    tail = tw >= tw[-1] - steady_window
    progress = direction * (yw - event.initial_m) / abs(size)
    t10 = _first_crossing(tw, progress, 0.1)
    t90 = _first_crossing(tw, progress, 0.9)
    deviation = np.abs(yw - event.final_m)
    integral = iae(tw, rw - yw) if tw.size >= 2 else 0.0
    return StepMetrics(
        step_start_s=event.start_time_s,
        step_size_m=size,
        final_reference_m=event.final_m,
        overshoot_pct=100.0 * overshoot_m / abs(size),
        overshoot_m=overshoot_m,
        settling_time_s=_settle_time(tw, deviation > band * abs(size), event.start_time_s),
        settling_band=band,
        rise_time_s=t90 - t10 if math.isfinite(t90) else math.nan,
        time_within_tolerance_s=_settle_time(tw, deviation > tolerance_m, event.start_time_s),
        tolerance_m=tolerance_m,
        steady_state_error_m=float(event.final_m - np.mean(yw[tail])),
        iae=integral,
        final_position_m=float(yw[-1]),
    )


# --------------------------------------------------------------------------------------
# Tracking (ramp)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingMetrics(_Record):
    """Tracking-error metrics over ``[analysis_start_s, analysis_end_s]``."""

    motion_start_s: float
    motion_end_s: float
    analysis_start_s: float
    analysis_end_s: float
    reference_speed_m_s: float
    tracking_error_p2p_m: float
    tracking_error_rms_m: float
    tracking_error_mean_m: float
    tracking_error_max_abs_m: float
    iae: float


def _analysis_window(
    t: np.ndarray, r: np.ndarray, transient_s: float, reference_tolerance_m: float
) -> Tuple[float, float, np.ndarray]:
    start, end = reference_motion_interval(t, r, reference_tolerance_m)
    mask = (t >= start + transient_s) & (t <= end)
    if np.count_nonzero(mask) < 2:
        raise MetricError(
            f"transient_s = {transient_s:g} s leaves fewer than 2 samples of the "
            f"moving reference ({start:g} s to {end:g} s)"
        )
    return start, end, mask


def tracking_metrics(
    time_s: Any,
    position_m: Any,
    reference_m: Any,
    *,
    transient_s: float = 0.1,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
) -> TrackingMetrics:
    """Tracking error ``r - y`` of a moving reference after a transient window.

    Parameters
    ----------
    time_s, position_m, reference_m : ndarray, shape (N,)
    transient_s : float
        Time after the reference starts moving that is left out [s] (>= 0).

    Raises
    ------
    MetricError
        Bad arrays; a reference that never moves; a transient longer than the motion.
    """
    t = _time(time_s)
    y = _series("position_m", position_m, t.size)
    r = _series("reference_m", reference_m, t.size)
    transient_s = _positive("transient_s", transient_s, allow_zero=True)
    start, end, mask = _analysis_window(t, r, transient_s, reference_tolerance_m)
    e = (r - y)[mask]
    tm = t[mask]
    moving = (t >= start) & (t <= end)
    speed = float((r[moving][-1] - r[moving][0]) / (end - start)) if end > start else math.nan
    after_start = t >= start
    return TrackingMetrics(
        motion_start_s=start,
        motion_end_s=end,
        analysis_start_s=float(tm[0]),
        analysis_end_s=float(tm[-1]),
        reference_speed_m_s=speed,
        tracking_error_p2p_m=float(np.max(e) - np.min(e)),
        tracking_error_rms_m=float(np.sqrt(np.mean(e**2))),
        tracking_error_mean_m=float(np.mean(e)),
        tracking_error_max_abs_m=float(np.max(np.abs(e))),
        iae=iae(t[after_start], (r - y)[after_start]),
    )


@dataclass(frozen=True)
class StickSlipEvent:
    """One stop of the table and its breakaway.

    Attributes
    ----------
    stop_s : float
        First sample with ``|v| <= stop_velocity_m_s`` [s].
    breakaway_s : float
        First sample moving again [s].
    position_m : float
        Where it stuck [m] (NaN when no position was given).
    """

    stop_s: float
    breakaway_s: float
    position_m: float

    @property
    def dwell_s(self) -> float:
        return self.breakaway_s - self.stop_s


def _runs(flags: np.ndarray) -> List[Tuple[int, int]]:
    """``[start, end)`` index ranges of consecutive True values."""
    padded = np.concatenate(([False], flags, [False])).astype(np.int8)
    edges = np.diff(padded)
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def stick_slip_events(
    time_s: Any,
    velocity_m_s: Any,
    reference_m: Any,
    *,
    stop_velocity_m_s: float = 1e-7,
    min_dwell_s: float = 2e-3,
    position_m: Any = None,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
    min_lag_m: float = 0.0,
) -> List[StickSlipEvent]:
    """Stops of the table followed by breakaways while the reference moves.

    Parameters
    ----------
    time_s, velocity_m_s, reference_m : ndarray, shape (N,)
        Sample times [s], true table velocity [m/s], reference on the same times [m].
    stop_velocity_m_s : float
        ``|v|`` at or below this counts as stopped [m/s] (>= 0; the simulator's stuck
        velocity is exactly 0).
    min_dwell_s : float
        Shortest stop that counts [s] (> 0), measured from the first stopped sample to the
        breakaway sample.
    position_m : ndarray, shape (N,), optional
        Position, to report where the table stuck.
    min_lag_m : float
        Shortest distance the reference must move during the stop [m] (>= 0). A stop the
        reference outruns by less than this (a sub-micrometre pause of a stiff loop at
        encoder level) is not a stick-slip event.

    Returns
    -------
    list of StickSlipEvent
        In time order.
    """
    t = _time(time_s)
    v = _series("velocity_m_s", velocity_m_s, t.size)
    r = _series("reference_m", reference_m, t.size)
    y = _series("position_m", position_m, t.size) if position_m is not None else None
    stop_velocity_m_s = _positive("stop_velocity_m_s", stop_velocity_m_s, allow_zero=True)
    min_dwell_s = _positive("min_dwell_s", min_dwell_s)
    min_lag_m = _positive("min_lag_m", min_lag_m, allow_zero=True)
    try:
        start, end = reference_motion_interval(t, r, reference_tolerance_m)
    except MetricError:
        return []
    events = []
    for first, stop_end in _runs(np.abs(v) <= stop_velocity_m_s):
        if stop_end >= t.size:
            continue  # still stuck at the end of the record: no breakaway
        stop_s, breakaway_s = float(t[first]), float(t[stop_end])
        if stop_s < start or breakaway_s > end or breakaway_s - stop_s < min_dwell_s:
            continue
        if abs(r[stop_end] - r[first]) < min_lag_m:
            continue
        events.append(StickSlipEvent(stop_s, breakaway_s, float(y[first]) if y is not None else math.nan))
    return events


def tracking_error_frequency(
    time_s: Any,
    position_m: Any,
    reference_m: Any,
    *,
    transient_s: float = 0.1,
    min_frequency_rad_s: float = 1.0,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
) -> float:
    """Dominant angular frequency of the tracking error after the transient [rad/s].

    Applies ``ballscrew_sim.spectrum.dominant_frequency`` (linear detrend, FFT, largest
    line above ``min_frequency_rad_s``) to ``r - y`` over the analysis window of
    :func:`tracking_metrics`. NaN when the error has no spectral content there.
    """
    from ballscrew_sim.spectrum import dominant_frequency
    from ballscrew_sim.errors import SpectrumError

    t = _time(time_s)
    y = _series("position_m", position_m, t.size)
    r = _series("reference_m", reference_m, t.size)
    transient_s = _positive("transient_s", transient_s, allow_zero=True)
    min_frequency_rad_s = _positive("min_frequency_rad_s", min_frequency_rad_s, allow_zero=True)
    _start, _end, mask = _analysis_window(t, r, transient_s, reference_tolerance_m)
    tm, e = t[mask], (r - y)[mask]
    keep = np.concatenate(([True], np.diff(tm) > 0))  # the spectrum needs increasing stamps
    try:
        return float(dominant_frequency(tm[keep], e[keep], min_frequency_rad_s))
    except SpectrumError as err:
        raise MetricError(f"dominant frequency of the tracking error: {err}") from None


# --------------------------------------------------------------------------------------
# Current
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CurrentMetrics(_Record):
    """Motor current after the start of the motion (see the module docstring)."""

    peak_current_a: float
    peak_current_time_s: float
    breakaway_peak_current_a: float
    breakaway_peak_time_s: float
    breakaway_window_s: float
    rms_current_a: float


def _signed_peak(t: np.ndarray, i: np.ndarray) -> Tuple[float, float]:
    k = int(np.argmax(np.abs(i)))
    return float(i[k]), float(t[k])


def current_metrics(
    time_s: Any, current_a: Any, start_time_s: float, *, breakaway_window_s: float = 0.02
) -> CurrentMetrics:
    """Peak and breakaway-pulse current after ``start_time_s``.

    Parameters
    ----------
    time_s, current_a : ndarray, shape (N,)
        Times [s] and motor current [A].
    start_time_s : float
        Start of the motion (step or ramp start) [s].
    breakaway_window_s : float
        Length of the window after ``start_time_s`` searched for the breakaway pulse [s].

    Raises
    ------
    MetricError
        Bad arrays; no sample at or after ``start_time_s``.
    """
    t = _time(time_s, minimum=1)
    i = _series("current_a", current_a, t.size)
    if isinstance(start_time_s, bool) or not math.isfinite(float(start_time_s)):
        raise MetricError(f"start_time_s must be a finite number, got {start_time_s!r}")
    window = _positive("breakaway_window_s", breakaway_window_s)
    after = t >= start_time_s
    if not after.any():
        raise MetricError(f"current_a has no sample at or after start_time_s = {start_time_s:g} s")
    peak, peak_t = _signed_peak(t[after], i[after])
    pulse = after & (t <= start_time_s + window)
    pulse_peak, pulse_t = _signed_peak(t[pulse], i[pulse])
    return CurrentMetrics(peak, peak_t, pulse_peak, pulse_t, window, float(np.sqrt(np.mean(i[after] ** 2))))


# --------------------------------------------------------------------------------------
# Hold
# --------------------------------------------------------------------------------------


def final_hold_window(
    time_s: Any,
    reference_m: Any,
    *,
    hold_window_s: Optional[float] = None,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
) -> Tuple[float, float]:
    """``(start_s, end_s)`` of the hold window at the end of a record (module docstring).

    Parameters
    ----------
    time_s, reference_m : ndarray, shape (N,)
        Position sample times [s] and the reference on them [m].
    hold_window_s : float, optional
        Length of the window, ending at the last sample [s] (> 0, at most the hold's
        length); default: the second half of the hold.
    reference_tolerance_m : float
        Reference changes below this are ignored [m].

    Raises
    ------
    MetricError
        Bad arrays; a reference that never moves (no last change); one that is still
        moving at the last sample (no hold); ``hold_window_s`` longer than the hold.
    """
    t = _time(time_s)
    r = _series("reference_m", reference_m, t.size)
    _start, last_change = reference_motion_interval(
        t, r, _positive("reference_tolerance_m", reference_tolerance_m, allow_zero=True)
    )
    end = float(t[-1])
    if last_change >= end:
        raise MetricError(
            f"reference_m still changes at the last sample ({end:g} s): the record ends without a hold"
        )
    if hold_window_s is None:
        return last_change + 0.5 * (end - last_change), end
    length = _positive("hold_window_s", hold_window_s)
    if length > end - last_change:
        raise MetricError(
            f"hold_window_s = {length:g} s is longer than the hold ({last_change:g} s to {end:g} s)"
        )
    return end - length, end


def hold_current_p2p(current_time_s: Any, current_a: Any, start_s: float, end_s: float) -> float:
    """Peak-to-peak motor current ``max i - min i`` over ``[start_s, end_s]`` [A].

    Parameters
    ----------
    current_time_s, current_a : ndarray, shape (M,)
        Current sample times [s] and values [A].
    start_s, end_s : float
        The window, e.g. from :func:`final_hold_window` [s].

    Raises
    ------
    MetricError
        Bad arrays; a window with fewer than 2 current samples.
    """
    t = _time(current_time_s, minimum=1)
    i = _series("current_a", current_a, t.size)
    inside = (t >= start_s) & (t <= end_s)
    if np.count_nonzero(inside) < 2:
        raise MetricError(
            f"current_a has {np.count_nonzero(inside)} sample(s) in the hold "
            f"window {start_s:g} s to {end_s:g} s; at least 2 are needed"
        )
    return float(np.max(i[inside]) - np.min(i[inside]))


def residual_error_counts(
    final_reference_m: float, encoder_position_m: float, encoder_resolution_m: float = 1e-7
) -> int:
    """Final position error in encoder counts, ``round((r_f - y_enc) / resolution)``."""
    resolution = _positive("encoder_resolution_m", encoder_resolution_m)
    for name, value in (("final_reference_m", final_reference_m), ("encoder_position_m", encoder_position_m)):
        if isinstance(value, bool) or not math.isfinite(float(value)):
            raise MetricError(f"{name} must be a finite number, got {value!r}")
    return int(round((float(final_reference_m) - float(encoder_position_m)) / resolution))


# --------------------------------------------------------------------------------------
# Positioning at rest: settled, stuck or hunting
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PositioningMetrics(_Record):
    """How a run ends at a resting reference (see the module docstring).

    Attributes
    ----------
    positioning_state : {'settled', 'stuck', 'hunting'}
    settled : bool
        Inside ``±tolerance_m`` from some instant to the end.
    hunting : bool
    hunting_reversals : int
        Reversals of the stick phases' error after the first entry into the band.
    hunting_amplitude_m, hunting_period_s : float
        Of the limit cycle [m, s]; NaN when not hunting.
    final_error_m : float
        ``r - y`` at the last sample [m].
    hold_error_max_abs_m : float
        ``max |r - y|`` over the hold window [m].
    time_within_tolerance_s : float
        From the last change of the reference to the first sample after which ``|r - y|``
        stays within the band [s]; NaN if the record ends outside.
    """

    positioning_state: str
    settled: bool
    hunting: bool
    hunting_reversals: int
    hunting_amplitude_m: float
    hunting_period_s: float
    final_error_m: float
    hold_error_max_abs_m: float
    time_within_tolerance_s: float


def positioning_metrics(
    time_s: Any,
    position_m: Any,
    velocity_m_s: Any,
    reference_m: Any,
    *,
    tolerance_m: float = 1e-6,
    stop_velocity_m_s: float = 1e-7,
    min_dwell_s: float = 2e-3,
    min_reversals: int = 2,
    hold_window_s: Optional[float] = None,
    reference_tolerance_m: float = DEFAULT_REFERENCE_TOLERANCE_M,
) -> PositioningMetrics:
    """Settled, stuck or hunting at the final hold of a record (module docstring).

    Parameters
    ----------
    time_s, position_m, velocity_m_s, reference_m : ndarray, shape (N,)
        Sample times [s], position [m], velocity [m/s] (the true velocity, exactly 0 while
        the simulated table sticks; or a differenced encoder's) and the reference [m].
    tolerance_m : float
        Half-width of the positioning band [m] (> 0).
    stop_velocity_m_s, min_dwell_s : float
        What counts as a stick phase: ``|v| <= stop_velocity_m_s`` [m/s] (>= 0) for at least
        ``min_dwell_s`` [s] (> 0).
    min_reversals : int
        Reversals that make a limit cycle (>= 1).
    hold_window_s : float, optional
        The hold window (:func:`final_hold_window`): a reversal must fall inside it.

    Raises
    ------
    MetricError
        Bad arrays or parameters; a reference that never moves, or still moves at the end.
    """
    t = _time(time_s)
    y = _series("position_m", position_m, t.size)
    v = _series("velocity_m_s", velocity_m_s, t.size)
    r = _series("reference_m", reference_m, t.size)
    tolerance_m = _positive("tolerance_m", tolerance_m)
    stop_velocity_m_s = _positive("stop_velocity_m_s", stop_velocity_m_s, allow_zero=True)
    min_dwell_s = _positive("min_dwell_s", min_dwell_s)
    if (
        isinstance(min_reversals, bool)
        or not isinstance(min_reversals, (int, np.integer))
        or min_reversals < 1
    ):
        raise MetricError(f"min_reversals must be an integer >= 1, got {min_reversals!r}")
    window_start, _end = final_hold_window(
        t, r, hold_window_s=hold_window_s, reference_tolerance_m=reference_tolerance_m
    )
    _start, last_change = reference_motion_interval(t, r, reference_tolerance_m)
    hold = t >= last_change
    th, error = t[hold], (r - y)[hold]
    outside = np.abs(error) > tolerance_m
    time_within = _settle_time(th, outside, last_change)
    entered = np.flatnonzero(~outside)
    counted_from = float(th[entered[0]]) if entered.size else last_change
    # Stick phases of the hold, by their first sample (the table rests: its error then).
    # (A run still at rest at the end of the record counts whatever its length: it rests.)
    phases = [
        (float(th[a]), float(error[a]))
        for a, b in _runs(np.abs(v[hold]) <= stop_velocity_m_s)
        if th[a] >= counted_from and (b == th.size or th[b] - th[a] >= min_dwell_s)
    ]
    reversal_times: List[float] = []
    reversing: List[float] = []
    for (_t0, e0), (t1, e1) in zip(phases, phases[1:]):
        if e0 * e1 < 0.0:
            reversal_times.append(t1)
            reversing.extend((e0, e1))
    hunting = len(reversal_times) >= min_reversals and any(rt >= window_start for rt in reversal_times)
    settled = not math.isnan(time_within)
    window = th >= window_start
    return PositioningMetrics(
        positioning_state="hunting" if hunting else ("settled" if settled else "stuck"),
        settled=settled,
        hunting=hunting,
        hunting_reversals=len(reversal_times),
        hunting_amplitude_m=0.5 * (max(reversing) - min(reversing)) if hunting else math.nan,
        hunting_period_s=(2.0 * float(np.median(np.diff(reversal_times))) if hunting else math.nan),
        final_error_m=float(error[-1]),
        hold_error_max_abs_m=float(np.max(np.abs(error[window]))),
        time_within_tolerance_s=time_within,
    )


@dataclass(frozen=True)
class SettlingStatistics(_Record):
    """Settled times over many runs; a run that never settles counts as infinite.

    Attributes
    ----------
    runs : int
    settled_fraction : float
        Runs that settle and stay, over ``runs`` (NaN for none).
    median_s, p95_s, worst_s : float
        Of the settled times [s]; ``inf`` once the runs that never settle reach that rank.
    """

    runs: int
    settled_fraction: float
    median_s: float
    p95_s: float
    worst_s: float


def settling_statistics(times_s: Any) -> SettlingStatistics:
    """:class:`SettlingStatistics` of ``time_within_tolerance_s`` values (NaN or None: never).

    Parameters
    ----------
    times_s : array_like, shape (N,)
        One settled time per run [s]; NaN (or None) for a run that never settles and stays.
    """
    values = np.array([math.nan if x is None else float(x) for x in np.ravel(times_s)], dtype=np.float64)
    if values.size == 0:
        return SettlingStatistics(0, math.nan, math.nan, math.nan, math.nan)
    if np.any(values[np.isfinite(values)] < 0):
        raise MetricError("times_s must be >= 0 (or NaN for a run that never settles)")
    ranked = np.where(np.isnan(values), np.inf, values)
    # method="lower": a rank is a run's own time (an interpolation with inf is inf or NaN).
    return SettlingStatistics(
        runs=int(values.size),
        settled_fraction=float(np.mean(np.isfinite(ranked))),
        median_s=float(np.quantile(ranked, 0.5, method="lower")),
        p95_s=float(np.quantile(ranked, 0.95, method="higher")),
        worst_s=float(np.max(ranked)),
    )
