"""Friction feed-forward: the rule, its validation, and its effect in closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.errors import ControllerConfigError
from hls_controller.feedforward import FrictionFeedforward
from hls_controller.discrete_controller import ControllerOptions

from .helpers import R0_M, gains, ramp_reference, step_reference, times

FF = FrictionFeedforward(
    enabled=True,
    static_n=100.0,
    coulomb_n=80.0,
    stribeck_velocity_m_s=1e-3,
    velocity_threshold_m_s=1e-6,
    error_band_m=2e-6,
    gain=0.9,
)
KT_R = 0.34 / 6.37e-4


@pytest.mark.parametrize("velocity", [1e-4, -3e-3, 2e-6])
def test_moving_reference_gets_the_tustin_force(velocity):
    level = 80.0 + 20.0 * math.exp(-abs(velocity) / 1e-3)
    expected = 0.9 * math.copysign(level, velocity) / KT_R
    assert FF.current_a(velocity, 5e-6) == pytest.approx(expected, rel=1e-14)


def test_reference_at_rest_pushes_towards_the_set_point_outside_the_band():
    assert FF.current_a(0.0, 3e-6) == pytest.approx(0.9 * 80.0 / KT_R, rel=1e-14)
    assert FF.current_a(0.0, -3e-6) == pytest.approx(-0.9 * 80.0 / KT_R, rel=1e-14)
    assert FF.current_a(0.0, 1.9e-6) == 0.0
    assert FF.current_a(5e-7, -1.9e-6) == 0.0  # below the velocity threshold counts as rest
    assert FrictionFeedforward().current_a(1e-3, 1e-3) == 0.0  # off by default


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(static_n=50.0), "feedforward.static_n"),
        (dict(stribeck_velocity_m_s=0.0), "feedforward.stribeck_velocity_m_s"),
        (dict(gain=3.0), "feedforward.gain"),
        (dict(error_band_m=math.nan), "feedforward.error_band_m"),
        (dict(enabled="yes"), "feedforward.enabled"),
    ],
)
def test_invalid_parameters_are_named(kwargs, name):
    with pytest.raises(ControllerConfigError, match=name):
        FrictionFeedforward(**kwargs)


def test_from_params_reads_the_controller_names():
    ff = FrictionFeedforward.from_params(
        {"feedforward.enabled": True, "feedforward.coulomb_n": 60, "feedforward.static_n": 90.0}
    )
    assert ff.enabled and ff.coulomb_n == 60.0 and ff.static_n == 90.0


def test_feedforward_removes_case1_step_overshoot_and_residual():
    """Case 1 (W = 10/s) overshoots a 1 mm step and creeps in; the standstill term fixes it."""
    n = 6000
    size = 1e-3
    ref = step_reference(n, size)
    results = {}
    for enabled in (False, True):
        options = ControllerOptions(feedforward=FrictionFeedforward(enabled=enabled))
        out = simulate_closed_loop(gains("case1"), PlantParameters(), ref, options=options)
        y = out["true_position_m"]
        results[enabled] = ((y.max() - (R0_M + size)) / size, abs(R0_M + size - y[5000]))
    (overshoot_off, residual_off), (overshoot_on, residual_on) = results[False], results[True]
    assert overshoot_off > 0.02
    assert overshoot_on < 0.25 * overshoot_off
    assert residual_on < 0.1 * residual_off


def test_feedforward_carries_the_friction_on_a_ramp():
    """On a 0.1 mm/s ramp the feedback no longer has to build the friction force itself."""
    n = 20000
    ref, vel = ramp_reference(n, 1e-4)
    moving = times(n) > 1.0
    feedback = {}
    for enabled in (False, True):
        options = ControllerOptions(feedforward=FrictionFeedforward(enabled=enabled))
        out = simulate_closed_loop(gains("case2"), PlantParameters(), ref, vel, options)
        feedback[enabled] = np.mean(out["command_a"][moving] - out["feedforward_a"][moving])
        if enabled:
            assert np.all(out["feedforward_a"][moving] > 0.18)
    assert feedback[False] > 0.15  # about the sliding friction, ~98 N / 534 N/A
    assert abs(feedback[True]) < 0.1 * feedback[False]
