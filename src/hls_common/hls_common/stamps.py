"""The one conversion of ROS time stamps to seconds.

``builtin_interfaces/Time`` and ``Duration`` carry ``sec`` and ``nanosec``; every node, the
bag reader, the replay and the tests turn them into a float with :func:`stamp_to_s`, so that
the same stamp always gives the same float64 (a lockstep run and its offline replay compare
stamps exactly).
"""

from __future__ import annotations

__all__ = ["NS_PER_S", "stamp_to_s", "ns_to_s"]

NS_PER_S = 1_000_000_000


def stamp_to_s(sec: int, nanosec: int) -> float:
    """``sec + nanosec·10⁻⁹`` [s], in this order of operations."""
    return sec + nanosec * 1e-9


def ns_to_s(ns: int) -> float:
    """Integer nanoseconds as seconds, split as a stamp is (``divmod`` then :func:`stamp_to_s`)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return stamp_to_s(sec, nanosec)
