"""The controller's subscriptions to streamed set points (``reference``, std_msgs/Float64),
as robust to late joining as ROS durability allows.

A set point published before a subscriber matched reaches it only when publisher and
subscriber are both TRANSIENT_LOCAL: the publisher keeps its last sample and hands it to
each reader that matches later, whichever of the two started first. A TRANSIENT_LOCAL
subscription matches no VOLATILE publisher, though, and a VOLATILE one gets no history. So
:class:`SetPointSubscription` holds both:

* ``live``: VOLATILE, reliable and deep (:data:`hls_common.qos.DATA_QOS`, as before): it
  matches every publisher and takes every set point published after it matched;
* ``latched``: TRANSIENT_LOCAL, as deep: it matches the latched publishers
  (:data:`hls_common.qos.REFERENCE_QOS`, ``ros2 topic pub``'s default) and also receives the
  last set point each of them published before they matched.

Everything ``live`` takes is applied at once. What ``latched`` takes is, but for its history,
a second copy of what ``live`` takes: the executors these nodes run (the EventsExecutor)
give a callback no message info to tell copies apart, so a sample of ``latched`` is applied
only when ``live`` has taken nothing in the :data:`HISTORY_WINDOW_S` (steady clock) around
it: that is a set point sent before the match, applied if nothing newer came. A copy, or a
history older than a live set point, is dropped.

A publisher that wants its first set point to arrive either offers
:data:`~hls_common.qos.REFERENCE_QOS`, or waits until the controller is matched
(``publisher.get_subscription_count() > 0``) before it publishes. A VOLATILE publisher logs
once that the latched subscription asks for a QoS it does not offer; that is expected.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable, Deque, List, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64

from hls_common import topics
from hls_common.qos import DATA_QOS

__all__ = ["SetPointSubscription", "HISTORY_WINDOW_S"]

#: How long a latched-only sample waits for its live copy before it counts as history [s].
HISTORY_WINDOW_S = 0.1

_LATCHED_QOS = QoSProfile(
    history=DATA_QOS.history,
    depth=DATA_QOS.depth,
    reliability=DATA_QOS.reliability,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class SetPointSubscription:
    """Both subscriptions to ``reference`` (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
    callback : callable
        Called with each std_msgs/Float64 set point, once.
    topic : str
        Relative topic name (default ``reference``).
    """

    def __init__(self, node, callback: Callable[[Float64], None], topic: str = topics.REFERENCE) -> None:
        self._callback = callback
        self._recent: Deque[Tuple[float, float]] = deque(maxlen=64)  # (steady s, value) live
        self._pending: List[Tuple[float, Float64]] = []  # latched-only, waiting for a copy
        self.live = node.create_subscription(Float64, topic, self._on_live, DATA_QOS)
        self.latched = node.create_subscription(
            Float64,
            topic,
            self._on_latched,
            _LATCHED_QOS,
            # A VOLATILE publisher does not match it: expected, the live one takes it.
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=lambda _event: None),
        )
        self._timer = node.create_timer(
            HISTORY_WINDOW_S / 2, self._apply_history, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._timer.cancel()

    def _on_live(self, msg: Float64) -> None:
        self._recent.append((time.monotonic(), msg.data))
        self._pending.clear()  # older than this one, or its copy
        self._callback(msg)

    def _on_latched(self, msg: Float64) -> None:
        now = time.monotonic()
        if any(now - t <= HISTORY_WINDOW_S and value == msg.data for t, value in self._recent):
            return  # the copy of a live set point already applied
        self._pending.append((now, msg))
        if self._timer.is_canceled():
            self._timer.reset()

    def _apply_history(self) -> None:
        now = time.monotonic()
        due = [msg for t, msg in self._pending if now - t >= HISTORY_WINDOW_S]
        self._pending = [(t, msg) for t, msg in self._pending if now - t < HISTORY_WINDOW_S]
        for msg in due:
            self._callback(msg)
        if not self._pending:
            self._timer.cancel()
