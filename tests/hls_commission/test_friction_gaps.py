"""Periods without a measurement (a CANopen TPDO after its deadline) in the breakaway ramps:
the breakaway is bracketed by the readings around the gap, so a ramp with one still counts
(at 4 ms over the CANopen bridge every ramp can have one)."""

from __future__ import annotations

import numpy as np

from hls_commission.friction import (
    MAX_BREAKAWAY_BRACKET_PERIODS,
    analyse_friction,
    friction_plan,
    rest_periods,
)
from hls_commission.settings import Settings
from hls_common.axis import load_axis
from tests.hls_commission.test_envelope import late_runner


def _friction_stage(missing=()):
    axis, runner, margin = late_runner(missing)
    settings = Settings.from_flat({"clock": "drive", "friction.speeds": 4})
    period_s, envelope, holding = runner.period_s, runner.envelope, runner.holding
    start = runner.measure_position()
    record = runner.run(friction_plan(start, axis, envelope, holding, settings, period_s), margin)
    data = analyse_friction(record, axis.force_per_ampere_n_per_a, period_s, axis["encoder.resolution_m"])
    return data, record


def _breakaway_periods(data_record):
    """Per breakaway ramp, the period the table was first read moving (the analysis' rule)."""
    _data, record = data_record
    c = record.columns
    axis = load_axis()
    at_rest = rest_periods(axis["drive.control_period_s"])
    firsts = []
    for part in record.plan.parts_labelled("breakaway"):
        position = c["position_m"][part.start : part.stop]
        rest = position[:at_rest]
        threshold = 3.0 * axis["encoder.resolution_m"] + 8.0 * float(np.std(rest))
        moved = np.flatnonzero(np.abs(position - np.median(rest)) > threshold)
        firsts.append(int(c["period"][part.start + moved[0]]))
    return firsts


def test_breakaways_with_unread_periods_around_them_are_kept_and_agree():
    clean = _friction_stage()
    assert clean[0].breakaway_n.size >= 4
    moved = _breakaway_periods(clean)
    # Around every breakaway the period before it goes unread, and in every ramp a few at rest.
    missing = sorted({k - 1 for k in moved} | {k - 40 for k in moved} | {k - 41 for k in moved})
    gapped, record = _friction_stage(missing)
    assert record.missing_measurements == len(missing)
    assert gapped.breakaway_n.size == clean[0].breakaway_n.size
    np.testing.assert_allclose(gapped.breakaway_n, clean[0].breakaway_n, rtol=0.02)


def test_a_breakaway_with_too_many_unread_periods_before_it_is_left_out():
    clean = _friction_stage()
    moved = _breakaway_periods(clean)
    gap = range(1, MAX_BREAKAWAY_BRACKET_PERIODS + 1)
    missing = sorted({moved[0] - j for j in gap})
    gapped, _record = _friction_stage(missing)
    assert gapped.breakaway_n.size == clean[0].breakaway_n.size - 1
