"""The simulator and the controller are lifecycle nodes, driven as ros2_control drives its
hardware and controllers: configure (parameters, gains), activate (the loop runs),
deactivate (0 A and hold; the plant held), cleanup (back to unconfigured)."""

from __future__ import annotations

import pytest

from tests.hls_controller.helpers import design
from tests.hls_controller.test_nodes import Bench, _controller, _parameter_gains

pytestmark = pytest.mark.ros


def test_the_controller_answers_by_its_lifecycle_state(rclpy_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    controller = _controller(
        rclpy_context, [*_parameter_gains(design("case2")), Parameter("autostart", value=False)]
    )
    bench = Bench(rclpy_context, controller)
    try:
        assert controller.lifecycle_state == "unconfigured"
        bench.wait_matched()
        # Unconfigured: not part of the loop, no answer.
        assert bench.measure(0.0, 0.05, 0.0, wait=False) is None
        bench.spin_until(lambda: False, 0.2)
        assert bench.commands == [] and controller.runtime.gains is None
        # Configured: gains acquired, every measurement answered with 0 A (holding).
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert controller.lifecycle_state == "inactive" and controller.runtime.gains is not None
        bench.reference(0.0505)
        assert bench.measure(1e-4, 0.05, 0.0) == 0.0
        assert controller.runtime.counters.updates == 0  # the loop did not run
        # Active: the loop runs (a 0.5 mm error gives a current).
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert controller.lifecycle_state == "active"
        running = [bench.measure(k * 1e-4, 0.05, 0.0) for k in range(2, 6)]
        assert all(abs(c) > 1e-3 for c in running) and controller.runtime.counters.updates == 4
        # Deactivated: 0 A at once, and for every measurement after.
        before = len(bench.commands)
        assert controller.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        assert bench.spin_until(lambda: len(bench.commands) > before)
        assert bench.commands[-1] == 0.0
        assert bench.measure(6e-4, 0.05, 0.0) == 0.0
        assert controller.runtime.counters.updates == 4
        # Cleaned up: the gains are dropped, nothing is answered.
        assert controller.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert controller.lifecycle_state == "unconfigured" and controller.runtime.gains is None
        before = len(bench.commands)
        bench.measure(7e-4, 0.05, 0.0, wait=False)
        bench.spin_until(lambda: False, 0.2)
        assert len(bench.commands) == before
    finally:
        bench.close()
        controller.destroy_node()


def test_the_controller_refuses_to_activate_without_gains(rclpy_context):
    """A design node that is not there: configure succeeds (it waits for the design),
    activate is refused and the controller stays inactive at 0 A."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    controller = _controller(
        rclpy_context,
        [Parameter("design_node_name", value="absent_design"), Parameter("autostart", value=False)],
    )
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert controller.trigger_activate() != TransitionCallbackReturn.SUCCESS
        assert controller.lifecycle_state == "inactive" and not controller.active
    finally:
        controller.destroy_node()


def test_the_simulator_steps_only_while_active(rclpy_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from ballscrew_sim.sim_node import SimNode
    from tests.ballscrew_sim.test_sim_node import Probe, spin_until

    sim = SimNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("autostart", value=False),
            Parameter("lockstep_republish", value=False),
        ],
    )
    probe = Probe(rclpy_context, law=lambda position: 0.1)
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(sim)
    executor.add_node(probe.node)
    try:
        assert sim.trigger_configure() == TransitionCallbackReturn.SUCCESS
        spin_until(executor, lambda: False, 0.3)
        assert probe.measurements == [] and sim.lifecycle_state == "inactive"
        # Activate: the loop runs (the probe answers every measurement).
        assert sim.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert spin_until(executor, lambda: len(probe.measurements) >= 20, 10.0)
        # Deactivate: the plant is held; no measurement follows the last answer.
        assert sim.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        spin_until(executor, lambda: False, 0.1)
        held = (len(probe.measurements), sim.core.plant.step)
        spin_until(executor, lambda: False, 0.3)
        assert (len(probe.measurements), sim.core.plant.step) == held
        # Active again: it goes on from where it was held.
        assert sim.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert spin_until(executor, lambda: sim.core.plant.step > held[1] + 10, 10.0)
    finally:
        executor.shutdown()
        probe.node.destroy_node()
        sim.destroy_node()


def _change_state_client(bench, node_name):
    """One ``change_state`` client of ``node_name``, matched to its service. One for the
    whole test: under load a new client per request may not match within a few seconds."""
    from lifecycle_msgs.srv import ChangeState

    client = bench.node.create_client(ChangeState, f"{node_name}/change_state")
    assert bench.spin_until(client.service_is_ready, timeout=30.0)
    return client


def _change_state(bench, client, transition_id=0, label=""):
    """``change_state`` over ``client``: the answer's ``success``."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    future = client.call_async(ChangeState.Request(transition=Transition(id=transition_id, label=label)))
    assert bench.spin_until(future.done, timeout=30.0)
    return future.result().success


@pytest.mark.parametrize("node", ["controller", "simulator"])
def test_a_transition_the_state_has_not_got_is_refused_and_the_node_goes_on(rclpy_context, node):
    """``deactivate`` while unconfigured, an unknown id, a label of another state: each is
    answered ``success: false`` and the state is kept (rclpy's own service raised from the
    state machine, which ended the node's executor: one wrong request killed the node)."""
    from lifecycle_msgs.msg import Transition
    from rclpy.parameter import Parameter

    if node == "controller":
        managed = _controller(
            rclpy_context, [*_parameter_gains(design("case2")), Parameter("autostart", value=False)]
        )
    else:
        from ballscrew_sim.sim_node import SimNode

        managed = SimNode(context=rclpy_context, parameter_overrides=[Parameter("autostart", value=False)])
    bench = Bench(rclpy_context, managed)
    try:
        client = _change_state_client(bench, managed.get_fully_qualified_name())
        assert managed.lifecycle_state == "unconfigured"
        assert sorted(managed.available_transitions().values()) == ["configure", "shutdown"]
        for transition_id, label in (
            (Transition.TRANSITION_DEACTIVATE, ""),
            (Transition.TRANSITION_ACTIVATE, ""),
            (200, ""),
            (0, "activate"),
            (0, "no_such_transition"),
        ):
            assert _change_state(bench, client, transition_id, label) is False
            assert managed.lifecycle_state == "unconfigured"
        # The node still takes the transitions its state has.
        assert _change_state(bench, client, Transition.TRANSITION_CONFIGURE) is True
        assert managed.lifecycle_state == "inactive"
        assert _change_state(bench, client, 0, "configure") is False
        assert _change_state(bench, client, 0, "cleanup") is True
        assert managed.lifecycle_state == "unconfigured"
    finally:
        bench.close()
        managed.destroy_node()
