"""NaN, inf, malformed and flooding messages sent to running nodes (in-process nodes).

Every case must end in a safe hold (finite command within the current limit, counted and
reported in /diagnostics) and the node must keep running afterwards.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from .graph import CURRENT_LIMIT_A, PERIOD_S, Probe, design_json, status_of, status_values

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]

BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308]


def _controller(context, tmp_path, **overrides):
    from rclpy.parameter import Parameter

    from hls_controller.controller_node import ControllerNode

    design = tmp_path / "design.json"
    design.write_text(design_json())
    values = {
        "gains_source": "design_json",
        "design_json_path": str(design),
        "watchdog_timeout_s": 0.0,
        "diagnostics_period_s": 0.1,
        "control_period_s": PERIOD_S,
        **overrides,
    }
    return ControllerNode(
        context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )


def _joint_state(t_s, position, velocity, name=("ballscrew",)):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(name), position=list(position), velocity=list(velocity))
    msg.header.stamp.sec = int(t_s)
    msg.header.stamp.nanosec = int(round((t_s - int(t_s)) * 1e9))
    return msg


def test_controller_holds_a_safe_command_on_bad_measurements(rclpy_context, tmp_path):
    from sensor_msgs.msg import JointState

    from hls_common.qos import DATA_QOS

    controller = _controller(rclpy_context, tmp_path)
    probe = Probe.create(rclpy_context)
    probe.executor.add_node(controller)
    pub = probe.node.create_publisher(JointState, "/ballscrew/joint_states", DATA_QOS)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 5)
    probe.publish_reference(0.05)
    assert probe.spin_until(lambda: controller.runtime.reference_m == 0.05, 5)
    dt = 2e-3
    k = 0

    def send(msg, expect_rows=1):
        before = len(probe.rows)
        pub.publish(msg)
        assert probe.spin_until(lambda: len(probe.rows) >= before + expect_rows, 5), "no answer"
        return probe.rows[-1][1]

    for k in range(50):  # a good run first: a 0.1 mm error so the command is non-zero
        good = send(_joint_state(k * dt, [0.0499], [0.0]))
    assert good["command_a"] != 0.0
    held = good["command_a"]
    bad_messages = []
    for value in BAD_NUMBERS[:3]:
        bad_messages += [_joint_state(0, [value], [0.0]), _joint_state(0, [0.05], [value])]
    bad_messages += [
        _joint_state(0, [], []),  # no values at all
        _joint_state(0, [0.05], [], ("ballscrew",)),  # velocity missing
        _joint_state(0, [0.05], [0.0], ("other_joint",)),  # unknown joint
        _joint_state(0, [0.05, 0.06], [0.0], ("a", "ballscrew")),
    ]  # no velocity for it
    for i, msg in enumerate(bad_messages):
        k += 1
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, int(k * dt * 1e9)
        row = send(msg)
        command = row["command_a"]
        assert math.isfinite(command) and abs(command) <= CURRENT_LIMIT_A, (i, row)
    assert controller.runtime.counters.measurement_faults == len(bad_messages)
    status = status_of(probe, "/ballscrew/hls_controller", lambda s: "non-finite" in s.message, 3)
    assert status.level == DiagnosticStatus.ERROR
    for j in range(20):  # and the loop runs on
        k += 1
        row = send(_joint_state(k * dt, [0.0499], [0.0]))
        assert math.isfinite(row["command_a"])
    assert abs(held) <= CURRENT_LIMIT_A
    probe.close()
    controller.destroy_node()


def test_controller_survives_a_flood_of_references_good_and_bad(rclpy_context, tmp_path):
    """5000 references in a burst, a third of them NaN/inf/outside the travel: no crash,
    every bad one counted, the last valid one in force, commands safe."""
    from std_msgs.msg import Float64

    from hls_common.qos import DATA_QOS

    controller = _controller(rclpy_context, tmp_path)
    probe = Probe.create(rclpy_context)
    probe.executor.add_node(controller)
    ref_pub = probe.node.create_publisher(Float64, "/ballscrew/reference", DATA_QOS)
    from sensor_msgs.msg import JointState

    meas = probe.node.create_publisher(JointState, "/ballscrew/joint_states", DATA_QOS)
    assert probe.spin_until(
        lambda: ref_pub.get_subscription_count() >= 1 and meas.get_subscription_count() >= 1, 5
    )
    rng = np.random.default_rng(7)
    n, bad, last_good = 5000, 0, None
    for i in range(n):
        if i % 3 == 0:
            value = [math.nan, math.inf, -math.inf, -1.0, 0.1 + 1e-9, 1e300][i % 6]
            bad += 1
        else:
            value = float(rng.uniform(0.0, 0.1))
            last_good = value
        ref_pub.publish(Float64(data=value))
        if i % 100 == 0:
            meas.publish(_joint_state(i * 1e-3, [0.05], [0.0]))
            probe.executor.spin_once(timeout_sec=0)
    assert probe.spin_until(lambda: controller.runtime.counters.rejected_references >= bad, 20), (
        controller.runtime.counters
    )
    probe.spin_until(lambda: controller.runtime.reference_m == last_good, 5)
    assert controller.runtime.reference_m == last_good
    commands = [v for _, v in probe.commands]
    assert commands and all(math.isfinite(v) and abs(v) <= CURRENT_LIMIT_A for v in commands)
    # A status published mid-burst counts fewer: wait for one that has seen the whole burst.
    status = status_of(
        probe,
        "/ballscrew/hls_controller",
        lambda s: "references rejected" in s.message and int(status_values(s)["rejected_references"]) >= bad,
        5,
    )
    assert int(status_values(status)["rejected_references"]) >= bad
    probe.close()
    controller.destroy_node()


def test_simulator_rejects_non_finite_commands_and_keeps_a_finite_current(rclpy_context):
    """NaN/inf currents to a running real-time simulator: counted, reported as ERROR, the
    applied current stays finite and within the limit, and huge finite values are clipped."""
    from rclpy.parameter import Parameter

    from ballscrew_sim.sim_node import SimNode
    from hls_common.qos import DATA_QOS

    sim = SimNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("mode", value="realtime"),
            Parameter("control_period_s", value=2e-3),
            Parameter("substeps", value=21),
            Parameter("diagnostics_period_s", value=0.1),
            # Every command of the burst must reach the simulator to be counted; the real-time
            # default (best effort, depth 1) would keep only the newest of a burst.
            Parameter("loop_qos", value="reliable"),
        ],
    )
    probe = Probe.create(rclpy_context)
    probe.executor.add_node(sim)
    from hls_interfaces.msg import CurrentCommand

    # The simulator applies the commands of the claimed controller only: publish as it.
    controller = __import__("rclpy").create_node(
        "hls_controller", namespace="/ballscrew", context=rclpy_context
    )
    pub = controller.create_publisher(CurrentCommand, "/ballscrew/current_command", DATA_QOS)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 5)
    pub.publish(CurrentCommand(current_a=0.1))
    probe.spin_for(0.1)
    for value in BAD_NUMBERS * 20:
        pub.publish(CurrentCommand(current_a=value))
        probe.executor.spin_once(timeout_sec=0)
    core = sim.core

    def reported(count: str) -> bool:
        status = probe.latest_status("/ballscrew/ballscrew_sim")
        return status is not None and status_values(status).get("rejected_commands") == count

    # Every command is delivered (reliable, deep); how soon depends on the machine's load (a
    # fixed 0.3 s saw 24 of 60 on a loaded CI run), so wait for the count, then for its report.
    probe.spin_until(lambda: core.rejected_commands >= 3 * 20 and reported("60"), 10.0)
    probe.spin_for(0.2)  # a 61st rejection would show up here
    assert core.rejected_commands == 3 * 20
    applied = core.plant.applied_current_a
    assert math.isfinite(applied) and abs(applied) <= core.plant.params.current_limit_a
    assert np.isfinite(core.plant.position_m) and np.isfinite(core.plant.velocity_m_s)
    errors = [
        s
        for _, s in probe.statuses
        if s.name.startswith("/ballscrew/ballscrew_sim") and s.level == DiagnosticStatus.ERROR
    ]
    assert errors and "non-finite" in errors[0].message
    assert status_values(probe.latest_status("/ballscrew/ballscrew_sim"))["rejected_commands"] == "60"
    probe.close()
    sim.destroy_node()
