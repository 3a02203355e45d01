"""Model-based friction feed-forward from the Tustin parameters (beyond the paper, off by default).

Rule (evaluated every update by :func:`hls_controller.kernel.friction_feedforward`)
--------------------------------------------------------------------------------
* Reference moving, ``|r_vel| > velocity_threshold_m_s``: the Coulomb/Stribeck part of
  Eq. 3 at the reference velocity,
  ``F = (Fc + (Fs - Fc) exp(-|r_vel|/ws)) sgn(r_vel)``. This is the force the table needs
  to slide at the reference speed on top of the nominal model, so the feedback does not
  have to build it up through the integrator of W (which is what causes stick-slip).
* Reference at rest: ``F = Fc sgn(e)`` while the position error ``|e| > error_band_m``,
  else 0. It helps the table break away towards the set point after a step and leaves
  the last ``error_band_m`` to the integrator, so the term does not chatter around the
  set point.
* The current is ``gain * F / (Kt/R)``. Viscous friction ``Fv r_vel`` is not included:
  it is part of the plant model the controller was designed for, and the loop's type
  (integrator in W plus the plant's) already follows ramps without it.

The term is added to the controller output before the current limit; the observer
anti-windup sees the limited total, so the controller state stays consistent with what is
applied.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from hls_common import plant_constants

from . import kernel
from .errors import ControllerConfigError
from .validation import as_bool, finite_float, positive_float

__all__ = ["FrictionFeedforward"]


@dataclass(frozen=True)
class FrictionFeedforward:
    """Friction feed-forward parameters (see the module docstring for the rule).

    Parameters
    ----------
    enabled : bool
        Off by default.
    static_n : float
        Fs [N], >= ``coulomb_n``.
    coulomb_n : float
        Fc [N], >= 0.
    stribeck_velocity_m_s : float
        ws [m/s], > 0.
    torque_constant_n_m_per_a : float
        Kt [N·m/A], > 0.
    screw_constant_m_per_rad : float
        R [m/rad], > 0; the force per ampere is Kt/R.
    velocity_threshold_m_s : float
        A reference speed above this counts as moving [m/s], >= 0.
    error_band_m : float
        No standstill term while ``|e|`` is within this band [m], >= 0.
    gain : float
        Scale of the whole term, in [0, 2].
    """

    enabled: bool = False
    static_n: float = 100.0
    coulomb_n: float = 80.0
    stribeck_velocity_m_s: float = 1.0e-3
    torque_constant_n_m_per_a: float = 0.34
    screw_constant_m_per_rad: float = 6.37e-4
    velocity_threshold_m_s: float = 1.0e-6
    error_band_m: float = 2.0e-6
    gain: float = 1.0

    def __post_init__(self) -> None:
        p = "feedforward."
        as_bool(p + "enabled", self.enabled)
        fc = finite_float(p + "coulomb_n", self.coulomb_n, minimum=0.0)
        fs = finite_float(p + "static_n", self.static_n, minimum=0.0)
        if fs < fc:
            raise ControllerConfigError(f"{p}static_n ({fs:g} N) must be >= {p}coulomb_n ({fc:g} N)")
        positive_float(p + "stribeck_velocity_m_s", self.stribeck_velocity_m_s)
        positive_float(p + "torque_constant_n_m_per_a", self.torque_constant_n_m_per_a)
        positive_float(p + "screw_constant_m_per_rad", self.screw_constant_m_per_rad)
        finite_float(p + "velocity_threshold_m_s", self.velocity_threshold_m_s, minimum=0.0)
        finite_float(p + "error_band_m", self.error_band_m, minimum=0.0)
        finite_float(p + "gain", self.gain, minimum=0.0, maximum=2.0)

    @property
    def force_per_ampere_n_per_a(self) -> float:
        """Kt/R [N/A]."""
        return plant_constants.force_per_ampere(self.torque_constant_n_m_per_a, self.screw_constant_m_per_rad)

    @classmethod
    def from_params(cls, flat: Mapping[str, Any], prefix: str = "feedforward.") -> "FrictionFeedforward":
        """Build from flattened ROS parameters (``feedforward.enabled``, ...); missing keys keep defaults."""
        names = (
            "enabled",
            "static_n",
            "coulomb_n",
            "stribeck_velocity_m_s",
            "torque_constant_n_m_per_a",
            "screw_constant_m_per_rad",
            "velocity_threshold_m_s",
            "error_band_m",
            "gain",
        )
        kwargs = {}
        for name in names:
            if prefix + name in flat:
                value = flat[prefix + name]
                # Integral numbers from YAML or `-p` are fine for float fields.
                if name != "enabled" and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                kwargs[name] = value
        return cls(**kwargs)

    def to_array(self) -> np.ndarray:
        """Parameter vector for :func:`hls_controller.kernel.friction_feedforward`, shape (FF_SIZE,)."""
        values = {
            kernel.FF_ENABLED: 1.0 if self.enabled else 0.0,
            kernel.FF_STATIC_FRICTION_N: self.static_n,
            kernel.FF_COULOMB_FRICTION_N: self.coulomb_n,
            kernel.FF_STRIBECK_VELOCITY_M_S: self.stribeck_velocity_m_s,
            kernel.FF_FORCE_PER_AMPERE_N_PER_A: self.force_per_ampere_n_per_a,
            kernel.FF_VELOCITY_THRESHOLD_M_S: self.velocity_threshold_m_s,
            kernel.FF_ERROR_BAND_M: self.error_band_m,
            kernel.FF_GAIN: self.gain,
        }
        ff = np.zeros(kernel.FF_SIZE)
        ff[list(values)] = list(values.values())
        return ff

    def current_a(self, reference_velocity_m_s: float, position_error_m: float) -> float:
        """Feed-forward current [A] for one update (same compiled rule as the loops)."""
        return float(
            kernel.friction_feedforward(
                float(reference_velocity_m_s), float(position_error_m), self.to_array()
            )
        )
