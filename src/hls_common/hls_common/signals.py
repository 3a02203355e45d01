"""SIGINT and SIGTERM recorded, not acted on inside the signal (no ROS; see :mod:`hls_common.executors`)."""

from __future__ import annotations

import signal
import threading
import time
from typing import Any, Callable, Dict, Optional

__all__ = ["SAME_REQUEST_WITHIN_S", "ShutdownSignals"]

#: Signals closer together than this are one request to stop [s]. A parent that dies with
#: several threads signals its child once per thread (``prctl(PR_SET_PDEATHSIG)``, see
#: :mod:`hls_common.lifeline`), milliseconds apart; a person's second Ctrl-C comes later.
SAME_REQUEST_WITHIN_S = 0.5


class ShutdownSignals:
    """Record SIGINT and SIGTERM instead of acting on them inside the signal.

    Use as a context manager around the spin loop (main thread only; elsewhere it records
    nothing and the previous handlers stay). :attr:`signum` is the first signal received,
    :attr:`count` how many requests to stop arrived (a second one may cut a drain short);
    signals within :data:`SAME_REQUEST_WITHIN_S` of the one before count as one request.

    Parameters
    ----------
    on_first : callable, optional
        Called (in the main thread, from the handler) when the first signal arrives, even
        while a callback of the spin loop is still running: a watchdog armed here ends a
        stop that never reaches the end of the loop.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, on_first: Optional[Callable[[], None]] = None) -> None:
        self.signum: Optional[int] = None
        self.count = 0
        self._on_first = on_first
        self._last_monotonic = -float("inf")
        self._previous: Dict[int, Any] = {}

    def __enter__(self) -> "ShutdownSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, _frame) -> None:
        now = time.monotonic()
        repeated = now - self._last_monotonic < SAME_REQUEST_WITHIN_S
        self._last_monotonic = now
        if repeated:
            return
        self.count += 1
        if self.signum is None:
            self.signum = signum
            if self._on_first is not None:
                self._on_first()

    @property
    def received(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else "none"

    def __exit__(self, *exc_info) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
