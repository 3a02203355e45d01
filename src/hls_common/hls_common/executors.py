"""Executor choice and the spin loop shared by every node executable of the suite.

No node logic lives here; every node executable of the suite (through
:mod:`hls_common.node_main`) and the composed graph spin through these three functions, so
a fix to how the suite spins reaches every node at once.
"""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from .realtime import freeze_start_up_heap

__all__ = ["EXECUTOR_ENV", "make_executor", "spin", "take_pending"]

#: Environment variable that overrides a node's ``executor`` parameter.
EXECUTOR_ENV = "HLS_EXECUTOR"


def make_executor(choice: str, context=None):
    """``'events'`` -> ``rclpy.experimental.EventsExecutor`` (when importable), else single-threaded."""
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except ImportError:  # pragma: no cover - rclpy without the experimental executor
            pass
    return SingleThreadedExecutor(context=context)


def spin(executor, context=None, timeout_s: float = 0.1) -> None:
    """Spin until the context shuts down (SIGINT, SIGTERM or ``rclpy.shutdown``).

    The heap built so far is frozen first (:func:`freeze_start_up_heap`). ``executor.spin()``
    is not used: with the rclpy 7.1 wheels the EventsExecutor's ``spin()`` busy-waits at
    100 % CPU and ignores SIGINT, while ``spin_once`` with a timeout blocks properly and
    returns when the context shuts down.
    """
    context = context or rclpy.get_default_context()
    freeze_start_up_heap()
    try:
        while context.ok():
            executor.spin_once(timeout_sec=timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def take_pending(subscription, callback) -> int:
    """Take and handle every message queued on ``subscription``; returns how many.

    A guard against missed executor wake-ups: the messages are taken exactly as the
    executor would take them, so a message is never handled twice.
    """
    taken = 0
    while True:
        with subscription.handle:
            info = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if info is None:
            return taken
        callback(info[0])
        taken += 1
