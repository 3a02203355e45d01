"""Spectrum tool (Fig. 1–2): FFT of the detrended position, on arrays and bags."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballscrew_sim.errors import SpectrumError
from ballscrew_sim.openloop import simulate_open_loop, sinusoidal_current
from ballscrew_sim.spectrum import dominant_frequency, plot_spectrum, position_spectrum


def on_bin_sine(n=2000, dt=1e-3, k=30, amplitude=2e-6, drift=1e-3):
    t = np.arange(n) * dt
    w = 2 * math.pi * k / (n * dt)
    return t, 0.05 + drift * t + amplitude * np.sin(w * t), w


def test_amplitude_and_frequency_of_a_sine_on_a_bin():
    t, y, w = on_bin_sine()
    frequency, amplitude = position_spectrum(t, y)
    assert frequency.shape == amplitude.shape == (1001,)
    assert frequency[1] == pytest.approx(2 * math.pi / 2.0)
    peak = int(np.argmax(amplitude[1:])) + 1
    assert frequency[peak] == pytest.approx(w)
    # The linear drift is removed; the sine keeps (almost) its amplitude.
    assert amplitude[peak] == pytest.approx(2e-6, rel=0.02)
    assert dominant_frequency(t, y) == pytest.approx(w)


def test_min_frequency_excludes_lower_lines():
    t = np.arange(4000) * 1e-3
    y = 1e-5 * np.sin(2 * math.pi * 1.0 * t) + 1e-6 * np.sin(2 * math.pi * 20.0 * t)
    assert dominant_frequency(t, y) == pytest.approx(2 * math.pi, rel=1e-9)
    assert dominant_frequency(t, y, min_frequency_rad_s=30.0) == pytest.approx(40 * math.pi, rel=1e-9)


def test_non_uniform_stamps_are_resampled():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.8e-3, 1.2e-3, 3000))
    w = 2 * math.pi * 7.0
    y = 3e-6 * np.sin(w * t)
    assert dominant_frequency(t, y) == pytest.approx(w, rel=0.05)


def test_flat_signal_has_no_dominant_frequency():
    t = np.arange(100) * 1e-4
    assert math.isnan(dominant_frequency(t, np.full(100, 0.05)))
    assert math.isnan(dominant_frequency(t, 0.05 + 1e-3 * t))  # a pure ramp detrends to zero


@pytest.mark.parametrize(
    "t, y, fragment",
    [
        (np.arange(3.0), np.zeros(3), "at least 4"),
        (np.arange(10.0), np.zeros(9), "equal lengths"),
        (np.arange(10.0)[::-1], np.zeros(10), "strictly increasing"),
        (np.arange(10.0), np.r_[np.zeros(9), np.nan], "position_m contains NaN"),
        (np.zeros((2, 5)), np.zeros((2, 5)), "1-D"),
    ],
)
def test_bad_signals(t, y, fragment):
    with pytest.raises(SpectrumError, match=fragment):
        position_spectrum(t, y)


def test_bad_min_frequency():
    t, y, _ = on_bin_sine()
    for bad in (-1.0, math.nan, "10"):
        with pytest.raises(SpectrumError, match="min_frequency_rad_s"):
            dominant_frequency(t, y, bad)
    with pytest.raises(SpectrumError, match="highest frequency"):
        dominant_frequency(t, y, 1e9)


def test_open_loop_sine_run_shows_its_input_frequency(params):
    """A sinusoidal current of w gives a stick-slip-shaped position whose line is at w."""
    w = 10.0
    duration = 2 * math.pi / w * 5  # whole periods: w falls on a bin
    run = simulate_open_loop(params, sinusoidal_current(0.4, w, duration, params.control_period_s))
    assert dominant_frequency(run["time_s"], run["true_position_m"]) == pytest.approx(w, rel=1e-3)
    assert dominant_frequency(run["time_s"], run["position_m"]) == pytest.approx(w, rel=1e-3)


def test_plot_writes_a_png(tmp_path):
    t, y, _ = on_bin_sine()
    path = plot_spectrum(t, y, tmp_path / "sub" / "spectrum.png", "test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000


def test_closed_loop_ramp_stick_slip_frequency_matches_the_breakaway_rate(params):
    """Ready for the Case-1 ramp: integral action + Stribeck friction hunt on a slow ramp;
    the spectrum's line sits at the stick-slip rate (breakaways per second)."""
    from ballscrew_sim.plant import BallscrewPlant

    ts, n = params.control_period_s, 20000
    plant = BallscrewPlant(params)
    t = np.arange(n) * ts
    reference = params.initial_position_m + 1e-4 * t  # 0.1 mm/s
    position, stuck, integral = np.empty(n), np.empty(n, bool), 0.0
    for k in range(n):
        measured, _ = plant.measure()
        position[k], stuck[k] = plant.position_m, plant.stuck
        error = reference[k] - measured
        integral += error * ts
        plant.advance(2000.0 * (error + 10.0 * integral))
    window = t >= 0.5
    breakaways = np.count_nonzero(~stuck[1:] & stuck[:-1] & window[1:])
    assert breakaways > 10  # it does stick-slip
    rate_rad_s = 2 * math.pi * breakaways / (t[window][-1] - t[window][0])
    error = reference - position
    assert dominant_frequency(t[window], error[window]) == pytest.approx(rate_rad_s, rel=0.15)
    assert dominant_frequency(t[window], position[window]) == pytest.approx(rate_rad_s, rel=0.15)
