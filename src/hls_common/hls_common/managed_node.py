"""The base of the suite's lifecycle (managed) nodes: the simulator and the controller.

``rclpy.lifecycle.LifecycleNode`` with what both nodes and their managers read: the
primary state's label and whether the loop runs. The transitions themselves are each
node's (``on_configure`` ...); :mod:`hls_bringup.lifecycle` drives them from outside.

A ``change_state`` request for a transition the current state has not got (``deactivate``
while unconfigured, an unknown id) is refused here: rclpy's own service raises from the
state machine, and the exception ends the node's executor, so one wrong request from a
manager or a shell killed the controller mid-run. The answer is ``success: false``, a
warning names the transition and the ones available, and the state is kept.
"""

from __future__ import annotations

from typing import Any, Dict

from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import LifecycleNode

__all__ = ["ManagedNode"]

#: ``lifecycle_msgs/Transition`` ids by name (``4: 'deactivate'``), for the refusal's message.
_TRANSITION_NAMES = {
    getattr(Transition, name): name[len("TRANSITION_") :].lower()
    for name in dir(Transition)
    if name.startswith("TRANSITION_")
}

#: The attributes under which rclpy's LifecycleNode keeps the state machine's services.
_STATE_MACHINE_SERVICES = (
    "_service_change_state",
    "_service_get_state",
    "_service_get_available_states",
    "_service_get_available_transitions",
    "_service_get_transition_graph",
)


class ManagedNode(LifecycleNode):
    """A lifecycle node whose ``on_activate``/``on_deactivate`` set :attr:`_active`."""

    _active = False

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        service = getattr(self, "_service_change_state", None)
        if service is not None:  # None without the communication interface
            service.callback = self._guarded_change_state(service.callback)

    def available_transitions(self) -> Dict[int, str]:
        """The transitions of the current state: ``{id: label}`` (``configure`` ...)."""
        return {transition[0]: transition[1] for transition in self._state_machine.available_transitions}

    def _guarded_change_state(self, change_state):
        """``change_state``'s service callback, answering an unavailable transition itself."""

        def guarded(request, response):
            transition = request.transition
            available = self.available_transitions()
            wanted = (
                repr(transition.label)
                if transition.label
                else f"{transition.id} ({_TRANSITION_NAMES.get(transition.id, 'unknown')})"
            )
            taken = transition.label in available.values() if transition.label else transition.id in available
            if not taken:
                self.get_logger().warning(
                    f"change_state: transition {wanted} is not available in state "
                    f"{self.lifecycle_state!r} (available: "
                    f"{', '.join(sorted(available.values())) or 'none'}); the state is kept"
                )
                response.success = False
                return response
            return change_state(request, response)

        return guarded

    def destroy_node(self) -> None:
        """Finalize the lifecycle state machine, then the node.

        rclpy's ``LifecycleNode`` (the Jazzy wheels) lists the state machine's own services
        among the node's services, so ``Node.destroy_node`` finalizes them, and the state
        machine, left to the garbage collector, finalizes them again at exit: a simulator
        crashed (SIGSEGV) and a controller hung at SIGINT that way. Here the state machine
        finalizes its services and transition publisher once, while the node is valid.
        """
        machine = getattr(self, "_state_machine", None)
        if machine is not None:
            owned = [getattr(self, name, None) for name in _STATE_MACHINE_SERVICES]
            self._services = [s for s in self._services if not any(s is o for o in owned)]
            machine.destroy_when_not_in_use()
        super().destroy_node()

    @property
    def lifecycle_state(self) -> str:
        """``'unconfigured'``, ``'inactive'``, ``'active'`` or ``'finalized'`` (what GetState
        answers)."""
        return self._state_machine.current_state[1]

    @property
    def active(self) -> bool:
        """The lifecycle state is active: the loop runs."""
        return self._active
