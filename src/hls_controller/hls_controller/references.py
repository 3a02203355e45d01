"""Reference profiles r(t) [m] and r_vel(t) [m/s]: step, ramp, sine, trapezoidal velocity.

Pure functions of time; the reference node only evaluates them at each clock tick.
Everything is relative to ``initial_position_m`` and starts at ``start_time_s``; before the
start the reference is ``initial_position_m`` with zero velocity.

* ``step``: ``r = r0 + amplitude_m`` from the start on; ``r_vel = 0`` always (the derivative
  of a step is never fed to the controller).
* ``ramp``: ``r = r0 + speed_m_s·τ`` (τ = t - start), for ``duration_s`` (0: no end), then held.
* ``sine``: ``r = r0 + amplitude_m·sin(frequency_rad_s·τ)``, for ``duration_s`` (0: no end),
  then held at the last value with zero velocity.
* ``trapezoid``: a move by ``amplitude_m`` (signed) with acceleration ``acceleration_m_s2``
  up to ``speed_m_s``, cruise, and the mirror deceleration (a triangle when the move is too
  short to reach the speed).

Scalar evaluation uses :mod:`math` only, and :meth:`ReferenceProfile.sample` evaluates
the same scalar functions, so a node and an offline run see bit-identical references for
identical times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Tuple

import numpy as np

from .errors import ReferenceProfileError
from .validation import as_choice, finite_float, positive_float

__all__ = ["PROFILES", "ReferenceProfile", "time_from_stamp"]

PROFILES = ("step", "ramp", "sine", "trapezoid")


def time_from_stamp(sec: int, nanosec: int) -> float:
    """builtin_interfaces/Time as seconds (float) — the one conversion used everywhere."""
    return sec + nanosec * 1e-9


@dataclass(frozen=True)
class ReferenceProfile:
    """A reference profile (see the module docstring).

    Parameters
    ----------
    profile : str
        ``step``, ``ramp``, ``sine`` or ``trapezoid``.
    initial_position_m : float
        r0 [m].
    start_time_s : float
        Start of the profile [s], >= 0.
    amplitude_m : float
        Step size, sine amplitude, or trapezoid move distance (signed) [m].
    speed_m_s : float
        Ramp speed (signed) or trapezoid cruise speed (> 0) [m/s].
    frequency_rad_s : float
        Sine frequency [rad/s], > 0 for ``sine``.
    acceleration_m_s2 : float
        Trapezoid acceleration [m/s²], > 0 for ``trapezoid``.
    duration_s : float
        Length of a ramp or sine before it is held [s]; 0 means no end.
    """

    profile: str = "step"
    initial_position_m: float = 0.05
    start_time_s: float = 0.0
    amplitude_m: float = 1.0e-3
    speed_m_s: float = 1.0e-4
    frequency_rad_s: float = 10.0
    acceleration_m_s2: float = 0.1
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        err = ReferenceProfileError
        as_choice("profile", self.profile, PROFILES, error=err)
        for name in ("initial_position_m", "amplitude_m", "speed_m_s"):
            object.__setattr__(self, name, finite_float(name, getattr(self, name), error=err))
        for name in ("start_time_s", "duration_s"):
            object.__setattr__(self, name, finite_float(name, getattr(self, name), minimum=0.0,
                                                        error=err))
        for name in ("frequency_rad_s", "acceleration_m_s2"):
            object.__setattr__(self, name, finite_float(name, getattr(self, name), error=err))
        if self.profile == "sine":
            positive_float("frequency_rad_s", self.frequency_rad_s, error=err)
        if self.profile == "trapezoid":
            positive_float("speed_m_s", self.speed_m_s, error=err)
            positive_float("acceleration_m_s2", self.acceleration_m_s2, error=err)

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "ReferenceProfile":
        """From flattened reference-node parameters; unknown keys are ignored."""
        names = ("profile", "initial_position_m", "start_time_s", "amplitude_m", "speed_m_s",
                 "frequency_rad_s", "acceleration_m_s2", "duration_s")
        kwargs = {}
        for name in names:
            if name in flat:
                value = flat[name]
                if isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                kwargs[name] = value
        return cls(**kwargs)

    # -- trapezoid timing ---------------------------------------------------------------
    def _trapezoid_times(self) -> Tuple[float, float, float]:
        """(acceleration time, cruise time, peak speed) of the trapezoid [s, s, m/s]."""
        distance = abs(self.amplitude_m)
        a, v = self.acceleration_m_s2, self.speed_m_s
        if distance * a < v * v:
            t_acc = math.sqrt(distance / a)
            return t_acc, 0.0, a * t_acc
        return v / a, (distance - v * v / a) / v, v

    def end_time_s(self) -> float:
        """Time after which the reference is constant [s] (inf for an endless ramp or sine)."""
        if self.profile == "step":
            return self.start_time_s
        if self.profile == "trapezoid":
            t_acc, t_cruise, _ = self._trapezoid_times()
            return self.start_time_s + 2.0 * t_acc + t_cruise
        return self.start_time_s + self.duration_s if self.duration_s > 0.0 else math.inf

    # -- evaluation ---------------------------------------------------------------------
    def position(self, t: float) -> float:
        """r(t) [m]."""
        return self.evaluate(t)[0]

    def velocity(self, t: float) -> float:
        """r_vel(t) [m/s] (0 for a step)."""
        return self.evaluate(t)[1]

    def evaluate(self, t: float) -> Tuple[float, float]:
        """(r(t) [m], r_vel(t) [m/s]) for a scalar time [s]."""
        r0 = self.initial_position_m
        tau = t - self.start_time_s
        if tau < 0.0:
            return r0, 0.0
        kind = self.profile
        if kind == "step":
            return r0 + self.amplitude_m, 0.0
        if kind == "ramp":
            if self.duration_s > 0.0 and tau > self.duration_s:
                return r0 + self.speed_m_s * self.duration_s, 0.0
            return r0 + self.speed_m_s * tau, self.speed_m_s
        if kind == "sine":
            w = self.frequency_rad_s
            if self.duration_s > 0.0 and tau > self.duration_s:
                return r0 + self.amplitude_m * math.sin(w * self.duration_s), 0.0
            return (r0 + self.amplitude_m * math.sin(w * tau),
                    self.amplitude_m * w * math.cos(w * tau))
        return self._trapezoid(tau)

    def _trapezoid(self, tau: float) -> Tuple[float, float]:
        r0 = self.initial_position_m
        sign = 1.0 if self.amplitude_m >= 0.0 else -1.0
        a = self.acceleration_m_s2
        t_acc, t_cruise, v_peak = self._trapezoid_times()
        if tau < t_acc:
            return r0 + sign * 0.5 * a * tau * tau, sign * a * tau
        d_acc = 0.5 * a * t_acc * t_acc
        if tau < t_acc + t_cruise:
            return r0 + sign * (d_acc + v_peak * (tau - t_acc)), sign * v_peak
        t_dec = tau - t_acc - t_cruise
        if t_dec < t_acc:
            return (r0 + sign * (d_acc + v_peak * t_cruise + v_peak * t_dec - 0.5 * a * t_dec * t_dec),
                    sign * (v_peak - a * t_dec))
        return r0 + self.amplitude_m, 0.0

    def sample(self, times_s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(r [m], r_vel [m/s]) at each time, shape (N,) each (same scalar code as the node)."""
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        position = np.empty(times.size)
        velocity = np.empty(times.size)
        for k, t in enumerate(times.tolist()):
            position[k], velocity[k] = self.evaluate(t)
        return position, velocity

    def extent_m(self) -> Tuple[float, float]:
        """(min, max) of r(t) over all time [m]."""
        r0 = self.initial_position_m
        kind = self.profile
        if kind in ("step", "trapezoid"):
            end = r0 + self.amplitude_m
        elif kind == "ramp":
            if self.duration_s == 0.0 and self.speed_m_s != 0.0:
                end = math.copysign(math.inf, self.speed_m_s)
            else:
                end = r0 + self.speed_m_s * self.duration_s
        else:
            a = abs(self.amplitude_m)
            if self.duration_s == 0.0 or self.frequency_rad_s * self.duration_s >= 2 * math.pi:
                return r0 - a, r0 + a
            tau = np.linspace(0.0, self.duration_s, 4097)
            values = r0 + self.amplitude_m * np.sin(self.frequency_rad_s * tau)
            return float(values.min()), float(values.max())
        return min(r0, end), max(r0, end)

    def check_travel(self, travel_min_m: float, travel_max_m: float) -> None:
        """Raise :class:`ReferenceProfileError` if a bounded r(t) leaves the travel [m].

        An endless ramp (``duration_s`` 0) is not refused here; see :meth:`travel_exit_time_s`.
        """
        if not self.initial_position_m >= travel_min_m or not self.initial_position_m <= travel_max_m:
            raise ReferenceProfileError(
                f"initial_position_m = {self.initial_position_m:g} m is outside the travel "
                f"[{travel_min_m:g}, {travel_max_m:g}] m")
        lo, hi = self.extent_m()
        if math.isinf(lo) or math.isinf(hi):
            return
        if lo < travel_min_m or hi > travel_max_m:
            raise ReferenceProfileError(
                f"profile {self.profile!r} from initial_position_m = {self.initial_position_m:g} m "
                f"reaches [{lo:g}, {hi:g}] m, outside the travel [{travel_min_m:g}, "
                f"{travel_max_m:g}] m")

    def travel_exit_time_s(self, travel_min_m: float, travel_max_m: float) -> float:
        """Time at which an endless ramp leaves the travel [s]; inf for every other profile."""
        if self.profile != "ramp" or self.duration_s > 0.0 or self.speed_m_s == 0.0:
            return math.inf
        edge = travel_max_m if self.speed_m_s > 0.0 else travel_min_m
        return self.start_time_s + (edge - self.initial_position_m) / self.speed_m_s
