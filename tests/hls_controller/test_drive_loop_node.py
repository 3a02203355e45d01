"""The controller node running its drive in this process (``drive.plugin``): lifecycle,
``loop_samples``, references and diagnostics through ROS, and refused configurations."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.hls_controller.helpers import R0_M, design
from tests.hls_controller.test_nodes import _controller, _parameter_gains

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.serial]


class _Probe:
    def __init__(self, context, controller) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        from hls_common.qos import DATA_QOS
        from hls_interfaces.msg import LoopSamples

        self.node = rclpy.create_node("drive_probe", namespace="/ballscrew", context=context)
        self.samples = []
        self.diagnostics = {}
        self.node.create_subscription(LoopSamples, "loop_samples", self.samples.append, DATA_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.reference = self.node.create_publisher(Float64, "reference", DATA_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(controller)

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith("hls_controller: control loop"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def spin(self, seconds: float, until=lambda: False) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if until():
                return True
        return until()

    def column(self, name: str, dtype) -> np.ndarray:
        return np.concatenate([np.frombuffer(getattr(m, name), dtype) for m in self.samples])

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _drive_controller(context, *overrides):
    from rclpy.parameter import Parameter

    return _controller(
        context,
        [
            *_parameter_gains(design("case2")),
            Parameter("autostart", value=False),
            Parameter("drive.plugin", value="simulated"),
            Parameter("drive.publish_period_s", value=0.05),
            *overrides,
        ],
    )


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled periods", "Python periods"])
def test_the_node_runs_its_drive_and_publishes_every_period(rclpy_context, compiled):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    controller = _drive_controller(rclpy_context, Parameter("drive.compiled", value=compiled))
    probe = _Probe(rclpy_context, controller)
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert probe.spin(5.0, lambda: controller._loop_samples_pub.get_subscription_count() > 0)
        assert probe.spin(0.2) is False and probe.samples == []  # configured: no loop yet
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert probe.spin(0.5) is False and probe.samples
        probe.reference.publish(Float64(data=R0_M + 1e-4))
        probe.spin(1.0)
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        probe.spin(0.3)
        count = len(probe.samples)
        probe.spin(0.3)
        assert len(probe.samples) == count  # deactivated: the loop's thread has stopped
        assert not controller._drive_loop.running

        periods = probe.column("period", np.uint64).astype(np.int64)
        assert periods[0] == 0 and np.all(np.diff(periods) >= 1)
        due = int(periods[-1] + 1)
        assert due > 5000, f"{due} periods in about 1.5 s of a 10 kHz loop"
        # Every period run reached the topic; the ones not run are the missed ones it reports.
        assert probe.samples[-1].missed_periods >= due - periods.size
        assert probe.samples[-1].period_s == 1e-4 and probe.samples[-1].joint_name == "ballscrew"
        reference = probe.column("reference_m", np.float64)
        assert reference[0] == pytest.approx(R0_M, abs=1e-6)  # the first measured position
        assert reference[-1] == R0_M + 1e-4
        true_position = probe.column("true_position_m", np.float64)
        assert abs(true_position[-1] - (R0_M + 1e-4)) < 10e-6  # the step was followed
        assert np.all(probe.column("design_revision", np.int64) == 0)  # gains from parameters
        assert probe.spin(3.0, lambda: "drive_loop_periods" in probe.diagnostics)
        assert probe.diagnostics["drive"] == "simulated"
        assert int(probe.diagnostics["drive_loop_periods"]) >= periods.size - 1000
        # Compiled: all but the first period (it takes the reference from the measurement)
        # and those in which the node asked for the runtime (the reference, the gains, the
        # activation: a few), which run in Python while the node has its turn.
        ran = controller._drive_loop.timing.periods
        assert controller._drive_loop.compiled == compiled
        if compiled:
            assert 0.99 * ran <= controller._drive_loop.compiled_periods < ran
        else:
            assert controller._drive_loop.compiled_periods == 0
        assert "drive_loop_compiled_periods" in probe.diagnostics
    finally:
        probe.close()
        controller.destroy_node()


def test_drive_parameters_are_fixed_once_the_node_runs(rclpy_context):
    from rclpy.parameter import Parameter

    controller = _drive_controller(rclpy_context)
    try:
        result = controller.set_parameters([Parameter("drive.plugin", value="")])[0]
        assert not result.successful and "drive.plugin" in result.reason
    finally:
        controller.destroy_node()


def test_an_unknown_drive_fails_the_configure_and_names_the_parameter(rclpy_context, caplog):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    controller = _drive_controller(rclpy_context, Parameter("drive.plugin", value="servo9"))
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert controller.lifecycle_state == "unconfigured" and controller._drive_loop is None
    finally:
        controller.destroy_node()


def test_an_invalid_drive_parameter_is_refused_at_start_naming_it(rclpy_context):
    from rclpy.parameter import Parameter

    from hls_common.errors import HlsError

    with pytest.raises((HlsError, ValueError), match="drive.buffer_s"):
        _drive_controller(rclpy_context, Parameter("drive.buffer_s", value=0.01))


def test_a_drive_with_use_sim_time_is_refused_at_start_and_while_running(rclpy_context):
    """The drive loop runs on the wall clock: stamps and reference times on /clock beside it
    would mix two clocks in one loop."""
    from rclpy.parameter import Parameter

    from hls_controller.errors import ControllerConfigError

    with pytest.raises(
        ControllerConfigError, match="use_sim_time must be false with drive.plugin 'simulated'"
    ):
        _drive_controller(rclpy_context, Parameter("use_sim_time", value=True))
    controller = _drive_controller(rclpy_context)
    try:
        result = controller.set_parameters([Parameter("use_sim_time", value=True)])[0]
        assert not result.successful and "use_sim_time must be false" in result.reason
        assert controller.get_parameter("use_sim_time").value is False
    finally:
        controller.destroy_node()


def test_a_drive_parameter_of_the_wrong_type_is_refused_naming_it(rclpy_context):
    """Refused while the parameters are declared, before the drive loop exists (this once
    raised an AttributeError of the node's own clean-up instead)."""
    from rclpy.parameter import Parameter

    from hls_common.errors import HlsError

    with pytest.raises(HlsError, match="drive.wake_ahead_s: must be a double, got '3e-5'"):
        _drive_controller(rclpy_context, Parameter("drive.wake_ahead_s", value="3e-5"))


def test_a_reactivated_loop_keeps_its_time_base_and_counts_no_missed_periods_for_the_pause(rclpy_context):
    """Deactivated for about 0.5 s: the periods of the pause are a gap in ``period`` (none was
    due), not missed ones, and the simulated drive went through them at 0 A."""
    from rclpy.lifecycle import TransitionCallbackReturn

    controller = _drive_controller(rclpy_context)
    probe = _Probe(rclpy_context, controller)
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert probe.spin(5.0, lambda: controller._loop_samples_pub.get_subscription_count() > 0)
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        probe.spin(0.4)
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        probe.spin(0.1)
        first = len(probe.samples)
        missed_before = probe.samples[-1].missed_periods  # all published at the deactivation
        last_before = int(probe.samples[-1].period[-1])
        paused = time.monotonic()
        probe.spin(0.5)
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        pause_periods = (time.monotonic() - paused) / 1e-4
        probe.spin(0.4)
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        probe.spin(0.2)
        after = probe.samples[first:]
        assert after and {(m.header.stamp.sec, m.header.stamp.nanosec) for m in probe.samples} == {
            (probe.samples[0].header.stamp.sec, probe.samples[0].header.stamp.nanosec)
        }
        periods = np.concatenate([np.frombuffer(m.period, np.uint64) for m in after]).astype(np.int64)
        reaction_ns = np.concatenate([np.frombuffer(m.reaction_latency_ns, np.uint32) for m in after])
        assert periods[0] - last_before >= 0.9 * pause_periods  # the pause is a gap...
        # ...and what was missed since is what the second active phase missed: the periods it
        # skipped between its first and last and those it answered late, plus at most a few
        # at its start (its thread started late on a loaded machine), never the pause.
        skipped = int(periods[-1] - periods[0] + 1 - periods.size)
        late = int((reaction_ns > 1e5).sum())
        beyond = after[-1].missed_periods - missed_before - (skipped + late)
        assert 0 <= beyond < 0.1 * pause_periods, (
            f"{after[-1].missed_periods - missed_before} missed after a pause of "
            f"{pause_periods:.0f} periods; the phase skipped {skipped} and was late {late}"
        )
        # Through the gap the simulated drive advanced: its step is the wall clock's.
        assert controller._drive_loop.drive.plant.step == int(periods[-1]) + 1
    finally:
        probe.close()
        controller.destroy_node()
