"""How far a table slides when it breaks away, before a sampled loop can answer.

At standstill short of the target, integral action (or the hybrid integrator's breakaway
ramp) raises the force until it reaches the static friction ``Fs``. The table breaks away
and its friction falls to the Coulomb level ``Fc`` within the Stribeck velocity. The drive
holds the command until the next period, so for at least one control period ``Ts`` the
table is driven by ``Fs`` against ``Fc + Fv v``:

    M dv/dt = (Fs - Fc) - Fv v,    v(0) = 0

    x(Ts) = (Fs - Fc)/Fv · (Ts - τ (1 - exp(-Ts/τ))),    τ = M/Fv

(friction at its Coulomb level from the start: the Stribeck part only adds drag, so the
slide is at most this). The loop sees the motion a period later and can stop it then (the
hybrid integrator's brake), so a breakaway moves the table by about ``x(Ts)`` or more:
the smallest correction the loop can make from standstill. Where ``x(Ts)`` exceeds a
tolerance band, the table holds inside the band only where its approach happens to stick
there; a nudge from outside jumps over it (``hls_controller.hybrid_integrator``).
"""

from __future__ import annotations

import math

from scipy.optimize import brentq

__all__ = ["breakaway_slide_m", "longest_period_within_s"]


def breakaway_slide_m(
    mass_kg: float, static_n: float, coulomb_n: float, viscous_n_s_per_m: float, period_s: float
) -> float:
    """The slide ``x(Ts)`` of the module docstring [m].

    Parameters
    ----------
    mass_kg : float
        The moving mass M [kg], > 0.
    static_n, coulomb_n : float
        Fs and Fc [N]; a table with ``Fs <= Fc`` does not jump (0 is returned).
    viscous_n_s_per_m : float
        Fv [N·s/m], > 0.
    period_s : float
        The control period Ts [s], > 0.
    """
    excess_n = static_n - coulomb_n
    if excess_n <= 0.0:
        return 0.0
    tau_s = mass_kg / viscous_n_s_per_m
    return excess_n / viscous_n_s_per_m * (period_s - tau_s * -math.expm1(-period_s / tau_s))


def longest_period_within_s(
    band_m: float, mass_kg: float, static_n: float, coulomb_n: float, viscous_n_s_per_m: float
) -> float:
    """The longest control period [s] whose breakaway slide stays within ``band_m`` [m]
    (:func:`breakaway_slide_m` grows with the period); ``inf`` when the table does not jump."""
    if static_n <= coulomb_n:
        return math.inf

    def excess(period_s: float) -> float:
        return breakaway_slide_m(mass_kg, static_n, coulomb_n, viscous_n_s_per_m, period_s) - band_m

    high = 1e-6
    while excess(high) < 0.0:
        high *= 2.0
    return float(brentq(excess, 0.0, high, xtol=1e-12, rtol=1e-10))
