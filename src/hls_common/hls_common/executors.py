"""Executor choice, the spin loop and the orderly stop shared by every node executable.

No node logic lives here; every node executable of the suite (through
:mod:`hls_common.node_main`) and the composed graph spin and stop through these
functions, so a fix to how the suite spins or stops reaches every node at once.

Why the suite handles SIGINT/SIGTERM itself
-------------------------------------------
rclpy's own signal handler shuts the context down from inside the signal. A timer or
subscription callback that runs afterwards publishes on a dead context and raises
``RCLError: publisher's context is invalid``, which rclpy reports as FATAL (seen in 8 of 13
real-time stops of the simulator). The nodes therefore start rclpy with
``SignalHandlerOptions.NO``; :class:`ShutdownSignals` records the signal, the spin loop
returns, and :func:`stop_node` cancels the node's timers and destroys it (publishers
first) while the context is still valid. Only then is the context shut down.
"""

from __future__ import annotations

from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from .realtime import freeze_start_up_heap
from .signals import ShutdownSignals

__all__ = [
    "EXECUTOR_ENV",
    "ShutdownSignals",
    "make_executor",
    "spin",
    "stop_node",
    "take_message",
    "take_pending",
]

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


def spin(executor, context=None, timeout_s: float = 0.1, until: Callable[[], bool] = lambda: False) -> None:
    """Spin until ``until()`` is true or the context shuts down.

    The heap built so far is frozen first (:func:`freeze_start_up_heap`). ``executor.spin()``
    is not used: with the rclpy 7.1 wheels the EventsExecutor's ``spin()`` busy-waits at
    100 % CPU and ignores SIGINT, while ``spin_once`` with a timeout blocks properly, so a
    signal recorded by :class:`ShutdownSignals` ends the loop within ``timeout_s``.
    """
    context = context or rclpy.get_default_context()
    freeze_start_up_heap()
    try:
        while context.ok() and not until():
            executor.spin_once(timeout_sec=timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def stop_node(node, executor) -> None:
    """Stop ``node`` in order while its context is still valid.

    Its timers are cancelled and destroyed first, so no callback publishes any more; then
    the node leaves the executor and is destroyed (publishers, subscriptions, services).
    The caller shuts the context down afterwards.
    """
    for timer in list(node.timers):
        timer.cancel()
        node.destroy_timer(timer)
    executor.remove_node(node)
    node.destroy_node()


def take_message(subscription):
    """Take the oldest message queued on ``subscription`` (bytes if it is ``raw``), or None.

    Taken exactly as the executor would take it, so a message is never handled twice.
    """
    with subscription.handle:
        info = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    return None if info is None else info[0]


def take_pending(subscription, callback) -> int:
    """Take and handle every message queued on ``subscription``; returns how many.

    A guard against missed executor wake-ups (see :func:`take_message`).
    """
    taken = 0
    while True:
        message = take_message(subscription)
        if message is None:
            return taken
        callback(message)
        taken += 1
