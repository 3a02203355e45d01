"""The safety envelope of a commissioning run: a travel window, a current and a speed.

Every period of every stage is checked against it before anything else is done with the
measurement, and every command before it is written. A breach is final for the run: 0 A at
once, the drive disabled, and :class:`EnvelopeBreach` raised with what was breached, by how
much and at which period (the stage runner saves what was measured up to then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

from hls_common.axis import Axis
from hls_common.errors import HlsError

__all__ = ["EnvelopeBreach", "SafetyEnvelope"]


class EnvelopeBreach(HlsError):
    """The run left its safety envelope; the drive is at 0 A and disabled.

    Attributes
    ----------
    quantity : str
        The envelope field breached (``envelope.travel_max_m``, ...).
    value, limit : float
        What was measured or commanded, and the bound.
    period : int
        The period it happened in (-1 for a plan refused before it ran).
    """

    def __init__(self, quantity: str, value: float, limit: float, period: int, text: str) -> None:
        super().__init__(text)
        self.quantity, self.value, self.limit, self.period = quantity, value, limit, period


@dataclass(frozen=True)
class SafetyEnvelope:
    """Bounds of a run: position window [m], |current| [A], |speed| [m/s].

    The window is the axis's ``envelope.travel_*``; the current is ``envelope.current_a``;
    the speed ``envelope.velocity_m_s``.
    """

    travel_min_m: float
    travel_max_m: float
    current_a: float
    velocity_m_s: float

    @classmethod
    def from_axis(cls, axis: Axis) -> "SafetyEnvelope":
        return cls(
            axis["envelope.travel_min_m"],
            axis["envelope.travel_max_m"],
            axis["envelope.current_a"],
            axis["envelope.velocity_m_s"],
        )

    @property
    def centre_m(self) -> float:
        return 0.5 * (self.travel_min_m + self.travel_max_m)

    @property
    def width_m(self) -> float:
        return self.travel_max_m - self.travel_min_m

    def measurement_breach(
        self, period: int, position_m: float, velocity_m_s: float
    ) -> Optional[EnvelopeBreach]:
        """The breach a measurement is, or None."""
        if not (math.isfinite(position_m) and math.isfinite(velocity_m_s)):
            return EnvelopeBreach(
                "envelope.travel_min_m",
                position_m,
                self.travel_min_m,
                period,
                f"period {period}: the drive measured position {position_m!r} m, "
                f"velocity {velocity_m_s!r} m/s (not finite)",
            )
        if position_m < self.travel_min_m:
            return self._breach(
                "envelope.travel_min_m", position_m, self.travel_min_m, period, "position", "m", "below"
            )
        if position_m > self.travel_max_m:
            return self._breach(
                "envelope.travel_max_m", position_m, self.travel_max_m, period, "position", "m", "above"
            )
        if abs(velocity_m_s) > self.velocity_m_s:
            return self._breach(
                "envelope.velocity_m_s", velocity_m_s, self.velocity_m_s, period, "speed", "m/s", "above"
            )
        return None

    def command_breach(self, period: int, current_a: float) -> Optional[EnvelopeBreach]:
        """The breach a command is, or None."""
        if not math.isfinite(current_a) or abs(current_a) > self.current_a:
            return self._breach(
                "envelope.current_a", current_a, self.current_a, period, "current command", "A", "above"
            )
        return None

    @staticmethod
    def _breach(
        quantity: str, value: float, limit: float, period: int, what: str, unit: str, relation: str
    ) -> EnvelopeBreach:
        return EnvelopeBreach(
            quantity,
            value,
            limit,
            period,
            f"period {period}: {what} {value:.6g} {unit} is {relation} the "
            f"envelope's {quantity} = {limit:.6g} {unit}; 0 A, drive disabled",
        )

    def check_plan(self, stage: str, references_m: Sequence[float], margin_m: float) -> None:
        """Refuse a stage whose reference would leave the window shrunk by ``margin_m``
        (the loop's lag and overshoot) before it runs.

        Raises
        ------
        EnvelopeBreach
            With ``period`` -1: the stage did not start.
        """
        low, high = min(references_m), max(references_m)
        if low < self.travel_min_m + margin_m or high > self.travel_max_m - margin_m:
            raise EnvelopeBreach(
                "envelope.travel_min_m" if low < self.travel_min_m + margin_m else "envelope.travel_max_m",
                low if low < self.travel_min_m + margin_m else high,
                self.travel_min_m if low < self.travel_min_m + margin_m else self.travel_max_m,
                -1,
                f"{stage}: the planned reference spans [{low:.6g}, {high:.6g}] m, which leaves "
                f"the envelope's window [{self.travel_min_m:.6g}, {self.travel_max_m:.6g}] m "
                f"less a margin of {margin_m:.3g} m; not started (widen envelope.travel_* or "
                "shorten the stage)",
            )
