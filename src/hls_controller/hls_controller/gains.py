"""The gains of a discrete controller: ``x+ = A x + B e``, ``u = C x + D e``, and their sources' layout.

No ROS here. :class:`ControllerGains` validates the matrices (shapes, finite values,
sample time) once, wherever they come from: the design node's served parameters, the
controller's own ``controller.*`` parameters, a design JSON file, the PID rule or a bag's
controller record. :func:`gains_from_params` reads the row-major flattened layout that the
design node serves and the controller takes as parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from .errors import ControllerConfigError, ControllerError, SampleTimeMismatch
from .validation import positive_float

__all__ = [
    "INPUT_LAYOUTS",
    "ControllerGains",
    "CONTROLLER_GAIN_PARAMETERS",
    "SAMPLE_TIME_RTOL",
    "gains_from_params",
    "check_sample_time",
]

#: Relative tolerance between a design's sample time and the controller's period: equal up
#: to rounding (1e-4 written as 1.0e-4 or computed as 1/10000).
SAMPLE_TIME_RTOL = 1e-9

#: The standalone gains (``gains_source: parameters``): declared without a default, given
#: in a params file or with ``-p``; the same names and layout the design node serves.
CONTROLLER_GAIN_PARAMETERS = (
    "controller.a",
    "controller.b",
    "controller.c",
    "controller.d",
    "controller.n_states",
    "controller.n_inputs",
    "controller.n_outputs",
    "controller.sample_time",
)


#: Controller inputs by their number m: the error form of a 1-DOF controller (position, or
#: position and velocity), and a two-degree-of-freedom controller, which also sees the
#: reference (its prefilter part): ``u = C x + D [e, e_vel, r - r0, r_vel]``, with ``r0``
#: the reference when the controller took over. The loop is linear and has integral action,
#: so the offset r0 changes nothing but the start: from the zero state, a controller fed the
#: absolute position (0.05 m at mid stroke, 50 times the step) would start far from its
#: equilibrium.
INPUT_LAYOUTS = {
    1: ("position_error_m",),
    2: ("position_error_m", "velocity_error_m_s"),
    4: ("position_error_m", "velocity_error_m_s", "reference_change_m", "reference_velocity_m_s"),
}


def _layouts_text() -> str:
    return "; ".join(f"{m}: [{', '.join(names)}]" for m, names in INPUT_LAYOUTS.items())


def _matrix(name: str, value: Any, shape: Tuple[int, int]) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ControllerError(f"{name} must be a numeric matrix: {exc}") from None
    if array.size != shape[0] * shape[1]:
        raise ControllerError(
            f"{name} must have {shape[0]}x{shape[1]} = {shape[0] * shape[1]} entries, got {array.size}"
        )
    array = np.ascontiguousarray(array.reshape(shape))
    if not np.all(np.isfinite(array)):
        raise ControllerError(f"{name} contains NaN or inf")
    return array


@dataclass(frozen=True)
class ControllerGains:
    """A discrete controller ``x+ = A x + B e``, ``u = C x + D e`` in negative feedback.

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, m)
        Inputs by :data:`INPUT_LAYOUTS`: ``[position_error_m]`` (m = 1),
        ``[position_error_m, velocity_error_m_s]`` (m = 2), or for a two-degree-of-freedom
        controller ``[position_error_m, velocity_error_m_s, reference_change_m,
        reference_velocity_m_s]`` (m = 4).
    c : array_like, shape (1, n)
        Output current [A].
    d : array_like, shape (1, m)
    sample_time_s : float
        Sample time the matrices were discretised for [s], > 0.
    revision : int
        Design revision these gains come from (0 when not from a design node).
    source : str
        Where the gains come from, for diagnostics.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    sample_time_s: float
    revision: int = 0
    source: str = "parameters"

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            if a.size == 0:
                a = np.zeros((0, 0))
            else:
                raise ControllerError(f"controller.a must be square, got shape {a.shape}")
        n = a.shape[0]
        d = np.asarray(self.d, dtype=np.float64)
        m = d.size
        if m not in INPUT_LAYOUTS:
            raise ControllerError(
                f"controller.d must have 1, 2 or 4 entries (inputs {_layouts_text()}), got {m} entries"
            )
        object.__setattr__(self, "a", _matrix("controller.a", a, (n, n)))
        object.__setattr__(self, "b", _matrix("controller.b", self.b, (n, m)))
        object.__setattr__(self, "c", _matrix("controller.c", self.c, (1, n)))
        object.__setattr__(self, "d", _matrix("controller.d", d, (1, m)))
        positive_float("controller.sample_time", self.sample_time_s, error=ControllerError)
        object.__setattr__(self, "sample_time_s", float(self.sample_time_s))

    @property
    def n_states(self) -> int:
        return self.a.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.d.shape[1]

    @classmethod
    def from_flat(
        cls,
        a: Sequence[float],
        b: Sequence[float],
        c: Sequence[float],
        d: Sequence[float],
        n_states: int,
        n_inputs: int,
        n_outputs: int,
        sample_time_s: float,
        revision: int = 0,
        source: str = "parameters",
    ) -> "ControllerGains":
        """Rebuild from the row-major flattened ``controller.*`` parameters of the design node."""
        for name, value in (
            ("controller.n_states", n_states),
            ("controller.n_inputs", n_inputs),
            ("controller.n_outputs", n_outputs),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ControllerError(f"{name} must be a non-negative integer, got {value!r}")
        if n_outputs != 1:
            raise ControllerError(f"controller.n_outputs must be 1 (motor current), got {n_outputs}")
        if n_inputs not in INPUT_LAYOUTS:
            raise ControllerError(
                f"controller.n_inputs must be 1, 2 or 4 ({_layouts_text()}), got {n_inputs}"
            )
        n, m = int(n_states), int(n_inputs)
        if n == 0:  # a static gain: leftover state-space entries mean a parameter set of the wrong size
            for name, values in (("controller.a", a), ("controller.b", b), ("controller.c", c)):
                if len(list(values)):
                    raise ControllerError(
                        f"{name} must be empty when controller.n_states is 0, got {len(list(values))} values"
                    )
        return cls(
            a=_matrix("controller.a", list(a), (n, n)) if n else np.zeros((0, 0)),
            b=_matrix("controller.b", list(b), (n, m)) if n else np.zeros((0, m)),
            c=_matrix("controller.c", list(c), (1, n)) if n else np.zeros((1, 0)),
            d=_matrix("controller.d", list(d), (1, m)),
            sample_time_s=sample_time_s,
            revision=revision,
            source=source,
        )

    @classmethod
    def from_design(
        cls, design: Mapping[str, Any], revision: int = 0, source: str = "design_json"
    ) -> "ControllerGains":
        """From a design result dict (``DesignResult.to_dict()`` / ``hls design --json``).

        Uses ``design['controller_discrete']`` with keys ``a, b, c, d, dt``. A
        ``hls_design.design.DesignResult`` is accepted too (through its ``to_dict()``).
        """
        if hasattr(design, "to_dict"):
            design = design.to_dict()
        try:
            disc = design["controller_discrete"]
            a, b, c, d, dt = disc["a"], disc["b"], disc["c"], disc["d"], disc["dt"]
        except (KeyError, TypeError) as exc:
            raise ControllerError(f"design has no controller_discrete.{{a,b,c,d,dt}} ({exc})") from None
        a = np.array(a, dtype=np.float64)
        d = np.array(d, dtype=np.float64).reshape(1, -1)
        n = a.shape[0] if a.ndim == 2 else 0
        return cls(
            a=a.reshape(n, n),
            b=np.array(b, dtype=np.float64).reshape(n, d.shape[1]),
            c=np.array(c, dtype=np.float64).reshape(1, n),
            d=d,
            sample_time_s=dt,
            revision=revision,
            source=source,
        )

    def with_revision(self, revision: int, source: Optional[str] = None) -> "ControllerGains":
        return replace(self, revision=revision, source=self.source if source is None else source)


def gains_from_params(
    flat: Mapping[str, Any], revision: int = 0, source: str = "parameters"
) -> ControllerGains:
    """Rebuild the gains from flattened ``controller.*`` parameters (row-major arrays).

    Raises
    ------
    ControllerConfigError
        A name is missing or unset, or the set is inconsistent (message names it).
    """
    missing = [name for name in CONTROLLER_GAIN_PARAMETERS if flat.get(name) is None]
    if missing:
        raise ControllerConfigError(f"gains incomplete: {', '.join(missing)} not set")
    try:
        return ControllerGains.from_flat(
            a=list(flat["controller.a"]),
            b=list(flat["controller.b"]),
            c=list(flat["controller.c"]),
            d=list(flat["controller.d"]),
            n_states=flat["controller.n_states"],
            n_inputs=flat["controller.n_inputs"],
            n_outputs=flat["controller.n_outputs"],
            sample_time_s=flat["controller.sample_time"],
            revision=revision,
            source=source,
        )
    except ControllerConfigError:
        raise
    except (ControllerError, TypeError) as exc:
        raise ControllerConfigError(str(exc)) from exc


def check_sample_time(gains: ControllerGains, control_period_s: float) -> None:
    """Refuse ``gains`` unless they were discretised for ``control_period_s`` [s].

    Raises
    ------
    SampleTimeMismatch
        Naming both periods and where the gains come from.
    """
    if abs(gains.sample_time_s - control_period_s) > SAMPLE_TIME_RTOL * control_period_s:
        revision = f" (design revision {gains.revision})" if gains.revision else ""
        raise SampleTimeMismatch(
            f"gains from {gains.source}{revision} are discretised for dt = {gains.sample_time_s:g} s, "
            f"but the controller runs at control_period_s = {control_period_s:g} s; refused"
        )
