"""The ``bench nogil`` compiled loop runs the period the offline loop runs: same kernels,
same numbers. It waits for its own deadlines (``clock_nanosleep``) without the interpreter,
so it is run here on the wall clock, alone (``serial``), at 5 ms periods under SCHED_FIFO
where the machine allows it. This host stalls even a FIFO thread for a few milliseconds
now and then, and a skipped period is not computed (as the loop skips it): the record is
compared up to the first skip, which must not come before half the periods."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.serial

PERIOD_NS = 5_000_000
PERIODS = 100


def test_the_compiled_loop_computes_what_the_offline_loop_computes():
    from bench import nogil
    from hls_tools.closed_loop import _RECORD_SIZE, _SAT, _run

    _period_kernel, compiled_loop = nogil._kernels()
    loop = nogil._loop_arrays(PERIODS)
    reaction_ns = np.zeros(PERIODS, dtype=np.int64)
    # Compiled at the first call (seconds): before the deadlines are set.
    compiled_loop(time.monotonic_ns(), PERIOD_NS, nogil._loop_arrays(1), np.zeros(1, np.int64))
    timing = {}

    def body():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(nogil.FIFO_PRIORITY))
        except PermissionError:
            pass
        timing["start_ns"] = start = time.monotonic_ns() + PERIOD_NS
        compiled_loop(start, PERIOD_NS, loop, reaction_ns)
        timing["end_ns"] = time.monotonic_ns()

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    # The loop waited for each due time (its clock is Python's: tests/hls_common/test_compiled_clock.py).
    assert timing["end_ns"] - timing["start_ns"] >= (PERIODS - 1) * PERIOD_NS
    skipped = np.flatnonzero(reaction_ns < 0)
    ran = skipped[0] if skipped.size else PERIODS
    assert ran >= PERIODS // 2, f"period {ran} skipped at {PERIOD_NS / 1e6:g} ms"
    assert np.all(reaction_ns[:ran] < PERIOD_NS)

    fresh = nogil._loop_arrays(PERIODS)
    record = np.zeros((PERIODS, _RECORD_SIZE))
    # The offline loop, every period in one call, with the same (disabled) soft limits.
    _run(*fresh[:-3], record, *fresh[-2:])
    np.testing.assert_array_equal(loop[-3][:ran], record[:ran])
    # The step (a tenth of the way in) is in what was compared: the command moved.
    assert ran > PERIODS // 10 and np.ptp(record[:ran, _SAT]) > 0.0
