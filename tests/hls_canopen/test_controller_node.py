"""The controller node with the canopen_cia402 drive (the simulated CiA 402 drive on a
virtual bus in this process): ``drive_state`` and diagnostics, a drive fault that stops the
loop at 0 A until ``~/fault_reset``, which re-enables the drive, and a stop that disables it."""

from __future__ import annotations

import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial]


def test_a_drive_fault_stops_the_loop_until_the_reset_request_which_re_enables_it(rclpy_context, rig):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from hls_common.qos import DATA_QOS
    from hls_design.design import design_from_params
    from hls_interfaces.msg import DriveState
    from tests.hls_controller.test_nodes import _controller, _parameter_gains

    one_khz = design_from_params({"sample_time": 1.0e-3, "q_sqrt": [1000.0, 12.5]})
    controller = _controller(
        rclpy_context,
        [
            *_parameter_gains(one_khz),
            Parameter("autostart", value=False),
            Parameter("control_period_s", value=1.0e-3),
            Parameter("drive.plugin", value="canopen_cia402"),
            # What is tested is the EMCY's fault and its reset: a host stall's run of late TPDOs
            # must not latch 0x8250 first (test_faults tests that limit).
            Parameter("drive.params_file", value=rig.params_file(**{"cycle.late_tpdo_limit": 1000})),
            Parameter("drive.publish_period_s", value=0.05),
            Parameter("drive.gil_switch_interval_s", value=1.0e-4),
        ],
    )
    import rclpy

    node = rclpy.create_node("drive_state_probe", namespace="/ballscrew", context=rclpy_context)
    states = []
    node.create_subscription(DriveState, "drive_state", states.append, DATA_QOS)
    reset = node.create_client(Trigger, "/ballscrew/hls_controller/fault_reset")
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(controller)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            executor.spin_once(timeout_sec=0.01)
        return until()

    def call_reset():
        future = reset.call_async(Trigger.Request())
        assert spin(5.0, future.done)
        return future.result()

    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert rig.slave.state == "switch_on_disabled"
        assert spin(5.0, lambda: reset.service_is_ready())
        assert call_reset().message.startswith("no fault latched")
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert spin(3.0, lambda: states and states[-1].state == "operation_enabled")
        assert rig.slave.state == "operation_enabled"
        assert "bus_load_computed" in states[-1].counter_names and states[-1].plugin == "canopen_cia402"
        rig.slave.inject("overcurrent")
        # The EMCY latches at once; the drive's fault statusword follows with the next TPDO.
        assert spin(3.0, lambda: states[-1].faulted and states[-1].state == "fault"), states[-1]
        assert states[-1].error_code == 0x2310 and not states[-1].enabled
        assert rig.slave.applied_current_a == 0.0
        assert spin(0.5) is False and rig.slave.state == "fault"  # nothing resets it
        assert not controller._drive_loop.running
        answer = call_reset()
        assert answer.success and "0x2310" in answer.message and "enabled again" in answer.message
        assert spin(3.0, lambda: states[-1].state == "operation_enabled" and not states[-1].faulted)
        assert rig.slave.state == "operation_enabled" and controller._drive_loop.running
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        assert rig.slave.state == "switch_on_disabled"
        assert spin(2.0, lambda: states[-1].state == "switch_on_disabled")
    finally:
        executor.shutdown()
        node.destroy_node()
        controller.destroy_node()
