"""The base of the suite's lifecycle (managed) nodes: the simulator and the controller.

``rclpy.lifecycle.LifecycleNode`` with what both nodes and their managers read: the
primary state's label and whether the loop runs. The transitions themselves are each
node's (``on_configure`` ...); :mod:`hls_bringup.lifecycle` drives them from outside.
"""
from __future__ import annotations

from rclpy.lifecycle import LifecycleNode

__all__ = ["ManagedNode"]


class ManagedNode(LifecycleNode):
    """A lifecycle node whose ``on_activate``/``on_deactivate`` set :attr:`_active`."""

    _active = False

    @property
    def lifecycle_state(self) -> str:
        """``'unconfigured'``, ``'inactive'``, ``'active'`` or ``'finalized'`` (what GetState
        answers)."""
        return self._state_machine.current_state[1]

    @property
    def active(self) -> bool:
        """The lifecycle state is active: the loop runs."""
        return self._active
