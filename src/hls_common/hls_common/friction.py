"""The Tustin friction law with the Stribeck effect (Eq. 3 of the paper): its one implementation.

    Fn(v) = (Fc + (Fs - Fc) exp(-|v| / ws)) sgn(v) + Fv v

``Fs`` static, ``Fc`` Coulomb friction [N], ``ws`` the Stribeck velocity [m/s], ``Fv`` the
viscous coefficient [N·s/m]. The simulator kernel integrates it, the friction feed-forward
of the controller compensates it and the identification fits it; all three call the
functions below, compiled with ``numba.njit`` for the kernels and as a NumPy ufunc for
arrays (:func:`stribeck_levels`), from the same source.

``sgn(0)`` is not defined by the law: a table at rest is the stick/slip logic's business
(the simulator kernel), not this module's.
"""

from __future__ import annotations

import functools
import math

import numba

__all__ = ["stribeck_level", "tustin_friction", "stribeck_levels"]


@numba.njit(cache=True, inline="always")
def stribeck_level(speed_m_s, static_n, coulomb_n, stribeck_velocity_m_s):
    """Magnitude of the Coulomb/Stribeck part, ``Fc + (Fs - Fc) exp(-speed/ws)`` [N].

    Parameters
    ----------
    speed_m_s : float
        ``|v|`` [m/s], >= 0.
    static_n, coulomb_n : float
        Fs, Fc [N].
    stribeck_velocity_m_s : float
        ws [m/s], > 0.
    """
    return coulomb_n + (static_n - coulomb_n) * math.exp(-speed_m_s / stribeck_velocity_m_s)


@numba.njit(cache=True, inline="always")
def tustin_friction(velocity_m_s, static_n, coulomb_n, stribeck_velocity_m_s, viscous_n_s_per_m):
    """Eq. 3 for a moving table (``velocity_m_s != 0``) [N], signed like the velocity."""
    level = stribeck_level(abs(velocity_m_s), static_n, coulomb_n, stribeck_velocity_m_s)
    direction = 1.0 if velocity_m_s > 0.0 else -1.0
    return direction * level + viscous_n_s_per_m * velocity_m_s


@functools.lru_cache(maxsize=1)
def _stribeck_ufunc():
    # Built on first use: loading the ufunc costs ~0.2 s that a node importing the kernels
    # should not pay.
    return numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)(
        stribeck_level.py_func
    )


def stribeck_levels(speed_m_s, static_n, coulomb_n, stribeck_velocity_m_s):
    """:func:`stribeck_level` element-wise on arrays (a NumPy ufunc of the same source).

    Arguments broadcast like NumPy's; returns an ndarray of the broadcast shape [N].
    """
    return _stribeck_ufunc()(speed_m_s, static_n, coulomb_n, stribeck_velocity_m_s)
