"""Open-loop runs of the plant (no ROS): the §2.4 constant-current experiment and
sinusoidal-current runs (friction identification, spectrum checks).
"""

from __future__ import annotations

import math
from typing import Dict

import numpy as np

from ballscrew_sim import kernel
from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.plant import PlantParameters, new_state, noise_sequence

__all__ = ["simulate_open_loop", "constant_current", "sinusoidal_current", "RECORD_FIELDS"]

#: Keys of :func:`simulate_open_loop`'s result -> kernel record column.
RECORD_FIELDS = {
    "time_s": kernel.R_TIME,
    "position_m": kernel.R_POSITION,
    "velocity_m_s": kernel.R_VELOCITY,
    "true_position_m": kernel.R_TRUE_POSITION,
    "true_velocity_m_s": kernel.R_TRUE_VELOCITY,
    "friction_n": kernel.R_FRICTION,
    "motor_force_n": kernel.R_MOTOR_FORCE,
    "applied_current_a": kernel.R_CURRENT,
    "at_limit": kernel.R_AT_LIMIT,
}


def _sample_count(duration_s: float, control_period_s: float) -> int:
    for name, value in (("duration_s", duration_s), ("control_period_s", control_period_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise PlantParameterError(name, f"must be a finite number > 0, got {value!r}")
    return max(1, int(round(duration_s / control_period_s)))


def constant_current(current_a: float, duration_s: float, control_period_s: float) -> np.ndarray:
    """A constant current for ``round(duration_s / control_period_s)`` periods [A]."""
    if not math.isfinite(current_a):
        raise PlantParameterError("current_a", f"must be finite, got {current_a!r}")
    return np.full(_sample_count(duration_s, control_period_s), float(current_a))


def sinusoidal_current(
    amplitude_a: float,
    frequency_rad_s: float,
    duration_s: float,
    control_period_s: float,
    offset_a: float = 0.0,
) -> np.ndarray:
    """``offset + amplitude sin(w t_k)`` sampled at ``t_k = k Ts`` [A].

    Parameters
    ----------
    amplitude_a : float
        Amplitude [A], >= 0.
    frequency_rad_s : float
        Angular frequency w [rad/s], > 0.
    duration_s, control_period_s : float
        Length of the run and Ts [s].
    offset_a : float
        Constant added [A].

    Returns
    -------
    ndarray, shape (N,)
    """
    for name, value in (("amplitude_a", amplitude_a), ("offset_a", offset_a)):
        if not math.isfinite(value):
            raise PlantParameterError(name, f"must be finite, got {value!r}")
    if amplitude_a < 0:
        raise PlantParameterError("amplitude_a", f"must be >= 0, got {amplitude_a!r}")
    if not (math.isfinite(frequency_rad_s) and frequency_rad_s > 0):
        raise PlantParameterError("frequency_rad_s", f"must be finite and > 0, got {frequency_rad_s!r}")
    n = _sample_count(duration_s, control_period_s)
    t = np.arange(n) * control_period_s
    return offset_a + amplitude_a * np.sin(frequency_rad_s * t)


def simulate_open_loop(params: PlantParameters, current_a: np.ndarray) -> Dict[str, np.ndarray]:
    """Run the plant from rest with a prescribed current, as the node would.

    Step k takes measurement k at ``t_k = k Ts`` (encoder, noise draw k of
    ``noise_sequence``), then applies ``current_a[k]`` over ``[t_k, t_k+1)``.

    Parameters
    ----------
    params : PlantParameters
        Plant, friction, encoder and timing parameters.
    current_a : ndarray, shape (N,)
        Commanded current per period [A]; NaN/inf entries hold the previous current.

    Returns
    -------
    dict of ndarray, each shape (N,)
        ``time_s``, ``position_m`` (encoder), ``velocity_m_s`` (measured),
        ``true_position_m``, ``true_velocity_m_s``, ``friction_n`` (at ``t_k``),
        ``motor_force_n`` (over the period ending at ``t_k``), ``applied_current_a``
        (saturated, over the period starting at ``t_k``), ``at_limit`` (-1/0/+1) and
        ``stuck`` (bool, true velocity exactly 0). The arrays match, sample by sample,
        what the node publishes on ``/ballscrew/joint_states`` and ``/ballscrew/true_state``.
    """
    if not isinstance(params, PlantParameters):
        raise TypeError(f"params must be PlantParameters, got {type(params).__name__}")
    current = np.ascontiguousarray(current_a, dtype=np.float64)
    if current.ndim != 1 or current.size == 0:
        raise PlantParameterError("current_a", f"must be a non-empty 1-D array, got shape {current.shape}")
    state = new_state(params)
    record = np.empty((current.size, kernel.RECORD_SIZE), dtype=np.float64)
    kernel.run_open_loop(state, params.to_array(), current, noise_sequence(params, current.size), record)
    result = {name: record[:, column].copy() for name, column in RECORD_FIELDS.items()}
    result["at_limit"] = result["at_limit"].astype(np.int8)
    result["stuck"] = result["true_velocity_m_s"] == 0.0
    return result
