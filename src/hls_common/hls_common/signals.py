"""SIGINT and SIGTERM recorded, not acted on inside the signal (no ROS; see :mod:`hls_common.executors`)."""

from __future__ import annotations

import signal
import threading
from typing import Any, Dict, Optional

__all__ = ["ShutdownSignals"]


class ShutdownSignals:
    """Record SIGINT and SIGTERM instead of acting on them inside the signal.

    Use as a context manager around the spin loop (main thread only; elsewhere it records
    nothing and the previous handlers stay). :attr:`signum` is the first signal received,
    :attr:`count` how many arrived (a second one may cut a drain short).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self.count = 0
        self._previous: Dict[int, Any] = {}

    def __enter__(self) -> "ShutdownSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, _frame) -> None:
        if self.signum is None:
            self.signum = signum
        self.count += 1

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
