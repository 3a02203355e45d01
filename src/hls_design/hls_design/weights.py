"""Loop-shaping weights: the dynamic pre-compensator W(s) and the constant Q^½.

W(s) acts on the plant input (current) and Q^½ on the measured outputs, so the shaped
plant is ``Ps = Q^½ P W`` (Fig. 4 of the paper).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Mapping, Tuple

import control as ct
import numpy as np

from .errors import DesignError
from .params import require_choice, require_float_list

__all__ = [
    "WEIGHT_PRESETS",
    "WEIGHT_CHOICES",
    "WeightSpec",
    "weight_system",
    "q_sqrt_matrix",
]

#: Named W(s) as (numerator, denominator), descending powers of s.
WEIGHT_PRESETS: Dict[str, Tuple[Tuple[float, ...], Tuple[float, ...]]] = {
    # Eq. 9: (10s + 10)/(0.01s + 1) · 1/s
    "eq9": ((10.0, 10.0), (0.01, 1.0, 0.0)),
    # Section 4.1, Case 2: (5s + 10)/(0.01s + 1) · 1/s
    "case2": ((5.0, 10.0), (0.01, 1.0, 0.0)),
    # Section 4.1, Case 1: 10/s (same low-frequency gain as Case 2, no 10 rad/s shaping)
    "case1": ((10.0,), (1.0, 0.0)),
}
WEIGHT_CHOICES: Tuple[str, ...] = tuple(WEIGHT_PRESETS) + ("custom",)

# Relative tolerance for "a root is on the imaginary axis / two roots coincide".
_ROOT_RTOL = 1e-9


def _strip_leading_zeros(coefficients: np.ndarray) -> np.ndarray:
    nonzero = np.flatnonzero(coefficients)
    return coefficients[nonzero[0] :] if nonzero.size else coefficients[:0]


@dataclass(frozen=True)
class WeightSpec:
    """W(s) = numerator(s)/denominator(s), validated.

    Attributes
    ----------
    preset : str
        ``'eq9'``, ``'case1'``, ``'case2'`` or ``'custom'``.
    numerator, denominator : tuple of float
        Coefficients in descending powers of s, leading zeros removed.
    """

    preset: str
    numerator: Tuple[float, ...]
    denominator: Tuple[float, ...]

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "WeightSpec":
        """From ``weight.preset`` (and, for ``custom``, ``weight.numerator/denominator``).

        Raises
        ------
        DesignError
            Unknown preset; empty or NaN/inf coefficients (always); for ``custom`` also a
            zero denominator, improper W, a right-half-plane pole, or a root shared by
            numerator and denominator.
        """
        preset = require_choice(params, "weight.preset", WEIGHT_CHOICES)
        # The coefficient lists must be well-formed even when a preset ignores them, so a
        # NaN never sits silently in the parameter set.
        numerator = _strip_leading_zeros(require_float_list(params, "weight.numerator"))
        denominator = _strip_leading_zeros(require_float_list(params, "weight.denominator"))
        if preset != "custom":
            return cls(preset, *WEIGHT_PRESETS[preset])
        if denominator.size == 0:
            raise DesignError("weight.denominator", "is identically zero")
        if numerator.size == 0:
            raise DesignError("weight.numerator", "is identically zero (W = 0 cannot shape the loop)")
        if numerator.size > denominator.size:
            raise DesignError(
                "weight.numerator",
                f"has degree {numerator.size - 1} above the denominator's degree "
                f"{denominator.size - 1}: W(s) must be proper",
            )
        _check_weight_roots(numerator, denominator)
        return cls(preset, tuple(map(float, numerator)), tuple(map(float, denominator)))

    def to_params(self) -> Dict[str, Any]:
        """Flat ``weight.*`` parameters (the coefficients actually used)."""
        return {
            "weight.preset": self.preset,
            "weight.numerator": list(self.numerator),
            "weight.denominator": list(self.denominator),
        }

    def system(self) -> ct.StateSpace:
        """State-space realisation of W; see :func:`weight_system`."""
        return weight_system(self.numerator, self.denominator)


def _check_weight_roots(numerator: np.ndarray, denominator: np.ndarray) -> None:
    poles = np.roots(denominator)
    zeros = np.roots(numerator)
    for pole in poles:
        if pole.real > _ROOT_RTOL * max(1.0, abs(pole)):
            raise DesignError(
                "weight.denominator",
                f"has the right-half-plane root s = {pole:.6g}: W(s) must not be unstable "
                "(poles on the imaginary axis, such as the integrator, are allowed)",
            )
    for zero in zeros:
        for pole in poles:
            if abs(zero - pole) <= 1e-8 * max(1.0, abs(pole)):
                raise DesignError(
                    "weight.numerator",
                    f"shares the root s = {pole:.6g} with weight.denominator; cancel it "
                    "(a cancelled mode makes the shaped plant non-minimal)",
                )


def weight_system(numerator, denominator) -> ct.StateSpace:
    """Controllable-canonical realisation of a proper SISO W(s).

    The companion form keeps poles that are exactly zero (integrators) exactly zero, so
    the integrator survives discretisation as z = 1.

    Parameters
    ----------
    numerator, denominator : sequence of float
        Descending powers of s; ``len(numerator) <= len(denominator)``, leading
        denominator coefficient non-zero.

    Returns
    -------
    StateSpace
        Order ``len(denominator) - 1``; input ``current_shaped``, output ``current_a``.
    """
    num = np.asarray(numerator, dtype=float)
    den = np.asarray(denominator, dtype=float)
    lead = den[0]
    den = den / lead
    num = np.concatenate([np.zeros(den.size - num.size), num]) / lead
    order = den.size - 1
    d = np.array([[num[0]]])
    if order == 0:
        return ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), d, name="W")
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = -den[:0:-1]
    b = np.zeros((order, 1))
    b[-1, 0] = 1.0
    # Strictly proper remainder num - d·den, in ascending order to match the states.
    c = (num[1:] - num[0] * den[1:])[::-1].reshape(1, order)
    return ct.ss(a, b, c, d, name="W")


def q_sqrt_matrix(values, n_outputs: int, name: str = "q_sqrt") -> np.ndarray:
    """Q^½ as a p×p matrix from a parameter list.

    Parameters
    ----------
    values : array_like, shape (p,) or (p*p,)
        ``p`` entries: the diagonal; ``p*p`` entries: the full matrix, row-major. For
        p = 1 the two readings coincide.
    n_outputs : int
        p, the number of plant outputs.

    Raises
    ------
    DesignError
        Wrong number of entries (the message gives both accepted lengths).
    """
    values = np.asarray(values, dtype=float).ravel()
    if values.size == n_outputs:
        return np.diag(values)
    if values.size == n_outputs * n_outputs:
        return values.reshape(n_outputs, n_outputs).copy()
    if n_outputs == 1:
        raise DesignError(name, f"has {values.size} entries; with 1 plant output it needs 1")
    raise DesignError(
        name,
        f"has {values.size} entries; with {n_outputs} plant outputs it needs "
        f"{n_outputs} (diagonal) or {n_outputs * n_outputs} (full matrix, row-major)",
    )
