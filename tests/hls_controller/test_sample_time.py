"""The controller knows its period and refuses gains made for another one, from every source."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hls_controller.controller_config import CONTROLLER_NODE_NAME, ControllerNodeConfig, default_params
from hls_controller.errors import SampleTimeMismatch
from hls_controller.gains import check_sample_time
from hls_controller.gains_acquisition import ApplyGains, GainsAcquisition
from hls_controller.runtime import ControllerRuntime
from hls_design import design_from_params

from .helpers import gains

#: A design valid at 1 kHz (bench/realtime.py's weights): crossover below 0.2 x Nyquist.
ONE_KHZ = {"sample_time": 1.0e-3, "q_sqrt": [1000.0, 12.5]}


def test_gains_of_another_sample_time_are_refused_and_the_gains_in_force_kept():
    runtime = ControllerRuntime(control_period_s=1.0e-4)
    runtime.set_gains(gains("case2"))
    fast = runtime.gains
    slow = type(fast).from_design(design_from_params(ONE_KHZ), revision=2, source="design_node")
    with pytest.raises(SampleTimeMismatch) as info:
        runtime.set_gains(slow)
    assert str(info.value) == (
        "gains from design_node (design revision 2) are discretised for "
        "dt = 0.001 s, but the controller runs at control_period_s = "
        "0.0001 s; refused"
    )
    assert runtime.gains is fast
    # Equal up to rounding is equal: 1e-4 computed as 1/10000.
    check_sample_time(fast, 1.0 / 10000.0)
    with pytest.raises(SampleTimeMismatch):
        check_sample_time(fast, 1.0e-4 * (1 + 1e-8))
    # Without a period (offline tools) any sample time is taken.
    ControllerRuntime().set_gains(slow)


def test_the_refusal_is_an_error_in_the_gains_acquisition():
    config = ControllerNodeConfig.from_params(default_params(CONTROLLER_NODE_NAME))
    machine = GainsAcquisition(config)
    actions = machine.after_apply(
        gains("case2"), "gains from design_json are discretised for dt = 0.001 s, but ...", None, error=True
    )
    assert actions[0].level == "error" and actions[0].text.endswith("commanding 0 A until gains arrive")
    assert machine.problem_is_error
    machine.after_apply(gains("case2"), None, gains("case2"))
    assert machine.problem is None and not machine.problem_is_error


def test_the_standalone_pid_is_tuned_at_the_controllers_period():
    config = ControllerNodeConfig.from_params(
        {
            **default_params(CONTROLLER_NODE_NAME),
            "gains_source": "pid",
            "pid.crossover_rad_s": 300.0,
            "control_period_s": 1.0e-3,
        }
    )
    actions = GainsAcquisition(config).start(config, {}, None, service_ready=False, now_s=0.0)
    applied = next(a for a in actions if isinstance(a, ApplyGains))
    assert applied.gains.sample_time_s == 1.0e-3


# -- through the node, one test per source ----------------------------------------------------


def _node(context, overrides):
    from rclpy.parameter import Parameter

    from hls_controller.controller_node import ControllerNode

    return ControllerNode(
        context=context,
        parameter_overrides=[
            Parameter("diagnostics_period_s", value=0.1),
            Parameter("watchdog_timeout_s", value=0.0),
            Parameter("gains_retry_period_s", value=0.1),
            *[Parameter(name, value=value) for name, value in overrides.items()],
        ],
    )


def _spin_until(executor, predicate, timeout=10.0):
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def _refused(context, controller, *others):
    """Spin until the controller reports the refusal; return its ERROR diagnostic."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    probe = Node("sample_time_probe", context=context)
    statuses = []
    probe.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: statuses.extend(s for s in m.status if s.name.startswith("/ballscrew/hls_controller")),
        100,
    )
    executor = SingleThreadedExecutor(context=context)
    for node in (probe, controller, *others):
        executor.add_node(node)
    try:
        assert _spin_until(
            executor,
            lambda: any(
                "control_period_s" in s.message and s.level == DiagnosticStatus.ERROR for s in statuses
            ),
        ), [s.message for s in statuses]
        return next(s for s in statuses if "control_period_s" in s.message)
    finally:
        executor.shutdown()
        probe.destroy_node()


@pytest.mark.ros
def test_gains_from_the_design_node_for_another_period_are_refused(rclpy_context):
    from rclpy.parameter import Parameter

    from hls_design.design_node import DesignNode

    designer = DesignNode(
        context=rclpy_context,
        parameter_overrides=[Parameter(name, value=value) for name, value in ONE_KHZ.items()],
    )
    controller = _node(rclpy_context, {})
    try:
        status = _refused(rclpy_context, controller, designer)
        assert "dt = 0.001 s" in status.message and "control_period_s = 0.0001 s" in status.message
        assert controller.runtime.gains is None
    finally:
        controller.destroy_node()
        designer.destroy_node()


@pytest.mark.ros
def test_gains_given_as_parameters_for_another_period_are_refused(rclpy_context):
    served = design_from_params(ONE_KHZ).served_parameters()
    controller = _node(
        rclpy_context,
        {"gains_source": "parameters", **{k: v for k, v in served.items() if k.startswith("controller.")}},
    )
    try:
        status = _refused(rclpy_context, controller)
        assert "gains from parameters are discretised for dt = 0.001 s" in status.message
        assert controller.runtime.gains is None
    finally:
        controller.destroy_node()


@pytest.mark.ros
def test_a_design_file_for_another_period_is_refused(rclpy_context, tmp_path):
    path = tmp_path / "design.json"
    path.write_text(design_from_params(ONE_KHZ).to_json())
    controller = _node(rclpy_context, {"gains_source": "design_json", "design_json_path": str(path)})
    try:
        status = _refused(rclpy_context, controller)
        assert "gains from design_json are discretised for dt = 0.001 s" in status.message
        assert controller.runtime.gains is None
    finally:
        controller.destroy_node()


@pytest.mark.ros
def test_a_pid_following_a_design_of_another_period_is_refused(rclpy_context):
    from rclpy.parameter import Parameter

    from hls_design.design_node import DesignNode

    designer = DesignNode(
        context=rclpy_context,
        parameter_overrides=[Parameter(name, value=value) for name, value in ONE_KHZ.items()],
    )
    controller = _node(rclpy_context, {"gains_source": "pid"})
    try:
        status = _refused(rclpy_context, controller, designer)
        assert "gains from pid (design revision 1) are discretised for dt = 0.001 s" in status.message
        assert controller.runtime.gains is None
    finally:
        controller.destroy_node()
        designer.destroy_node()


@pytest.mark.ros
def test_at_its_own_period_the_controller_takes_the_gains(rclpy_context):
    served = design_from_params(ONE_KHZ).served_parameters()
    controller = _node(
        rclpy_context,
        {
            "gains_source": "parameters",
            "control_period_s": 1.0e-3,
            **{k: v for k, v in served.items() if k.startswith("controller.")},
        },
    )
    try:
        assert controller.runtime.gains is not None
        np.testing.assert_array_equal(controller.runtime.gains.a.ravel(), served["controller.a"])
        assert json.loads(json.dumps(controller.runtime.control_period_s)) == 1.0e-3
    finally:
        controller.destroy_node()
