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

:func:`trajectory_points` turns a profile into the points of one stamped trajectory
(``/ballscrew/reference_trajectory``), in integer nanoseconds of absolute time. Every
branch of :meth:`ReferenceProfile.evaluate` becomes a segment from its first to its last
nanosecond, each end evaluated by :meth:`~ReferenceProfile.evaluate` itself: where the
profile is linear in time (step, ramp, trapezoid cruise, holds) linear interpolation at
integer-nanosecond stamps reproduces it to float rounding; curved parts (sine, trapezoid
acceleration and deceleration) are sampled every ``sample_period_s`` h, with the
interpolation error bounded by ``max|r''|·h²/8`` (:meth:`ReferenceProfile.interpolation_error_bound_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, List, Mapping, Tuple

import numpy as np

from hls_common.stamps import ns_to_s

from .errors import ReferenceProfileError
from .validation import as_choice, finite_float, positive_float

__all__ = ["PROFILES", "ReferenceProfile", "TrajectoryPoints", "trajectory_points"]

PROFILES = ("step", "ramp", "sine", "trapezoid")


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
            object.__setattr__(self, name, finite_float(name, getattr(self, name), minimum=0.0, error=err))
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
        names = (
            "profile",
            "initial_position_m",
            "start_time_s",
            "amplitude_m",
            "speed_m_s",
            "frequency_rad_s",
            "acceleration_m_s2",
            "duration_s",
        )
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
            return (r0 + self.amplitude_m * math.sin(w * tau), self.amplitude_m * w * math.cos(w * tau))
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
            return (
                r0 + sign * (d_acc + v_peak * t_cruise + v_peak * t_dec - 0.5 * a * t_dec * t_dec),
                sign * (v_peak - a * t_dec),
            )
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
                f"[{travel_min_m:g}, {travel_max_m:g}] m"
            )
        lo, hi = self.extent_m()
        if math.isinf(lo) or math.isinf(hi):
            return
        if lo < travel_min_m or hi > travel_max_m:
            raise ReferenceProfileError(
                f"profile {self.profile!r} from initial_position_m = {self.initial_position_m:g} m "
                f"reaches [{lo:g}, {hi:g}] m, outside the travel [{travel_min_m:g}, "
                f"{travel_max_m:g}] m"
            )

    def interpolation_error_bound_m(self, sample_period_s: float) -> float:
        """Bound of |r(t) - linear interpolation| on the sampled parts [m].

        ``max|r''|·h²/8``: ``|A|·ω²·h²/8`` for the sine, ``a·h²/8`` for the trapezoid's
        acceleration phases, 0 (float rounding only) for step and ramp.
        """
        h = positive_float("trajectory_sample_period_s", sample_period_s, error=ReferenceProfileError)
        if self.profile == "sine":
            return abs(self.amplitude_m) * self.frequency_rad_s**2 * h * h / 8.0
        if self.profile == "trapezoid":
            return self.acceleration_m_s2 * h * h / 8.0
        return 0.0

    def travel_exit_time_s(self, travel_min_m: float, travel_max_m: float) -> float:
        """Time at which an endless ramp leaves the travel [s]; inf for every other profile."""
        if self.profile != "ramp" or self.duration_s > 0.0 or self.speed_m_s == 0.0:
            return math.inf
        edge = travel_max_m if self.speed_m_s > 0.0 else travel_min_m
        return self.start_time_s + (edge - self.initial_position_m) / self.speed_m_s


@dataclass(frozen=True)
class TrajectoryPoints:
    """Points of one trajectory: absolute times [ns], positions [m], velocities [m/s].

    ``truncated`` is true when an endless sine was cut at the horizon (held after it).
    """

    times_ns: Tuple[int, ...]
    positions_m: Tuple[float, ...]
    velocities_m_s: Tuple[float, ...]
    truncated: bool = False


def _first_ns(nominal_s: float, inside: Callable[[float], bool]) -> int:
    """First integer nanosecond whose time satisfies the monotone predicate ``inside``."""
    ns = max(0, int(round(nominal_s * 1e9)))
    while ns > 0 and inside(ns_to_s(ns - 1)):
        ns -= 1
    while not inside(ns_to_s(ns)):
        ns += 1
    return ns


def trajectory_points(
    profile: ReferenceProfile,
    travel_min_m: float,
    travel_max_m: float,
    sample_period_s: float = 1.0e-3,
    horizon_s: float = 10.0,
) -> TrajectoryPoints:
    """The profile as trajectory points in absolute time (see the module docstring).

    Parameters
    ----------
    profile : ReferenceProfile
    travel_min_m, travel_max_m : float
        An endless ramp ends (and is held) at its last position within the travel [m].
    sample_period_s : float
        Spacing h of the samples on curved parts [s], > 0.
    horizon_s : float
        An endless sine is sampled for this long after its start, then held [s], > 0.

    Returns
    -------
    TrajectoryPoints
        Non-decreasing times; a step is two points at the same time (a jump).
    """
    err = ReferenceProfileError
    h_ns = int(round(positive_float("trajectory_sample_period_s", sample_period_s, error=err) * 1e9))
    if h_ns < 1:
        raise err(f"trajectory_sample_period_s = {sample_period_s:g} s is below 1 ns")
    horizon = positive_float("trajectory_horizon_s", horizon_s, error=err)
    start = profile.start_time_s
    times: List[int] = []
    positions: List[float] = []
    velocities: List[float] = []

    def add(ns: int, hold: bool = False) -> None:
        r, v = profile.evaluate(ns_to_s(ns))
        times.append(ns)
        positions.append(r)
        velocities.append(0.0 if hold else v)

    def after(offset_s: float, strict: bool = False) -> Callable[[float], bool]:
        # The same comparison evaluate() makes on tau = t - start_time_s.
        if strict:
            return lambda t: t - start > offset_s
        return lambda t: t - start >= offset_s

    def segment(first: int, last: int, curved: bool) -> None:
        """Points of one branch of evaluate(), first and last nanosecond included."""
        add(first)
        if curved:
            ns = first + h_ns
            while ns < last:
                add(ns)
                ns += h_ns
        if last > first:
            add(last)

    begin = _first_ns(start, after(0.0))
    kind = profile.profile
    if kind == "step":
        times += [begin, begin]
        positions += [profile.initial_position_m, profile.evaluate(ns_to_s(begin))[0]]
        velocities += [0.0, 0.0]
        return TrajectoryPoints(tuple(times), tuple(positions), tuple(velocities))
    if begin > 0:
        add(begin - 1)  # the last nanosecond before the start: r0 exactly
    truncated = False
    if kind in ("ramp", "sine"):
        if profile.duration_s > 0.0:
            end = _first_ns(start + profile.duration_s, after(profile.duration_s, strict=True))
        elif kind == "ramp":
            exit_s = profile.travel_exit_time_s(travel_min_m, travel_max_m)
            if math.isinf(exit_s):
                add(begin, hold=True)  # speed 0: a constant
                return TrajectoryPoints(tuple(times), tuple(positions), tuple(velocities))
            end = _first_ns(exit_s, lambda t: not travel_min_m <= profile.evaluate(t)[0] <= travel_max_m)
        else:
            end = _first_ns(start + horizon, after(horizon))
            truncated = True
        segment(begin, end - 1, curved=kind == "sine")
        if profile.duration_s > 0.0:
            add(end, hold=True)
        else:
            # Held at the last value inside the travel (ramp) or of the horizon (sine).
            times.append(end)
            positions.append(positions[-1])
            velocities.append(0.0)
        return TrajectoryPoints(tuple(times), tuple(positions), tuple(velocities), truncated)
    t_acc, t_cruise, _ = profile._trapezoid_times()
    cruise = _first_ns(start + t_acc, after(t_acc))
    decel = _first_ns(start + t_acc + t_cruise, after(t_acc + t_cruise))
    # evaluate() holds once tau - t_acc - t_cruise >= t_acc.
    end = _first_ns(start + 2.0 * t_acc + t_cruise, lambda t: not (t - start) - t_acc - t_cruise < t_acc)
    segment(begin, cruise - 1, curved=True)
    if decel > cruise:
        segment(cruise, decel - 1, curved=False)
    segment(decel, end - 1, curved=True)
    add(end, hold=True)
    return TrajectoryPoints(tuple(times), tuple(positions), tuple(velocities))
