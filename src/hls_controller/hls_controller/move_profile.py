"""The reference profile of a move: from the set point's current position and velocity to
rest at a target, within a speed and an acceleration limit (no ROS).

A :class:`MoveProfile` is a sequence of phases of constant acceleration ``±a`` or 0, from
``(p0, v0)`` at its start. For ``d = target - p0``, ``σ = sign(d)`` and ``w0 = σ·v0`` (the
speed towards the target):

* when the set point moves away from the target (``w0 < 0``), or moves towards it so fast
  that braking at ``a`` stops beyond it (``w0² / 2a > |d|``), it first brakes to rest
  (``|v0| / a``, ``v0·|v0| / 2a`` further on), and moves from there as from rest;
* otherwise it changes speed at ``a`` to the peak ``v_p = min(v_max, sqrt(a·|d| + w0²/2))``
  (down to ``v_max`` if it moves faster), cruises at ``v_p`` and brakes at ``a`` to rest at
  the target: the time-optimal profile with these limits (a triangle when ``v_p < v_max``).

:meth:`MoveProfile.evaluate` gives ``(r, ṙ)`` at a time; :meth:`MoveProfile.points` the
points of a stamped trajectory (``/ballscrew/reference_trajectory``): every phase boundary,
and samples every ``h`` on the phases that accelerate, so that linear interpolation (what
the controller does between points) is exact where the profile is linear and within
``a·h²/8`` elsewhere (:meth:`MoveProfile.interpolation_error_bound_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

from .errors import ReferenceProfileError

__all__ = ["MoveProfile", "plan_move", "stop_profile"]

#: A set point slower than this is at rest (1 pm/s: its squares would underflow the plan).
_REST_M_S = 1e-12


@dataclass(frozen=True)
class MoveProfile:
    """A move: ``phases`` of ``(duration [s], acceleration [m/s²])`` from ``(p0, v0)``.

    Attributes
    ----------
    p0, v0 : float
        Position [m] and velocity [m/s] at the start.
    phases : tuple of (float, float)
        Durations > 0 and accelerations, in order; at the end the velocity is 0.
    target_m : float
        Where it ends [m] (the last phase's end, to float rounding, is set to it exactly).
    """

    p0: float
    v0: float
    phases: Tuple[Tuple[float, float], ...]
    target_m: float

    @property
    def duration_s(self) -> float:
        """Time from the start to rest at the target [s]."""
        return sum(duration for duration, _ in self.phases)

    def _states(self) -> List[Tuple[float, float, float]]:
        """``(start time, position, velocity)`` at the start of each phase."""
        t, p, v = 0.0, self.p0, self.v0
        out = []
        for duration, acc in self.phases:
            out.append((t, p, v))
            t, p, v = t + duration, p + v * duration + 0.5 * acc * duration * duration, v + acc * duration
        return out

    def evaluate(self, tau_s: float) -> Tuple[float, float]:
        """``(r [m], ṙ [m/s])`` at ``tau_s`` [s] from the start (``p0`` before it, the target
        at rest after it)."""
        if tau_s <= 0.0 or not self.phases:
            return (self.p0, self.v0) if self.phases else (self.target_m, 0.0)
        for (t, p, v), (duration, acc) in zip(self._states(), self.phases):
            if tau_s < t + duration:
                dt = tau_s - t
                return p + v * dt + 0.5 * acc * dt * dt, v + acc * dt
        return self.target_m, 0.0

    def extent_m(self) -> Tuple[float, float]:
        """``(min, max)`` of the position over the move [m] (a brake past ``p0`` included)."""
        values = [self.p0, self.target_m]
        for (t, p, v), (duration, acc) in zip(self._states(), self.phases):
            values.append(p)  # each phase's start (a brake's end is the next one's start)
            if acc != 0.0 and 0.0 < -v / acc < duration:  # the velocity crosses zero here
                dt = -v / acc
                values.append(p + v * dt + 0.5 * acc * dt * dt)
        return min(values), max(values)

    def interpolation_error_bound_m(self, sample_period_s: float) -> float:
        """Bound of ``|r(t) - linear interpolation of the points|`` [m]: ``a·h²/8``."""
        peak = max((abs(acc) for _, acc in self.phases), default=0.0)
        return peak * sample_period_s * sample_period_s / 8.0

    def points(self, sample_period_s: float) -> Tuple[List[float], List[float], List[float]]:
        """``(times [s] from the start, positions [m], velocities [m/s])`` of a trajectory:
        every phase boundary, and every ``sample_period_s`` within accelerating phases."""
        if not sample_period_s > 0.0:
            raise ReferenceProfileError(f"sample period {sample_period_s!r} s must be > 0")
        times: List[float] = [0.0]
        for (t, _p, _v), (duration, acc) in zip(self._states(), self.phases):
            if acc != 0.0:
                k = 1
                while k * sample_period_s < duration:
                    times.append(t + k * sample_period_s)
                    k += 1
            times.append(t + duration)
        positions, velocities = [], []
        for time in times[:-1]:
            r, v = self.evaluate(time)
            positions.append(r)
            velocities.append(v)
        positions.append(self.target_m)
        velocities.append(0.0)
        return times, positions, velocities


def _check(name: str, value: float, positive: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0.0):
        raise ReferenceProfileError(f"{name} = {value!r} must be finite{' and > 0' if positive else ''}")
    return value


def _rest_to_rest(
    p0: float, target: float, v0_towards: float, v_max: float, a: float
) -> List[Tuple[float, float]]:
    """Phases from speed ``v0_towards >= 0`` (towards the target) to rest at the target,
    for a stop that does not pass it (``v0_towards² / 2a <= |target - p0|``)."""
    distance = abs(target - p0)
    sign = 1.0 if target >= p0 else -1.0
    w0 = v0_towards
    phases: List[Tuple[float, float]] = []
    if w0 > v_max:
        peak = v_max
        phases.append(((w0 - v_max) / a, -sign * a))
        d_change = (w0 * w0 - v_max * v_max) / (2.0 * a)
    else:
        peak = min(v_max, math.sqrt(a * distance + 0.5 * w0 * w0))
        if peak > w0:
            phases.append(((peak - w0) / a, sign * a))
        d_change = (peak * peak - w0 * w0) / (2.0 * a)
    d_brake = peak * peak / (2.0 * a)
    cruise = distance - d_change - d_brake
    if peak > 0.0 and cruise > 0.0:
        phases.append((cruise / peak, 0.0))
    if peak > 0.0:
        phases.append((peak / a, -sign * a))
    return [(duration, acc) for duration, acc in phases if duration > 0.0]


def plan_move(
    p0_m: float, v0_m_s: float, target_m: float, max_velocity_m_s: float, max_acceleration_m_s2: float
) -> MoveProfile:
    """The move from ``(p0, v0)`` to rest at ``target`` (see the module docstring).

    Raises
    ------
    ReferenceProfileError
        A value that is not finite, or a limit that is not > 0 (naming it).
    """
    p0 = _check("p0_m", p0_m)
    v0 = _check("v0_m_s", v0_m_s)
    if abs(v0) < _REST_M_S:
        v0 = 0.0
    target = _check("target_m", target_m)
    v_max = _check("max_velocity_m_s", max_velocity_m_s, positive=True)
    a = _check("max_acceleration_m_s2", max_acceleration_m_s2, positive=True)
    d = target - p0
    sign = 1.0 if d >= 0.0 else -1.0
    w0 = sign * v0
    phases: List[Tuple[float, float]] = []
    start = p0
    if w0 < 0.0 or w0 * w0 / (2.0 * a) > abs(d):
        brake = abs(v0) / a
        phases.append((brake, -math.copysign(a, v0)))
        start = p0 + v0 * abs(v0) / (2.0 * a)
        w0 = 0.0
    phases += _rest_to_rest(start, target, w0, v_max, a)
    return MoveProfile(p0, v0, tuple(phases), target)


def stop_profile(p0_m: float, v0_m_s: float, max_acceleration_m_s2: float) -> MoveProfile:
    """Brake from ``(p0, v0)`` to rest at ``a``: where it stops is ``p0 + v0·|v0| / 2a``."""
    p0 = _check("p0_m", p0_m)
    v0 = _check("v0_m_s", v0_m_s)
    a = _check("max_acceleration_m_s2", max_acceleration_m_s2, positive=True)
    end = p0 + v0 * abs(v0) / (2.0 * a)
    phases = ((abs(v0) / a, -math.copysign(a, v0)),) if v0 != 0.0 else ()
    return MoveProfile(p0, v0, phases, end)
