"""Positions without a measurement (a CANopen TPDO after its deadline) in the frequency-response
passes: while two periods came without one, the periods with one are left out; with fewer the
positions are interpolated, no period is lost, and the FRF is the one measured without the
gaps, within its standard errors (at 4 ms over the CANopen bridge, every period can have
such a gap)."""

from __future__ import annotations

import numpy as np

from hls_commission.frf import estimate_frf, fill_missing_positions, frf_plan, plan_excitation
from hls_commission.settings import Settings
from tests.hls_commission.test_envelope import late_runner

N = 64


def _pass(periods: int = 5) -> np.ndarray:
    """A ramp plus a response periodic in N: what a pass measures."""
    k = np.arange(1 + periods * N)
    phase = 2 * np.pi * k / N
    return 1e-5 * k + 3e-6 * np.sin(phase) + 1e-6 * np.cos(7 * phase + 0.3)


def test_gaps_are_filled_on_the_line_between_their_known_ends():
    truth = _pass()
    measured = truth.copy()
    gaps = [5, 70, 71, 72, 200, 263]
    measured[gaps] = np.nan
    filled = fill_missing_positions(measured, np.zeros_like(truth))
    assert np.isfinite(filled).all()
    np.testing.assert_array_equal(np.delete(filled, gaps), np.delete(truth, gaps))
    np.testing.assert_allclose(filled[71], truth[69] + 0.5 * (truth[73] - truth[69]), rtol=0, atol=1e-18)
    np.testing.assert_allclose(filled[5], 0.5 * (truth[4] + truth[6]), rtol=0, atol=1e-18)


def test_a_gap_of_a_skipped_period_or_at_the_ends_is_left_missing():
    truth = _pass()
    measured, command = truth.copy(), np.zeros_like(truth)
    measured[[0, 40, -1]] = np.nan
    command[40] = np.nan  # the wall clock skipped it: what the drive applied is unknown
    filled = fill_missing_positions(measured, command)
    assert np.isnan(filled[[0, 40, -1]]).all() and np.isfinite(np.delete(filled, [0, 40, -1])).all()


def _frf_stage(missing=()):
    axis, runner, margin = late_runner(missing)
    settings = Settings.from_flat({"clock": "drive", "frf.period_samples": 512, "frf.periods": 4})
    period_s, envelope = runner.period_s, runner.envelope
    friction = {
        name: axis[name]
        for name in (
            "friction.coulomb_n",
            "plant.viscous_friction_n_s_per_m",
            "friction.stribeck_velocity_m_s",
        )
    }
    excitation = plan_excitation(friction, axis, envelope, settings, period_s, margin)
    start = runner.measure_position()
    record = runner.run(frf_plan(start, excitation, envelope, settings, period_s, margin), margin)
    return estimate_frf(record, excitation.multisine), record


def test_the_frf_with_3_percent_of_the_measurements_missing_is_the_frf_without_within_its_errors():
    clean, record = _frf_stage()
    n = 512
    periods = []  # of the measured periods of each pass, away from its ends (left missing)
    for part in record.plan.parts_labelled("frf"):
        first = part.start + part.info["first"]
        periods += list(
            record.columns["period"][first + 5 : first + part.info["periods"] * n - 5].astype(int)
        )
    rng = np.random.default_rng(7)
    starts = rng.choice(periods, size=len(periods) // 60, replace=False)
    missing = sorted({int(k) + j for k in starts for j in range(int(rng.integers(1, 4)))})
    gapped, record = _frf_stage(missing)
    assert record.missing_measurements == len(missing)
    assert gapped.segments == clean.segments and gapped.dropped_segments == 0
    assert gapped.filled_samples == len(missing)
    # The filled periods scatter more (the held commands are not the loop's own), and their
    # spread is in the standard error the fit weighs the lines with.
    error = np.abs(gapped.position - clean.position)
    relative, in_std = error / np.abs(clean.position), error / gapped.position_std
    print(
        f"{len(missing)} missing: relative difference median {np.median(relative):.2e}, max "
        f"{relative.max():.2e}; in standard errors median {np.median(in_std):.2f}, max {in_std.max():.2f}"
    )
    assert np.median(relative) < 0.02 and np.median(in_std) < 2.0 and in_std.max() < 8.0


def test_periods_with_a_gap_are_left_out_while_two_came_without_one():
    clean, record = _frf_stage()
    part = record.plan.parts_labelled("frf")[0]
    first = part.start + part.info["first"]
    in_the_first_period = int(record.columns["period"][first + 100])
    gapped, record = _frf_stage([in_the_first_period])
    assert record.missing_measurements == 1
    assert gapped.segments == clean.segments - 1 and gapped.dropped_segments == 1
    assert gapped.filled_samples == 0
