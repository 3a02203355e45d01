"""The worker processes that analyse bags and draw figures in parallel (``--jobs``)."""

from __future__ import annotations

import os
from typing import Any, List, Sequence, Tuple


def _call(job: Tuple[Any, ...]) -> Any:
    """``function(*args)`` of a ``(function, *args)`` tuple (a pool's work item)."""
    return job[0](*job[1:])


def map_jobs(jobs: Sequence[Tuple[Any, ...]], workers: int) -> List[Any]:
    """:func:`_call` of every job, in order; in ``workers`` forked processes when > 1.

    Forked workers share what this process imported (matplotlib, the design code), and
    a process pool keeps the figures' content: each figure is drawn whole in one process.
    This process's objects are collected and then frozen (:func:`gc.freeze`) while the
    workers run, so that a worker's collector never finalises one of them: an rclpy node
    left for the collector here (a caller that used ROS before the report) would otherwise
    be destroyed in a worker, against DDS threads that a fork does not copy (a segfault).
    A caller's own frozen heap (``hls_common.realtime.freeze_start_up_heap``) stays frozen.
    """
    if workers <= 1 or len(jobs) <= 1:
        return [_call(job) for job in jobs]
    import gc
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    caller_froze = gc.get_freeze_count() > 0
    gc.collect()
    gc.freeze()
    try:
        with ProcessPoolExecutor(
            min(workers, len(jobs)), mp_context=multiprocessing.get_context("fork")
        ) as pool:
            return list(pool.map(_call, jobs))
    finally:
        if not caller_froze:  # unfreeze() cannot tell the caller's objects from these
            gc.unfreeze()


def default_jobs() -> int:
    """Worker processes of a report by default: the CPUs this process may use, at most 4."""
    try:
        return max(1, min(4, len(os.sched_getaffinity(0))))
    except AttributeError:  # not Linux
        return max(1, min(4, os.cpu_count() or 1))
