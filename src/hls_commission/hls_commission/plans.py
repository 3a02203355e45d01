"""What a stage asks of the loop, period by period: a position reference and an injected
current, with labelled parts that its analysis later cuts the record by.

A :class:`Plan` is built segment by segment (:class:`PlanBuilder`): dwells, constant-speed
ramps, and currents added at the command (the multisine). The reference is piecewise
linear, so under the holding loop each ramp is a constant-velocity pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List

import numpy as np

__all__ = ["Plan", "PlanBuilder", "Part"]


@dataclass(frozen=True)
class Part:
    """A labelled span ``[start, stop)`` of a plan's periods, with what it is."""

    label: str
    start: int
    stop: int
    info: Dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """Per-period reference [m] and injected current [A] of one stage, and its parts.

    Attributes
    ----------
    name : str
    reference_m, injection_a : ndarray, shape (n,)
    parts : list of Part
    """

    name: str
    reference_m: np.ndarray
    injection_a: np.ndarray
    parts: List[Part]

    @property
    def periods(self) -> int:
        return int(self.reference_m.size)

    def parts_labelled(self, label: str) -> List[Part]:
        return [part for part in self.parts if part.label == label]


class PlanBuilder:
    """Builds a :class:`Plan` from the position the table is at.

    Parameters
    ----------
    name : str
    start_m : float
        Where the stage starts [m].
    period_s : float
        The loop's period [s].
    """

    def __init__(self, name: str, start_m: float, period_s: float) -> None:
        self.name = name
        self.period_s = float(period_s)
        self._position = float(start_m)
        self._reference: List[np.ndarray] = []
        self._injection: List[tuple] = []
        self._parts: List[Part] = []
        self._length = 0

    @property
    def position_m(self) -> float:
        """The reference at the end of what was built so far [m]."""
        return self._position

    @property
    def length(self) -> int:
        """Periods built so far."""
        return self._length

    def _append(self, values: np.ndarray, label: str, info: Dict[str, Any]) -> Part:
        part = Part(label, self._length, self._length + values.size, dict(info))
        self._reference.append(values)
        self._length += values.size
        if label:
            self._parts.append(part)
        return part

    def dwell(self, seconds: float, label: str = "", **info: Any) -> Part:
        """Hold the reference for ``seconds``."""
        n = max(1, int(round(seconds / self.period_s)))
        return self._append(np.full(n, self._position), label, info)

    def ramp(self, velocity_m_s: float, seconds: float, label: str = "", **info: Any) -> Part:
        """Move the reference at ``velocity_m_s`` (signed) for ``seconds``."""
        n = max(1, int(round(seconds / self.period_s)))
        values = self._position + velocity_m_s * self.period_s * np.arange(1, n + 1)
        self._position = float(values[-1])
        return self._append(values, label, {"velocity_m_s": velocity_m_s, **info})

    def move_to(self, target_m: float, speed_m_s: float, label: str = "", **info: Any) -> Part:
        """Ramp to ``target_m`` at ``speed_m_s`` (> 0), then stay there."""
        distance = target_m - self._position
        if distance == 0.0:
            return self.dwell(self.period_s, label, **info)
        seconds = abs(distance) / speed_m_s
        n = max(1, int(math.ceil(seconds / self.period_s)))
        values = self._position + distance * np.arange(1, n + 1) / n
        self._position = float(target_m)
        return self._append(values, label, {"velocity_m_s": math.copysign(speed_m_s, distance), **info})

    def inject(self, start: int, current_a: np.ndarray) -> None:
        """Add ``current_a`` [A] at the command from period ``start`` of this plan on."""
        self._injection.append((int(start), np.asarray(current_a, dtype=float)))

    def build(self) -> Plan:
        reference = np.concatenate(self._reference) if self._reference else np.zeros(0)
        injection = np.zeros(reference.size)
        for start, values in self._injection:
            stop = min(reference.size, start + values.size)
            injection[start:stop] += values[: stop - start]
        return Plan(self.name, reference, injection, list(self._parts))
