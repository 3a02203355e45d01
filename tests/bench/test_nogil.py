"""The ``bench nogil`` compiled loop runs the period the offline loop runs: same kernels,
same numbers. It waits for its own deadlines (``clock_nanosleep``) without the interpreter,
so it is run here at 1 ms, on the wall clock, alone (``serial``)."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.serial


def test_the_compiled_loop_computes_what_the_offline_loop_computes():
    from bench import nogil

    _period_kernel, monotonic_ns, compiled_loop = nogil._kernels()
    n = 300
    loop = nogil._loop_arrays(n)
    reaction_ns = np.zeros(n, dtype=np.int64)
    timespec, wake = np.zeros(2, np.int64), np.zeros(2, np.int64)
    period_ns = 1_000_000
    # Compiled at the first call (seconds): before the deadlines are set.
    compiled_loop(monotonic_ns(timespec), period_ns, timespec, wake, nogil._loop_arrays(1),
                  np.zeros(1, np.int64))
    start = monotonic_ns(timespec) + 5_000_000
    assert abs(start - 5_000_000 - time.monotonic_ns()) < 50_000_000  # the same clock as Python's
    compiled_loop(start, period_ns, timespec, wake, loop, reaction_ns)
    assert np.all(reaction_ns >= 0), f"{int((reaction_ns < 0).sum())} periods skipped at 1 ms"
    assert np.all(reaction_ns < period_ns)
    # Waited for each due time: the loop took about n periods of wall time.
    assert monotonic_ns(timespec) - start >= (n - 1) * period_ns

    from hls_tools.closed_loop import _RECORD_SIZE, _run

    fresh = nogil._loop_arrays(n)
    record = np.zeros((n, _RECORD_SIZE))
    _run(*fresh[:-1], record)  # the offline loop: all n periods in one call
    np.testing.assert_array_equal(loop[-1], record)
    # The step is in the record: the command moved.
    from hls_tools.closed_loop import _SAT
    assert np.ptp(record[:, _SAT]) > 0.0
