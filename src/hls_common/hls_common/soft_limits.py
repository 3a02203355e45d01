"""Software position limits: the braking envelope that keeps a table inside them.

A CiA 402 drive has software position limits (0x607D) inside the mechanical stroke; here
the controller and the drive (the simulator, any drive) each have a pair, ``[lower_m,
upper_m]``. Near a limit, a command that pushes outward is cut to what still stops the
table before the limit at the deceleration the current limit gives, ``a = g i_max`` with
``g = Kt / (R M)`` the acceleration per ampere.

The command ``u`` is held over one period ``Ts``: it changes the velocity by ``w = g u Ts``
and moves the table to ``x + v Ts + w Ts / 2``, from where braking at ``a`` takes
``(v + w)² / (2 a)`` more. The largest ``u`` that keeps that short of the limit, ``d`` ahead,
is the larger root of ``w² + (2 v + a Ts) w + v² - a (2 d - 2 v Ts) = 0``::

    w_max = (-(2 v + a Ts) + sqrt(a (a Ts² - 4 v Ts + 8 d))) / 2,    u_max = w_max / (g Ts)

(full braking, ``-i_max``, when the root is complex or below it), and the command is
``min(u, u_max)`` towards the upper limit, the mirror image towards the lower one. ``d`` is
the room ahead less one period's travel at the measured speed: the differenced encoder
velocity lags by half a period, and a real-time drive holds the previous command for a
period. Friction and the viscous force only help to brake and are left out, so the
envelope is conservative: a rigid mass without friction, pushed outward at full current and
cut every period, stops short of the limit (tested). A command inwards is never changed;
beyond a limit an outward one is cut to what stops the motion, 0 A at rest. Far from the
limits, or moving slowly, nothing is cut, so a loop that stays inside them runs unchanged.

:func:`braking_cut` is compiled (``numba.njit``) so that the simulator, the controller and
the fused offline loop (``hls_tools.closed_loop``) call the same machine code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Tuple

import numba

from .errors import ParameterError
from .validation import finite_real

__all__ = ["braking_cut", "SoftLimits"]


@numba.njit(cache=True)
def _largest_push(distance_m, velocity_m_s, braking_m_s2, g, period_s, current_limit_a):
    """The largest command [A] towards a limit ``distance_m`` ahead (see :func:`braking_cut`)."""
    if distance_m <= 0.0:
        # At or beyond the limit: no push outward, only what stops an outward motion.
        return max(-velocity_m_s / (g * period_s), -current_limit_a)
    # The room ahead, less one period's travel at the measured speed (the lag of a
    # differenced encoder velocity, and the period a real-time drive holds the last command).
    room = distance_m - max(velocity_m_s, 0.0) * period_s
    discriminant = braking_m_s2 * (
        braking_m_s2 * period_s * period_s - 4.0 * velocity_m_s * period_s + 8.0 * room
    )
    if discriminant < 0.0:
        return -current_limit_a  # too late for any command to stop it: brake as hard as can be
    gain = (-(2.0 * velocity_m_s + braking_m_s2 * period_s) + math.sqrt(discriminant)) / 2.0
    return max(gain / (g * period_s), -current_limit_a)


@numba.njit(cache=True)
def braking_cut(
    command_a,
    position_m,
    velocity_m_s,
    lower_m,
    upper_m,
    acceleration_per_ampere_m_s2_per_a,
    current_limit_a,
    period_s,
):
    """The command [A] the braking envelope allows (see the module docstring).

    Parameters
    ----------
    command_a : float
        The command before the cut [A] (positive pushes towards ``upper_m``).
    position_m, velocity_m_s : float
        The measured position [m] and velocity [m/s] the command answers.
    lower_m, upper_m : float
        The soft limits [m], ``lower_m < upper_m``.
    acceleration_per_ampere_m_s2_per_a : float
        ``g = Kt / (R M)`` [m/s² per A], > 0.
    current_limit_a : float
        ``i_max`` [A], > 0: the braking command and, through ``g``, the deceleration.
    period_s : float
        The control period ``Ts`` [s], > 0, over which the command is held.

    Returns
    -------
    float
        ``command_a``, or the cut command when it pushes outward too fast to stop (a NaN
        command is returned as it is: the caller's own check refuses it).
    """
    g = acceleration_per_ampere_m_s2_per_a
    braking = g * current_limit_a
    cut = command_a
    high = _largest_push(upper_m - position_m, velocity_m_s, braking, g, period_s, current_limit_a)
    if cut > high:
        cut = high
    low = -_largest_push(position_m - lower_m, -velocity_m_s, braking, g, period_s, current_limit_a)
    if cut < low:
        cut = low
    return cut


@dataclass(frozen=True)
class SoftLimits:
    """A pair of software position limits and what the envelope needs.

    Attributes
    ----------
    enabled : bool
        False: no cut, and references are checked against the stroke only.
    lower_m, upper_m : float
        The soft limits [m], inside the stroke.
    acceleration_per_ampere_m_s2_per_a : float
        ``Kt / (R M)`` of the axis [m/s² per A].
    """

    enabled: bool
    lower_m: float
    upper_m: float
    acceleration_per_ampere_m_s2_per_a: float

    @classmethod
    def from_params(
        cls,
        flat: Mapping[str, Any],
        stroke: Tuple[float, float],
        acceleration_per_ampere: Optional[float] = None,
        error: type = ParameterError,
        prefix: str = "soft_limits.",
    ) -> "SoftLimits":
        """Validate ``soft_limits.enabled/min_m/max_m`` (and, unless
        ``acceleration_per_ampere`` is given, ``soft_limits.acceleration_per_ampere_m_s2_per_a``)
        against ``stroke = (travel_min_m, travel_max_m)``.

        Raises
        ------
        error
            (a :class:`~hls_common.errors.ParameterError` by default) naming the parameter.
        """

        def number(name: str) -> float:
            return finite_real(
                prefix + name,
                flat.get(prefix + name),
                error=lambda parameter, message: _error(error, parameter, message),
            )

        enabled = flat.get(prefix + "enabled", True)
        if not isinstance(enabled, bool):
            raise _error(error, prefix + "enabled", f"must be a bool, got {enabled!r}")
        lower, upper = number("min_m"), number("max_m")
        low, high = stroke
        if not low <= lower < upper <= high:
            raise _error(
                error,
                prefix + "min_m",
                f"the soft limits [{lower:g}, {upper:g}] m must lie inside the stroke "
                f"[{low:g}, {high:g}] m, min below max",
            )
        if acceleration_per_ampere is None:
            acceleration_per_ampere = number("acceleration_per_ampere_m_s2_per_a")
            if acceleration_per_ampere <= 0.0:
                raise _error(
                    error,
                    prefix + "acceleration_per_ampere_m_s2_per_a",
                    f"must be > 0, got {acceleration_per_ampere!r}",
                )
        return cls(enabled, lower, upper, float(acceleration_per_ampere))

    def contains(self, position_m: float) -> bool:
        return self.lower_m <= position_m <= self.upper_m

    def cut(
        self,
        command_a: float,
        position_m: float,
        velocity_m_s: float,
        current_limit_a: float,
        period_s: float,
    ) -> float:
        """:func:`braking_cut` with these limits (the command unchanged when disabled)."""
        if not self.enabled:
            return command_a
        return braking_cut(
            command_a,
            position_m,
            velocity_m_s,
            self.lower_m,
            self.upper_m,
            self.acceleration_per_ampere_m_s2_per_a,
            current_limit_a,
            period_s,
        )


def _error(error: type[Exception], name: str, message: str) -> Exception:
    """``error(name, message)`` for a ParameterError type, else ``error("name: message")``."""
    if issubclass(error, ParameterError):
        return error(name, message)
    return error(f"{name}: {message}")
