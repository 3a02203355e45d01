"""Controller and reference nodes in-process (composition) against test publishers."""

from __future__ import annotations

import math
import time

import pytest

from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_controller import controller_state as cs
from hls_controller.runtime import ControllerRuntime

from .helpers import design, gains

pytestmark = pytest.mark.ros


def _ros():
    import rclpy  # noqa: F401 - imported lazily so collection works without a ROS context
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401 - handed out by locals()
    from rclpy.executors import SingleThreadedExecutor  # noqa: F401
    from rclpy.node import Node  # noqa: F401
    from rclpy.parameter import Parameter  # noqa: F401
    from rosgraph_msgs.msg import Clock  # noqa: F401
    from sensor_msgs.msg import JointState  # noqa: F401
    from std_msgs.msg import Float64  # noqa: F401
    from std_srvs.srv import SetBool, Trigger  # noqa: F401
    from hls_interfaces.msg import ControllerState, CurrentCommand  # noqa: F401

    return locals()


class Bench:
    """A test node with the controller's counterpart topics, and one executor for all."""

    def __init__(self, context, *nodes):
        r = _ros()
        from hls_common.qos import DATA_QOS

        self.r = r
        self.node = r["Node"]("bench", context=context)
        self.executor = r["SingleThreadedExecutor"](context=context)
        for node in (self.node, *nodes):
            self.executor.add_node(node)
        self.commands, self.states, self.diagnostics = [], [], []
        self.references, self.velocities = [], []
        n = self.node
        n.create_subscription(
            r["CurrentCommand"],
            "/ballscrew/current_command",
            lambda m: self.commands.append(m.current_a),
            DATA_QOS,
        )
        n.create_subscription(
            r["ControllerState"],
            "/ballscrew/controller_state",
            lambda m: self.states.append((cs.LABEL, cs.state_row(m))),
            DATA_QOS,
        )
        n.create_subscription(
            r["DiagnosticArray"], "/diagnostics", lambda m: self.diagnostics.extend(m.status), 100
        )
        n.create_subscription(
            r["Float64"], "/ballscrew/reference", lambda m: self.references.append(m.data), DATA_QOS
        )
        n.create_subscription(
            r["Float64"], "/ballscrew/reference_velocity", lambda m: self.velocities.append(m.data), DATA_QOS
        )
        self.measurement_pub = n.create_publisher(r["JointState"], "/ballscrew/joint_states", DATA_QOS)
        self.reference_pub = n.create_publisher(r["Float64"], "/ballscrew/reference", DATA_QOS)
        self.clock_pub = n.create_publisher(r["Clock"], "/clock", DATA_QOS)
        self.measurement = r["JointState"](name=["ballscrew"], position=[0.0], velocity=[0.0], effort=[0.0])

    def spin_until(self, predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def wait_matched(self, timeout=5.0):
        assert self.spin_until(
            lambda: (
                self.measurement_pub.get_subscription_count() > 0
                and self.node.count_publishers("/ballscrew/current_command") > 0
            ),
            timeout,
        )

    def measure(self, t_s, position, velocity, wait=True):
        m = self.measurement
        m.header.stamp.sec = int(t_s)
        m.header.stamp.nanosec = int(round((t_s - int(t_s)) * 1e9))
        m.position = [float(position)]
        m.velocity = [float(velocity)]
        before = len(self.commands)
        self.measurement_pub.publish(m)
        if wait:
            assert self.spin_until(lambda: len(self.commands) > before), "no command"
            return self.commands[-1]
        return None

    def reference(self, value):
        self.reference_pub.publish(self.r["Float64"](data=float(value)))
        self.spin_until(lambda: False, 0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def r_diag():
    from diagnostic_msgs.msg import DiagnosticStatus

    return DiagnosticStatus


def _parameter_gains(result):
    from rclpy.parameter import Parameter

    served = result.served_parameters()
    return [Parameter("gains_source", value="parameters")] + [
        Parameter(name, value=served[name]) for name in served if name.startswith("controller.")
    ]


def _controller(context, overrides=()):
    from rclpy.parameter import Parameter
    from hls_controller.controller_node import ControllerNode

    # The watchdog is off unless a test turns it on: a slow test machine must not trip it.
    return ControllerNode(
        context=context,
        parameter_overrides=[
            Parameter("diagnostics_period_s", value=0.2),
            Parameter("watchdog_timeout_s", value=0.0),
            *overrides,
        ],
    )


def test_standalone_gains_lockstep_by_hand_equals_the_runtime(rclpy_context):
    """Fake lockstep: measurement k -> command k -> plant step; commands equal the core's."""
    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        plant = BallscrewPlant(PlantParameters())
        reference_plant = BallscrewPlant(PlantParameters())
        core = ControllerRuntime()
        core.set_gains(gains("case2"))
        commands, expected, measured = [], [], []
        for k in range(300):
            if k == 50:
                bench.reference(0.0502)
                core.set_reference(0.0502)
            t = k * 1e-4
            y, v = plant.measure()
            measured.append(y)
            commands.append(bench.measure(t, y, v))
            plant.advance(commands[-1])
            y_ref, v_ref = reference_plant.measure()
            expected.append(core.step(t, y_ref, v_ref))
            reference_plant.advance(expected[-1])
        assert commands == expected
        assert bench.spin_until(lambda: len(bench.states) == 300)
        label, first = bench.states[0]
        assert label == cs.LABEL
        assert first[cs.REFERENCE_M] == measured[0]  # held the first measured position
        assert bench.states[-1][1][cs.REFERENCE_M] == 0.0502
        assert all(0.0 < row[cs.COMPUTE_TIME_S] < 0.05 for _, row in bench.states)
        assert bench.states[100][1][cs.DESIGN_REVISION] == 0.0  # gains from parameters
        assert plant.position_m > 0.0501  # the table moved towards the new reference
    finally:
        bench.close()
        controller.destroy_node()


def test_without_gains_it_commands_zero_and_says_why(rclpy_context):
    from rclpy.parameter import Parameter

    controller = _controller(rclpy_context, [Parameter("design_node_name", value="no_such_design_node")])
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        bench.reference(0.06)
        assert bench.measure(0.0, 0.05, 0.0) == 0.0
        assert bench.measure(1e-4, 0.05, 0.0) == 0.0
        assert bench.spin_until(lambda: any("no gains" in s.message for s in bench.diagnostics), 3.0)
        status = next(s for s in bench.diagnostics if "no gains" in s.message)
        assert status.level == r_diag().WARN
        assert "no_such_design_node" in status.message
        assert bench.states[-1][1][cs.DESIGN_REVISION] == -1.0
    finally:
        bench.close()
        controller.destroy_node()


def test_bad_references_are_rejected_over_ros(rclpy_context):
    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        bench.reference(0.052)
        for bad in (math.nan, math.inf, 0.2, -0.01):
            bench.reference(bad)
        bench.measure(0.0, 0.05, 0.0)
        assert bench.spin_until(lambda: len(bench.states) == 1)
        assert bench.states[0][1][cs.REFERENCE_M] == 0.052
        assert controller.runtime.counters.rejected_references == 4
        assert bench.spin_until(lambda: any("rejected" in s.message for s in bench.diagnostics), 3.0)
    finally:
        bench.close()
        controller.destroy_node()


def test_hold_and_reset_services(rclpy_context):
    r = _ros()
    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    bench = Bench(rclpy_context, controller)
    hold = bench.node.create_client(r["SetBool"], "/ballscrew/hls_controller/hold")
    reset = bench.node.create_client(r["Trigger"], "/ballscrew/hls_controller/reset")
    try:
        bench.wait_matched()
        assert bench.spin_until(lambda: hold.service_is_ready() and reset.service_is_ready())
        bench.reference(0.051)
        bench.measure(0.0, 0.05, 0.0)

        def call(client, request):
            future = client.call_async(request)
            assert bench.spin_until(future.done)
            return future.result()

        assert call(hold, r["SetBool"].Request(data=True)).success
        bench.reference(0.07)
        bench.measure(1e-4, 0.05, 0.0)
        assert bench.spin_until(lambda: len(bench.states) == 2)
        assert bench.states[-1][1][cs.REFERENCE_M] == 0.051
        assert call(hold, r["SetBool"].Request(data=False)).success
        assert call(reset, r["Trigger"].Request()).success
        assert bench.measure(2e-4, 0.0634, 0.0) == 0.0
        assert bench.spin_until(lambda: len(bench.states) == 3)
        assert bench.states[-1][1][cs.REFERENCE_M] == 0.0634
    finally:
        bench.close()
        controller.destroy_node()


def test_invalid_parameter_change_is_refused_and_the_old_value_kept(rclpy_context):
    from rclpy.parameter import Parameter

    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    try:
        (result,) = controller.set_parameters([Parameter("current_limit_a", value=-1.0)])
        assert not result.successful and "current_limit_a" in result.reason
        assert controller.get_parameter("current_limit_a").value == 2.0
        (result,) = controller.set_parameters([Parameter("controller.n_states", value=3)])
        assert not result.successful and "controller." in result.reason
        (result,) = controller.set_parameters([Parameter("current_limit_a", value=0.5)])
        assert result.successful
        assert controller.runtime.options.current_limit_a == 0.5
    finally:
        controller.destroy_node()


def test_watchdog_commands_zero_when_measurements_stop_in_real_time(rclpy_context):
    from rclpy.parameter import Parameter

    controller = _controller(
        rclpy_context, [*_parameter_gains(design("case2")), Parameter("watchdog_timeout_s", value=0.2)]
    )
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        bench.reference(0.0502)
        for k in range(20):
            bench.measure(k * 1e-4, 0.05, 0.0)
        regular = len(bench.commands)
        assert bench.commands[-1] > 0.05  # pushing towards the reference
        assert bench.spin_until(lambda: len(bench.commands) > regular, 2.0)
        assert bench.commands[regular] == 0.0
        assert bench.spin_until(
            lambda: any(s.level == r_diag().ERROR and "watchdog" in s.message for s in bench.diagnostics), 2.0
        )
        # Back to normal, continuing from 0 A without a jump.
        assert abs(bench.measure(1.0, 0.05, 0.0)) < 1e-12
    finally:
        bench.close()
        controller.destroy_node()


def test_watchdog_stays_quiet_while_the_controller_has_no_gains(rclpy_context):
    """Without gains the command is 0 A already: a measurement gap then (a simulator starved
    while the design node computes) is not a fault to report."""
    from rclpy.parameter import Parameter

    controller = _controller(
        rclpy_context,
        [
            Parameter("design_node_name", value="no_such_design_node"),
            Parameter("watchdog_timeout_s", value=0.05),
        ],
    )
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        for k in range(5):
            assert bench.measure(k * 1e-4, 0.05, 0.0) == 0.0
        answered = len(bench.commands)
        # Ten watchdog periods of silence, and diagnostics published meanwhile.
        assert bench.spin_until(lambda: any("no gains" in s.message for s in bench.diagnostics), 3.0)
        bench.spin_until(lambda: False, 0.5)
        assert len(bench.commands) == answered
        assert not any("watchdog" in s.message and s.level == r_diag().ERROR for s in bench.diagnostics)
    finally:
        bench.close()
        controller.destroy_node()


def test_watchdog_counts_silence_from_the_gains_not_from_a_gap_before_them(rclpy_context):
    """A gap in the measurements while the design node computes, then gains: the watchdog
    starts from the gains. It tripped at once on a loaded CI machine before (the last
    measurement was 0.33 s older than the gains, at watchdog_timeout_s 0.05 s)."""
    r = _ros()
    Parameter = r["Parameter"]
    controller = _controller(
        rclpy_context,
        [
            Parameter("design_node_name", value="late_design"),
            Parameter("gains_retry_period_s", value=0.05),
            Parameter("watchdog_timeout_s", value=0.2),
        ],
    )
    bench = Bench(rclpy_context, controller)
    late_design = None
    try:
        bench.wait_matched()
        for k in range(5):
            assert bench.measure(k * 1e-4, 0.05, 0.0) == 0.0
        bench.spin_until(lambda: False, 0.6)  # three watchdog periods of silence, without gains
        late_design = r["Node"]("late_design", namespace="/ballscrew", context=rclpy_context)
        late_design.declare_parameter("design_revision", 1)
        for name, value in design("case2").served_parameters().items():
            late_design.declare_parameter(name, value)
        bench.executor.add_node(late_design)
        assert bench.spin_until(lambda: controller.runtime.gains is not None, 10.0), [
            s.message for s in bench.diagnostics
        ][-3:]
        # The watchdog's 10 ms timer runs before the next measurement arrives, as on CI.
        bench.spin_until(lambda: False, 0.05)
        for k in range(5, 200):
            bench.measure(k * 1e-4, 0.05, 0.0)
        assert not any("watchdog" in s.message and s.level == r_diag().ERROR for s in bench.diagnostics)
        # Armed all the same: silence after the gains trips it.
        assert bench.spin_until(
            lambda: any("watchdog" in s.message and s.level == r_diag().ERROR for s in bench.diagnostics), 2.0
        )
    finally:
        bench.close()
        if late_design is not None:
            late_design.destroy_node()
        controller.destroy_node()


def test_the_stamps_period_is_checked_against_control_period_s_and_missed_samples_are_not_a_mismatch(
    rclpy_context,
):
    """Measurements stamped every 1 ms at control_period_s 0.1 ms: an ERROR naming both. Missed
    measurements (a controller behind under load) lengthen the gaps, not the period."""
    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    bench = Bench(rclpy_context, controller)

    def period_errors():
        return [
            s.message
            for s in bench.diagnostics
            if s.level == r_diag().ERROR and "control_period_s" in s.message
        ]

    try:
        bench.wait_matched()
        bench.reference(0.05)
        stamps = [k * 1e-4 for k in range(400) if k % 3 != 1]  # a third of them missed
        for t in stamps:
            bench.measure(t, 0.05, 0.0)
        bench.spin_until(lambda: len(bench.diagnostics) >= 2, 3.0)
        assert period_errors() == []
        for k in range(1, 200):
            bench.measure(0.04 + k * 1e-3, 0.05, 0.0)
        assert bench.spin_until(lambda: period_errors(), 3.0)
        assert "stamped every 0.001 s but control_period_s is 0.0001 s" in period_errors()[-1]
    finally:
        bench.close()
        controller.destroy_node()


def test_watchdog_is_off_in_sim_time(rclpy_context):
    from rclpy.parameter import Parameter

    controller = _controller(
        rclpy_context, [*_parameter_gains(design("case2")), Parameter("use_sim_time", value=True)]
    )
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        bench.measure(0.0, 0.05, 0.0)
        count = len(bench.commands)
        bench.spin_until(lambda: False, 0.2)
        assert len(bench.commands) == count
    finally:
        bench.close()
        controller.destroy_node()


def _reference_node(context, **values):
    from rclpy.parameter import Parameter
    from hls_controller.reference_node import ReferenceNode

    return ReferenceNode(
        context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )


def test_reference_node_publishes_the_profile_on_each_clock_tick(rclpy_context):
    from hls_common.stamps import stamp_to_s
    from hls_controller.references import ReferenceProfile

    r = _ros()
    node = _reference_node(
        rclpy_context, profile="ramp", speed_m_s=2e-4, start_time_s=0.001, use_sim_time=True, output="stream"
    )
    bench = Bench(rclpy_context, node)
    try:
        assert bench.spin_until(
            lambda: (
                bench.clock_pub.get_subscription_count() > 0
                and bench.node.count_publishers("/ballscrew/reference") > 0
            )
        )
        profile = ReferenceProfile(profile="ramp", speed_m_s=2e-4, start_time_s=0.001)
        ticks_ns = [k * 100_000 for k in range(40)]
        for ns in ticks_ns:
            msg = r["Clock"]()
            msg.clock.nanosec = ns
            bench.clock_pub.publish(msg)
        assert bench.spin_until(lambda: len(bench.references) == 40)
        expected = [profile.evaluate(stamp_to_s(0, ns)) for ns in ticks_ns]
        assert bench.references == [e[0] for e in expected]
        # A stream is positions only: the velocity reference comes with a trajectory, so no
        # separate velocity topic can tear from the position.
        assert bench.velocities == []
        assert bench.node.count_publishers("/ballscrew/reference_velocity") == 0
    finally:
        bench.close()
        node.destroy_node()


def test_reference_node_step_sends_no_velocity_and_refuses_bad_changes(rclpy_context):
    from rclpy.parameter import Parameter

    r = _ros()
    node = _reference_node(
        rclpy_context, profile="step", amplitude_m=1e-3, use_sim_time=True, output="stream"
    )
    bench = Bench(rclpy_context, node)
    try:
        assert bench.spin_until(lambda: bench.clock_pub.get_subscription_count() > 0)
        for k in range(5):
            msg = r["Clock"]()
            msg.clock.nanosec = k * 100_000
            bench.clock_pub.publish(msg)
        assert bench.spin_until(lambda: len(bench.references) == 5)
        bench.spin_until(lambda: False, 0.1)
        assert bench.velocities == []
        assert bench.references[-1] == 0.05 + 1e-3
        (result,) = node.set_parameters([Parameter("amplitude_m", value=0.08)])
        assert not result.successful and "outside the travel" in result.reason
        (result,) = node.set_parameters([Parameter("profile", value="zigzag")])
        assert not result.successful and "profile" in result.reason
        assert node.get_parameter("amplitude_m").value == 1e-3
    finally:
        bench.close()
        node.destroy_node()


def test_gains_source_can_change_while_running(rclpy_context, tmp_path):
    import json
    from rclpy.parameter import Parameter

    controller = _controller(rclpy_context, _parameter_gains(design("case2")))
    bench = Bench(rclpy_context, controller)
    try:
        bench.wait_matched()
        bench.reference(0.0501)
        for k in range(30):
            bench.measure(k * 1e-4, 0.05, 0.0)
        last = bench.commands[-1]
        result = controller.set_parameters_atomically(
            [Parameter("gains_source", value="pid"), Parameter("pid.crossover_rad_s", value=2000.0)]
        )
        assert result.successful, result.reason
        assert controller.runtime.gains.source == "pid"
        # bumpless: the first PID command continues from the last H-infinity one
        assert bench.measure(30e-4, 0.05, 0.0) == pytest.approx(last, abs=1e-9)
        path = tmp_path / "design.json"
        path.write_text(json.dumps(design("case1").to_dict()))
        result = controller.set_parameters_atomically(
            [Parameter("gains_source", value="design_json"), Parameter("design_json_path", value=str(path))]
        )
        assert result.successful, result.reason
        assert controller.runtime.gains.source == "design_json"
        assert controller.runtime.gains.n_states == design("case1").controller_discrete.nstates
    finally:
        bench.close()
        controller.destroy_node()


def test_a_live_design_change_between_1_dof_and_2_dof_is_bumpless(rclpy_context):
    """The design node's two_dof.enabled switched on and off while the controller runs: the
    controller follows each design revision (2 inputs, then 4, then 2) and each first command
    of a new layout continues from the last one."""
    from hls_design.design_node import DesignNode

    r = _ros()
    Parameter = r["Parameter"]
    designer = DesignNode(context=rclpy_context)
    controller = _controller(rclpy_context, [Parameter("gains_retry_period_s", value=0.1)])
    bench = Bench(rclpy_context, controller, designer)
    try:
        bench.wait_matched()
        assert bench.spin_until(lambda: controller.runtime.gains is not None, 30.0)
        bench.reference(0.0502)
        k = 0
        for layout, enabled in ((4, True), (2, False)):
            for _ in range(30):
                bench.measure(k * 1e-4, 0.05 + 1e-7 * k, 0.0)
                k += 1
            last = bench.commands[-1]
            (result,) = designer.set_parameters([Parameter("two_dof.enabled", value=enabled)])
            assert result.successful, result.reason
            assert bench.spin_until(lambda: controller.runtime.gains.n_inputs == layout, 30.0)
            first = bench.measure(k * 1e-4, 0.05 + 1e-7 * k, 0.0)
            k += 1
            assert first == pytest.approx(last, abs=1e-9), (layout, first, last)
            # ... and then it controls: the next commands move on from there.
            for _ in range(30):
                bench.measure(k * 1e-4, 0.05 + 1e-7 * k, 0.0)
                k += 1
            assert bench.commands[-1] != last
    finally:
        bench.close()
        controller.destroy_node()
        designer.destroy_node()


def test_reference_node_timer_mode(rclpy_context):
    node = _reference_node(
        rclpy_context, profile="sine", amplitude_m=1e-4, publish_period_s=0.02, output="stream"
    )
    bench = Bench(rclpy_context, node)
    try:
        assert bench.spin_until(lambda: len(bench.references) >= 5)
        assert node._clock_sub is None  # timer mode does not listen to /clock
        assert all(abs(r - 0.05) <= 1e-4 for r in bench.references)
    finally:
        bench.close()
        node.destroy_node()
