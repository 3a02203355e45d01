"""Metrics on analytic signals whose answers are computed here, independently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_tools import metrics as m

from .synthetic import second_order_step

DT = 1e-5


def _first_order(size, tau, t0, duration, initial=0.0, offset=0.0, dt=DT):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    tau_t = np.clip(t - t0, 0.0, None)
    r = np.where(t >= t0, initial + size, initial)
    y = initial + (size - offset) * (1.0 - np.exp(-tau_t / tau))
    return t, y, r


@pytest.mark.parametrize("zeta", [0.2, 0.45, 0.7])
@pytest.mark.parametrize("size", [1e-3, -2e-4])
def test_second_order_overshoot_and_settling(zeta, size):
    wn = 400.0
    run = second_order_step(zeta, wn, size, 0.01, DT, 0.25, initial_m=5e-3)
    result = m.step_metrics(run.time_s, run.position_m, run.reference_m)
    expected_pct = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert result.overshoot_pct == pytest.approx(expected_pct, rel=1e-4)
    assert result.step_start_s == pytest.approx(0.01)
    assert result.step_size_m == pytest.approx(size)
    # The settling time obeys its definition ...
    t_settle = 0.01 + result.settling_time_s
    band = 0.02 * abs(size)
    after = run.time_s >= t_settle - 1e-12
    assert np.all(np.abs(run.position_m[after] - run.reference_m[after]) <= band)
    before = np.flatnonzero(~after)[-1]
    assert abs(run.position_m[before] - run.reference_m[before]) > band
    # ... and is no later than where the exponential envelope enters the band.
    envelope = -math.log(0.02 * math.sqrt(1.0 - zeta**2)) / (zeta * wn)
    assert result.settling_time_s <= envelope + DT
    peak_time = math.pi / (wn * math.sqrt(1.0 - zeta**2))
    assert result.rise_time_s < peak_time
    assert result.steady_state_error_m == pytest.approx(0.0, abs=1e-6 * abs(size))


def test_first_order_rise_settling_iae_and_tolerance():
    size, tau, t0, duration = 1e-3, 5e-3, 0.02, 0.2
    t, y, r = _first_order(size, tau, t0, duration)
    result = m.step_metrics(t, y, r, settling_band=0.05, tolerance_m=1e-6)
    assert result.overshoot_pct == 0.0
    assert result.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2 * DT)
    assert result.settling_time_s == pytest.approx(tau * math.log(1 / 0.05), abs=2 * DT)
    assert result.time_within_tolerance_s == pytest.approx(tau * math.log(size / 1e-6), abs=2 * DT)
    span = duration - t0
    assert result.iae == pytest.approx(size * tau * (1.0 - math.exp(-span / tau)), rel=1e-6)
    assert result.final_reference_m == size


def test_steady_state_error_of_a_response_that_stops_short():
    t, y, r = _first_order(1e-3, 2e-3, 0.01, 0.1, offset=3e-6)
    result = m.step_metrics(t, y, r, steady_state_window_s=0.02)
    assert result.steady_state_error_m == pytest.approx(3e-6, rel=1e-6)
    assert result.overshoot_pct == 0.0
    assert math.isnan(result.time_within_tolerance_s)  # never within 1 µm
    assert math.isfinite(result.settling_time_s)  # but within 2 % of 1 mm


def test_step_window_ends_at_the_next_reference_change():
    t, y, r = _first_order(1e-3, 2e-3, 0.01, 0.1)
    r = np.where(t >= 0.06, 0.0, r)  # the reference returns: the step window ends there
    event = m.detect_step(t, r)
    assert event.end_index == int(np.flatnonzero(t >= 0.06)[0])
    result = m.step_metrics(t, y, r)
    assert result.final_position_m == pytest.approx(y[event.end_index - 1])


def test_classify_reference_and_motion_interval():
    t = np.linspace(0.0, 1.0, 1001)
    assert m.classify_reference(t, np.zeros_like(t)) == "constant"
    assert m.classify_reference(t, np.where(t >= 0.1, 1e-3, 0.0)) == "step"
    ramp = np.clip(t - 0.1, 0.0, None) * 1e-4
    assert m.classify_reference(t, ramp) == "ramp"
    assert m.classify_reference(t, 1e-4 * np.sin(10.0 * t)) == "other"
    start, end = m.reference_motion_interval(t, np.clip(ramp, 0.0, 0.5e-4))
    assert start == pytest.approx(0.1) and end == pytest.approx(0.6)


def test_zero_order_hold():
    held = m.zero_order_hold([0.0, 1.0, 2.0], [-1.0, 0.0, 0.5, 1.0, 1.99, 5.0], [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(held, [10.0, 10.0, 10.0, 20.0, 20.0, 30.0])


def test_tracking_metrics_and_dominant_frequency_of_a_sinusoidal_error():
    dt, t0, speed, c, a, w = 1e-4, 0.05, 1e-4, 2e-6, 0.5e-6, 40.0
    t = np.arange(int(3.0 / dt) + 1) * dt
    r = np.where(t >= t0, speed * (t - t0), 0.0)
    e = np.where(t >= t0, c + a * np.sin(w * t), 0.0)
    y = r - e
    result = m.tracking_metrics(t, y, r, transient_s=0.2)
    window = t >= t0 + 0.2
    assert result.analysis_start_s == pytest.approx(t0 + 0.2, abs=dt)
    assert result.tracking_error_p2p_m == pytest.approx(2 * a, rel=1e-4)
    assert result.tracking_error_mean_m == pytest.approx(c, rel=2e-2)
    assert result.tracking_error_rms_m == pytest.approx(math.sqrt(c**2 + a**2 / 2), rel=2e-2)
    assert result.reference_speed_m_s == pytest.approx(speed)
    assert result.iae == pytest.approx(np.trapezoid(np.abs(e[t >= t0]), t[t >= t0]), rel=1e-9)
    frequency = m.tracking_error_frequency(t, y, r, transient_s=0.2, min_frequency_rad_s=5.0)
    resolution = 2 * math.pi / (t[window][-1] - t[window][0])
    assert abs(frequency - w) <= resolution
    with pytest.raises(m.MetricError, match="transient_s"):
        m.tracking_metrics(t, y, r, transient_s=10.0)


def test_stick_slip_events_count_stops_and_breakaways_while_the_reference_moves():
    dt, t0 = 1e-4, 0.1
    t = np.arange(int(1.0 / dt) + 1) * dt
    r = np.where(t >= t0, 1e-4 * (t - t0), 0.0)
    v = np.where(t >= t0 + 0.01, 1e-4, 0.0)  # at rest before and just after the start: not an event

    def stop(start, dwell, value=0.0):
        v[(t >= start - 1e-9) & (t < start + dwell - 1e-9)] = value

    stop(0.30, 0.010)  # event
    stop(0.45, 0.001)  # 1 ms: too short
    stop(0.60, 0.0025, 3e-8)  # |v| below the threshold: event
    stop(0.95, 0.06)  # still stuck at the end: no breakaway, no event
    y = np.cumsum(v) * dt
    events = m.stick_slip_events(t, v, r, stop_velocity_m_s=1e-7, min_dwell_s=2e-3, position_m=y)
    assert [(round(e.stop_s, 4), round(e.breakaway_s, 4)) for e in events] == [(0.30, 0.31), (0.60, 0.6025)]
    assert events[0].dwell_s == pytest.approx(0.010)
    assert events[0].position_m == pytest.approx(y[int(round(0.30 / dt))])
    # Exactly-zero threshold: the 3e-8 m/s creep no longer counts as a stop.
    assert len(m.stick_slip_events(t, v, r, stop_velocity_m_s=0.0)) == 1
    # A constant reference: no motion, no events.
    assert m.stick_slip_events(t, v, np.zeros_like(t)) == []


def test_current_metrics_peak_and_breakaway_pulse():
    t = np.arange(0, 0.3, 1e-4)
    t0 = 0.05
    i = np.where(t >= t0, 0.3 + 1.2 * np.exp(-(t - t0) / 0.002), 0.0)
    i[int(round(0.02 / 1e-4))] = 5.0  # before the start: ignored
    i[int(round(0.15 / 1e-4))] = -2.0  # later spike: the peak, but outside the pulse window
    result = m.current_metrics(t, i, t0, breakaway_window_s=0.02)
    assert result.peak_current_a == -2.0
    assert result.peak_current_time_s == pytest.approx(0.15)
    assert result.breakaway_peak_current_a == pytest.approx(1.5)
    assert result.breakaway_peak_time_s == pytest.approx(t0)


def test_residual_error_counts():
    assert m.residual_error_counts(1e-3, 1e-3 - 3e-7) == 3
    assert m.residual_error_counts(1e-3, 1e-3 + 2e-7, encoder_resolution_m=1e-7) == -2
    with pytest.raises(m.MetricError, match="encoder_resolution_m"):
        m.residual_error_counts(1e-3, 1e-3, encoder_resolution_m=0.0)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda t, y, r: m.step_metrics(t, np.where(t > 0.05, np.nan, y), r), "position_m"),
        (lambda t, y, r: m.step_metrics(t, y[:-1], r), "position_m"),
        (lambda t, y, r: m.step_metrics(t, y, r, settling_band=0.0), "settling_band"),
        (lambda t, y, r: m.step_metrics(t, y, r, tolerance_m=float("inf")), "tolerance_m"),
        (lambda t, y, r: m.step_metrics(t, y, np.zeros_like(r)), "reference_m"),
        (lambda t, y, r: m.step_metrics(t[::-1], y, r), "time_s"),
        (lambda t, y, r: m.step_metrics(np.stack([t, t]), y, r), "time_s"),
        (lambda t, y, r: m.stick_slip_events(t, y, r, min_dwell_s=-1.0), "min_dwell_s"),
        (lambda t, y, r: m.current_metrics(t, y, 99.0), "start_time_s"),
        (lambda t, y, r: m.tracking_metrics(t, y, r, transient_s="0.1"), "transient_s"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    t, y, r = _first_order(1e-3, 2e-3, 0.01, 0.1, dt=1e-4)
    with pytest.raises(m.MetricError, match=name):
        call(t, y, r)


def _hunting_step(amplitude_a=0.18, period_s=0.037, dt=1e-4, duration_s=1.0, t0=0.01):
    """A step at ``t0`` whose current is a breakaway pulse, then a ±amplitude sawtooth."""
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    r = np.where(t >= t0, 1e-3, 0.0)
    phase = ((t - t0) / period_s) % 1.0
    current = amplitude_a * (2.0 * phase - 1.0) + 0.02
    current[(t >= t0) & (t < t0 + 0.02)] = 1.5  # the pulse must not count: it is no hold
    current[t < t0] = 0.0
    return t, r, current


def test_hold_current_p2p_of_a_sawtooth_is_its_peak_to_peak():
    t, r, current = _hunting_step()
    start, end = m.final_hold_window(t, r)
    # The hold runs from the step (the reference's last change) to the end: its second half.
    last_change = t[np.flatnonzero(np.diff(r))[0] + 1]
    assert (start, end) == pytest.approx((last_change + 0.5 * (t[-1] - last_change), t[-1]))
    p2p = m.hold_current_p2p(t, current, start, end)
    inside = (t >= start) & (t <= end)
    # A sampled sawtooth reaches its top within one sample of the ramp (0.36 A per period).
    assert p2p == pytest.approx(0.36, abs=0.36 * 1e-4 / 0.037 + 1e-12)
    assert p2p == pytest.approx(np.ptp(current[inside]), rel=1e-12)
    # A settled loop (constant current) holds at p2p 0; a shorter window is accepted.
    steady = np.where(t >= 0.5, 0.13, current)
    assert m.hold_current_p2p(t, steady, *m.final_hold_window(t, r, hold_window_s=0.4)) == 0.0


def test_hold_window_errors_name_the_parameter():
    t = np.linspace(0.0, 1.0, 101)
    ramp = 1e-4 * t
    with pytest.raises(m.MetricError, match="without a hold"):
        m.final_hold_window(t, ramp)
    step = np.where(t >= 0.5, 1e-3, 0.0)
    with pytest.raises(m.MetricError, match="hold_window_s"):
        m.final_hold_window(t, step, hold_window_s=0.8)
    with pytest.raises(m.MetricError, match="at least 2"):
        m.hold_current_p2p(t, np.zeros_like(t), 2.0, 3.0)


# --- positioning at rest: settled, stuck, hunting ------------------------------------------
def _stick_phases(phases, t_step=0.01, duration=2.0, dt=1e-4, slip_s=2e-3):
    """A step to 1 mm at ``t_step`` whose table rests at the errors ``phases`` [(start_s,
    error_m)], sliding linearly (velocity nonzero) for ``slip_s`` into each one."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    r = np.where(t >= t_step, 1e-3, 0.0)
    e = np.where(t >= t_step, 1e-3, 0.0)
    v = np.zeros_like(t)
    previous = 1e-3
    for start, error in phases:
        slide = (t >= start - slip_s) & (t < start)
        e[slide] = previous + (error - previous) * (t[slide] - (start - slip_s)) / slip_s
        v[slide] = -(error - previous) / slip_s
        e[t >= start] = error
        previous = error
    return t, r - e, v, r


def test_a_table_that_rests_inside_the_band_is_settled_and_not_hunting():
    t, y, v, r = _stick_phases([(0.05, -3e-6), (0.2, 0.4e-6)])
    p = m.positioning_metrics(t, y, v, r)
    assert p.positioning_state == "settled" and p.settled and not p.hunting
    # It slides from -3 um to +0.4 um in the 2 ms before 0.2 s, in the band from -1 um on.
    entry = 0.2 - 2e-3 + 2e-3 * (2.0 / 3.4)
    assert p.time_within_tolerance_s == pytest.approx(entry - 0.01, abs=1.1e-4)
    assert p.final_error_m == pytest.approx(0.4e-6) and math.isnan(p.hunting_amplitude_m)
    assert p.hunting_reversals == 0


def test_a_table_stuck_outside_the_band_is_stuck_with_its_residual():
    t, y, v, r = _stick_phases([(0.05, -8e-6), (0.3, 2.5e-6)])
    p = m.positioning_metrics(t, y, v, r)
    assert p.positioning_state == "stuck" and not p.settled and not p.hunting
    assert p.final_error_m == pytest.approx(2.5e-6)
    assert p.hold_error_max_abs_m == pytest.approx(2.5e-6)  # the hold window: the last second


def test_a_stick_slip_limit_cycle_is_hunting_with_its_amplitude_and_period():
    # +1.2 um / -4.2 um every 0.5 s (a period of 1 s), as the 2-DOF run through the graph.
    phases = [(0.04, -3e-6), (0.1, 0.5e-6)] + [(0.2 + 0.5 * i, (1.2e-6, -4.2e-6)[i % 2]) for i in range(4)]
    t, y, v, r = _stick_phases(phases)
    p = m.positioning_metrics(t, y, v, r)
    assert p.positioning_state == "hunting" and p.hunting and not p.settled
    # Counted from the first entry (0.1 s): +0.5 -> +1.2 no reversal, then three.
    assert p.hunting_reversals == 3
    assert p.hunting_amplitude_m == pytest.approx(0.5 * (1.2e-6 + 4.2e-6))
    assert p.hunting_period_s == pytest.approx(1.0)
    # The mean over the tail hides it; the hold window's largest error does not.
    assert p.hold_error_max_abs_m == pytest.approx(4.2e-6)


def test_reversals_that_end_in_a_rest_long_before_the_hold_window_are_not_hunting():
    t, y, v, r = _stick_phases([(0.03, -3e-6), (0.05, 2e-6), (0.07, -1.5e-6), (0.09, 0.3e-6)])
    p = m.positioning_metrics(t, y, v, r)
    assert p.hunting_reversals == 2 and not p.hunting and p.positioning_state == "settled"


def test_positioning_needs_a_final_hold_and_names_bad_arguments():
    t = np.linspace(0.0, 1.0, 101)
    with pytest.raises(m.MetricError, match="still changes"):
        m.positioning_metrics(t, t, np.ones_like(t), t)
    t, y, v, r = _stick_phases([(0.05, 0.0)])
    with pytest.raises(m.MetricError, match="min_reversals"):
        m.positioning_metrics(t, y, v, r, min_reversals=0)
    with pytest.raises(m.MetricError, match="tolerance_m"):
        m.positioning_metrics(t, y, v, r, tolerance_m=-1.0)


def test_settling_statistics_count_a_run_that_never_settles_as_the_worst():
    stats = m.settling_statistics([0.05, 0.04, None, 0.06, math.nan])
    assert stats.runs == 5 and stats.settled_fraction == pytest.approx(0.6)
    assert stats.median_s == pytest.approx(0.06)
    assert stats.p95_s == math.inf and stats.worst_s == math.inf
    every = m.settling_statistics(np.linspace(0.01, 0.2, 20))
    assert every.settled_fraction == 1.0 and every.worst_s == pytest.approx(0.2)
    assert every.p95_s == pytest.approx(0.2) and every.median_s == pytest.approx(0.1)
    assert math.isnan(m.settling_statistics([]).settled_fraction)
