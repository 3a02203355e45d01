"""Stage 3, the frequency response: a multisine at the current command during constant-velocity
passes under the holding loop, and the plant's FRF estimated from the closed-loop data.

Why a constant-velocity pass: the table keeps sliding one way, so the Coulomb friction is a
constant force and the plant is linear around the pass (the Stribeck drop is left behind:
the speed stays above ten Stribeck velocities, the multisine's velocity swing below half
the speed). Why the injected signal as reference: with feedback, the current and the
position both respond to the encoder's noise, and ``Y/U`` of the raw spectra would be biased
towards the controller's inverse. Their responses to the injected ``r`` are not: with
``S_ry`` and ``S_ru`` the cross spectra (``scipy.signal.csd``, one segment per multisine
period, rectangular window: the excitation is periodic, so no leakage),

    P(e^{jwT}) = S_r,dy(w) / S_r,u(w) / (1 - e^{-jwT})

where ``dy`` is the differenced position (the pass's ramp is a constant in it, the DC bin,
which carries no line) and the last factor undoes the difference. The coherences
``|S_ry|^2 / (S_rr S_yy)`` (``scipy.signal.coherence``) of the position and of the current say
how much of each response is the injected signal's; the spread of the per-period ratios
gives each line's standard error. The first period of each pass is the loop's transient
and is dropped, and so is a period the wall clock skipped a sample in (the command the
drive applied then is unknown: held by a drive that runs on its own clock, not run at all
by one that steps on each SYNC).

A sample without a measurement (a CANopen TPDO after its deadline: the command was held
and is known) costs its period only while two periods without such a gap remain: where a
measurement was late the bus may have been late with the command too. With fewer, the
missing positions are interpolated linearly between the known ends of each gap, which
assumes nothing of the other periods (around a late measurement the drive's cycle need not
be what it is elsewhere). :attr:`FrfEstimate.filled_samples` counts the positions filled in
the periods used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List

import numpy as np
from scipy import signal

from hls_common.axis import Axis

from .envelope import SafetyEnvelope
from .multisine import Multisine, design_multisine
from .plans import Plan, PlanBuilder
from .runner import StageRecord

__all__ = ["FrfEstimate", "FrfPlan", "estimate_frf", "fill_missing_positions", "frf_plan", "plan_excitation"]

_MIN_SPEED_OVER_STRIBECK = 10.0
_SWING_OVER_SPEED = 0.2  # rms velocity swing over the pass speed (3 sigma: 0.6 of it)
_STEADY_CURRENT_SHARE = 0.4  # of the envelope's current, at the pass speed
_PEAK_SHARE = 0.8  # steady current + 3 rms of the multisine, of the envelope's current
_MIN_COMPLETE_PERIODS = 2  # periods without a gap that suffice on their own (module docstring)


@dataclass(frozen=True)
class FrfPlan:
    """The pass speed [m/s], the multisine and the periods averaged per direction."""

    speed_m_s: float
    multisine: Multisine
    periods: int
    steady_current_a: float


def plan_excitation(
    friction: Dict[str, float],
    axis: Axis,
    envelope: SafetyEnvelope,
    settings,
    period_s: float,
    margin_m: float,
) -> FrfPlan:
    """Speed, amplitude and length of the passes, from the friction fit (module docstring).

    Raises
    ------
    ValueError
        No speed is both fast enough to leave the Stribeck drop behind and slow enough for
        the envelope's current, speed and window (the message says which bound).
    """
    k_f = axis.force_per_ampere_n_per_a
    fc, fv = friction["friction.coulomb_n"], friction["plant.viscous_friction_n_s_per_m"]
    ws = friction["friction.stribeck_velocity_m_s"]
    samples, periods = settings["frf.period_samples"], settings["frf.periods"]
    settle = settings["friction.settle_s"]

    def steady_current(speed: float) -> float:
        return (fc + fv * speed) / k_f

    def pass_length(speed: float, count: int) -> float:
        return speed * (settle + (count + 1) * samples * period_s)

    room = envelope.width_m - 2.0 * margin_m
    speed = settings["frf.speed_m_s"]
    slowest = _MIN_SPEED_OVER_STRIBECK * ws
    if speed == 0.0:
        by_current = (_STEADY_CURRENT_SHARE * envelope.current_a * k_f - fc) / fv
        by_travel = room / (settle + (periods + 1) * samples * period_s)
        speed = min(by_current, 0.5 * envelope.velocity_m_s, by_travel)
        if speed < slowest:
            if by_current < slowest or 0.5 * envelope.velocity_m_s < slowest:
                raise ValueError(
                    f"frf: a pass must run at least {slowest:.3g} m/s (10 Stribeck velocities), "
                    f"but the envelope allows {min(by_current, 0.5 * envelope.velocity_m_s):.3g} "
                    "m/s (40 % of envelope.current_a at the fitted friction, half of "
                    "envelope.velocity_m_s); raise them or set commission.frf.speed_m_s"
                )
            speed = slowest
    while periods > 2 and pass_length(speed, periods) > room:
        periods -= 1
    if pass_length(speed, periods) > room:
        raise ValueError(
            f"frf: a pass of {periods + 1} periods at {speed:.3g} m/s needs "
            f"{pass_length(speed, periods):.3g} m, the window has {room:.3g} m; "
            "widen envelope.travel_* or lower commission.frf.period_samples"
        )
    amplitude = settings["frf.amplitude_a"]
    steady = steady_current(speed)
    if amplitude == 0.0:
        by_swing = _SWING_OVER_SPEED * speed * fv / k_f
        by_peak = (_PEAK_SHARE * envelope.current_a - steady) / 3.0
        amplitude = min(by_swing, by_peak)
        if amplitude <= 0.0:
            raise ValueError(
                f"frf: the steady current {steady:.3g} A at {speed:.3g} m/s leaves "
                "no room for the multisine within envelope.current_a"
            )
    nyquist = 0.5 / period_s
    multisine = design_multisine(
        samples,
        period_s,
        settings["frf.lines"],
        settings["frf.min_frequency_hz"],
        settings["frf.max_frequency_fraction"] * nyquist,
        amplitude,
        seed=settings["frf.seed"],
    )
    return FrfPlan(float(speed), multisine, int(periods), float(steady))


def frf_plan(
    start_m: float, excitation: FrfPlan, envelope: SafetyEnvelope, settings, period_s: float, margin_m: float
) -> Plan:
    """To the low end of the window, a pass up and a pass down with the multisine, back."""
    builder = PlanBuilder("frf", start_m, period_s)
    speed = excitation.speed_m_s
    multisine = excitation.multisine
    settle = int(round(settings["friction.settle_s"] / period_s))
    length = (excitation.periods + 1) * multisine.samples
    distance = speed * (settle + length) * period_s
    low = envelope.travel_min_m + margin_m
    start = envelope.centre_m - 0.5 * distance
    builder.move_to(max(low, start), speed)
    builder.dwell(0.05)
    for direction in (1.0, -1.0):
        part = builder.ramp(
            direction * speed,
            (settle + length) * period_s,
            "frf",
            direction=direction,
            first=settle + multisine.samples,
            periods=excitation.periods,
        )
        builder.inject(part.start + settle, multisine.periods(excitation.periods + 1))
        builder.dwell(0.05)
    builder.move_to(start_m, speed)
    builder.dwell(0.05)
    return builder.build()


@dataclass(frozen=True)
class FrfEstimate:
    """The plant's measured frequency response at the multisine's lines.

    Attributes
    ----------
    frequency_hz : ndarray, shape (L,)
    position : ndarray of complex, shape (L,)
        Encoder position per current command, ``P(e^{jwT})`` [m/A].
    position_std : ndarray, shape (L,)
        Standard error of ``position`` (absolute) [m/A].
    coherence_position, coherence_current : ndarray, shape (L,)
        Coherence of the differenced position and of the current with the injected signal.
    period_s : float
    segments : int
        Multisine periods averaged.
    dropped_segments : int
        Periods left out (a sample skipped by the wall clock).
    filled_samples : int
        Positions without a measurement filled from the other periods, in the periods used
        (module docstring).
    """

    frequency_hz: np.ndarray
    position: np.ndarray
    position_std: np.ndarray
    coherence_position: np.ndarray
    coherence_current: np.ndarray
    period_s: float
    segments: int
    dropped_segments: int
    filled_samples: int = 0

    @property
    def omega_rad_s(self) -> np.ndarray:
        return 2.0 * math.pi * self.frequency_hz

    @property
    def velocity(self) -> np.ndarray:
        """The differenced encoder velocity per current, ``(1 - z^-1)/T P`` [m/s/A] (what a
        controller with the encoder's velocity sees)."""
        z = np.exp(1j * self.omega_rad_s * self.period_s)
        return self.position * (1.0 - 1.0 / z) / self.period_s

    def subset(self, mask: np.ndarray) -> "FrfEstimate":
        """The lines where ``mask`` is true."""
        return FrfEstimate(
            self.frequency_hz[mask],
            self.position[mask],
            self.position_std[mask],
            self.coherence_position[mask],
            self.coherence_current[mask],
            self.period_s,
            self.segments,
            self.dropped_segments,
            self.filled_samples,
        )

    def to_dict(self) -> Dict[str, List[float]]:
        return {
            "frequency_hz": self.frequency_hz.tolist(),
            "position_re_m_per_a": self.position.real.tolist(),
            "position_im_m_per_a": self.position.imag.tolist(),
            "position_std_m_per_a": self.position_std.tolist(),
            "coherence_position": self.coherence_position.tolist(),
            "coherence_current": self.coherence_current.tolist(),
        }


def fill_missing_positions(position: np.ndarray, command: np.ndarray) -> np.ndarray:
    """A pass's positions with the missing ones interpolated between the known ends of each gap.

    Parameters
    ----------
    position : ndarray, shape (S,)
        Positions, NaN where the drive gave no measurement.
    command : ndarray, shape (S,)
        The current commanded in the same periods; NaN where the period did not run (the
        wall clock skipped it): such a gap is not filled.

    Returns
    -------
    ndarray, shape (S,)
        The positions. A gap at either end, or one where ``command`` is NaN, stays NaN.
    """
    y = np.array(position, dtype=float)
    known = np.flatnonzero(np.isfinite(y))
    if known.size < 2:
        return y
    k = np.arange(y.size)
    fill = ~np.isfinite(y) & np.isfinite(command) & (k > known[0]) & (k < known[-1])
    y[fill] = np.interp(k[fill], known, y[known])
    return y


def _segments(record: StageRecord, multisine: Multisine):
    """``(r, dy, u)`` of every complete multisine period of the record, each shape (S, N),
    the periods dropped and the positions filled."""
    c = record.columns
    n = multisine.samples
    complete, gapped = [], []  # (r, dy, u, positions filled) per period
    dropped = 0
    for part in record.plan.parts_labelled("frf"):
        first = part.start + part.info["first"]
        measured = slice(first - 1, first + part.info["periods"] * n)
        raw = c["position_m"][measured]
        position = fill_missing_positions(raw, c["command_a"][measured])
        for index in range(part.info["periods"]):
            window = slice(index * n, (index + 1) * n + 1)
            y = position[window]
            u = c["command_a"][measured][window][1:]
            r = c["injection_a"][measured][window][1:]
            if y.size != n + 1 or not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
                dropped += 1
                continue
            filled = int(np.count_nonzero(~np.isfinite(raw[window][1:])))
            gap = not np.all(np.isfinite(raw[window]))  # the sample before counts: dy[0]
            (gapped if gap else complete).append((r, np.diff(y), u, filled))
    # A period with a gap is used only when fewer than two came without one: where a TPDO
    # was late the bus may have been late with the command too, which no fill can see.
    if len(complete) >= _MIN_COMPLETE_PERIODS:
        used, dropped = complete, dropped + len(gapped)
    else:
        used = complete + gapped
    if not used:
        raise ValueError("frf: no complete multisine period was measured")
    r_all, dy_all, u_all, filled_all = zip(*used)
    return np.array(r_all), np.array(dy_all), np.array(u_all), dropped, int(sum(filled_all))


def estimate_frf(record: StageRecord, multisine: Multisine) -> FrfEstimate:
    """The FRF of the measured passes (module docstring)."""
    r, dy, u, dropped, filled = _segments(record, multisine)
    n = multisine.samples
    fs = 1.0 / multisine.period_s
    # One segment per period, back to back: scipy.signal's averaged spectra over the periods.
    flat = {name: values.ravel() for name, values in (("r", r), ("dy", dy), ("u", u))}
    options = dict(fs=fs, window="boxcar", nperseg=n, noverlap=0, detrend=False, scaling="spectrum")
    _f, s_r_dy = signal.csd(flat["r"], flat["dy"], **options)
    _f, s_r_u = signal.csd(flat["r"], flat["u"], **options)
    _f, coh_dy = signal.coherence(
        flat["r"], flat["dy"], fs=fs, window="boxcar", nperseg=n, noverlap=0, detrend=False
    )
    _f, coh_u = signal.coherence(
        flat["r"], flat["u"], fs=fs, window="boxcar", nperseg=n, noverlap=0, detrend=False
    )
    bins = multisine.bins
    omega_t = 2.0 * math.pi * bins / n
    undo = 1.0 - np.exp(-1j * omega_t)
    response = s_r_dy[bins] / s_r_u[bins] / undo
    # The spread of the per-period estimates: each line's standard error.
    per_period = (np.fft.rfft(dy, axis=1)[:, bins] / np.fft.rfft(u, axis=1)[:, bins]) / undo
    segments = per_period.shape[0]
    spread = np.std(per_period, axis=0, ddof=1) if segments > 1 else np.abs(response)
    return FrfEstimate(
        bins / (n * multisine.period_s),
        response,
        spread / math.sqrt(segments),
        coh_dy[bins],
        coh_u[bins],
        multisine.period_s,
        segments,
        dropped,
        filled,
    )
