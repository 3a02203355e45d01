"""A MoveTo client for the tests: goals to any axis, with their feedback and results, spun
by ``spin_once`` on one executor in the test process."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional


@dataclass
class GoalRun:
    """One goal sent: its handle, the feedback received, and the result when it came."""

    target_m: float
    handle: Any = None
    feedback: List[Any] = field(default_factory=list)
    result: Any = None
    status: Optional[int] = None

    @property
    def states(self) -> List[int]:
        """The feedback states in order, repeats dropped."""
        out: List[int] = []
        for fb in self.feedback:
            if not out or out[-1] != fb.state:
                out.append(fb.state)
        return out


class MoveToClient:
    """Action clients of ``<axis>/move_to`` for several axes, in the test's context."""

    def __init__(self, context, axes=("/ballscrew",), name: str = "move_to_test_client") -> None:
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor

        from hls_interfaces.action import MoveTo

        self.MoveTo = MoveTo
        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.clients: Dict[str, Any] = {
            axis: ActionClient(self.node, MoveTo, f"{axis}/move_to") for axis in axes
        }

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_for_servers(self, timeout: float = 60.0) -> None:
        ready = self.spin_until(lambda: all(c.server_is_ready() for c in self.clients.values()), timeout)
        assert ready, {axis: c.server_is_ready() for axis, c in self.clients.items()}

    def wait_for_loops(self, timeout: float = 120.0) -> None:
        """Wait until each axis's controller answers measurements with gains (the graph runs),
        seen on its controller_state or, with observation_batch_steps > 1, its batches."""
        from hls_interfaces.msg import ControllerState, ObservationBatch
        from rclpy.qos import qos_profile_sensor_data

        running = {axis: False for axis in self.clients}

        def seen(axis, msg) -> None:
            running[axis] = running[axis] or msg.design_revision >= 0

        def seen_batch(axis, msg) -> None:
            column = list(msg.fields).index("design_revision")
            revisions = msg.values[column :: len(msg.fields)]
            running[axis] = running[axis] or any(r >= 0 for r in revisions)

        subscriptions = [
            self.node.create_subscription(
                kind, f"{axis}/{topic}", lambda msg, a=axis, on=on: on(a, msg), qos_profile_sensor_data
            )
            for axis in self.clients
            for kind, topic, on in (
                (ControllerState, "controller_state", seen),
                (ObservationBatch, "controller_state_batch", seen_batch),
            )
        ]
        try:
            assert self.spin_until(lambda: all(running.values()), timeout), running
        finally:
            for subscription in subscriptions:
                self.node.destroy_subscription(subscription)

    def send(self, axis: str, target_m: float, timeout: float = 30.0, **fields) -> GoalRun:
        """Send a goal (fields of MoveTo.Goal besides the target) and wait until accepted."""
        run = GoalRun(target_m)
        goal = self.MoveTo.Goal(target_position_m=float(target_m), **fields)
        future = self.clients[axis].send_goal_async(
            goal, feedback_callback=lambda message: run.feedback.append(message.feedback)
        )
        assert self.spin_until(future.done, timeout), f"{axis}: goal to {target_m} not answered"
        run.handle = future.result()
        assert run.handle.accepted
        result = run.handle.get_result_async()

        def done(f) -> None:
            run.result, run.status = f.result().result, f.result().status

        result.add_done_callback(done)
        return run

    def wait(self, run: GoalRun, timeout: float = 120.0) -> Any:
        assert self.spin_until(lambda: run.result is not None, timeout), (
            f"no result for the goal to {run.target_m} within {timeout} s; last feedback "
            f"{run.feedback[-1] if run.feedback else None}"
        )
        return run.result

    def cancel(self, run: GoalRun, timeout: float = 30.0) -> Any:
        future = run.handle.cancel_goal_async()
        assert self.spin_until(future.done, timeout), "cancel not answered"
        return future.result()

    def close(self) -> None:
        for client in self.clients.values():
            client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()
