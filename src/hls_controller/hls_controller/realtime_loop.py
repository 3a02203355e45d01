"""The in-process real-time loop: read the drive, update the controller, write the drive.

This is what ros2_control's controller manager does in its real-time thread, for one drive
and one controller, without ROS: no message is on the loop's path. :class:`RealtimeLoop`
runs periods ``k = 0, 1, ...`` due at ``t_k = t_0 + k Ts`` (monotonic clock):

1. wait until ``t_k`` (sleep until ``t_k - wake_ahead_s``, then spin: the sleep's wake-up
   latency is what a busy wait buys off, at the price of that much CPU per period);
2. ``drive.read(k)`` -> position, velocity (and ``drive.true_state()``, a simulated drive's
   state at ``t_k``); ``runtime.step(k Ts, ...)`` -> command (under the lock the node takes
   to change gains or references); the soft limits' braking envelope
   (:func:`~hls_controller.compiled_loop.soft_limit_cut`, the controller's ``soft_limits.*``:
   near a limit an outward command is cut to what stops the table before it);
   ``drive.write(command)``;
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

Two forms of the same period: in Python (above), or, with ``compiled`` and a drive that
offers C functions for its read and write, in blocks of periods compiled off the
interpreter (:mod:`hls_controller.compiled_loop`), so that no other Python thread of the
process can delay a period. The node changes the runtime through a :class:`RuntimeLock`,
which ends a block after its current period; the first period after a change that needs
Python (gains switched, a reference taken from the measurement, a trajectory started) runs
in Python. Both forms compute the same numbers.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable, Dict, Optional, Tuple

import numpy as np
from hls_common.compiled_drive_io import READ_OUT_SIZE
from hls_common.soft_limits import SoftLimits

from . import compiled_loop as cl
from . import controller_state as cs
from .drive import Drive
from .hybrid_integrator import HEADER_SIZE as HYBRID_HEADER_SIZE
from .kernel import FF_SIZE
from .runtime import ControllerRuntime

__all__ = ["LoopSamples", "LoopTiming", "RealtimeLoop", "RuntimeLock", "SAMPLE_FIELDS"]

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
    reads slots below it, so the two threads need no lock (the GIL orders the stores; the
    compiled loop, which runs without it, fences them: :func:`~hls_common.compiled_clock.release_fence`).
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.columns: Dict[str, np.ndarray] = {
            name: np.zeros(self.capacity, dtype) for name, dtype in SAMPLE_FIELDS.items()
        }
        # Periods appended since the start, in an array the compiled loop advances too.
        self.written_count = np.zeros(1, dtype=np.int64)
        self.taken = 0  # periods handed to the reader
        self.overwritten = 0  # periods lost because the reader was more than `capacity` behind

    @property
    def written(self) -> int:
        """Periods appended since the start."""
        return int(self.written_count[0])

    @written.setter
    def written(self, value: int) -> None:
        self.written_count[0] = value

    def take(self) -> Dict[str, np.ndarray]:
        """Every period appended since the last take, oldest first: ``{column: (n,) array}``
        (copies: the writer goes on filling the slots)."""
        return {
            name: np.concatenate(parts) if len(parts) > 1 else parts[0].copy()
            for name, parts in self.take_views().items()
        }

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
            return {name: (column[first : first + n],) for name, column in self.columns.items()}
        wrap = first + n - self.capacity
        return {name: (column[first:], column[:wrap]) for name, column in self.columns.items()}


def _count(index: int, doc: str) -> property:
    """An int property over ``self.counts[index]``."""

    def get(self) -> int:
        return int(self.counts[index])

    def set_(self, value: int) -> None:
        self.counts[index] = value

    return property(get, set_, doc=doc)


class LoopTiming:
    """Counters of a running loop (read by the node's diagnostics; written by the loop).

    Kept in one int64 array, :attr:`counts` (``compiled_loop.T_*``), which the compiled loop
    advances in place: the node reads them live whichever form runs.
    """

    def __init__(self) -> None:
        self.counts = np.zeros(cl.TIMING_SIZE, dtype=np.int64)

    periods = _count(cl.T_PERIODS, "Periods run (read, updated, written).")
    skipped_periods = _count(cl.T_SKIPPED_PERIODS, "Periods not run: the loop woke after the next was due.")
    late_periods = _count(cl.T_LATE_PERIODS, "Periods run whose command came after the next was due.")
    max_reaction_latency_ns = _count(
        cl.T_MAX_REACTION_LATENCY_NS, "The largest reaction latency so far [ns]."
    )
    soft_limit_cuts = _count(cl.T_SOFT_LIMIT_CUTS, "Periods whose command the soft limits cut.")

    @property
    def missed_periods(self) -> int:
        """Skipped plus late periods."""
        return self.skipped_periods + self.late_periods


class RuntimeLock:
    """The lock of a runtime that a compiled loop steps: whoever changes the runtime asks first.

    ``with lock:`` (the node, around every change of the runtime) raises :attr:`requests`,
    so that a compiled block (which holds :attr:`loop` meanwhile) ends after its current
    period, then takes the lock; the loop's thread takes :attr:`loop` itself, without asking,
    and does not start a block while someone asks.
    """

    def __init__(self) -> None:
        self.loop = threading.Lock()
        #: requests[0]: threads waiting for (or holding) the lock through ``with``.
        self.requests = np.zeros(1, dtype=np.int64)
        self._count = threading.Lock()

    def __enter__(self) -> "RuntimeLock":
        with self._count:
            self.requests[0] += 1
        self.loop.acquire()
        return self

    def __exit__(self, *exc_info) -> None:
        self.loop.release()
        with self._count:
            self.requests[0] -= 1


class RealtimeLoop:
    """Fixed-period read -> update -> write of ``drive`` with ``runtime`` (module docstring).

    Parameters
    ----------
    drive : Drive
    runtime : ControllerRuntime
        Stepped under ``lock``; whoever changes its gains or references takes the same lock.
    samples : LoopSamples
    lock : threading.Lock or RuntimeLock
        A :class:`RuntimeLock` for ``compiled``.
    wake_ahead_s : float
        Spin (instead of sleeping) for this long before each due time [s], >= 0.
    compiled : bool
        Run the periods compiled, off the interpreter (:mod:`hls_controller.compiled_loop`),
        whenever the drive offers C functions (``compiled_io``) and the runtime allows
        (gains in force, a reference); the other periods run in Python.
    soft_limits : SoftLimits, optional
        The controller's software position limits (``soft_limits.*``); None: no cut.
        :meth:`set_soft_limits` changes them.
    clock_ns, sleep_s
        Monotonic clock [ns] and sleep [s] of the Python periods (injectable for tests;
        the compiled ones read CLOCK_MONOTONIC, which :func:`time.monotonic_ns` reads).
    """

    #: The most periods of one compiled block [periods]: the loop's thread comes back to
    #: Python this often at least. Each return costs 1-2 periods at 10 kHz (the dispatch of
    #: the next block): blocks of 500 periods missed about 0.5 % of the periods, so a
    #: block ends on a request or :meth:`request_stop` instead, and this bounds only how
    #: long a ``stop`` event alone takes to be seen.
    BLOCK_PERIODS = 10_000

    def __init__(
        self,
        drive: Drive,
        runtime: ControllerRuntime,
        samples: LoopSamples,
        lock,
        *,
        wake_ahead_s: float = 0.0,
        compiled: bool = False,
        soft_limits: Optional[SoftLimits] = None,
        clock_ns: Callable[[], int] = time.monotonic_ns,
        sleep_s: Callable[[float], None] = time.sleep,
    ) -> None:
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
        self.next_period = 0  # the period a further run() starts with
        self._clock_ns = clock_ns
        self._sleep_s = sleep_s
        io = getattr(drive, "compiled_io", None)
        #: The drive's C functions, when the periods run compiled (None: all in Python).
        self.compiled_io = io() if compiled and io is not None else None
        if self.compiled_io is not None and not isinstance(lock, RuntimeLock):
            raise TypeError("a compiled loop needs a RuntimeLock (the node asks it for the runtime)")
        #: Periods run compiled and in Python (the rest of timing.periods).
        self.compiled_periods = 0
        self._ctl = np.zeros(cl.CTL_SIZE)
        self._counters = np.zeros(cl.RUNTIME_COUNTER_SIZE, dtype=np.int64)
        self._io = np.zeros(READ_OUT_SIZE)
        #: The soft limits and their last measurement (compiled_loop.S_*), read every period.
        self.soft = cl.soft_vector(soft_limits)
        #: stop_flag[0] != 0 ends a compiled block at once (:meth:`request_stop`).
        self.stop_flag = np.zeros(1, dtype=np.int64)
        self._columns = tuple(samples.columns[name] for name in SAMPLE_FIELDS)
        self._load_python_kernels()
        if self.compiled_io is not None:
            self._load_compiled_block()

    def _load_compiled_block(self) -> None:
        """One period of :func:`~hls_controller.compiled_loop.run_block` on scratch arrays:
        numba loads it from its cache (or compiles it, once per machine) here, not in the
        loop's first block."""
        io = self.compiled_io
        assert io is not None, "only a drive with compiled read/write has a block to load"
        scratch = LoopSamples(1)
        one, square = np.zeros(1), np.zeros((1, 1))
        period_ns = self.period_ns
        cl.run_block(
            io.read,
            io.write,
            io.state.copy(),
            np.zeros(READ_OUT_SIZE),
            0,
            1,
            time.monotonic_ns() - 10 * period_ns,
            period_ns,
            0,
            1e-9 * period_ns,
            np.zeros(1, np.int64),
            np.zeros(1, np.int64),
            np.zeros(cl.CTL_SIZE),
            np.zeros(cl.RUNTIME_COUNTER_SIZE, np.int64),
            one.copy(),
            one.copy(),
            square,
            square,
            square,
            square,
            one,
            np.zeros(FF_SIZE),
            1.0,
            0,
            np.zeros(HYBRID_HEADER_SIZE),
            one.copy(),
            one,
            one,
            np.zeros(0),
            np.zeros(len(cs.FIELDS)),
            cl.soft_vector(),
            np.zeros(cl.TIMING_SIZE, np.int64),
            tuple(scratch.columns[name] for name in SAMPLE_FIELDS),
            scratch.written_count,
            scratch.capacity,
        )

    def _load_python_kernels(self) -> None:
        """The kernel a Python period calls besides the runtime's (which
        :mod:`~hls_controller.runtime` loads), once on scratch arrays: numba loads it from its
        cache here, or compiles it, not in a period, where its first call would hold the
        interpreter for milliseconds (seconds on a cold cache) and starve the drive's own
        threads (a CANopen master's heartbeat and receive thread)."""
        cl.soft_limit_cut(self.soft.copy(), 0.0, 0.0, 0.0, 1.0, 1e-3)

    def set_soft_limits(self, limits: Optional[SoftLimits]) -> None:
        """New soft limits from the next period on (the caller holds :attr:`lock`); the last
        measurement is kept."""
        soft = cl.soft_vector(limits)
        soft[cl.S_LAST_POSITION_M :] = self.soft[cl.S_LAST_POSITION_M :]
        self.soft[:] = soft

    def request_stop(self) -> None:
        """End a compiled block after its current period (set ``stop`` too: :meth:`run`
        returns once it sees it). :meth:`allow_run` undoes it for a later run."""
        self.stop_flag[0] = 1

    def allow_run(self) -> None:
        """Clear :meth:`request_stop` (before the thread of a new :meth:`run` starts)."""
        self.stop_flag[0] = 0

    def run(
        self,
        stop: threading.Event,
        *,
        max_periods: int = 0,
        first_period: int = 0,
        start_ns: Optional[int] = None,
    ) -> None:
        """Run periods from ``first_period`` until ``stop`` is set (or ``max_periods`` were run).

        Blocks the calling thread (the node runs it in a thread of its own). Period k is due
        at ``start_ns + k Ts`` (monotonic clock [ns]); by default ``first_period`` is due one
        period after the call. The drive is enabled first (:meth:`Drive.enable`); it stays
        enabled when the run ends (:class:`~hls_controller.drive_loop.DriveLoop` disables it).

        Raises
        ------
        DriveError
            The drive refused to enable, or faulted in a period (it holds 0 A).
        """
        self.drive.enable()
        start = (
            self._clock_ns() + self.period_ns - first_period * self.period_ns
            if start_ns is None
            else start_ns
        )
        self.start_ns = start
        k = first_period
        run = 0
        while not stop.is_set() and self.stop_flag[0] == 0 and (max_periods == 0 or run < max_periods):
            ran = 0
            if self.compiled_io is not None:
                k, ran = self._compiled_block(
                    k,
                    start,
                    self.BLOCK_PERIODS if max_periods == 0 else min(self.BLOCK_PERIODS, max_periods - run),
                )
            if ran == 0:
                k = self._python_period(k, start)
                ran = 1
            run += ran
        self.next_period = k

    def _compiled_block(self, k: int, start: int, most: int) -> Tuple[int, int]:
        """Periods from ``k`` compiled, unless the runtime needs a Python period or someone
        asks for it; ``(next period, periods run)`` (0 run: none was)."""
        lock = self.lock
        if lock.requests[0] > 0:
            return k, 0  # let the one who asks go first
        io = self.compiled_io
        assert io is not None, "compiled blocks run only with the drive's compiled read/write"
        with lock.loop:
            ctl = self._ctl
            arguments = self.runtime.export_block(ctl)
            if arguments is None:
                return k, 0
            (
                x,
                x_next,
                a,
                b,
                c,
                d,
                l_aw,
                ff,
                limit,
                anti_windup,
                hybrid,
                error,
                times,
                positions,
                velocities,
                row,
            ) = arguments
            counters = self._counters
            counters[:] = 0
            samples = self.samples
            before = self.timing.periods
            k = cl.run_block(
                io.read,
                io.write,
                io.state,
                self._io,
                k,
                min(most, io.prepare()),
                start,
                self.period_ns,
                self.wake_ahead_ns,
                self.drive.control_period_s,
                lock.requests,
                self.stop_flag,
                ctl,
                counters,
                x,
                x_next,
                a,
                b,
                c,
                d,
                l_aw,
                ff,
                limit,
                anti_windup,
                hybrid,
                error,
                times,
                positions,
                velocities,
                row,
                self.soft,
                self.timing.counts,
                self._columns,
                samples.written_count,
                samples.capacity,
            )
            self.runtime.import_block(ctl, counters)
        ran = self.timing.periods - before
        self.compiled_periods += ran
        return k, ran

    def _python_period(self, k: int, start: int) -> int:
        """Period ``k`` (or the newest one due) in Python; the next period."""
        clock = self._clock_ns
        period_ns = self.period_ns
        drive, runtime, samples, timing = self.drive, self.runtime, self.samples, self.timing
        lock = self.lock.loop if isinstance(self.lock, RuntimeLock) else self.lock
        due = start + k * period_ns
        now = clock()
        if now >= due + period_ns:
            # Woke after the next period was due too: skip to the newest one due.
            newest = (now - start) // period_ns
            timing.skipped_periods += newest - k
            k = newest
            due = start + k * period_ns
        else:
            remaining = due - now - self.wake_ahead_ns
            if remaining > 0:
                self._sleep_s(remaining * 1e-9)
            while clock() < due:
                pass
        t_read = clock()
        position, velocity = drive.read(k)
        # At t_k, the instant of the measurement (as the lockstep graph's true_state and
        # the offline loop record it); after the write it would be t_k+1's.
        true_position, true_velocity = drive.true_state()
        with lock:
            command = runtime.step(k * drive.control_period_s, position, velocity)
            unlimited = command
            command = cl.soft_limit_cut(
                self.soft,
                command,
                position,
                velocity,
                runtime.options.current_limit_a,
                drive.control_period_s,
            )
            if command < unlimited or command > unlimited:  # a cut (never a NaN)
                timing.soft_limit_cuts += 1
                runtime.row[cs.COMMAND_A] = command
        drive.write(command)
        t_written = clock()
        reaction = t_written - due
        if reaction > period_ns:
            timing.late_periods += 1
        if reaction > timing.max_reaction_latency_ns:
            timing.max_reaction_latency_ns = reaction
        row = runtime.row
        (
            c_period,
            c_pos,
            c_vel,
            c_ref,
            c_ref_vel,
            c_unsat,
            c_cmd,
            c_ff,
            c_true_pos,
            c_true_vel,
            c_read,
            c_reaction,
            c_revision,
        ) = self._columns
        slot = samples.written % samples.capacity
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
        return k + 1
