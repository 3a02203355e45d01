"""hls_common.compiled_clock: the C library's clock and absolute sleep from numba code."""

from __future__ import annotations

import time

import numba
import numpy as np

from hls_common.compiled_clock import data_pointer, monotonic_ns, release_fence, sleep_until_ns


@numba.njit(nogil=True)
def _read_clock():
    return monotonic_ns()


@numba.njit(nogil=True)
def _sleep_until(due_ns):
    result = sleep_until_ns(due_ns)
    return result, monotonic_ns()


@numba.njit
def _write_through_pointer(values):
    pointer = data_pointer(values)
    buffer = numba.carray(pointer, values.shape)
    buffer[1] = 7.5
    release_fence()
    return values[1]


def test_the_compiled_clock_is_pythons_monotonic_clock():
    before = time.monotonic_ns()
    compiled = _read_clock()
    after = time.monotonic_ns()
    assert before <= compiled <= after


def test_the_sleep_waits_until_the_absolute_time_and_not_before():
    due = time.monotonic_ns() + 20_000_000
    result, woke = _sleep_until(due)
    assert result == 0 and woke >= due
    # A time already past returns at once.
    started = time.monotonic_ns()
    result, woke = _sleep_until(started - 1_000_000_000)
    assert result == 0 and woke - started < 10_000_000


def test_the_data_pointer_is_the_arrays_own_memory():
    values = np.zeros(3)
    assert _write_through_pointer(values) == 7.5 and values[1] == 7.5
