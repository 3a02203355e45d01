"""Driving managed (lifecycle) nodes from outside: GetState and ChangeState, as a manager does.

The simulator and the controller are lifecycle nodes (``rclpy.lifecycle``), like ros2_control's
hardware components and controllers. ``hls run`` and the launch file's supervisor start them
with ``autostart: false`` and drive them: configure (parameters validated, the controller
acquires its gains), activate the controllers (refused until they have gains), activate the
simulators (the start of the run), and deactivate the simulators at the end (the plant held).
"""

from __future__ import annotations

from typing import Optional

__all__ = ["LifecycleClient", "STATE_UNCONFIGURED", "STATE_INACTIVE", "STATE_ACTIVE"]

#: lifecycle_msgs/State primary states.
STATE_UNCONFIGURED, STATE_INACTIVE, STATE_ACTIVE = 1, 2, 3


class LifecycleClient:
    """The ``get_state`` and ``change_state`` services of one managed node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose clients call the services (it must be spun by the caller's executor,
        or by :func:`rclpy.spin_until_future_complete` on it).
    target : str
        Fully qualified name of the managed node (``/x/ballscrew_sim``).
    """

    def __init__(self, node, target: str) -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.node, self.target = node, target
        self._get = node.create_client(GetState, f"{target}/get_state")
        self._change = node.create_client(ChangeState, f"{target}/change_state")

    def ready(self) -> bool:
        """Both services are available."""
        return self._get.service_is_ready() and self._change.service_is_ready()

    def _call(self, client, request, timeout_s: float):
        import rclpy

        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_s)
        return future.result() if future.done() else None

    def state(self, timeout_s: float = 2.0) -> Optional[int]:
        """The primary state id (:data:`STATE_ACTIVE`, ...), or None without an answer."""
        from lifecycle_msgs.srv import GetState

        if not self._get.service_is_ready():
            return None
        response = self._call(self._get, GetState.Request(), timeout_s)
        return None if response is None else int(response.current_state.id)

    def change(self, transition: str, timeout_s: float = 10.0) -> bool:
        """Request ``transition`` (``configure``, ``activate``, ``deactivate``, ``cleanup``,
        ``shutdown``); True when the node took it."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        ids = {
            "configure": Transition.TRANSITION_CONFIGURE,
            "activate": Transition.TRANSITION_ACTIVATE,
            "deactivate": Transition.TRANSITION_DEACTIVATE,
            "cleanup": Transition.TRANSITION_CLEANUP,
            "shutdown": Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
        }
        if transition not in ids:
            raise ValueError(f"transition must be one of {sorted(ids)}, got {transition!r}")
        if not self._change.service_is_ready():
            return False
        response = self._call(
            self._change, ChangeState.Request(transition=Transition(id=ids[transition])), timeout_s
        )
        return bool(response is not None and response.success)
