"""The controller node's in-process loop with a drive: its thread and its ``loop_samples``.

With ``drive.plugin`` set, the controller node (``controller_node.py``) does what
ros2_control's controller manager does: it owns the drive (:mod:`hls_controller.drive`) and
runs :class:`~hls_controller.realtime_loop.RealtimeLoop` in a thread of its own, under
``realtime_priority``, while the node's executor thread handles everything else (gains,
references, parameters, lifecycle, diagnostics). :class:`DriveLoop` is the part between the
two:

* :meth:`start` / :meth:`stop`: the loop's thread (SCHED_FIFO ``realtime_priority``; the
  periods compiled off the interpreter with ``drive.compiled`` and a drive that offers it,
  so that the executor thread's Python cannot delay them; Python's thread switch interval
  set to ``drive.gil_switch_interval_s`` while it runs, which matters to the Python periods
  only: a short one shortens their waits for the executor thread, but lets that thread
  switch the loop's thread out in mid-period; Python's 5 ms missed fewer periods);
* :meth:`publish`: called by an executor timer every ``drive.publish_period_s``; drains the
  ring of periods into one ``hls_interfaces/LoopSamples`` message, every period, so that a
  10 kHz loop is recorded whole at 100 messages/s.

No DDS call is made on the loop's thread.
"""

from __future__ import annotations

import array
import sys
import threading
import time
from typing import Callable, Dict, Optional, Tuple

import numpy as np
from builtin_interfaces.msg import Time
from hls_common.realtime import set_realtime_priority
from hls_common.soft_limits import SoftLimits
from hls_interfaces.msg import LoopSamples as LoopSamplesMsg

from .drive import Drive
from .realtime_loop import LoopSamples, LoopTiming, RealtimeLoop, RuntimeLock
from .runtime import ControllerRuntime

__all__ = ["DriveLoop"]

#: array.array typecodes of the message's sequence fields (what rosidl's setters take as is).
_TYPECODES = {
    np.dtype(np.float64): "d",
    np.dtype(np.uint64): "Q",
    np.dtype(np.uint32): "I",
    np.dtype(np.int64): "q",
}


class DriveLoop:
    """The loop's thread and the publication of its periods.

    Parameters
    ----------
    drive : Drive
    runtime : ControllerRuntime
    lock : RuntimeLock
        Taken by the loop around each update (or compiled block) and by the node around
        every change of the runtime (gains, references, options).
    publisher
        ``loop_samples`` publisher (rclpy).
    now_msg : callable
        ``() -> builtin_interfaces/Time`` of the node's clock (the stamp of period 0).
    buffer_s, wake_ahead_s, gil_switch_interval_s : float
        ``drive.*`` parameters [s].
    compiled : bool
        ``drive.compiled``: periods compiled off the interpreter when the drive offers it.
    soft_limits : SoftLimits, optional
        The controller's ``soft_limits.*``: each period's command is cut by their braking
        envelope before it is written (None: no cut).
    realtime_priority : int
        SCHED_FIFO priority of the loop's thread (0: normal scheduling).
    warn : callable
        Logs a warning (a refused priority).
    """

    def __init__(
        self,
        drive: Drive,
        runtime: ControllerRuntime,
        lock: RuntimeLock,
        publisher,
        now_msg: Callable[[], Time],
        *,
        buffer_s: float,
        wake_ahead_s: float,
        gil_switch_interval_s: float,
        realtime_priority: int,
        warn: Callable[[str], None],
        compiled: bool = True,
        soft_limits: Optional[SoftLimits] = None,
    ) -> None:
        self.drive = drive
        self.samples = LoopSamples(max(2, int(round(buffer_s / drive.control_period_s))))
        self.loop = RealtimeLoop(
            drive,
            runtime,
            self.samples,
            lock,
            wake_ahead_s=wake_ahead_s,
            compiled=compiled,
            soft_limits=soft_limits,
        )
        self._publisher = publisher
        self._now_msg = now_msg
        self._switch_interval_s = gil_switch_interval_s
        self._priority = realtime_priority
        self._warn = warn
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._saved_switch_interval: Optional[float] = None
        self._epoch_ns: Optional[int] = None  # when period 0 was due (monotonic clock)
        self.error: Optional[BaseException] = None
        self._message = LoopSamplesMsg(period_s=drive.control_period_s, joint_name=drive.joint_name)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def compiled(self) -> bool:
        """The periods run compiled, off the interpreter (``drive.compiled`` and a drive that
        offers it)."""
        return self.loop.compiled_io is not None

    @property
    def compiled_periods(self) -> int:
        """Periods run compiled so far (the others of :attr:`timing` ran in Python)."""
        return self.loop.compiled_periods

    @property
    def timing(self) -> LoopTiming:
        return self.loop.timing

    def start(self) -> None:
        """Start the loop's thread.

        The first start makes period 0 due one period from now and stamps it (node clock).
        A restart keeps that time base and goes on with the next period due: the periods
        while the loop was stopped are a gap in ``period``, not missed ones (none was due),
        and a simulated drive advances through them at 0 A, so that its time stays the
        wall clock's.
        """
        if self.running:
            return
        self._stop.clear()
        self.loop.allow_run()
        self._saved_switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(self._switch_interval_s)
        self._thread = threading.Thread(target=self._run, name="drive_loop", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        refused = set_realtime_priority(self._priority, calling_thread_only=True)
        if refused:
            self._warn(refused)
        try:
            # The time base is taken here, on the loop's thread, just before its first period.
            period_ns = self.loop.period_ns
            epoch_ns = self._epoch_ns
            if epoch_ns is None:
                stamp = self._now_msg()
                epoch_ns = self._epoch_ns = time.monotonic_ns() + period_ns
                due_ns = stamp.sec * 1_000_000_000 + stamp.nanosec + period_ns
                stamp.sec, stamp.nanosec = divmod(due_ns, 1_000_000_000)
                self._message.header.stamp = stamp
                first = 0
            else:
                now_ns = time.monotonic_ns()
                next_due = -(-(now_ns + period_ns - epoch_ns) // period_ns)  # ceiling
                first = max(self.loop.next_period, next_due)
            self.loop.run(self._stop, first_period=first, start_ns=epoch_ns)
        except BaseException as exc:  # noqa: BLE001 - reported by the node, and the drive held
            self.error = exc
            self.drive.hold()

    def stop(self) -> None:
        """Stop the loop's thread, then disable the drive (0 A)."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            self.loop.request_stop()  # a compiled block ends after its current period
            thread.join()
            self._thread = None
        if self._saved_switch_interval is not None:
            sys.setswitchinterval(self._saved_switch_interval)
            self._saved_switch_interval = None
        self.drive.disable()

    def close(self) -> None:
        """Release the drive (its bus and threads), if it has a ``close()``; after :meth:`stop`."""
        close = getattr(self.drive, "close", None)
        if close is not None:
            close()

    def publish(self) -> int:
        """Publish the periods since the last call as one LoopSamples; returns how many."""
        views: Dict[str, Tuple[np.ndarray, ...]] = self.samples.take_views()
        n = sum(len(part) for part in views["period"])
        if n == 0:
            return 0
        msg = self._message
        msg.missed_periods = self.loop.timing.missed_periods
        # One copy per column, straight from the ring into the array rosidl takes as is: the
        # executor thread holds the interpreter meanwhile, and the loop's thread waits for it.
        for name, parts in views.items():
            values = array.array(_TYPECODES[parts[0].dtype])
            for part in parts:
                values.frombytes(part.data.cast("B"))
            setattr(msg, name, values)
        self._publisher.publish(msg)
        return n
