"""The stamp rule of the drives (hls_common.command_stamps)."""

from __future__ import annotations

import pytest

from hls_common.command_stamps import APPLY, FOREIGN, FUTURE, STALE, AnswerWindow

MS = 1_000_000  # ns


def window_of(n: int, size: int = 4, max_age_s: float = 0.05) -> AnswerWindow:
    window = AnswerWindow(size, max_age_s)
    for k in range(n):
        window.measured(k * MS, k * 1e-3)
    return window


def test_a_command_applies_only_to_one_of_the_last_measurements_not_yet_answered():
    window = window_of(10)  # stamps 0..9 ms; the last 4 are 6..9 ms
    now = 9.2e-3
    assert window.classify(9 * MS, now) == APPLY
    assert window.classify(7 * MS, now) == APPLY
    assert window.classify(5 * MS, now) == STALE  # older than the window
    assert window.classify(10 * MS, now) == FUTURE  # not measured yet
    assert window.classify(7 * MS + 500_000, now) == FOREIGN  # between two of ours
    window.answer(8 * MS)
    assert window.classify(8 * MS, now) == STALE  # answered already
    assert window.classify(7 * MS, now) == STALE  # older than an answered one
    assert window.classify(9 * MS, now) == APPLY


def test_the_age_limit_and_an_empty_window():
    window = window_of(10, max_age_s=0.002)
    assert window.classify(9 * MS, 9e-3 + 0.0015) == APPLY
    assert window.classify(9 * MS, 9e-3 + 0.0025) == STALE  # taken too long ago
    assert AnswerWindow(4).classify(0, 0.0) == FOREIGN
    no_age_limit = window_of(10, max_age_s=0.0)
    assert no_age_limit.classify(6 * MS, 100.0) == APPLY


def test_clear_and_resize_keep_what_they_should():
    window = window_of(10)
    window.answer(7 * MS)
    wider = window.resized(8, 0.05)
    assert wider.classify(7 * MS, 9e-3) == STALE and wider.classify(8 * MS, 9e-3) == APPLY
    window.clear()
    assert window.classify(0, 0.0) == FOREIGN
    window.measured(0, 0.0)
    assert window.classify(0, 0.0) == APPLY
    with pytest.raises(ValueError, match="size"):
        AnswerWindow(0)
