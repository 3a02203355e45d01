"""The controller in the real graph: design_node, sim_node (lockstep), reference_node as processes.

* a lockstep run reproduces the offline fused loop bit for bit, given the references the
  controller recorded in /ballscrew/controller_state;
* a new design revision is picked up while running; the PID source follows the design.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_controller import controller_state as cs
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.gains_sources import DESIGN_GAINS_REQUEST, gains_from_design_values

pytestmark = pytest.mark.ros

STOP_TIME_S = 0.08
STEPS = 800


def _spin_until(executor, predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def _call(executor, client, request, timeout=10.0):
    assert _spin_until(executor, client.service_is_ready, timeout), client.srv_name
    future = client.call_async(request)
    assert _spin_until(executor, future.done, timeout), client.srv_name
    return future.result()


def test_lockstep_graph_equals_offline_loop_and_follows_new_designs(node_processes, rclpy_context):
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter, parameter_value_to_python
    from hls_interfaces.msg import ControllerState, CurrentCommand, PlantState
    from std_srvs.srv import SetBool

    from hls_common.qos import DATA_QOS
    from hls_controller.controller_node import ControllerNode

    sim_time = ["-p", "use_sim_time:=true"]
    design = node_processes.start("design_node", ["--ros-args", *sim_time])
    sim = node_processes.start(
        "sim_node",
        [
            "--ros-args",
            "-p",
            "start_paused:=true",
            "-p",
            "lockstep_republish:=false",
            "-p",
            f"stop_time_s:={STOP_TIME_S}",
        ],
    )
    controller = node_processes.start(
        "controller_node", ["--ros-args", *sim_time, "-p", "diagnostics_period_s:=0.2"]
    )
    reference = node_processes.start(
        "reference_node",
        [
            "--ros-args",
            *sim_time,
            "-p",
            "profile:=step",
            "-p",
            "start_time_s:=0.01",
            "-p",
            "amplitude_m:=0.0005",
            "-p",
            "output:=stream",
        ],
    )

    bench = Node("graph_bench", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(bench)
    states, commands, truth = [], [], []
    diagnostics = {}
    bench.create_subscription(
        ControllerState, "/ballscrew/controller_state", lambda m: states.append(cs.state_row(m)), DATA_QOS
    )
    bench.create_subscription(
        CurrentCommand, "/ballscrew/current_command", lambda m: commands.append(m.current_a), DATA_QOS
    )
    bench.create_subscription(
        PlantState, "/ballscrew/true_state", lambda m: truth.append(m.position_m), DATA_QOS
    )

    def on_diagnostics(msg):
        for status in msg.status:
            diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    bench.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
    try:

        def wired():
            for proc in (design, sim, controller, reference):
                assert proc.poll() is None, node_processes.log_text(proc)
            loop = diagnostics.get("/ballscrew/hls_controller: control loop", {})

            def subs(topic):
                return {i.node_name for i in bench.get_subscriptions_info_by_topic(topic)}

            def pubs(topic):
                return {i.node_name for i in bench.get_publishers_info_by_topic(topic)}

            return (
                loop.get("has_gains") == "true"
                and "hls_controller" in pubs("/ballscrew/controller_state")
                and "ballscrew_sim" in pubs("/ballscrew/true_state")
                and "ballscrew_sim" in subs("/ballscrew/current_command")
                and "hls_controller" in subs("/ballscrew/joint_states")
                and "hls_controller" in subs("/ballscrew/reference")
                and "reference_node" in pubs("/ballscrew/reference")
                and "reference_node" in subs("/clock")
            )

        assert _spin_until(executor, wired, 60.0), diagnostics
        # Graph discovery (what the bench sees) runs ahead of the DDS match between the
        # reference node's Float64 writer and the controller's reader, which nothing here can
        # observe; under load 0.5 s was once not enough and the step never arrived.
        _spin_until(executor, lambda: False, 2.0)
        pause = bench.create_client(SetBool, "/ballscrew/ballscrew_sim/pause")
        assert _call(executor, pause, SetBool.Request(data=False)).success
        assert _spin_until(
            executor, lambda: len(states) >= STEPS and len(truth) >= STEPS and len(commands) >= STEPS, 60.0
        ), (len(states), len(truth), len(commands), node_processes.log_text(sim)[-2000:])
        _spin_until(executor, lambda: False, 0.3)
        assert len(states) == STEPS and len(commands) == STEPS and len(truth) == STEPS

        # The gains in force, read the way the controller reads them.
        get = bench.create_client(GetParameters, "/ballscrew/design_node/get_parameters")
        response = _call(executor, get, GetParameters.Request(names=list(DESIGN_GAINS_REQUEST)))
        values = {n: parameter_value_to_python(v) for n, v in zip(DESIGN_GAINS_REQUEST, response.values)}
        gains = gains_from_design_values(values)
        rows = np.array(states)
        assert np.all(rows[:, cs.DESIGN_REVISION] == gains.revision)
        offline = simulate_closed_loop(
            gains, PlantParameters.from_file(), rows[:, cs.REFERENCE_M], rows[:, cs.REFERENCE_VELOCITY_M_S]
        )
        assert rows[-1, cs.REFERENCE_M] == 0.05 + 0.0005  # the step reached the controller
        assert np.array_equal(offline["command_a"], np.array(commands))
        assert np.array_equal(offline["command_a"], rows[:, cs.COMMAND_A])
        assert np.array_equal(offline["true_position_m"], np.array(truth))
        assert np.array_equal(offline["position_error_m"], rows[:, cs.POSITION_ERROR_M])

        # A new design revision reaches the running controller through /parameter_events.
        old_revision = gains.revision
        set_params = bench.create_client(SetParameters, "/ballscrew/design_node/set_parameters")
        change = ParameterMsg(
            name="weight.preset",
            value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="case1"),
        )
        result = _call(executor, set_params, SetParameters.Request(parameters=[change]))
        assert result.results[0].successful, result.results[0].reason

        def revision_in_controller():
            loop = diagnostics.get("/ballscrew/hls_controller: control loop", {})
            return loop.get("design_revision") == str(old_revision + 1)

        assert _spin_until(executor, revision_in_controller, 10.0), diagnostics

        # The PID source follows the same design node (composed in this process). In a
        # namespace of its own: a second controller on /ballscrew/current_command withdraws.
        pid = ControllerNode(
            context=rclpy_context,
            node_name="pid_controller",
            namespace="/pid_check",
            parameter_overrides=[
                Parameter("gains_source", value="pid"),
                Parameter("watchdog_timeout_s", value=0.0),
                Parameter("design_node_name", value="/ballscrew/design_node"),
            ],
        )
        executor.add_node(pid)
        assert _spin_until(executor, lambda: pid.runtime.gains is not None, 10.0)
        assert pid.runtime.gains.source == "pid"
        assert pid.runtime.gains.revision == old_revision + 1
        executor.remove_node(pid)
        pid.destroy_node()
    finally:
        executor.shutdown()
        bench.destroy_node()


def test_invalid_start_up_parameters_exit_non_zero_naming_them(node_processes):
    controller = node_processes.start("controller_node", ["--ros-args", "-p", "current_limit_a:=-1.0"])
    reference = node_processes.start("reference_node", ["--ros-args", "-p", "amplitude_m:=0.2"])
    assert controller.wait(60) == 1
    assert reference.wait(60) == 1
    assert "current_limit_a" in node_processes.log_text(controller)
    assert "outside the travel" in node_processes.log_text(reference)
