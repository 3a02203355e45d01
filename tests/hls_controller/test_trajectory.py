"""Stamped reference trajectories: interpolation, validation, runtime, nodes and a lockstep graph.

The point of the trajectory interface is that the reference applied to a measurement is a
function of that measurement's stamp only; the tests compare the references the controller
used with :meth:`ReferenceProfile.evaluate` at the measurement stamps.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_controller import controller_state as cs
from hls_tools.closed_loop import simulate_closed_loop
from hls_common.stamps import ns_to_s, stamp_to_s
from hls_controller.references import ReferenceProfile, trajectory_points
from hls_controller.runtime import ControllerRuntime
from hls_controller.trajectory import ReferenceTrajectory, TrajectoryCursor, TrajectoryError

from .helpers import design, gains

TRAVEL = (0.0, 0.1)
#: Linear parts are reproduced to float rounding: a few ulp of 0.05 m (ulp 6.9e-18 m).
ROUNDING_M = 1e-16


def _trajectory(times, positions, velocities=None, start=0.0, names=("ballscrew",)):
    n_joints = len(names)
    column = list(names).index("ballscrew") if "ballscrew" in names else 0

    def row(value):
        values = [0.05] * n_joints
        values[column] = value
        return values

    return ReferenceTrajectory.from_points(
        list(names),
        start,
        list(times),
        [row(p) for p in positions],
        [row(v) for v in velocities] if velocities is not None else [[] for _ in times],
        *TRAVEL,
    )


def _profile_trajectory(profile: ReferenceProfile, **kwargs) -> ReferenceTrajectory:
    points = trajectory_points(profile, *TRAVEL, **kwargs)
    return _trajectory([ns_to_s(ns) for ns in points.times_ns], points.positions_m, points.velocities_m_s)


# -- interpolation -------------------------------------------------------------------------
def test_hold_before_and_after_and_linear_in_between_without_velocities():
    cursor = TrajectoryCursor(_trajectory([0.1, 0.3], [0.05, 0.052]))
    assert cursor.evaluate(0.0) == (0.05, 0.0)  # before the first point: rv = 0
    r, rv = cursor.evaluate(0.2)
    assert r == pytest.approx(0.051, abs=1e-15)
    assert rv == pytest.approx(0.01, rel=1e-12)  # the slope, no velocities given
    assert cursor.evaluate(0.3) == (0.052, 0.0)  # the last point has no slope
    assert cursor.evaluate(5.0) == (0.052, 0.0)


def test_point_velocities_are_interpolated_and_the_last_one_applies_at_its_time():
    cursor = TrajectoryCursor(
        _trajectory([0.0, 1.0, 2.0], [0.05, 0.0505, 0.051], velocities=[0.0, 1e-3, 2e-3])
    )
    r, rv = cursor.evaluate(0.25)
    assert r == pytest.approx(0.05 + 0.25 * 5e-4, abs=1e-15)  # position stays linear
    assert rv == pytest.approx(0.25e-3, rel=1e-12)  # velocity interpolated between points
    assert cursor.evaluate(1.5)[1] == pytest.approx(1.5e-3, rel=1e-12)
    assert cursor.evaluate(2.0) == (0.051, 2e-3)
    assert cursor.evaluate(2.0 + 1e-9) == (0.051, 0.0)


def test_equal_times_are_a_jump_and_the_later_point_applies_from_that_time():
    cursor = TrajectoryCursor(_trajectory([0.0, 0.01, 0.01, 0.02], [0.05, 0.05, 0.051, 0.051]))
    assert cursor.evaluate(0.01 - 1e-12)[0] == 0.05
    assert cursor.evaluate(0.01) == (0.051, 0.0)
    assert cursor.evaluate(0.015) == (0.051, 0.0)


def test_cursor_handles_time_going_backwards_and_agrees_with_a_fresh_cursor():
    trajectory = _profile_trajectory(
        ReferenceProfile(profile="sine", amplitude_m=1e-3, duration_s=0.05, start_time_s=0.002)
    )
    rng = np.random.default_rng(3)
    stamps = np.concatenate([np.arange(700) * 1e-4, rng.uniform(-0.01, 0.07, 300)])
    cursor = TrajectoryCursor(trajectory)
    for t in stamps.tolist():
        assert cursor.evaluate(t) == TrajectoryCursor(trajectory).evaluate(t)


def test_a_cursor_moving_forward_stays_on_its_segment_or_the_next_ones():
    """The cursor starts its search at the segment it used last (the per-update cost does
    not grow with the trajectory; ``python -m bench lockstep`` times the controller's
    period with a trajectory): at increasing times its index is the last point at or before
    the time and never goes back."""
    trajectory = _profile_trajectory(ReferenceProfile(profile="sine", amplitude_m=1e-3, duration_s=2.0))
    times = np.array(trajectory.times_s)
    cursor = TrajectoryCursor(trajectory)
    previous = -1
    for t in (np.arange(21000) * 1e-4).tolist():  # past the end (2 s) too
        cursor.evaluate(t)
        assert cursor.index >= previous
        assert cursor.index == int(np.searchsorted(times, t, side="right")) - 1, t
        previous = cursor.index
    assert previous == len(times) - 1


# -- validation ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, named",
    [
        (dict(times=[0.0, 0.1], positions=[0.05, math.nan]), "points[1].positions[0]"),
        (dict(times=[0.0, 0.1], positions=[0.05, 0.2]), "points[1].positions[0]"),
        (dict(times=[0.0, 0.2, 0.1], positions=[0.05, 0.05, 0.05]), "points[2].time_from_start"),
        (dict(times=[0.0, math.inf], positions=[0.05, 0.05]), "points[1].time_from_start"),
        (
            dict(times=[0.0, 0.1], positions=[0.05, 0.05], velocities=[0.0, math.nan]),
            "points[1].velocities[0]",
        ),
        (dict(times=[0.0], positions=[0.05], names=("x", "y")), "joint_names ['x', 'y']"),
        (dict(times=[0.0], positions=[0.05], start=math.nan), "header.stamp"),
        (dict(times=[], positions=[]), "points is empty"),
    ],
)
def test_invalid_trajectories_are_rejected_naming_the_value(kwargs, named):
    with pytest.raises(TrajectoryError, match=named.replace("[", r"\[").replace("]", r"\]")):
        _trajectory(**kwargs)


def test_outside_travel_names_the_point_and_the_travel():
    with pytest.raises(TrajectoryError, match=r"points\[1\].*0.2.*travel \[0, 0.1\]"):
        _trajectory([0.0, 0.1], [0.05, 0.2])


def test_size_mismatches_are_rejected():
    with pytest.raises(TrajectoryError, match=r"points\[0\].positions has 1 values for 2"):
        ReferenceTrajectory.from_points(["other", "ballscrew"], 0.0, [0.0], [[0.05]], [[]], *TRAVEL)
    with pytest.raises(TrajectoryError, match="all points or none"):
        ReferenceTrajectory.from_points(
            ["ballscrew"], 0.0, [0.0, 1.0], [[0.05], [0.05]], [[0.0], []], *TRAVEL
        )


def test_the_ballscrew_column_is_used_among_several_joints():
    trajectory = _trajectory([0.0, 1.0], [0.05, 0.06], names=("other", "ballscrew"))
    assert trajectory.positions_m == (0.05, 0.06)


# -- runtime -------------------------------------------------------------------------------
def test_float64_cancels_a_trajectory_and_a_trajectory_replaces_float64():
    runtime = ControllerRuntime()
    runtime.set_gains(gains("case2"))
    assert runtime.set_reference(0.051) is None
    runtime.step(0.0, 0.05, 0.0)
    assert runtime.row[cs.REFERENCE_M] == 0.051
    assert runtime.set_trajectory(_trajectory([0.0, 1.0], [0.06, 0.07], velocities=[0.01, 0.01])) is None
    runtime.step(0.5, 0.05, 0.0)  # zero stamp: τ = 0 at this measurement
    assert (runtime.row[cs.REFERENCE_M], runtime.row[cs.REFERENCE_VELOCITY_M_S]) == (0.06, 0.01)
    runtime.step(1.0, 0.05, 0.0)
    assert runtime.row[cs.REFERENCE_M] == pytest.approx(0.065, abs=1e-15)
    assert runtime.set_reference_velocity(0.5) is None  # ignored: the trajectory gives rv
    runtime.step(1.1, 0.05, 0.0)
    assert runtime.row[cs.REFERENCE_VELOCITY_M_S] == 0.01
    assert runtime.set_reference(0.052) is None
    assert runtime.trajectory is None
    runtime.step(0.7, 0.05, 0.0)
    # The velocity the trajectory gave last is not kept with a Float64 position.
    assert (runtime.row[cs.REFERENCE_M], runtime.row[cs.REFERENCE_VELOCITY_M_S]) == (0.052, 0.0)


def test_a_rejected_trajectory_keeps_the_previous_reference():
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.06)
    runtime.set_reference(0.051)
    problem = runtime.set_trajectory(_trajectory([0.0, 1.0], [0.05, 0.07]))
    assert problem is not None and "points[1]" in problem and "0.051" in problem
    assert runtime.counters.rejected_references == 1
    runtime.step(0.5, 0.05, 0.0)
    assert runtime.row[cs.REFERENCE_M] == 0.051


def test_a_zero_stamp_starts_at_the_next_measurement_and_a_stamp_is_absolute():
    relative = ControllerRuntime()
    relative.step(1.0, 0.05, 0.0)
    relative.set_trajectory(_trajectory([0.0, 0.0, 1.0], [0.05, 0.06, 0.06]))
    relative.step(2.0, 0.05, 0.0)  # τ = 0 here: the jump applies
    assert relative.row[cs.REFERENCE_M] == 0.06
    absolute = ControllerRuntime()
    absolute.set_trajectory(_trajectory([0.0, 0.0, 1.0], [0.05, 0.06, 0.06], start=2.5))
    absolute.step(2.0, 0.05, 0.0)
    assert absolute.row[cs.REFERENCE_M] == 0.05  # before the start: the first point
    absolute.step(2.5, 0.05, 0.0)
    assert absolute.row[cs.REFERENCE_M] == 0.06


def test_hold_freezes_the_last_trajectory_value_and_reset_drops_the_trajectory():
    runtime = ControllerRuntime()
    runtime.set_trajectory(_trajectory([0.0, 1.0], [0.05, 0.06]))
    runtime.step(0.5, 0.05, 0.0)
    used = runtime.row[cs.REFERENCE_M]
    runtime.hold(True)
    runtime.step(0.9, 0.05, 0.0)
    assert runtime.row[cs.REFERENCE_M] == used and runtime.row[cs.REFERENCE_VELOCITY_M_S] == 0.0
    runtime.hold(False)
    runtime.set_trajectory(_trajectory([0.0, 1.0], [0.05, 0.06]))
    runtime.reset()
    runtime.step(0.9, 0.0634, 0.0)
    assert runtime.trajectory is None and runtime.row[cs.REFERENCE_M] == 0.0634


def test_replaying_the_recorded_references_reproduces_the_commands():
    """What hls_tools.replay does with controller_state, on a trajectory-driven run."""
    profile = ReferenceProfile(
        profile="sine", amplitude_m=2e-4, frequency_rad_s=60.0, duration_s=0.05, start_time_s=0.005
    )
    runtime = ControllerRuntime()
    runtime.set_gains(gains("case2"))
    runtime.set_trajectory(_profile_trajectory(profile))
    plant = BallscrewPlant(PlantParameters())
    stamps, measured, rows, commands = [], [], [], []
    for k in range(800):
        t = ns_to_s(k * 100_000)
        y, v = plant.measure()
        commands.append(runtime.step(t, y, v))
        stamps.append(t)
        measured.append((y, v))
        rows.append(list(runtime.row))
        plant.advance(commands[-1])
    replay = ControllerRuntime()
    replay.set_gains(gains("case2"))
    replayed = []
    for t, (y, v), row in zip(stamps, measured, rows):
        replay.set_reference(row[cs.REFERENCE_M])
        replay.set_reference_velocity(row[cs.REFERENCE_VELOCITY_M_S])
        replayed.append(replay.step(t, y, v))
    assert replayed == commands
    assert max(abs(c) for c in commands) > 0.01  # the sine really moved the table


# -- profiles as trajectories ----------------------------------------------------------------
PROFILES = [
    ReferenceProfile(profile="step", start_time_s=0.01, amplitude_m=5e-4),
    ReferenceProfile(profile="step", start_time_s=0.0, amplitude_m=-5e-4),
    ReferenceProfile(profile="ramp", start_time_s=0.0123, speed_m_s=1e-4, duration_s=0.0311),
    ReferenceProfile(profile="ramp", start_time_s=0.01, speed_m_s=-2e-3, duration_s=0.03),
    ReferenceProfile(
        profile="sine", start_time_s=0.003, amplitude_m=1e-3, frequency_rad_s=80.0, duration_s=0.0405
    ),
    ReferenceProfile(
        profile="trapezoid", start_time_s=0.002, amplitude_m=-2e-5, speed_m_s=1e-3, acceleration_m_s2=0.5
    ),
    ReferenceProfile(
        profile="trapezoid", start_time_s=0.002, amplitude_m=1e-5, speed_m_s=2e-3, acceleration_m_s2=0.5
    ),  # a triangle
]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.profile)
def test_trajectory_points_reproduce_the_profile_at_nanosecond_stamps(profile):
    h = 1e-3
    trajectory = _profile_trajectory(profile, sample_period_s=h)
    times = np.array(trajectory.times_s)
    assert np.all(np.diff(times) >= 0.0)
    cursor = TrajectoryCursor(trajectory)
    # 1e-4 s steps plus odd stamps, all integer nanoseconds as measurement stamps are.
    stamps_ns = sorted(set(range(0, 60_000_000, 100_000)) | set(range(0, 60_000_000, 77_777)))
    errors, velocity_errors = [], []
    for ns in stamps_ns:
        t = ns_to_s(ns)
        r, rv = cursor.evaluate(t)
        r_ref, rv_ref = profile.evaluate(t)
        errors.append(abs(r - r_ref))
        velocity_errors.append(abs(rv - rv_ref))
    bound = profile.interpolation_error_bound_m(h)
    if profile.profile in ("step", "ramp"):
        assert bound == 0.0
        assert max(errors) <= ROUNDING_M, max(errors)
        assert max(velocity_errors) <= 1e-12 * max(abs(profile.speed_m_s), 1.0)
    else:
        assert 0.0 < max(errors) <= bound * (1.0 + 1e-6) + ROUNDING_M, (max(errors), bound)
        assert max(errors) > 0.2 * bound  # the bound is not vacuous for these profiles
    # Exactly at the points the profile's own value is used.
    for ns, p in zip(trajectory_points(profile, *TRAVEL, sample_period_s=h).times_ns, trajectory.positions_m):
        assert p == profile.evaluate(ns_to_s(ns))[0] or profile.profile == "step"


def test_the_step_is_a_jump_at_the_start_time():
    points = trajectory_points(ReferenceProfile(profile="step", start_time_s=0.01), *TRAVEL)
    assert points.times_ns == (10_000_000, 10_000_000)
    assert points.positions_m == (0.05, 0.05 + 1e-3)


def test_the_endless_ramp_holds_its_last_position_in_the_travel_and_the_sine_its_horizon():
    ramp = ReferenceProfile(profile="ramp", speed_m_s=1e-2, initial_position_m=0.05)
    points = trajectory_points(ramp, *TRAVEL)
    exit_s = ramp.travel_exit_time_s(*TRAVEL)
    assert ns_to_s(points.times_ns[-1]) == pytest.approx(exit_s, abs=2e-9)
    assert points.positions_m[-1] <= 0.1 and points.positions_m[-1] > 0.1 - 1e-9
    assert points.velocities_m_s[-1] == 0.0
    sine = ReferenceProfile(profile="sine", amplitude_m=1e-4)
    points = trajectory_points(sine, *TRAVEL, sample_period_s=1e-3, horizon_s=0.5)
    assert points.truncated and ns_to_s(points.times_ns[-1]) == pytest.approx(0.5, abs=2e-9)
    assert len(points.times_ns) == pytest.approx(501, abs=2)


def test_trajectory_modules_do_not_import_rclpy():
    code = (
        "import sys, hls_controller.trajectory, hls_controller.references, "
        "hls_controller.runtime; sys.exit('rclpy' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_reference_node_config_validates_the_output_parameters():
    from hls_controller.controller_config import REFERENCE_NODE_NAME, ReferenceNodeConfig, default_params
    from hls_controller.errors import ReferenceProfileError

    flat = default_params(REFERENCE_NODE_NAME)
    config = ReferenceNodeConfig.from_params(flat)
    assert (config.output, config.trajectory_sample_period_s) == ("trajectory", 1e-3)
    for name, bad in (
        ("output", "both"),
        ("trajectory_sample_period_s", 0.0),
        ("trajectory_sample_period_s", math.nan),
        ("trajectory_horizon_s", -1.0),
    ):
        with pytest.raises(ReferenceProfileError, match=name):
            ReferenceNodeConfig.from_params({**flat, name: bad})


# -- nodes ---------------------------------------------------------------------------------
def _spin_until(executor, predicate, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def _trajectory_msg(profile, names=("ballscrew",), stamp_s=0.0):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    points = trajectory_points(profile, *TRAVEL)
    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp.sec = int(stamp_s)
    msg.points = [
        JointTrajectoryPoint(
            positions=[p] * len(names),
            velocities=[v] * len(names),
            time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9),
        )
        for ns, p, v in zip(points.times_ns, points.positions_m, points.velocities_m_s)
    ]
    return msg


@pytest.mark.ros
def test_reference_node_publishes_one_latched_trajectory(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64
    from trajectory_msgs.msg import JointTrajectory

    from hls_common.qos import DATA_QOS, LATCHED_QOS as TRAJECTORY_QOS

    TRAJECTORY_TOPIC = "/ballscrew/reference_trajectory"  # the default namespace's
    from hls_controller.reference_node import ReferenceNode

    profile = ReferenceProfile(
        profile="sine", amplitude_m=1e-4, frequency_rad_s=30.0, duration_s=0.2, start_time_s=0.01
    )
    node = ReferenceNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("profile", value="sine"),
            Parameter("amplitude_m", value=1e-4),
            Parameter("frequency_rad_s", value=30.0),
            Parameter("duration_s", value=0.2),
            Parameter("start_time_s", value=0.01),
            Parameter("use_sim_time", value=True),
        ],
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    assert node.trajectories_published == 1  # at start-up, before any /clock
    # A subscriber that appears after the publication still receives it (transient local).
    bench = Node("trajectory_bench", context=rclpy_context)
    executor.add_node(bench)
    received, floats = [], []
    bench.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, received.append, TRAJECTORY_QOS)
    bench.create_subscription(Float64, "/ballscrew/reference", floats.append, DATA_QOS)
    try:
        assert _spin_until(executor, lambda: len(received) == 1)
        executor_spin_extra = _spin_until(executor, lambda: len(received) > 1, 0.3)
        assert not executor_spin_extra and floats == []
        msg = received[0]
        assert list(msg.joint_names) == ["ballscrew"]
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 0)
        expected = trajectory_points(profile, *TRAVEL)
        assert [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points] == list(
            expected.times_ns
        )
        assert [p.positions[0] for p in msg.points] == list(expected.positions_m)
        assert [p.velocities[0] for p in msg.points] == list(expected.velocities_m_s)
        # An accepted change publishes the new profile; a refused one publishes nothing.
        (result,) = node.set_parameters([Parameter("amplitude_m", value=0.08)])
        assert not result.successful and node.trajectories_published == 1
        (result,) = node.set_parameters([Parameter("amplitude_m", value=2e-4)])
        assert result.successful
        assert _spin_until(executor, lambda: len(received) == 2)
        assert max(p.positions[0] for p in received[1].points) > 0.05 + 1.9e-4
    finally:
        executor.shutdown()
        bench.destroy_node()
        node.destroy_node()


@pytest.mark.ros
def test_controller_follows_a_trajectory_in_lockstep_and_float64_cancels_it(rclpy_context):
    """Fake lockstep (measurement k -> command k -> plant); the reference of every step is r(t_k)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from hls_interfaces.msg import ControllerState, CurrentCommand
    from std_msgs.msg import Float64
    from trajectory_msgs.msg import JointTrajectory

    from hls_common.qos import DATA_QOS
    from hls_common.qos import LATCHED_QOS as TRAJECTORY_QOS

    TRAJECTORY_TOPIC = "/ballscrew/reference_trajectory"  # the default namespace's
    from hls_controller.controller_node import ControllerNode

    served = design("case2").served_parameters()
    controller = ControllerNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("gains_source", value="parameters"),
            Parameter("watchdog_timeout_s", value=0.0),
            *[Parameter(n, value=served[n]) for n in served if n.startswith("controller.")],
        ],
    )
    bench = Node("lockstep_bench", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(controller)
    executor.add_node(bench)
    commands, states = [], []
    bench.create_subscription(
        CurrentCommand, "/ballscrew/current_command", lambda m: commands.append(m.current_a), DATA_QOS
    )
    bench.create_subscription(
        ControllerState, "/ballscrew/controller_state", lambda m: states.append(cs.state_row(m)), DATA_QOS
    )
    measurement_pub = bench.create_publisher(JointState, "/ballscrew/joint_states", DATA_QOS)
    reference_pub = bench.create_publisher(Float64, "/ballscrew/reference", DATA_QOS)
    trajectory_pub = bench.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
    profile = ReferenceProfile(profile="ramp", speed_m_s=1e-4, start_time_s=0.002, duration_s=0.01)
    try:
        # A wrong joint is refused naming the names, and nothing is followed.
        trajectory_pub.publish(_trajectory_msg(profile, names=("x_axis",)))
        assert _spin_until(executor, lambda: controller.runtime.counters.rejected_references == 1)
        assert controller.runtime.trajectory is None
        trajectory_pub.publish(_trajectory_msg(profile))
        assert _spin_until(executor, lambda: controller.runtime.trajectory is not None)
        assert _spin_until(executor, lambda: measurement_pub.get_subscription_count() > 0)
        plant = BallscrewPlant(PlantParameters())
        msg = JointState(name=["ballscrew"], position=[0.0], velocity=[0.0], effort=[0.0])
        stamps = []
        for k in range(200):
            ns = k * 100_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
            y, v = plant.measure()
            msg.position, msg.velocity = [y], [v]
            before = len(commands)
            measurement_pub.publish(msg)
            assert _spin_until(executor, lambda: len(commands) > before), k
            plant.advance(commands[-1])
            stamps.append(stamp_to_s(*divmod(ns, 10**9)))
        assert _spin_until(executor, lambda: len(states) == 200)
        rows = np.array(states)
        expected = profile.sample(np.array(stamps))
        assert np.max(np.abs(rows[:, cs.REFERENCE_M] - expected[0])) <= ROUNDING_M
        assert np.allclose(rows[:, cs.REFERENCE_VELOCITY_M_S], expected[1], rtol=1e-9, atol=0.0)
        assert rows[-1, cs.REFERENCE_M] == pytest.approx(0.05 + 1e-6, abs=1e-15)  # held at the end
        # A Float64 reference cancels the trajectory.
        reference_pub.publish(Float64(data=0.0503))
        assert _spin_until(executor, lambda: controller.runtime.trajectory is None)
        msg.header.stamp.nanosec = 200 * 100_000
        measurement_pub.publish(msg)
        assert _spin_until(executor, lambda: len(states) == 201)
        assert states[-1][cs.REFERENCE_M] == 0.0503
    finally:
        executor.shutdown()
        bench.destroy_node()
        controller.destroy_node()


# -- the real graph ------------------------------------------------------------------------
GRAPH_STEPS = 800
GRAPH_PROFILES = {
    "ramp": ["profile:=ramp", "speed_m_s:=0.0001", "start_time_s:=0.0105", "duration_s:=0.05"],
    "sine": [
        "profile:=sine",
        "amplitude_m:=0.0002",
        "frequency_rad_s:=60.0",
        "start_time_s:=0.005",
        "duration_s:=0.0603",
    ],
}


def _args(pairs):
    return [arg for pair in pairs for arg in ("-p", pair)]


@pytest.mark.ros
@pytest.mark.parametrize("kind", sorted(GRAPH_PROFILES))
def test_lockstep_graph_uses_the_profile_at_every_measurement_stamp(node_processes, rclpy_context, kind):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    from sensor_msgs.msg import JointState
    from hls_interfaces.msg import ControllerState, CurrentCommand
    from std_srvs.srv import SetBool

    from hls_controller.controller_config import REFERENCE_NODE_NAME, ReferenceNodeConfig, default_params
    from hls_common.qos import DATA_QOS
    from hls_controller.gains_sources import DESIGN_GAINS_REQUEST, gains_from_design_values

    sim_time = ["-p", "use_sim_time:=true"]
    processes = [
        node_processes.start("design_node", ["--ros-args", *sim_time]),
        node_processes.start(
            "sim_node",
            [
                "--ros-args",
                "-p",
                "start_paused:=true",
                "-p",
                "lockstep_republish:=false",
                "-p",
                f"stop_time_s:={GRAPH_STEPS * 1e-4}",
            ],
        ),
        node_processes.start("controller_node", ["--ros-args", *sim_time, "-p", "diagnostics_period_s:=0.2"]),
        # The reference node starts last, publishes at once, and the controller gets the
        # trajectory through transient local whenever it matches.
        node_processes.start(
            "reference_node", ["--ros-args", *sim_time, *_args(GRAPH_PROFILES[kind] + ["output:=trajectory"])]
        ),
    ]
    flat = dict(default_params(REFERENCE_NODE_NAME))
    for pair in GRAPH_PROFILES[kind]:
        name, value = pair.split(":=")
        flat[name] = value if name == "profile" else float(value)
    config = ReferenceNodeConfig.from_params(flat)
    profile = config.profile

    bench = Node("trajectory_graph_bench", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(bench)
    states, commands, joints = [], [], []
    loop = {}
    bench.create_subscription(
        ControllerState, "/ballscrew/controller_state", lambda m: states.append(cs.state_row(m)), DATA_QOS
    )
    bench.create_subscription(
        CurrentCommand, "/ballscrew/current_command", lambda m: commands.append(m.current_a), DATA_QOS
    )
    bench.create_subscription(
        JointState,
        "/ballscrew/joint_states",
        lambda m: joints.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
        DATA_QOS,
    )

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name == "/ballscrew/hls_controller: control loop":
                loop.update({kv.key: kv.value for kv in status.values})

    bench.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
    try:

        def ready():
            for proc in processes:
                assert proc.poll() is None, node_processes.log_text(proc)
            subs = {i.node_name for i in bench.get_subscriptions_info_by_topic("/ballscrew/current_command")}
            return (
                loop.get("has_gains") == "true"
                and loop.get("reference_source") == "trajectory"
                and "ballscrew_sim" in subs
                and bench.count_subscribers("/ballscrew/joint_states") >= 2
            )

        assert _spin_until(executor, ready, 60.0), loop
        _spin_until(executor, lambda: False, 0.5)
        pause = bench.create_client(SetBool, "/ballscrew/ballscrew_sim/pause")
        assert _spin_until(executor, pause.service_is_ready, 10.0)
        future = pause.call_async(SetBool.Request(data=False))
        assert _spin_until(executor, future.done, 10.0) and future.result().success
        # The commands too: the comparison with the offline loop needs every one of them.
        assert _spin_until(
            executor,
            lambda: (
                len(states) >= GRAPH_STEPS and len(joints) >= GRAPH_STEPS and len(commands) >= GRAPH_STEPS
            ),
            60.0,
        ), (len(states), len(joints), len(commands))
        _spin_until(executor, lambda: False, 0.3)
        assert len(states) == GRAPH_STEPS and len(joints) == GRAPH_STEPS
        assert len(commands) == GRAPH_STEPS

        rows = np.array(states)
        stamps = np.array([ns_to_s(ns) for ns in joints])
        assert np.array_equal(rows[:, cs.STAMP_S], stamps)
        r_profile, rv_profile = profile.sample(stamps)
        error = np.abs(rows[:, cs.REFERENCE_M] - r_profile)
        bound = profile.interpolation_error_bound_m(config.trajectory_sample_period_s)
        assert error.max() <= max(bound * (1.0 + 1e-6), 0.0) + ROUNDING_M, (error.max(), bound)
        if kind == "ramp":
            assert bound == 0.0
            assert np.allclose(rows[:, cs.REFERENCE_VELOCITY_M_S], rv_profile, rtol=1e-9, atol=0.0)
        # The profile really moved during the run, from r0 to its end.
        assert r_profile[0] == 0.05 and abs(r_profile[-1] - 0.05) > 1e-6
        assert rows[-1, cs.REFERENCE_M] == pytest.approx(r_profile[-1], abs=bound + ROUNDING_M)

        # The recorded references still make the run reproducible offline, bit for bit.
        get = bench.create_client(GetParameters, "/ballscrew/design_node/get_parameters")
        assert _spin_until(executor, get.service_is_ready, 10.0)
        future = get.call_async(GetParameters.Request(names=list(DESIGN_GAINS_REQUEST)))
        assert _spin_until(executor, future.done, 10.0)
        values = {
            n: parameter_value_to_python(v) for n, v in zip(DESIGN_GAINS_REQUEST, future.result().values)
        }
        offline = simulate_closed_loop(
            gains_from_design_values(values),
            PlantParameters.from_file(),
            rows[:, cs.REFERENCE_M],
            rows[:, cs.REFERENCE_VELOCITY_M_S],
        )
        assert np.array_equal(offline["command_a"], np.array(commands))
    finally:
        executor.shutdown()
        bench.destroy_node()
