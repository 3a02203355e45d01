"""The in-process real-time loop: read the drive, update the controller, write the drive.

This is what ros2_control's controller manager does in its real-time thread, for one drive
and one controller, without ROS: no message is on the loop's path. :class:`RealtimeLoop`
runs periods ``k = 0, 1, ...`` due at ``t_k = t_0 + k Ts`` (monotonic clock):

1. wait until ``t_k`` (sleep until ``t_k - wake_ahead_s``, then spin: the sleep's wake-up
   latency is what a busy wait buys off, at the price of that much CPU per period);
2. ``drive.read(k)`` -> position, velocity (and ``drive.true_state()``, a simulated drive's
   state at ``t_k``); ``runtime.step(k Ts, ...)`` -> command (under the lock the node takes
   to change gains or references); ``drive.write(command)``;
3. append the period to :class:`LoopSamples`, which the node drains off the loop's thread and
   publishes in batches (``hls_interfaces/LoopSamples``).

Timing, per period ``k`` (all against its due time ``t_k``)::

    read latency      r_k = t_read,k - t_k
    reaction latency  L_k = t_written,k - t_k      (what the goal p99 <= 50 us is about)
    period jitter     |(t_read,k - t_read,k-1) - Ts|

A period is *missed* when its command is written after the next period was due
(``L_k > Ts``), or when the loop wakes so late that the next period is due as well: such a
period is skipped (no read, no write; the drive holds its current: a simulated drive
advances through it at :meth:`Drive.read`), and the loop goes on with the newest period due.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from . import controller_state as cs
from .drive import Drive
from .runtime import ControllerRuntime

__all__ = ["LoopSamples", "LoopTiming", "RealtimeLoop", "SAMPLE_FIELDS"]

#: Columns of :class:`LoopSamples` and their dtypes: the ``hls_interfaces/LoopSamples`` arrays.
SAMPLE_FIELDS: Dict[str, type] = {
    "period": np.uint64,
    "position_m": np.float64,
    "velocity_m_s": np.float64,
    "reference_m": np.float64,
    "reference_velocity_m_s": np.float64,
    "command_unsaturated_a": np.float64,
    "command_a": np.float64,
    "feedforward_a": np.float64,
    "true_position_m": np.float64,
    "true_velocity_m_s": np.float64,
    "read_latency_ns": np.uint32,
    "reaction_latency_ns": np.uint32,
    "design_revision": np.int64,
}

_LATENCY_CAP_NS = np.iinfo(np.uint32).max


class LoopSamples:
    """A ring of the loop's periods: one writer (the loop's thread), one reader (the node's).

    Parameters
    ----------
    capacity : int
        Periods kept, >= 1. A reader that falls further behind loses the oldest ones; they are
        counted in :attr:`overwritten` (never silently: the node reports it).

    Notes
    -----
    The writer only ever advances :attr:`written` after filling a slot, and the reader only
    reads slots below it, so the two threads need no lock (the GIL orders the stores).
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.columns = {name: np.zeros(self.capacity, dtype) for name, dtype in SAMPLE_FIELDS.items()}
        self.written = 0      # periods appended since the start
        self.taken = 0        # periods handed to the reader
        self.overwritten = 0  # periods lost because the reader was more than `capacity` behind

    def take(self) -> Dict[str, np.ndarray]:
        """Every period appended since the last take, oldest first: ``{column: (n,) array}``
        (copies: the writer goes on filling the slots)."""
        return {name: np.concatenate(parts) if len(parts) > 1 else parts[0].copy()
                for name, parts in self.take_views().items()}

    def take_views(self) -> Dict[str, Tuple[np.ndarray, ...]]:
        """As :meth:`take`, without the copy: per column one or two views of the ring (two
        when the periods wrap around its end), valid until the writer comes round again.

        The reader that publishes uses this to copy each column once, into its message.
        """
        end = self.written
        start = self.taken
        if end - start > self.capacity:
            self.overwritten += end - start - self.capacity
            start = end - self.capacity
        self.taken = end
        n = end - start
        first = start % self.capacity
        if first + n <= self.capacity:
            return {name: (column[first:first + n],) for name, column in self.columns.items()}
        wrap = first + n - self.capacity
        return {name: (column[first:], column[:wrap]) for name, column in self.columns.items()}


@dataclass
class LoopTiming:
    """Counters of a running loop (read by the node's diagnostics; written by the loop)."""

    periods: int = 0            # periods run (read, updated, written)
    skipped_periods: int = 0    # periods not run: the loop woke after the next was due
    late_periods: int = 0       # periods run whose command came after the next was due
    max_reaction_latency_ns: int = 0

    @property
    def missed_periods(self) -> int:
        """Skipped plus late periods."""
        return self.skipped_periods + self.late_periods


class RealtimeLoop:
    """Fixed-period read -> update -> write of ``drive`` with ``runtime`` (module docstring).

    Parameters
    ----------
    drive : Drive
    runtime : ControllerRuntime
        Stepped under ``lock``; whoever changes its gains or references takes the same lock.
    samples : LoopSamples
    lock : threading.Lock
    wake_ahead_s : float
        Spin (instead of sleeping) for this long before each due time [s], >= 0.
    clock_ns, sleep_s
        Monotonic clock [ns] and sleep [s] (injectable for tests).
    """

    def __init__(self, drive: Drive, runtime: ControllerRuntime, samples: LoopSamples,
                 lock: threading.Lock, *, wake_ahead_s: float = 0.0,
                 clock_ns: Callable[[], int] = time.monotonic_ns,
                 sleep_s: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(wake_ahead_s) and wake_ahead_s >= 0.0):
            raise ValueError(f"wake_ahead_s must be >= 0, got {wake_ahead_s!r}")
        self.drive = drive
        self.runtime = runtime
        self.samples = samples
        self.lock = lock
        self.period_ns = int(round(drive.control_period_s * 1e9))
        if self.period_ns <= 0:
            raise ValueError(f"the drive's control_period_s must be > 0, got {drive.control_period_s!r}")
        self.wake_ahead_ns = int(round(wake_ahead_s * 1e9))
        self.timing = LoopTiming()
        self.start_ns: Optional[int] = None  # t_0, monotonic
        self.next_period = 0                 # the period a further run() starts with
        self._clock_ns = clock_ns
        self._sleep_s = sleep_s

    def run(self, stop: threading.Event, *, max_periods: int = 0, first_period: int = 0,
            start_ns: Optional[int] = None) -> None:
        """Run periods from ``first_period`` until ``stop`` is set (or ``max_periods`` were run).

        Blocks the calling thread (the node runs it in a thread of its own). Period k is due
        at ``start_ns + k Ts`` (monotonic clock [ns]); by default ``first_period`` is due one
        period after the call.
        """
        clock, sleep = self._clock_ns, self._sleep_s
        period_ns, ahead_ns = self.period_ns, self.wake_ahead_ns
        period_s = self.drive.control_period_s
        drive, runtime, lock = self.drive, self.runtime, self.lock
        samples, timing = self.samples, self.timing
        columns = samples.columns
        capacity = samples.capacity
        (c_period, c_pos, c_vel, c_ref, c_ref_vel, c_unsat, c_cmd, c_ff, c_true_pos, c_true_vel,
         c_read, c_reaction, c_revision) = (columns[name] for name in SAMPLE_FIELDS)
        row = runtime.row
        start = clock() + period_ns - first_period * period_ns if start_ns is None else start_ns
        self.start_ns = start
        k = first_period
        run = 0
        while not stop.is_set() and (max_periods == 0 or run < max_periods):
            due = start + k * period_ns
            now = clock()
            if now >= due + period_ns:
                # Woke after the next period was due too: skip to the newest one due.
                newest = (now - start) // period_ns
                timing.skipped_periods += newest - k
                k = newest
                due = start + k * period_ns
            else:
                remaining = due - now - ahead_ns
                if remaining > 0:
                    sleep(remaining * 1e-9)
                while clock() < due:
                    pass
            t_read = clock()
            position, velocity = drive.read(k)
            # At t_k, the instant of the measurement (as the lockstep graph's true_state and
            # the offline loop record it); after the write it would be t_k+1's.
            true_position, true_velocity = drive.true_state()
            with lock:
                command = runtime.step(k * period_s, position, velocity)
            drive.write(command)
            t_written = clock()
            reaction = t_written - due
            if reaction > period_ns:
                timing.late_periods += 1
            if reaction > timing.max_reaction_latency_ns:
                timing.max_reaction_latency_ns = reaction
            slot = samples.written % capacity
            c_period[slot] = k
            c_pos[slot] = position
            c_vel[slot] = velocity
            c_ref[slot] = row[cs.REFERENCE_M]
            c_ref_vel[slot] = row[cs.REFERENCE_VELOCITY_M_S]
            c_unsat[slot] = row[cs.COMMAND_UNSATURATED_A]
            c_cmd[slot] = command
            c_ff[slot] = row[cs.FEEDFORWARD_A]
            c_true_pos[slot] = true_position
            c_true_vel[slot] = true_velocity
            c_read[slot] = min(t_read - due, _LATENCY_CAP_NS)
            c_reaction[slot] = min(reaction, _LATENCY_CAP_NS)
            c_revision[slot] = int(row[cs.DESIGN_REVISION])
            samples.written += 1
            timing.periods += 1
            run += 1
            k += 1
        self.next_period = k

