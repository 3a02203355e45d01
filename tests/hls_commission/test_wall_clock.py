"""The wall clock's stalls: a period run up to CATCH_UP_PERIODS late is still run and recorded
(the next ones catch up), a longer stall skips the periods it covers and counts them."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ballscrew_sim.drive import simulated_drive
from hls_commission.envelope import SafetyEnvelope
from hls_commission.holding import HoldingLoop
from hls_commission.plans import PlanBuilder
from hls_commission.runner import CATCH_UP_PERIODS, StageRunner
from hls_common.axis import load_axis

# Real time: run where nothing else loads the machine.
pytestmark = [pytest.mark.slow, pytest.mark.serial]

PERIOD_S = 4.0e-3


class Stalling:
    """The simulated drive, whose read of one period takes ``stall_s`` (a busy machine)."""

    def __init__(self, drive, period: int, stall_s: float) -> None:
        self.drive, self.period, self.stall_s = drive, period, stall_s

    def read(self, period):
        if period == self.period:
            time.sleep(self.stall_s)
        return self.drive.read(period)

    def __getattr__(self, name):
        return getattr(self.drive, name)


def _dwell(stall_periods: float):
    axis = load_axis()
    drive = Stalling(simulated_drive(control_period_s=PERIOD_S), 20, stall_periods * PERIOD_S)
    runner = StageRunner(
        drive, SafetyEnvelope.from_axis(axis), HoldingLoop.for_axis(axis, 100.0, 3.0, PERIOD_S), "wall"
    )
    start = runner.measure_position()
    builder = PlanBuilder("hold", start, PERIOD_S)
    builder.dwell(60 * PERIOD_S)
    return runner.run(builder.build(), 1e-3)


def test_a_stall_shorter_than_the_catch_up_loses_no_period():
    record = _dwell(1.0)
    assert record.skipped_periods == 0 and bool(np.all(record.ran))


def test_a_longer_stall_skips_the_periods_it_covers_and_counts_them():
    record = _dwell(CATCH_UP_PERIODS + 3)
    assert record.skipped_periods >= 3 and np.count_nonzero(~record.ran) == record.skipped_periods
