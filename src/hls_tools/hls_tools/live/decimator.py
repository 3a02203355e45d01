"""A per-topic rate limit that keeps the newest sample (ROS-free, no clock of its own).

At 10 kHz lockstep a browser cannot draw every sample. :class:`Decimator` lets at most one
message through per ``1 / max_rate_hz`` seconds. A message arriving before its slot is not
dropped at once but held as *the pending sample*; a newer one replaces it, and
:meth:`Decimator.take_due` hands it over as soon as the slot opens. So what a client sees is
always the newest sample at the time of sending, and the last sample of a burst (the final
position when a run ends) is never held back longer than one period.
"""
from __future__ import annotations

import math
from typing import Any, Optional

__all__ = ["Decimator"]


class Decimator:
    """Rate limit for one topic.

    Parameters
    ----------
    max_rate_hz : float
        Highest rate of messages let through [Hz]; ``0`` lets every message through.

    Raises
    ------
    ValueError
        ``max_rate_hz`` negative or not finite.
    """

    __slots__ = ("max_rate_hz", "period_s", "_next_s", "_pending", "offered", "passed")

    def __init__(self, max_rate_hz: float) -> None:
        if not (math.isfinite(max_rate_hz) and max_rate_hz >= 0.0):
            raise ValueError(f"max_rate_hz must be finite and >= 0, got {max_rate_hz!r}")
        self.max_rate_hz = float(max_rate_hz)
        self.period_s = 1.0 / self.max_rate_hz if self.max_rate_hz > 0.0 else 0.0
        self._next_s = -math.inf  # when the next message may go out [s]
        self._pending: Optional[Any] = None
        #: Messages offered and messages let through (now or later), for diagnostics.
        self.offered = 0
        self.passed = 0

    @property
    def limited(self) -> bool:
        """True when the topic is rate limited (``max_rate_hz > 0``)."""
        return self.period_s > 0.0

    @property
    def pending(self) -> bool:
        """True while a sample waits for its slot."""
        return self._pending is not None

    def offer(self, sample: Any, now_s: float) -> Optional[Any]:
        """A new sample at time ``now_s`` [s, any monotonic clock].

        Returns
        -------
        object or None
            ``sample`` when it may be sent now; ``None`` when it is held (replacing an older
            pending sample) until :meth:`take_due`.
        """
        self.offered += 1
        if now_s >= self._next_s:
            self._pending = None
            self._open_slot(now_s)
            self.passed += 1
            return sample
        self._pending = sample
        return None

    def take_due(self, now_s: float) -> Optional[Any]:
        """The pending sample if its slot has opened by ``now_s``, else ``None``."""
        if self._pending is None or now_s < self._next_s:
            return None
        sample, self._pending = self._pending, None
        self._open_slot(now_s)
        self.passed += 1
        return sample

    def _open_slot(self, now_s: float) -> None:
        # Counted from the send, not from the due time: two messages are never closer than
        # one period, so a late flush cannot cause a catch-up burst above max_rate_hz.
        self._next_s = now_s + self.period_s
