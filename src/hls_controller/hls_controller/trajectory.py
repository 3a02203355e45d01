"""Stamped reference trajectories: validation and per-step interpolation (no ROS).

A trajectory is what ``/ballscrew/reference_trajectory`` (trajectory_msgs/JointTrajectory)
carries for the joint ``ballscrew``: a start stamp and points ``(time_from_start [s],
position [m], velocity [m/s] optional)``. The controller evaluates it at each measurement
stamp, so the reference applied to a measurement depends on that measurement's time only,
never on when a message happened to be delivered.

Semantics (``τ`` = measurement stamp - start, or stamp - first measurement stamp after
arrival for a zero start stamp):

* ``τ`` before the first point: the first point's position, velocity 0;
* between points ``i`` and ``i + 1`` (``t_i <= τ < t_{i+1}``): position by linear
  interpolation; velocity by linear interpolation of the point velocities, or the
  segment slope when the trajectory has none;
* two points with the same time are a jump: the later one applies from that time on;
* exactly at the last point: its position and velocity (0 without velocities); after it:
  its position, velocity 0.

:class:`TrajectoryCursor` keeps the index of the current segment, so a monotone sequence
of stamps costs O(1) amortised per evaluation (a stamp going backwards, e.g. after a
simulator reset, costs one bisection). :func:`evaluate_trajectory` is the compiled
evaluation the cursor and the drive loop's compiled periods share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numba
import numpy as np
from hls_common.topics import JOINT_NAME

from .errors import ControllerError

__all__ = ["TrajectoryError", "ReferenceTrajectory", "TrajectoryCursor", "evaluate_trajectory"]


class TrajectoryError(ControllerError):
    """A reference trajectory that cannot be followed (the message names the offending value)."""


@dataclass(frozen=True)
class ReferenceTrajectory:
    """A validated position reference trajectory of the joint ``ballscrew``.

    Build it with :meth:`from_points`, which validates everything.

    Attributes
    ----------
    start_time_s : float
        Start stamp in the controller's time base [s]; 0 means "at the next measurement".
    times_s : tuple of float, length N >= 1
        Point times from the start [s], non-decreasing.
    positions_m : tuple of float, length N
        Point positions [m], within the travel.
    velocities_m_s : tuple of float (length N) or None
        Point velocities [m/s]; None: the piecewise-linear slope is used.
    """

    start_time_s: float
    times_s: Tuple[float, ...]
    positions_m: Tuple[float, ...]
    velocities_m_s: Optional[Tuple[float, ...]]

    @property
    def n_points(self) -> int:
        return len(self.times_s)

    @property
    def starts_at_next_measurement(self) -> bool:
        return self.start_time_s == 0.0

    @property
    def duration_s(self) -> float:
        """Time of the last point from the start [s]."""
        return self.times_s[-1]

    @classmethod
    def from_points(
        cls,
        joint_names: Sequence[str],
        start_time_s: float,
        times_s: Sequence[float],
        positions: Sequence[Sequence[float]],
        velocities: Sequence[Sequence[float]],
        travel_min_m: float,
        travel_max_m: float,
    ) -> "ReferenceTrajectory":
        """Validate a whole trajectory as received (one row per point, one column per joint).

        Parameters
        ----------
        joint_names : sequence of str
            Must contain ``ballscrew``; its index selects the column used.
        start_time_s : float
            Header stamp [s], finite and >= 0 (0: start at the next measurement).
        times_s : sequence of float, length N >= 1
            ``time_from_start`` of each point [s], finite, >= 0, non-decreasing.
        positions : sequence of sequence of float, shape (N, len(joint_names))
            Positions [m]; the ``ballscrew`` column finite and within the travel.
        velocities : sequence of sequence of float, shape (N, len(joint_names)) or all empty
            Velocities [m/s]: every point has them, or none does.
        travel_min_m, travel_max_m : float
            Valid positions [m].

        Raises
        ------
        TrajectoryError
            Naming the offending field (``joint_names``, ``points[i].positions``, ...).
        """
        names = list(joint_names)
        if JOINT_NAME not in names:
            raise TrajectoryError(f"joint_names {names!r} do not contain {JOINT_NAME!r}")
        if len(set(names)) != len(names):
            raise TrajectoryError(f"joint_names {names!r} name a joint twice")
        column = names.index(JOINT_NAME)
        if not (
            isinstance(start_time_s, (int, float)) and math.isfinite(start_time_s) and start_time_s >= 0.0
        ):
            raise TrajectoryError(f"header.stamp = {start_time_s!r} s must be finite and >= 0")
        n = len(times_s)
        if n == 0:
            raise TrajectoryError("points is empty")
        if len(positions) != n or len(velocities) != n:
            raise TrajectoryError(
                f"{n} times but {len(positions)} positions and {len(velocities)} velocities"
            )
        with_velocities = len(velocities[0]) > 0
        times, points, speeds = [], [], []
        previous = -math.inf
        for i in range(n):
            t = float(times_s[i])
            if not math.isfinite(t) or t < 0.0:
                raise TrajectoryError(f"points[{i}].time_from_start = {t!r} s must be finite and >= 0")
            if t < previous:
                raise TrajectoryError(
                    f"points[{i}].time_from_start = {t:.9g} s is before "
                    f"points[{i - 1}] at {previous:.9g} s (times must not decrease)"
                )
            previous = t
            row = positions[i]
            if len(row) != len(names):
                raise TrajectoryError(
                    f"points[{i}].positions has {len(row)} values for {len(names)} joint_names"
                )
            p = float(row[column])
            if not math.isfinite(p) or not travel_min_m <= p <= travel_max_m:
                raise TrajectoryError(
                    f"points[{i}].positions[{column}] = {p!r} m must be finite and within the "
                    f"travel [{travel_min_m:g}, {travel_max_m:g}] m"
                )
            v_row = velocities[i]
            if with_velocities:
                if len(v_row) != len(names):
                    raise TrajectoryError(
                        f"points[{i}].velocities has {len(v_row)} values for "
                        f"{len(names)} joint_names (all points or none)"
                    )
                v = float(v_row[column])
                if not math.isfinite(v):
                    raise TrajectoryError(f"points[{i}].velocities[{column}] = {v!r} m/s is not finite")
                speeds.append(v)
            elif len(v_row):
                raise TrajectoryError(
                    f"points[{i}].velocities has values but points[0] has none (all points or none)"
                )
            times.append(t)
            points.append(p)
        return cls(
            float(start_time_s), tuple(times), tuple(points), tuple(speeds) if with_velocities else None
        )


class TrajectoryCursor:
    """Evaluates a :class:`ReferenceTrajectory` at a sequence of times (see module docstring).

    Parameters
    ----------
    trajectory : ReferenceTrajectory
    """

    __slots__ = ("trajectory", "_index", "_arrays")

    def __init__(self, trajectory: ReferenceTrajectory) -> None:
        self.trajectory = trajectory
        # Index of the last point with time <= τ (-1: before the first point).
        self._index = -1
        self._arrays = (
            np.array(trajectory.times_s, dtype=np.float64),
            np.array(trajectory.positions_m, dtype=np.float64),
            np.array(trajectory.velocities_m_s or (), dtype=np.float64),
        )

    @property
    def index(self) -> int:
        """The segment in use: the last point with time <= the last τ (-1: before the first)."""
        return self._index

    @index.setter
    def index(self, value: int) -> None:
        self._index = int(value)

    def arrays(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(times_s, positions_m, velocities_m_s)`` as float64 arrays, shape (n,) each
        (velocities shape (0,) when the trajectory has none): what
        :func:`evaluate_trajectory` takes."""
        return self._arrays

    def evaluate(self, tau_s: float) -> Tuple[float, float]:
        """(r [m], r_vel [m/s]) at ``tau_s`` [s] from the trajectory's start."""
        times, positions, velocities = self.arrays()
        position, velocity, self._index = evaluate_trajectory(
            times, positions, velocities, self._index, tau_s
        )
        return position, velocity


@numba.njit(cache=True, nogil=True)
def evaluate_trajectory(times, positions, velocities, index, tau_s):
    """``(r [m], r_vel [m/s], index)`` of a trajectory at ``tau_s`` [s] from its start
    (module docstring), for the cursor and the compiled loop alike.

    Parameters
    ----------
    times, positions : ndarray, shape (n,)
        Point times [s] (non-decreasing) and positions [m].
    velocities : ndarray, shape (n,) or (0,)
        Point velocities [m/s]; none: the segment slope is the velocity.
    index : int
        The segment of the previous evaluation: the last point with time <= the previous
        τ (-1 before the first point). A monotone sequence of τ costs O(1) amortised.
    tau_s : float
        Time from the start [s].
    """
    last = times.shape[0] - 1
    i = index
    if i >= 0 and tau_s < times[i]:
        # Time went backwards: start over from the right segment (one bisection).
        i = np.searchsorted(times, tau_s, side="right") - 1
    else:
        while i < last and times[i + 1] <= tau_s:
            i += 1
    if i < 0:
        return positions[0], 0.0, i
    has_velocities = velocities.shape[0] > 0
    if i == last:
        if tau_s == times[i] and has_velocities:
            return positions[i], velocities[i], i
        return positions[i], 0.0, i
    t0 = times[i]
    p0 = positions[i]
    span = times[i + 1] - t0
    slope = (positions[i + 1] - p0) / span
    elapsed = tau_s - t0
    position = p0 + slope * elapsed
    if not has_velocities:
        return position, slope, i
    v0 = velocities[i]
    return position, v0 + (velocities[i + 1] - v0) * (elapsed / span), i
