"""What a real-time loop process needs: its scheduling policy, a frozen start-up heap, and
the choice of QoS for the loop's subscriptions.

Plain ``os``/``gc`` calls (no rclpy), so the parameter checks can be shared by the
simulator's and the controller's configuration, and tested without ROS. The QoS profiles
themselves are in :mod:`hls_common.qos`.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
from typing import Any, Callable, Dict, Iterator, Optional, Tuple

__all__ = [
    "MAX_REALTIME_PRIORITY",
    "LOOP_QOS_CHOICES",
    "freeze_start_up_heap",
    "normal_scheduling",
    "realtime_loop_on_this_thread",
    "realtime_priority_problem",
    "set_realtime_priority",
]

#: Highest SCHED_FIFO priority Linux accepts.
MAX_REALTIME_PRIORITY = 99
#: Values of the ``loop_qos`` parameter of the simulator and the controller: ``reliable``
#: (every sample, repaired late if lost: lockstep), ``latest`` (best effort, depth 1: real
#: time), ``auto`` (reliable in lockstep, latest in real time).
LOOP_QOS_CHOICES = ("auto", "reliable", "latest")


def freeze_start_up_heap() -> int:
    """Collect once, then move every object alive after start-up out of the collector's view.

    A node imports numpy, scipy, numba and rclpy: some 10⁵–10⁶ tracked objects. Without this,
    each full (generation 2) collection walks all of them, a pause of tens of milliseconds in
    the middle of a 1 kHz loop (measured: 53 ms reaction-latency maxima). Objects created
    later are still collected; only the start-up heap, which lives as long as the process,
    is exempt.

    Returns
    -------
    int
        Number of objects frozen.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def realtime_priority_problem(value: Any) -> Optional[str]:
    """What is wrong with a ``realtime_priority`` value (an int, 0 to 99), or None.

    The caller raises its own parameter error with this text after the parameter's name.
    """
    if isinstance(value, bool) or not isinstance(value, int):
        return f"must be an integer 0..{MAX_REALTIME_PRIORITY}, got {value!r}"
    if not 0 <= value <= MAX_REALTIME_PRIORITY:
        return f"must be 0 (normal scheduling) to {MAX_REALTIME_PRIORITY} (SCHED_FIFO), got {value}"
    return None


def set_realtime_priority(priority: int, *, calling_thread_only: bool = False) -> Optional[str]:
    """Run every thread of this process (and those it creates later) under SCHED_FIFO.

    The executor thread and the DDS receive threads then pre-empt ordinary processes, so
    a 1 kHz loop is not delayed by whatever else the machine runs. This is what
    ros2_control's controller manager does with its ``thread_priority``. Every node of the
    suite waits in ``spin_once`` rather than polling, so a FIFO thread does not starve the
    machine.

    Parameters
    ----------
    priority : int
        1..99; 0 leaves the scheduling alone.
    calling_thread_only : bool
        Only the thread that calls (and those it creates later): the controller's drive loop
        above the node's other threads.

    Raises
    ------
    ValueError
        ``priority`` is not an int in 0..99.

    Returns
    -------
    str or None
        None when applied (or 0); otherwise why not (the process keeps normal scheduling),
        for the node to log as a warning.
    """
    problem = realtime_priority_problem(priority)
    if problem is not None:
        raise ValueError(f"realtime_priority {problem}")
    if priority == 0:
        return None
    param = os.sched_param(priority)
    try:
        # Linux applies a policy per thread (0: the calling one); threads created afterwards
        # inherit it.
        for tid in [0] if calling_thread_only else os.listdir("/proc/self/task"):
            try:
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
            except ProcessLookupError:  # the thread ended meanwhile
                pass
    except PermissionError:
        return (
            f"realtime_priority {priority}: SCHED_FIFO refused (needs CAP_SYS_NICE or an "
            "rtprio limit in /etc/security/limits.conf); running with normal scheduling"
        )
    except (OSError, AttributeError) as exc:
        return f"realtime_priority {priority}: SCHED_FIFO unavailable ({exc}); normal scheduling"
    return None


def normal_scheduling() -> None:
    """Put the calling thread back under SCHED_OTHER (a thread started by a SCHED_FIFO one
    inherits its policy: a worker that computes must not run at the loop's priority)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):  # never raised: a thread may always lower itself
        pass


def _thread_policies() -> Dict[int, Tuple[int, Any]]:
    """``{thread id: (policy, sched_param)}`` of this process's threads now."""
    policies = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            policies[int(tid)] = (os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)))
        except (OSError, AttributeError):  # the thread ended meanwhile; no sched_* here
            pass
    return policies


@contextlib.contextmanager
def realtime_loop_on_this_thread(
    priority: int, gil_switch_interval_s: float, warn: Callable[[str], None]
) -> Iterator[None]:
    """Within: the calling thread under SCHED_FIFO ``priority``, the process's other threads
    at ``priority - 1``, and Python's thread switch interval at ``gil_switch_interval_s``
    [s]; after: all as they were.

    What the controller's drive loop runs under (:mod:`hls_controller.drive_loop` and the
    controller's ``realtime_priority``), for a loop on a thread that lives on afterwards
    (``hls commission``'s stages). The other threads are real-time too because they are
    the loop's own: a bus's receive thread and the master's heartbeat, which a drive
    process under SCHED_FIFO on the same cores would otherwise starve. The switch interval
    matters where another Python thread computes beside the loop: it holds the GIL for up
    to the interval (5 ms by default) before the loop, or the receive thread, gets it back.
    A refused priority is ``warn``-ed and the loop runs with normal scheduling.
    """
    if not gil_switch_interval_s > 0.0:
        raise ValueError(f"gil_switch_interval_s must be > 0, got {gil_switch_interval_s!r}")
    saved_interval = sys.getswitchinterval()
    saved = _thread_policies() if priority else {}
    refused = set_realtime_priority(max(priority - 1, 1)) if priority else None
    if not refused:
        refused = set_realtime_priority(priority, calling_thread_only=True)
    if refused:
        warn(refused)
    sys.setswitchinterval(gil_switch_interval_s)
    try:
        yield
    finally:
        sys.setswitchinterval(saved_interval)
        for tid, (policy, param) in saved.items():
            try:
                os.sched_setscheduler(tid, policy, param)
            except OSError:  # the thread ended meanwhile
                pass
