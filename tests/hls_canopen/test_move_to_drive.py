"""MoveTo with the drive in the controller's process (canopen_cia402 on the in-process
virtual bus, the simulated CiA 402 drive behind it): the reference node judges goals on
``loop_samples``, a drive fault in the middle of a move aborts the goal as a fault that names
the drive's error code, and a controller deactivated under a goal aborts it as the drive
disabled. Everything spins on one executor in this process, at 250 Hz on the wall clock (a
SYNC's round trip in one Python process takes most of a 1 kHz period's TPDO deadline on a
small VM, so at 1 kHz the deadline is left to chance; what is tested is the goal's outcome). The
drive's limit of late TPDOs in a row is raised so that a busy machine's delays are not the
fault: the test injects its own. (On a busy machine periods of this in-process bus miss
their TPDO deadline, so the measurements, and a goal's final error, may be NaN here; the
judgement of missing measurements is tested in tests/hls_controller/test_move_to.py.)"""

from __future__ import annotations

import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial, pytest.mark.timeout(180)]

PERIOD_S = 4.0e-3


def test_a_drive_fault_aborts_the_goal_naming_the_code_and_a_deactivation_disables_it(rclpy_context, rig):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from hls_common.qos import DATA_QOS
    from hls_controller.reference_node import ReferenceNode
    from hls_design.design import design_from_params
    from hls_interfaces.msg import DriveState
    from tests.hls_controller.test_nodes import _controller, _parameter_gains
    from tests.move_to_harness import MoveToClient

    # A softer loop than the 1 kHz one (crossover below a fifth of Nyquist at 250 Hz).
    design = design_from_params({"sample_time": PERIOD_S, "q_sqrt": [100.0, 5.0]})
    controller = _controller(
        rclpy_context,
        [
            *_parameter_gains(design),
            Parameter("autostart", value=False),
            Parameter("control_period_s", value=PERIOD_S),
            Parameter("drive.plugin", value="canopen_cia402"),
            Parameter("drive.params_file", value=rig.params_file(**{"cycle.late_tpdo_limit": 100_000})),
            Parameter("drive.publish_period_s", value=0.05),
            Parameter("drive.gil_switch_interval_s", value=1.0e-4),
        ],
    )
    reference = ReferenceNode(
        context=rclpy_context, parameter_overrides=[Parameter("amplitude_m", value=0.0)]
    )
    client = MoveToClient(rclpy_context, name="move_to_drive_client")
    client.executor.add_node(controller)
    client.executor.add_node(reference)
    states = []
    client.node.create_subscription(DriveState, "/ballscrew/drive_state", states.append, DATA_QOS)
    reset = client.node.create_client(Trigger, "/ballscrew/hls_controller/fault_reset")
    MoveTo = client.MoveTo
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        client.wait_for_servers(30.0)
        assert client.spin_until(lambda: states and states[-1].state == "operation_enabled", 5.0)

        # A slow move (1 mm at 2 mm/s): the fault comes while the set point is on its way.
        run = client.send("/ballscrew", 0.051, max_velocity_m_s=0.002, timeout_s=30.0)
        assert client.spin_until(lambda: len(run.feedback) > 5, 10.0), run.feedback
        assert run.feedback[-1].state == MoveTo.Feedback.MOVING, run.feedback[-1]
        rig.slave.inject("overcurrent")
        injected = time.monotonic()
        result = client.wait(run, timeout=10.0)
        assert (result.outcome, result.abort_reason) == (MoveTo.Result.ABORTED, MoveTo.Result.ABORT_FAULT), (
            result
        )
        assert "0x2310" in result.message, result.message
        assert time.monotonic() - injected < 1.0  # the diagnostic, not the fault timeout
        assert run.status == 6  # ABORTED
        # While the fault is latched the loop is stopped: a goal cannot start.
        stopped = client.wait(client.send("/ballscrew", 0.0505), timeout=10.0)
        assert stopped.outcome == MoveTo.Result.ABORTED, stopped

        answer = reset.call_async(Trigger.Request())
        assert client.spin_until(answer.done, 5.0) and answer.result().success, answer.result()
        assert client.spin_until(lambda: states[-1].state == "operation_enabled", 5.0)

        # The drive runs again; deactivating the controller under a goal disables it.
        run = client.send("/ballscrew", 0.0495, max_velocity_m_s=0.002, timeout_s=30.0)
        assert client.spin_until(lambda: len(run.feedback) > 5, 10.0), run.feedback
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        result = client.wait(run, timeout=10.0)
        assert (result.outcome, result.abort_reason) == (
            MoveTo.Result.ABORTED,
            MoveTo.Result.ABORT_DRIVE_DISABLED,
        ), result
        assert "left the active state" in result.message and rig.slave.state == "switch_on_disabled"
    finally:
        client.executor.remove_node(controller)
        client.executor.remove_node(reference)
        client.close()
        reference.destroy_node()
        controller.destroy_node()
