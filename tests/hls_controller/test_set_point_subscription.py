"""Set points on ``reference``: a latched publisher's last set point reaches a controller that
joins after it published; volatile publishers work as before; each set point is applied
once and in order, on both executors the nodes run; a history older than a live set point
is dropped."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros


def _spin(executor, seconds: float, until=lambda: False) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        executor.spin_once(timeout_sec=0.01)


def _executor(kind: str, context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context) if kind == "events" else SingleThreadedExecutor(context=context)


@pytest.mark.parametrize("kind", ["events", "single_threaded"])
def test_a_late_controller_gets_the_last_latched_set_point_and_volatile_publishers_work(rclpy_context, kind):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from hls_common.qos import REFERENCE_QOS
    from hls_controller.set_point_subscription import HISTORY_WINDOW_S, SetPointSubscription

    source = Node("set_point_source", namespace="/sp", context=rclpy_context)
    latched = source.create_publisher(Float64, "reference", REFERENCE_QOS)
    latched.publish(Float64(data=0.060))
    latched.publish(Float64(data=0.061))  # the last one before anybody listens
    controller = Node("controller", namespace="/sp", context=rclpy_context)
    got = []
    subscription = SetPointSubscription(controller, lambda msg: got.append((time.monotonic(), msg.data)))
    values = lambda: [v for _, v in got]  # noqa: E731
    executor = _executor(kind, rclpy_context)
    for node in (source, controller):
        executor.add_node(node)
    try:
        created = time.monotonic()
        _spin(executor, 5.0, until=lambda: got)
        _spin(executor, 0.3)
        assert values() == [0.061], "the latched set point published before the match was lost"
        assert got[0][0] - created >= HISTORY_WINDOW_S  # held back until no live copy came
        for value in (0.062, 0.063, 0.064):  # each arrives on both subscriptions
            latched.publish(Float64(data=value))
        _spin(executor, 0.5)
        assert values() == [0.061, 0.062, 0.063, 0.064]
        volatile = source.create_publisher(
            Float64, "reference", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        _spin(executor, 5.0, until=lambda: volatile.get_subscription_count() > 0)
        volatile.publish(Float64(data=0.070))
        _spin(executor, 0.3)
        latched.publish(Float64(data=0.071))
        _spin(executor, 0.5)
        assert values() == [0.061, 0.062, 0.063, 0.064, 0.070, 0.071]
        assert subscription.live.get_publisher_count() == 2
        assert subscription.latched.get_publisher_count() == 1
    finally:
        executor.shutdown()


def test_a_history_older_than_a_live_set_point_is_dropped(rclpy_context, monkeypatch):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from hls_controller import set_point_subscription as sps

    now = [100.0]
    monkeypatch.setattr(sps.time, "monotonic", lambda: now[0])
    got = []
    subscription = sps.SetPointSubscription(
        Node("c", context=rclpy_context), lambda msg: got.append(msg.data)
    )
    subscription._on_latched(Float64(data=0.05))  # a latched publisher's history ...
    now[0] += 0.05
    subscription._on_live(Float64(data=0.07))  # ... and a live set point before it was due
    now[0] += 0.2
    subscription._apply_history()
    assert got == [0.07]
    subscription._on_live(Float64(data=0.08))
    subscription._on_latched(Float64(data=0.08))  # its latched copy: dropped
    subscription._on_latched(Float64(data=0.09))  # history, nothing live after it: applied
    now[0] += 0.2
    subscription._apply_history()
    assert got == [0.07, 0.08, 0.09] and subscription._timer.is_canceled()
