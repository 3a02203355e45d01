"""The base of the suite's lifecycle (managed) nodes: the simulator and the controller.

``rclpy.lifecycle.LifecycleNode`` with what both nodes and their managers read: the
primary state's label and whether the loop runs. The transitions themselves are each
node's (``on_configure`` ...); :mod:`hls_bringup.lifecycle` drives them from outside.
"""
from __future__ import annotations

from rclpy.lifecycle import LifecycleNode

__all__ = ["ManagedNode"]

#: The attributes under which rclpy's LifecycleNode keeps the state machine's services.
_STATE_MACHINE_SERVICES = ("_service_change_state", "_service_get_state",
                           "_service_get_available_states", "_service_get_available_transitions",
                           "_service_get_transition_graph")


class ManagedNode(LifecycleNode):
    """A lifecycle node whose ``on_activate``/``on_deactivate`` set :attr:`_active`."""

    _active = False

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
