"""The stabilising loop every stage runs under: a low-gain position loop from the axis file.

Nothing runs open loop: a ball screw with friction is an integrator. Before anything is
identified only the axis file's first guesses are known, so the loop is made robust rather
than fast::

    u = Kp / (s/w_lp + 1) (r - y),    Kp = w_h Fv / (Kt/R),    w_lp = lowpass_ratio w_h

On the rigid plant ``(Kt/R) / (s (M s + Fv))``, far below ``Fv/M`` an integrator
``(Kt/R)/(Fv s)``, the loop crosses over at ``w_h`` with about 90 - atan(1/ratio) degrees
of phase margin, whatever the guesses are within a factor of two; the low-pass rolls the
loop gain off before a first resonance a few times higher. It has no integral action: at
constant velocity the table runs at the reference's speed with a constant lag, and the
current is then the friction's (what the friction passes measure).

The discrete form (period T, ``a = exp(-w_lp T)``): ``x_k = a x_{k-1} + (1 - a) Kp e_k``,
``u_k = x_k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hls_common.axis import Axis

__all__ = ["HoldingLoop"]


@dataclass(frozen=True)
class HoldingLoop:
    """Gains of the stabilising loop.

    Attributes
    ----------
    proportional_a_per_m : float
        Kp [A/m].
    lowpass_decay : float
        ``exp(-w_lp T)`` of the low-pass (0 <= a < 1).
    crossover_rad_s : float
        The crossover it was made for on the axis file's plant [rad/s].
    """

    proportional_a_per_m: float
    lowpass_decay: float
    crossover_rad_s: float

    @classmethod
    def for_axis(
        cls, axis: Axis, crossover_rad_s: float, lowpass_ratio: float, period_s: float
    ) -> "HoldingLoop":
        """The loop for the axis file's plant (module docstring)."""
        kp = crossover_rad_s * axis["plant.viscous_friction_n_s_per_m"] / axis.force_per_ampere_n_per_a
        return cls(kp, math.exp(-lowpass_ratio * crossover_rad_s * period_s), crossover_rad_s)

    def lag_m(self, current_a: float) -> float:
        """The position lag [m] at which the loop commands ``current_a`` [A] (steady state)."""
        return abs(current_a) / self.proportional_a_per_m
