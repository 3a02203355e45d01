"""Reference profiles r(t), r_vel(t)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_controller.errors import ReferenceProfileError
from hls_common.stamps import stamp_to_s
from hls_controller.references import ReferenceProfile


def test_step_has_zero_velocity_and_starts_at_the_start_time():
    p = ReferenceProfile(profile="step", initial_position_m=0.05, start_time_s=0.01, amplitude_m=1e-3)
    r, v = p.sample(np.array([0.0, 0.0099, 0.01, 0.5]))
    np.testing.assert_array_equal(r, [0.05, 0.05, 0.05 + 1e-3, 0.05 + 1e-3])
    np.testing.assert_array_equal(v, 0.0)


def test_ramp_and_its_duration():
    p = ReferenceProfile(
        profile="ramp", initial_position_m=0.02, start_time_s=0.5, speed_m_s=-2e-3, duration_s=1.0
    )
    assert p.evaluate(0.25) == (0.02, 0.0)
    r, v = p.evaluate(1.0)
    assert r == pytest.approx(0.02 - 2e-3 * 0.5) and v == -2e-3
    assert p.evaluate(3.0) == (pytest.approx(0.018), 0.0)
    assert p.end_time_s() == 1.5


def test_sine_velocity_is_the_derivative():
    p = ReferenceProfile(profile="sine", amplitude_m=1e-4, frequency_rad_s=10.0, start_time_s=0.1)
    t = np.linspace(0.1, 2.0, 20001)
    r, v = p.sample(t)
    np.testing.assert_allclose(r, 0.05 + 1e-4 * np.sin(10.0 * (t - 0.1)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.gradient(r, t)[1:-1], v[1:-1], rtol=0, atol=1e-7)


@pytest.mark.parametrize("distance, speed, accel", [(5e-3, 0.01, 0.1), (-5e-3, 0.01, 0.1), (1e-4, 0.01, 0.1)])
def test_trapezoid_respects_its_limits_and_arrives(distance, speed, accel):
    p = ReferenceProfile(
        profile="trapezoid", amplitude_m=distance, speed_m_s=speed, acceleration_m_s2=accel, start_time_s=0.02
    )
    t = np.arange(0.0, p.end_time_s() + 0.05, 1e-5)
    r, v = p.sample(t)
    assert np.max(np.abs(v)) <= speed * (1 + 1e-12)
    a = np.diff(v) / np.diff(t)
    assert np.max(np.abs(a)) <= accel * (1 + 1e-6)
    # Position is the integral of the velocity.
    integral = 0.05 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    np.testing.assert_allclose(r, integral, rtol=0, atol=1e-9)
    assert r[-1] == pytest.approx(0.05 + distance, abs=1e-15)
    assert v[-1] == 0.0
    assert np.all(np.sign(v[v != 0]) == np.sign(distance))
    # Short moves never reach the cruise speed: a triangle.
    reaches = abs(distance) >= speed**2 / accel
    assert (np.max(np.abs(v)) == pytest.approx(speed)) == reaches


def test_sample_equals_scalar_evaluation_bit_for_bit():
    p = ReferenceProfile(profile="sine", amplitude_m=3e-4, frequency_rad_s=7.0)
    t = np.arange(1000) * 1e-4
    r, v = p.sample(t)
    for k in (0, 17, 999):
        assert (r[k], v[k]) == p.evaluate(float(t[k]))


def test_stamp_conversion():
    assert stamp_to_s(3, 500_000_000) == 3.5


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(profile="square"), "profile"),
        (dict(amplitude_m=math.nan), "amplitude_m"),
        (dict(start_time_s=-1.0), "start_time_s"),
        (dict(profile="sine", frequency_rad_s=0.0), "frequency_rad_s"),
        (dict(profile="trapezoid", acceleration_m_s2=-1.0), "acceleration_m_s2"),
        (dict(profile="trapezoid", speed_m_s=0.0), "speed_m_s"),
        (dict(initial_position_m="0.05"), "initial_position_m"),
    ],
)
def test_invalid_profiles_name_the_parameter(kwargs, name):
    with pytest.raises(ReferenceProfileError, match=name):
        ReferenceProfile(**kwargs)


def test_travel_check():
    ReferenceProfile(profile="step", amplitude_m=0.05).check_travel(0.0, 0.1)
    with pytest.raises(ReferenceProfileError, match="outside the travel"):
        ReferenceProfile(profile="step", amplitude_m=0.0501).check_travel(0.0, 0.1)
    with pytest.raises(ReferenceProfileError, match="outside the travel"):
        ReferenceProfile(profile="sine", amplitude_m=0.06).check_travel(0.0, 0.1)
    endless = ReferenceProfile(profile="ramp", speed_m_s=1e-3, start_time_s=1.0)
    endless.check_travel(0.0, 0.1)  # not refused, but it says when it leaves
    assert endless.travel_exit_time_s(0.0, 0.1) == pytest.approx(51.0)
