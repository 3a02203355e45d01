"""Balanced truncation of the loop-shaping controller (Eq. 19).

The closed-loop stability check of the truncated controller needs the plant and lives in
:func:`hls_design.design.design`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from slycot import ab09ad, ab09md

from .errors import ReductionError

__all__ = ["ReducedController", "balanced_truncation"]


@dataclass(frozen=True)
class ReducedController:
    """A balanced truncation.

    Attributes
    ----------
    system : StateSpace
        The reduced controller (same D as the full one).
    full_order, order : int
        States before and after.
    hankel_singular_values : ndarray, shape (n_stable,)
        Of the stable part of the full controller, descending.
    error_bound : float
        Balanced-truncation bound ``2 Σ`` of the discarded Hankel singular values on
        ``‖K - K_r‖∞`` (stable part; 0 when nothing was discarded).
    """

    system: ct.StateSpace
    full_order: int
    order: int
    hankel_singular_values: np.ndarray
    error_bound: float


def balanced_truncation(
    system: ct.StateSpace, order: int, parameter: str = "reduced_order"
) -> ReducedController:
    """Reduce a continuous-time system to ``order`` states by balanced truncation.

    Square-root balanced truncation (SLICOT AB09AD) of a stable system; if the system has
    poles with Re >= 0 they are kept and only the stable part is truncated (AB09MD).
    ``order`` equal to the full order returns the system unchanged.

    Parameters
    ----------
    system : StateSpace
        Order n.
    order : int
        Target order, 1 <= order <= n.
    parameter : str
        Name to blame in errors.

    Raises
    ------
    ReductionError
        ``order`` > n, < 1, fewer than the unstable poles, or a minimal realisation has
        fewer states than ``order`` (the message gives the Hankel singular values).
    """
    a, b, c = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C))
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    if order > n:
        raise ReductionError(parameter, f"is {order}, larger than the full controller order {n}")
    if order < 1:
        raise ReductionError(parameter, f"must be >= 1, got {order}")
    unstable = int(np.sum(np.linalg.eigvals(a).real >= 0.0))
    if unstable:
        if order < unstable:
            raise ReductionError(
                parameter,
                f"is {order}, but the controller has {unstable} poles with Re >= 0 that truncation must keep",
            )
        # alpha = 0 puts the boundary on the jw axis; the unstable part is kept whole.
        nr, ar, br, cr, _, hsv = ab09md("C", "B", "N", n, m, p, a, b, c, alpha=0.0, nr=order, tol=0.0)
    elif order == n:
        nr, ar, br, cr, hsv = n, a, b, c, _hankel_singular_values(system)
    else:
        nr, ar, br, cr, hsv = ab09ad("C", "B", "N", n, m, p, a, b, c, nr=order, tol=0.0)
    hsv = np.sort(np.asarray(hsv, dtype=float))[::-1]
    if nr != order:
        raise ReductionError(
            parameter,
            f"is {order}, but the controller's minimal realisation has only {nr} "
            f"states (Hankel singular values {np.array2string(hsv, precision=3)})",
        )
    kept_stable = order - unstable
    bound = float(2.0 * np.sum(hsv[kept_stable:])) if order < n else 0.0
    reduced = ct.ss(
        ar[:nr, :nr],
        br[:nr, :],
        cr[:, :nr],
        np.asarray(system.D, dtype=float),
        name=f"{system.name}_r{order}" if system.name else None,
    )
    return ReducedController(reduced, n, order, hsv, bound)


def _hankel_singular_values(system: ct.StateSpace) -> np.ndarray:
    try:
        return np.asarray(ct.hsvd(system), dtype=float)
    except (ValueError, np.linalg.LinAlgError):
        return np.array([])
