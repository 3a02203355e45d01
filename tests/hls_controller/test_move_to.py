"""MoveTo without ROS: the move profile (from a moving set point, within the limits, to rest
at the target), the goal's checks, and the judgement of the measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hls_controller.move_profile import plan_move, stop_profile
from hls_controller.move_to import GoalRefused, GoalTracker, MoveDefaults, MoveToConfig, check_goal
from hls_controller.controller_config import ReferenceNodeConfig, default_params
from hls_controller.errors import ReferenceProfileError
from hls_controller.trajectory import ReferenceTrajectory, TrajectoryCursor

DEFAULTS = MoveDefaults(max_velocity_m_s=0.01, max_acceleration_m_s2=0.5, timeout_margin_s=2.0)


def _sampled(profile, n: int = 4001):
    tau = np.linspace(-0.01, profile.duration_s + 0.01, n)
    values = np.array([profile.evaluate(t) for t in tau])
    return tau, values[:, 0], values[:, 1]


@settings(max_examples=200, deadline=None)
@given(
    p0=st.floats(0.0, 0.1, allow_subnormal=False),
    v0=st.floats(-0.02, 0.02, allow_subnormal=False),
    target=st.floats(0.0, 0.1, allow_subnormal=False),
    v_max=st.floats(1e-4, 0.05),
    a=st.floats(0.01, 5.0),
)
def test_a_move_ends_at_rest_on_the_target_within_its_limits(p0, v0, target, v_max, a):
    profile = plan_move(p0, v0, target, v_max, a)
    r0, rv0 = profile.evaluate(0.0)  # continuous with the set point's motion
    assert r0 == p0 and abs(rv0 - v0) <= 1e-12
    r_end, v_end = profile.evaluate(profile.duration_s + 1e-9)
    assert (r_end, v_end) == (target, 0.0)
    tau, r, v = _sampled(profile)
    # Speed within the limit once it is reached (a faster start is slowed at a).
    assert np.all(np.abs(v) <= max(v_max, abs(v0)) * (1 + 1e-9) + 1e-12)
    acc = np.diff(v) / np.diff(tau)
    assert np.all(np.abs(acc) <= a * (1 + 1e-6) + 1e-9)
    # Positions join up: the last phase ends on the target to float rounding.
    start, stop = profile.evaluate(profile.duration_s * (1 - 1e-12))[0], target
    assert abs(start - stop) <= 1e-12 + 1e-9 * abs(target)
    low, high = profile.extent_m()
    assert low <= r.min() + 1e-12 and high >= r.max() - 1e-12


def test_the_move_is_time_optimal_a_trapezoid_or_a_triangle():
    trapezoid = plan_move(0.05, 0.0, 0.051, 0.01, 0.5)  # 20 ms up, 80 ms at speed, 20 ms down
    assert [round(d, 12) for d, _ in trapezoid.phases] == [0.02, 0.08, 0.02]
    triangle = plan_move(0.05, 0.0, 0.05002, 0.01, 0.5)  # too short to reach the speed
    assert [a for _, a in triangle.phases] == [0.5, -0.5]
    assert triangle.duration_s == pytest.approx(2 * math.sqrt(0.00002 / 0.5))
    assert plan_move(0.05, 0.0, 0.05, 0.01, 0.5).duration_s == 0.0


def test_a_set_point_moving_away_brakes_first_and_the_extent_shows_it():
    profile = plan_move(0.05, -0.01, 0.051, 0.01, 0.5)  # moving down, target above
    assert profile.phases[0] == (pytest.approx(0.02), 0.5)
    assert profile.extent_m()[0] == pytest.approx(0.05 - 0.01**2 / (2 * 0.5))
    assert profile.evaluate(profile.duration_s) == (0.051, 0.0)


def test_a_stop_brakes_at_the_acceleration_and_holds_where_it_stops():
    stop = stop_profile(0.05, 0.01, 0.5)
    assert stop.target_m == pytest.approx(0.05 + 1e-4) and stop.duration_s == pytest.approx(0.02)
    assert stop_profile(0.05, 0.0, 0.5).phases == () and stop_profile(0.05, 0.0, 0.5).target_m == 0.05


@pytest.mark.parametrize(
    "args, name",
    [
        ((math.nan, 0.0, 0.05, 0.01, 0.5), "p0_m"),
        ((0.05, 0.0, math.inf, 0.01, 0.5), "target_m"),
        ((0.05, 0.0, 0.06, 0.0, 0.5), "max_velocity_m_s"),
        ((0.05, 0.0, 0.06, 0.01, -1.0), "max_acceleration_m_s2"),
    ],
)
def test_a_profile_of_bad_values_is_refused_naming_the_value(args, name):
    with pytest.raises(ReferenceProfileError, match=name):
        plan_move(*args)


def test_the_points_interpolate_to_the_profile_as_the_controller_evaluates_them():
    profile = plan_move(0.05, 0.003, 0.0512, 0.01, 0.5)
    times, positions, velocities = profile.points(1e-3)
    trajectory = ReferenceTrajectory.from_points(
        ["ballscrew"], 1.0, times, [[p] for p in positions], [[v] for v in velocities], 0.0, 0.1
    )
    cursor = TrajectoryCursor(trajectory)
    bound = profile.interpolation_error_bound_m(1e-3)
    assert bound == pytest.approx(0.5 * 1e-6 / 8)
    for tau in np.linspace(0.0, profile.duration_s + 0.05, 3001):
        assert abs(cursor.evaluate(tau)[0] - profile.evaluate(tau)[0]) <= bound + 1e-15
    assert positions[-1] == 0.0512 and velocities[-1] == 0.0


def _goal(**fields):
    values = dict(
        target_position_m=0.06,
        max_velocity_m_s=0.0,
        max_acceleration_m_s2=0.0,
        tolerance_m=1e-6,
        settle_time_s=0.05,
        timeout_s=0.0,
    )
    values.update(fields)
    return values


def test_a_goal_takes_the_servers_limits_for_zero_and_keeps_its_own():
    spec = check_goal(_goal(), (0.0, 0.1), DEFAULTS)
    assert (spec.max_velocity_m_s, spec.max_acceleration_m_s2) == (0.01, 0.5)
    spec = check_goal(_goal(max_velocity_m_s=0.002, max_acceleration_m_s2=2.0), (0.0, 0.1), DEFAULTS)
    assert (spec.max_velocity_m_s, spec.max_acceleration_m_s2) == (0.002, 2.0)


@pytest.mark.parametrize(
    "fields, words",
    [
        (dict(target_position_m=0.11), "target_position_m = 0.11 m is outside [0, 0.1] m (travel)"),
        (dict(target_position_m=math.nan), "target_position_m = nan is not finite"),
        (dict(max_velocity_m_s=-1.0), "max_velocity_m_s = -1.0 must be >= 0"),
        (dict(max_acceleration_m_s2=math.inf), "max_acceleration_m_s2 = inf is not finite"),
        (dict(tolerance_m=0.0), "tolerance_m = 0.0 must be > 0"),
        (dict(settle_time_s=-0.1), "settle_time_s = -0.1 must be >= 0"),
        (dict(timeout_s=math.nan), "timeout_s = nan is not finite"),
    ],
)
def test_a_goal_that_cannot_start_is_refused_naming_the_field(fields, words):
    with pytest.raises(GoalRefused) as info:
        check_goal(_goal(**fields), (0.0, 0.1), DEFAULTS, "travel")
    assert str(info.value) == words


def test_the_tracker_settles_only_after_the_profile_and_a_run_inside_the_tolerance():
    spec = check_goal(_goal(settle_time_s=0.003), (0.0, 0.1), DEFAULTS)
    tracker = GoalTracker(spec, start_s=1.0, profile_end_s=1.01, timeout_s=1.0)
    assert tracker.update(1.005, 0.06, 0.059) is None and tracker.state == "moving"  # inside, but moving
    assert tracker.update(1.010, 0.06 + 2e-6, 0.06) is None and tracker.state == "settling"
    assert tracker.update(1.011, 0.06 + 5e-7, 0.06) is None and tracker.inside_since == 1.011
    assert tracker.update(1.013, 0.06 + 2e-6, 0.06) is None and tracker.inside_since is None
    assert tracker.update(1.0131, 0.06, 0.06) is None
    assert tracker.update(1.000, 0.06, 0.06) is None  # older than the last: ignored
    assert tracker.update(1.0162, 0.06 - 9e-7, 0.06) == "reached" and tracker.state == "in position"
    assert tracker.error_m == pytest.approx(9e-7) and tracker.elapsed_s == pytest.approx(0.0162)


def test_a_missing_measurement_breaks_the_settling_and_keeps_the_last_position():
    spec = check_goal(_goal(settle_time_s=0.003), (0.0, 0.1), DEFAULTS)
    tracker = GoalTracker(spec, start_s=0.0, profile_end_s=0.01, timeout_s=1.0)
    assert tracker.update(0.010, 0.06 + 5e-7, 0.06) is None and tracker.inside_since == 0.010
    assert tracker.update(0.011, math.nan, math.nan) is None and tracker.inside_since is None
    assert tracker.last_position_m == 0.06 + 5e-7 and tracker.last_reference_m == 0.06
    assert tracker.error_m == pytest.approx(-5e-7) and tracker.elapsed_s == pytest.approx(0.011)
    assert tracker.update(0.012, 0.06, 0.06) is None
    assert tracker.update(0.0151, 0.06, 0.06) == "reached"


def test_the_tracker_times_out_from_the_start():
    spec = check_goal(_goal(), (0.0, 0.1), DEFAULTS)
    tracker = GoalTracker(spec, start_s=0.0, profile_end_s=0.1, timeout_s=0.5)
    assert tracker.update(0.5, 0.06 + 3e-6, 0.06) is None
    assert tracker.update(0.5001, 0.06 + 3e-6, 0.06) == "timed out"
    assert tracker.update(0.6, 0.06, 0.06) == "timed out"  # it stays over


def test_the_move_to_parameters_are_checked_with_the_node_and_named():
    flat = dict(default_params("reference_node"))
    assert ReferenceNodeConfig.from_params(flat).move_to == MoveToConfig()
    for name, value, words in [
        ("move_to.max_velocity_m_s", 0.0, "must be > 0"),
        ("move_to.limit_parameters", ["travel_min_m"], "must name 2"),
        ("move_to.watched_nodes", "hls_controller", "list of node"),
        ("move_to.enabled", 1, "true or false"),
    ]:
        with pytest.raises(ReferenceProfileError, match=f"{name}.*{words}|{words}"):
            ReferenceNodeConfig.from_params({**flat, name: value})
