"""A per-topic rate limit that sends the newest sample (ROS-free, no clock of its own).

At 10 kHz lockstep a browser cannot draw every sample, and the live view should not spend
a Python callback on each one either. A rate-limited topic is therefore read by polling: its
subscription keeps only the newest sample (DDS ``KEEP_LAST`` 1, filled without any Python),
and :class:`Decimator` says when the next one may be taken and sent: at most one per
``1 / max_rate_hz`` seconds, counted from the previous send. A topic with nothing new is
not due again until a new sample arrives, so the last sample of a burst (the final position
when a run ends) goes out within one poll.
"""

from __future__ import annotations

import math

__all__ = ["Decimator"]


class Decimator:
    """Rate limit for one topic.

    Parameters
    ----------
    max_rate_hz : float
        Highest rate of messages sent [Hz]; ``0`` sends every message.

    Raises
    ------
    ValueError
        ``max_rate_hz`` negative or not finite.
    """

    __slots__ = ("max_rate_hz", "period_s", "_next_s", "sent")

    def __init__(self, max_rate_hz: float) -> None:
        if not (math.isfinite(max_rate_hz) and max_rate_hz >= 0.0):
            raise ValueError(f"max_rate_hz must be finite and >= 0, got {max_rate_hz!r}")
        self.max_rate_hz = float(max_rate_hz)
        self.period_s = 1.0 / self.max_rate_hz if self.max_rate_hz > 0.0 else 0.0
        self._next_s = -math.inf  # when the next message may go out [s]
        #: Messages sent.
        self.sent = 0

    @property
    def limited(self) -> bool:
        """True when the topic is rate limited (``max_rate_hz > 0``)."""
        return self.period_s > 0.0

    def due(self, now_s: float) -> bool:
        """True when a message may be sent at ``now_s`` [s, any monotonic clock]."""
        return now_s >= self._next_s

    def mark_sent(self, now_s: float) -> None:
        """A message was sent at ``now_s``: the next one is due one period later.

        Counted from the send, not from the due time, so that two messages are never closer
        than one period (a late poll causes no catch-up burst above ``max_rate_hz``).
        """
        self._next_s = now_s + self.period_s
        self.sent += 1
