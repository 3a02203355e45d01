"""The ROS side of ``hls run --drive``: drive the controller's lifecycle and watch its loop.

:class:`DriveRunWatcher` configures the controller (the drive's bring-up), waits until the
design is served and the recorder reads every topic of the run, activates the controller
(the loop's period 0), follows the loop on ``loop_samples`` and the drive on
``drive_state``, and deactivates the controller at the end (the drive is disabled). ERROR
diagnostics of any node are collected as the run's errors.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, Dict, List, Optional

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hls_interfaces.msg import DriveState, LoopSamples
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hls_common.errors import HlsError
from hls_common import topics
from hls_common.qos import DATA_QOS

from .lifecycle import STATE_ACTIVE, STATE_INACTIVE, STATE_UNCONFIGURED, LifecycleClient
from .supervisor import GraphSupervisor

__all__ = ["DriveRunWatcher", "WatchError"]

#: The topics the recorder must read before the loop starts (relative: the axis's namespace).
RECORDED = (
    topics.LOOP_SAMPLES,
    topics.DRIVE_STATE,
    topics.DESIGN_RECORD,
    topics.CONTROLLER_RECORD,
    topics.REFERENCE_TRAJECTORY,
)
#: No loop_samples for this long while the loop runs is a stall [s].
STALL_S = 5.0


class WatchError(HlsError, RuntimeError):
    """The controller did not come up, or its loop stalled."""


class DriveRunWatcher(Node):
    """See the module docstring; ``namespace`` is the axis's."""

    node_parameters = GraphSupervisor.node_parameters

    def __init__(self, namespace: str = topics.DEFAULT_NAMESPACE) -> None:
        super().__init__("drive_run_watcher")
        self.namespace = namespace
        self.controller = topics.qualify("hls_controller", namespace)
        self._lifecycle = LifecycleClient(self, self.controller)
        self._design = self.create_client(
            GetParameters, f"{topics.qualify('design_node', namespace)}/get_parameters"
        )
        self.last_period = -1
        self.missed_periods = 0
        self.drive_state: Optional[DriveState] = None
        self.errors: List[str] = []
        self.create_subscription(
            LoopSamples, topics.qualify(topics.LOOP_SAMPLES, namespace), self._on_samples, DATA_QOS
        )
        self.create_subscription(
            DriveState, topics.qualify(topics.DRIVE_STATE, namespace), self._on_drive_state, DATA_QOS
        )
        self.create_subscription(
            DiagnosticArray,
            topics.DIAGNOSTICS,
            self._on_diagnostics,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )

    def _on_samples(self, msg: LoopSamples) -> None:
        if len(msg.period):
            self.last_period = int(msg.period[-1])
        self.missed_periods = int(msg.missed_periods)

    def _on_drive_state(self, msg: DriveState) -> None:
        self.drive_state = msg

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            if level >= 2:
                self.errors.append(f"{status.name}: {status.message}")

    def _spin(self, seconds: float, alive: Callable[[], None]) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))
            alive()

    def configure(self, timeout_s: float, alive: Callable[[], None]) -> None:
        """Configure the controller: it loads the drive (the drive's bring-up)."""
        deadline = time.monotonic() + timeout_s
        state = None
        while state is None:
            if time.monotonic() > deadline:
                raise WatchError(f"{self.controller}: no lifecycle services after {timeout_s:.0f} s")
            self._spin(0.05, alive)
            state = self._lifecycle.state() if self._lifecycle.ready() else None
        if state == STATE_UNCONFIGURED and not self._lifecycle.change("configure", timeout_s):
            raise WatchError(f"{self.controller}: configure failed (the drive's bring-up; its log says why)")

    def _design_served(self) -> bool:
        if not self._design.service_is_ready():
            return False
        future = self._design.call_async(GetParameters.Request(names=["design_revision"]))
        rclpy.spin_until_future_complete(self, future, timeout_sec=2.0)
        result = future.result() if future.done() else None
        return bool(result is not None and result.values and result.values[0].type == 2)

    def _missing(self) -> List[str]:
        missing = [] if self._design_served() else ["no design served yet"]
        for name in (*RECORDED, topics.DIAGNOSTICS):
            topic = topics.qualify(name, self.namespace) if not name.startswith("/") else name
            if not self.get_publishers_info_by_topic(topic):
                missing.append(f"{topic} (no publisher yet)")
            elif not any(
                f"{info.node_namespace.rstrip('/')}/{info.node_name}" == "/recorder"
                for info in self.get_subscriptions_info_by_topic(topic)
            ):
                missing.append(f"{topic} (recorder not subscribed)")
        return missing

    def wait_ready(self, timeout_s: float, alive: Callable[[], None], settle_s: float = 0.5) -> None:
        """Until the design is served and the recorder reads every topic of the run."""
        deadline = time.monotonic() + timeout_s
        missing = ["nothing checked yet"]
        while time.monotonic() < deadline:
            self._spin(0.1, alive)
            missing = self._missing()
            if not missing:
                self._spin(settle_s, alive)
                return
        raise WatchError(f"graph not ready after {timeout_s:.0f} s: {'; '.join(missing)}")

    def activate(self, timeout_s: float, alive: Callable[[], None]) -> None:
        """Activate the controller (it refuses until it has gains): the loop starts."""
        deadline = time.monotonic() + timeout_s
        while self._lifecycle.state() != STATE_ACTIVE:
            if time.monotonic() > deadline:
                raise WatchError(
                    f"{self.controller}: not active after {timeout_s:.0f} s "
                    "(no gains, or the drive did not enable: its log says why)"
                )
            if self._lifecycle.state() == STATE_INACTIVE:
                self._lifecycle.change("activate")
            self._spin(0.25, alive)

    def wait_periods(
        self, periods: int, period_s: float, show_progress: bool, alive: Callable[[], None]
    ) -> None:
        """Spin until the loop ran ``periods`` periods, with a line per 10 %."""
        last, changed, shown = self.last_period, time.monotonic(), -1
        start = time.monotonic()
        while self.last_period + 1 < periods:
            self._spin(0.05, alive)
            now = time.monotonic()
            if self.last_period != last:
                last, changed = self.last_period, now
            elif now - changed > STALL_S:
                state = self.drive_state_summary()
                raise WatchError(
                    f"the loop stalled at period {self.last_period} (no loop_samples "
                    f"for {STALL_S:g} s); drive {state.get('state')}, "
                    f"fault {state.get('fault')!r}"
                )
            decile = int(10 * max(self.last_period + 1, 0) / periods)
            if show_progress and decile > shown:
                shown = decile
                sys.stderr.write(
                    f"  {10 * decile:5.1f} %  t = {(self.last_period + 1) * period_s:.3f} s  "
                    f"{self.missed_periods} missed  {now - start:.1f} s\n"
                )

    def deactivate(self, alive: Callable[[], None]) -> None:
        """Deactivate the controller (the loop stops, the drive is disabled) and take the
        drive state it publishes then."""
        if self._lifecycle.state() == STATE_ACTIVE:
            self._lifecycle.change("deactivate")
        self._spin(0.5, alive)

    def drive_state_summary(self) -> Dict[str, object]:
        """The last ``drive_state`` as a dict ({} before the first)."""
        msg = self.drive_state
        if msg is None:
            return {}
        return {
            "state": msg.state,
            "enabled": msg.enabled,
            "faulted": msg.faulted,
            "error_code": msg.error_code,
            "fault": msg.fault,
            "counters": dict(zip(msg.counter_names, msg.counter_values)),
        }
