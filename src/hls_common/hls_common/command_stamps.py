"""Which measurement a command answers: the one stamp rule of the drives, lockstep and real time.

A command (``hls_interfaces/CurrentCommand``) carries the stamp of the measurement it
answers. A drive applies it only if that stamp is one of its own last ``size``
measurements, taken no longer than ``max_age_s`` ago on the drive's clock, and newer than
the last command it applied. Everything else is refused and counted:

=============  ==================================================================
``STALE``      one of the drive's stamps, but answered already (a duplicate, an answer
               that arrived after a newer one), older than the window, or too old
``FUTURE``     newer than the drive's newest measurement: it answers nothing yet
``FOREIGN``    within the window but none of the drive's stamps (another time base, a
               publisher that does not answer measurements)
=============  ==================================================================

The clock is the drive's: sim time in lockstep, where the newest measurement waits for its
answer (so only that one can be answered, and the lockstep guarantee of one command per
measurement follows from the same rule), the wall clock in real time, where ``max_age_s``
is the ``command_timeout_s`` after which a drive applies 0 A anyway.
"""

from __future__ import annotations

from collections import deque
from typing import Deque, Optional, Tuple

__all__ = ["APPLY", "STALE", "FUTURE", "FOREIGN", "VERDICTS", "AnswerWindow"]

APPLY, STALE, FUTURE, FOREIGN = 0, 1, 2, 3
#: Verdict -> the word diagnostics and logs use.
VERDICTS = {APPLY: "applied", STALE: "stale", FUTURE: "future", FOREIGN: "foreign"}


class AnswerWindow:
    """The drive's last measurements, by stamp, and the newest one answered.

    Parameters
    ----------
    size : int
        How many of the last measurements a command may answer, >= 1.
    max_age_s : float
        Oldest measurement a command may answer, on the drive's clock [s]; 0: no age limit.
    """

    def __init__(self, size: int, max_age_s: float = 0.0) -> None:
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"size must be an integer >= 1, got {size!r}")
        if not max_age_s >= 0.0:
            raise ValueError(f"max_age_s must be >= 0, got {max_age_s!r}")
        self.size = size
        self.max_age_s = float(max_age_s)
        self._taken: Deque[Tuple[int, float]] = deque(maxlen=size)
        self._answered: Optional[int] = None

    def measured(self, stamp_ns: int, time_s: float) -> None:
        """A measurement stamped ``stamp_ns`` [ns] went out at ``time_s`` [s, drive clock]."""
        self._taken.append((stamp_ns, time_s))

    def resized(self, size: int, max_age_s: float) -> "AnswerWindow":
        """A window of another size or age limit that keeps the newest measurements and the
        newest answer (a parameter change while the loop runs)."""
        window = AnswerWindow(size, max_age_s)
        for stamp, time_s in self._taken:
            window.measured(stamp, time_s)
        window._answered = self._answered
        return window

    def clear(self) -> None:
        """Forget every measurement and answer (a reset: stamps start again from zero)."""
        self._taken.clear()
        self._answered = None

    @property
    def newest_stamp_ns(self) -> Optional[int]:
        return self._taken[-1][0] if self._taken else None

    def classify(self, stamp_ns: int, now_s: float) -> int:
        """The verdict on a command stamped ``stamp_ns`` [ns] that arrived at ``now_s``."""
        taken = self._taken
        if not taken:
            return FOREIGN  # no measurement out: nothing to answer
        if stamp_ns > taken[-1][0]:
            return FUTURE
        if self._answered is not None and stamp_ns <= self._answered:
            return STALE
        for stamp, time_s in reversed(taken):  # the newest first: the usual answer
            if stamp == stamp_ns:
                if self.max_age_s > 0.0 and now_s - time_s > self.max_age_s:
                    return STALE
                return APPLY
            if stamp < stamp_ns:
                break
        return STALE if stamp_ns < taken[0][0] else FOREIGN

    def answer(self, stamp_ns: int) -> None:
        """A command for ``stamp_ns`` was applied: that one and older ones are answered."""
        self._answered = stamp_ns
