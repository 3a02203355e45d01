"""Discretisation of the controller and the sampled plant, and the computation delay."""

from __future__ import annotations

from typing import Tuple

import control as ct
import numpy as np

from .errors import DesignError

__all__ = [
    "DISCRETISATION_METHODS",
    "COMPUTATION_DELAYS",
    "discretise",
    "sample_plant",
    "add_output_delay",
]

#: Controller discretisation: Tustin (bilinear, keeps stability and the DC gain, warps
#: frequency by ~(ωT)²/12) or zero-order hold (step invariant).
DISCRETISATION_METHODS: Tuple[str, ...] = ("tustin", "zoh")

#: One-sample computation delay between sampling y[k] and applying u[k]:
#: ``none``; ``loop`` - present in the real loop, modelled in the analysis only;
#: ``controller`` - appended (z⁻¹) to the published controller, so that a zero-latency
#: simulation reproduces it.
COMPUTATION_DELAYS: Tuple[str, ...] = ("none", "loop", "controller")


def discretise(system: ct.StateSpace, sample_time: float, method: str = "tustin") -> ct.StateSpace:
    """Discrete-time equivalent of a continuous controller.

    Parameters
    ----------
    system : StateSpace
        Continuous (dt = 0).
    sample_time : float
        T [s], > 0.
    method : {'tustin', 'zoh'}

    Returns
    -------
    StateSpace
        Same order and signal sizes, dt = T.

    Raises
    ------
    DesignError
        Naming ``sample_time`` or ``discretisation.method``.
    """
    if isinstance(sample_time, bool) or not np.isfinite(sample_time) or sample_time <= 0:
        raise DesignError("sample_time", f"must be a finite number > 0 s, got {sample_time!r}")
    if method not in DISCRETISATION_METHODS:
        raise DesignError(
            "discretisation.method", f"must be one of {'|'.join(DISCRETISATION_METHODS)}, got {method!r}"
        )
    return ct.sample_system(system, sample_time, method=method)


def sample_plant(plant: ct.StateSpace, sample_time: float) -> ct.StateSpace:
    """Exact ZOH sampling of the plant: the current is held over each period by the drive."""
    return ct.sample_system(plant, sample_time, method="zoh")


def add_output_delay(system: ct.StateSpace) -> ct.StateSpace:
    """Append a one-sample delay ``z⁻¹`` to every output of a discrete system.

    ``u[k] = y_C[k-1]``: the extra states hold the previous output. With n states, p
    inputs and m outputs the result has n + m states and no direct feedthrough::

        A' = [[A, 0], [C, 0]],  B' = [[B], [D]],  C' = [0, I],  D' = 0
    """
    if not system.dt:
        raise ValueError("a sample delay needs a discrete-time system")
    a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
    n, m, p = a.shape[0], c.shape[0], b.shape[1]
    a_new = np.block([[a, np.zeros((n, m))], [c, np.zeros((m, m))]])
    b_new = np.vstack([b, d])
    c_new = np.hstack([np.zeros((m, n)), np.eye(m)])
    return ct.ss(a_new, b_new, c_new, np.zeros((m, p)), system.dt)
