"""The braking envelope of the soft limits (hls_common.soft_limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_common.errors import ParameterError
from hls_common.soft_limits import SoftLimits, braking_cut

G = 0.34 / 6.37e-4 / 0.49  # the paper's table, m/s² per A
I_MAX, TS = 2.0, 1e-4
LO, HI = 0.001, 0.099


def cut(u, x, v, ts=TS):
    return braking_cut(u, x, v, LO, HI, G, I_MAX, ts)


def test_far_from_the_limits_or_inwards_nothing_is_cut():
    assert cut(2.0, 0.05, 0.2) == 2.0 and cut(-2.0, 0.05, -0.2) == -2.0
    assert cut(-2.0, 0.0985, 0.2) == -2.0  # braking near the upper limit: untouched
    assert cut(0.3, 0.0989, 0.0) == 0.3  # at rest 0.1 mm from it: a push still allowed


def test_an_outward_command_near_a_limit_is_cut_to_braking():
    assert cut(2.0, HI - 10e-6, 0.2) == -I_MAX  # too fast to stop: full braking
    assert cut(-2.0, LO + 10e-6, -0.2) == I_MAX
    assert cut(1.0, HI, 0.0) == 0.0  # at the limit, at rest: no push out
    assert cut(1.0, HI + 1e-4, 0.0) == 0.0  # beyond it too
    assert math.isclose(cut(1.0, HI + 1e-4, 0.01), -0.01 / (G * TS))
    assert math.isnan(cut(math.nan, 0.05, 0.0))


@pytest.mark.parametrize("ts", [1e-4, 1e-3])
def test_the_table_driven_outward_at_full_current_stops_before_the_limit(ts):
    """A rigid mass pushed at +2 A from mid stroke, the envelope cutting every period, with
    no friction to help: it stops short of the upper soft limit."""
    x, v, peak = 0.05, 0.0, 0.05
    for _ in range(int(0.5 / ts)):
        u = cut(2.0, x, v, ts)
        a = G * u
        x += v * ts + 0.5 * a * ts * ts
        v += a * ts
        peak = max(peak, x)
    assert peak <= HI and HI - peak < 1e-3


def test_parameters_are_checked_against_the_stroke():
    flat = {
        "soft_limits.enabled": True,
        "soft_limits.min_m": 0.002,
        "soft_limits.max_m": 0.098,
        "soft_limits.acceleration_per_ampere_m_s2_per_a": 1089.3,
    }
    limits = SoftLimits.from_params(flat, (0.0, 0.1))
    assert limits.contains(0.05) and not limits.contains(0.099)
    with pytest.raises(ParameterError, match="soft_limits.min_m.*inside the stroke"):
        SoftLimits.from_params({**flat, "soft_limits.max_m": 0.2}, (0.0, 0.1))
    with pytest.raises(ParameterError, match="acceleration_per_ampere"):
        SoftLimits.from_params({**flat, "soft_limits.acceleration_per_ampere_m_s2_per_a": 0.0}, (0.0, 0.1))
    off = SoftLimits.from_params({**flat, "soft_limits.enabled": False}, (0.0, 0.1))
    assert off.cut(2.0, 0.0979, 1.0, I_MAX, TS) == 2.0
    assert np.isfinite(limits.cut(2.0, 0.0979, 1.0, I_MAX, TS))
