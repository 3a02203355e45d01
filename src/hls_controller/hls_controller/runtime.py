"""Discrete controller runtime: gains, anti-windup, bumpless switching, reference handling.

No ROS here. :class:`DiscreteController` runs ``C = W·C∞·Q^½`` (or the PID baseline) as a
discrete state-space system through the compiled :mod:`hls_controller.kernel`;
:class:`ControllerRuntime` adds what the controller node needs around it (reference
validation, the bumpless start at the first measured position, hold, reset, counters).

Anti-windup (observer form)
---------------------------
``x+ = A x + B e + L (u_sat - u)``, with ``u = C x + D e + u_ff``. Below the limit the
correction is zero, so the nominal controller runs exactly. At the limit the state evolves
with ``A - L C``. :func:`observer_gain` chooses ``L`` so that the integrator of W (every
mode on or outside the unit circle) is moved onto the slowest stable real zero of the
position-error channel — W's own zero for the paper's weights, where W's PI part then
acts as a plain gain while saturated (tracking time = integral time, Hanus' conditioning
restricted to the integrator) — or to ``exp(-anti_windup_bandwidth_rad_s·dt)`` when the
channel has no such zero. The other modes are left where they are.

Bumpless switch
---------------
When new gains arrive while running, the new state is chosen at the next update as the
most stationary state of the new controller that reproduces the last applied command:
``C x = u_last - D e - u_ff`` exactly, and among those states the one with the least
``||(I - A) x - B e||`` (the new controller's steady state for the current error, in the
least-squares sense), minimum norm if that is still not unique. The first command of the
new controller therefore equals the last applied one.
"""
from __future__ import annotations

import array
import math
from dataclasses import dataclass, field, replace
from typing import Any, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import scipy.linalg as sla

from . import controller_state as cs
from . import kernel
from .errors import ControllerConfigError, ControllerError
from .feedforward import FrictionFeedforward
from .trajectory import ReferenceTrajectory, TrajectoryCursor
from .validation import as_bool, as_choice, finite_float, positive_float

__all__ = [
    "ANTI_WINDUP_MODES", "ControllerGains", "ControllerOptions", "DiscreteController",
    "ControllerRuntime", "RuntimeCounters", "observer_gain", "anti_windup_targets",
    "position_channel_zeros", "bumpless_state",
]

#: Values of the ``anti_windup`` option.
ANTI_WINDUP_MODES = ("observer", "none")
_ANTI_WINDUP_CODES = {"observer": kernel.ANTI_WINDUP_OBSERVER, "none": kernel.ANTI_WINDUP_NONE}


def _matrix(name: str, value: Any, shape: Tuple[int, int]) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ControllerError(f"{name} must be a numeric matrix: {exc}") from None
    if array.size != shape[0] * shape[1]:
        raise ControllerError(f"{name} must have {shape[0]}x{shape[1]} = {shape[0] * shape[1]} "
                              f"entries, got {array.size}")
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
        Inputs ``[position_error_m, velocity_error_m_s]`` (m = 2) or ``[position_error_m]``
        (m = 1).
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
        if m not in (1, 2):
            raise ControllerError(f"controller.d must be 1x1 or 1x2 (inputs [position_error_m"
                                  f"(, velocity_error_m_s)]), got {m} entries")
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
    def from_flat(cls, a: Sequence[float], b: Sequence[float], c: Sequence[float],
                  d: Sequence[float], n_states: int, n_inputs: int, n_outputs: int,
                  sample_time_s: float, revision: int = 0, source: str = "parameters"
                  ) -> "ControllerGains":
        """Rebuild from the row-major flattened ``controller.*`` parameters of the design node."""
        for name, value in (("controller.n_states", n_states), ("controller.n_inputs", n_inputs),
                            ("controller.n_outputs", n_outputs)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ControllerError(f"{name} must be a non-negative integer, got {value!r}")
        if n_outputs != 1:
            raise ControllerError(f"controller.n_outputs must be 1 (motor current), got {n_outputs}")
        if n_inputs not in (1, 2):
            raise ControllerError(f"controller.n_inputs must be 1 or 2, got {n_inputs}")
        n, m = int(n_states), int(n_inputs)
        if n == 0:  # a static gain: leftover state-space entries mean a parameter set of the wrong size
            for name, values in (("controller.a", a), ("controller.b", b), ("controller.c", c)):
                if len(list(values)):
                    raise ControllerError(f"{name} must be empty when controller.n_states is 0, "
                                          f"got {len(list(values))} values")
        return cls(a=_matrix("controller.a", list(a), (n, n)) if n else np.zeros((0, 0)),
                   b=_matrix("controller.b", list(b), (n, m)) if n else np.zeros((0, m)),
                   c=_matrix("controller.c", list(c), (1, n)) if n else np.zeros((1, 0)),
                   d=_matrix("controller.d", list(d), (1, m)),
                   sample_time_s=sample_time_s, revision=revision, source=source)

    @classmethod
    def from_design(cls, design: Mapping[str, Any], revision: int = 0,
                    source: str = "design_json") -> "ControllerGains":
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
        return cls(a=a.reshape(n, n), b=np.array(b, dtype=np.float64).reshape(n, d.shape[1]),
                   c=np.array(c, dtype=np.float64).reshape(1, n), d=d, sample_time_s=dt,
                   revision=revision, source=source)

    def with_revision(self, revision: int, source: Optional[str] = None) -> "ControllerGains":
        return replace(self, revision=revision, source=self.source if source is None else source)


@dataclass(frozen=True)
class ControllerOptions:
    """Runtime options of a :class:`DiscreteController`.

    Parameters
    ----------
    current_limit_a : float
        Symmetric current limit [A], > 0.
    anti_windup : str
        ``observer`` (default) or ``none``.
    anti_windup_bandwidth_rad_s : float
        Modes slower than this are moved to ``-bandwidth`` while the limit is active
        [rad/s], > 0 and below the Nyquist frequency of the gains.
    feedforward : FrictionFeedforward
        Friction feed-forward (off by default).
    """

    current_limit_a: float = 2.0
    anti_windup: str = "observer"
    anti_windup_bandwidth_rad_s: float = 300.0
    feedforward: FrictionFeedforward = field(default_factory=FrictionFeedforward)

    def __post_init__(self) -> None:
        object.__setattr__(self, "current_limit_a",
                           positive_float("current_limit_a", self.current_limit_a))
        as_choice("anti_windup", self.anti_windup, ANTI_WINDUP_MODES)
        object.__setattr__(self, "anti_windup_bandwidth_rad_s",
                           positive_float("anti_windup_bandwidth_rad_s",
                                          self.anti_windup_bandwidth_rad_s))
        if not isinstance(self.feedforward, FrictionFeedforward):
            raise ControllerConfigError("feedforward must be a FrictionFeedforward")

    @property
    def anti_windup_code(self) -> int:
        return _ANTI_WINDUP_CODES[self.anti_windup]


def position_channel_zeros(gains: "ControllerGains") -> np.ndarray:
    """Finite transmission zeros of the position-error channel ``e_pos -> u`` (z-plane).

    Zeros of the Rosenbrock pencil ``[[A - zI, B_p], [C, D_p]]``; for ``D_p != 0`` these are
    the eigenvalues of ``A - B_p C / D_p``, the state matrix of Hanus' conditioned
    controller.

    Returns
    -------
    ndarray, complex, shape (k,)
    """
    n = gains.n_states
    if n == 0:
        return np.zeros(0, dtype=complex)
    pencil = np.zeros((n + 1, n + 1))
    pencil[:n, :n] = gains.a
    pencil[:n, n] = gains.b[:, 0]
    pencil[n, :n] = gains.c[0]
    pencil[n, n] = gains.d[0, 0]
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    values = sla.eigvals(pencil, mass)
    return values[np.isfinite(values)]


def anti_windup_targets(gains: "ControllerGains", bandwidth_rad_s: float) -> List[Tuple[complex, float]]:
    """(mode to move, where to) pairs of the anti-windup rule (see :func:`observer_gain`)."""
    dt = gains.sample_time_s
    floor = math.exp(-bandwidth_rad_s * dt)
    eig = np.linalg.eigvals(gains.a) if gains.n_states else np.zeros(0)
    # Integrators (z = 1 up to rounding) and unstable modes would wind up.
    winding = sorted((z for z in eig if abs(z) >= 1.0 - 1e-9), key=lambda z: -abs(z))
    zeros = position_channel_zeros(gains)
    slow_zeros = sorted((float(z.real) for z in zeros
                         if abs(z.imag) <= 1e-9 and floor < z.real < 1.0 - 1e-9), reverse=True)
    pairs = []
    for k, mode in enumerate(winding):
        target = slow_zeros[k] if k < len(slow_zeros) else floor
        pairs.append((complex(mode), target))
    return pairs


def observer_gain(gains: "ControllerGains", bandwidth_rad_s: float) -> np.ndarray:
    """Anti-windup gain ``L`` of the observer form ``x+ = A x + B e + L (u_sat - u)``.

    Rule: every controller mode on or outside the unit circle (the integrator of W, or of
    the PID) is moved, while the limit is active, onto the slowest stable real zero of the
    position-error channel that is slower than ``bandwidth_rad_s``; when there is none, to
    ``exp(-bandwidth·dt)``. All other modes are kept. For ``W = k (s + w_z)/(s (τs + 1))``
    the zero is W's own ``-w_z``: while saturated, the PI part of W cancels to a gain and
    stops integrating — the classic tracking time ``Tt = Ti`` of PI anti-windup
    (Hanus' conditioning, applied to the integrator only, because the other zeros of a
    Tustin controller sit at z = -1 and would not be a stable tracking dynamics).

    The gain is built one mode at a time: for a simple eigenvalue λ with right
    eigenvector v, ``L_k = (λ - μ) v / (C v)`` moves λ to μ and leaves every other
    eigenvalue in place (the left eigenvectors of the others are orthogonal to v).

    Parameters
    ----------
    gains : ControllerGains
    bandwidth_rad_s : float
        Fallback tracking rate [rad/s], ``bandwidth·dt < π``.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ControllerError
        If a mode to move is not observable from the controller output, or the placement
        does not give the requested eigenvalues.
    """
    n = gains.n_states
    dt = gains.sample_time_s
    if n == 0:
        return np.zeros(0)
    if bandwidth_rad_s * dt >= math.pi:
        raise ControllerError(f"anti_windup_bandwidth_rad_s = {bandwidth_rad_s:g} is above the "
                              f"Nyquist frequency {math.pi / dt:g} rad/s")
    pairs = anti_windup_targets(gains, bandwidth_rad_s)
    work = gains.a.astype(np.complex128)
    c_row = gains.c[0].astype(np.complex128)
    gain = np.zeros(n, dtype=np.complex128)
    for mode, target in pairs:
        values, vectors = np.linalg.eig(work)
        k = int(np.argmin(np.abs(values - mode)))
        v = vectors[:, k]
        cv = complex(c_row @ v)
        if abs(cv) <= 1e-10 * np.linalg.norm(c_row) * np.linalg.norm(v):
            raise ControllerError(
                f"anti_windup: controller mode z = {mode:.6g} is not observable from the "
                f"controller output and cannot be moved; use anti_windup: none or a minimal "
                f"realisation")
        step = (values[k] - target) * v / cv
        gain += step
        work = work - np.outer(step, c_row)
    if np.max(np.abs(gain.imag)) > 1e-6 * max(1.0, np.max(np.abs(gain.real))):
        raise ControllerError("anti_windup: observer gain is not real; placement failed")
    l_aw = np.ascontiguousarray(gain.real)
    placed = np.abs(np.linalg.eigvals(gains.a - np.outer(l_aw, gains.c[0])))
    if placed.size and placed.max() >= 1.0:
        raise ControllerError(f"anti_windup: placement left |z| = {placed.max():.9g} >= 1")
    return l_aw


def bumpless_state(gains: ControllerGains, error: np.ndarray, output_a: float) -> np.ndarray:
    """State of ``gains`` whose output for ``error`` is ``output_a`` (see module docstring).

    Parameters
    ----------
    gains : ControllerGains
    error : ndarray, shape (m,)
        Controller input of the switching update.
    output_a : float
        Required ``C x + D e`` [A].

    Returns
    -------
    ndarray, shape (n,)
    """
    n = gains.n_states
    if n == 0:
        return np.zeros(0)
    c = gains.c[0]
    required = output_a - float(gains.d[0] @ error)
    c_norm2 = float(c @ c)
    if c_norm2 == 0.0:
        # The output does not depend on the state: any state gives the same jump.
        x_particular = np.zeros(n)
    else:
        x_particular = c * (required / c_norm2)
    # Null space of c: x = x_particular + N z keeps C x fixed for every z.
    _, _, vt = np.linalg.svd(c.reshape(1, n))
    null_space = vt[1:].T if c_norm2 != 0.0 else np.eye(n)
    stationarity = np.eye(n) - gains.a
    rhs = gains.b @ error - stationarity @ x_particular
    z, *_ = np.linalg.lstsq(stationarity @ null_space, rhs, rcond=None)
    return np.ascontiguousarray(x_particular + null_space @ z)


class DiscreteController:
    """One controller instance running on the compiled kernel.

    Parameters
    ----------
    gains : ControllerGains
    options : ControllerOptions, optional

    Notes
    -----
    :meth:`update` is the hot path: it does no allocation in Python beyond the float
    results. :meth:`switch_gains` takes effect at the next :meth:`update`, where the error
    of that update is known and the switch can be made exactly bumpless.
    """

    def __init__(self, gains: ControllerGains, options: Optional[ControllerOptions] = None) -> None:
        self._options = options or ControllerOptions()
        self._pending: Optional[Tuple[ControllerGains, bool, np.ndarray]] = None
        self._install(gains, self._anti_windup_gain(gains))
        self._state = np.zeros(gains.n_states)
        self.last_command_a = 0.0
        # numba loads the kernel from its cache at the first call (~0.1 s): here, on scratch
        # arrays, rather than in the first control period after the gains arrive.
        kernel.controller_step(np.zeros(gains.n_states), gains.a, gains.b, gains.c, gains.d,
                               self._l_aw, np.zeros(gains.n_inputs), self._ff, 0.0, self._limit,
                               self._aw_code)

    # -- configuration ------------------------------------------------------------------
    def _anti_windup_gain(self, gains: ControllerGains) -> np.ndarray:
        if self._options.anti_windup == "observer":
            return observer_gain(gains, self._options.anti_windup_bandwidth_rad_s)
        return np.zeros(gains.n_states)

    def _install(self, gains: ControllerGains, l_aw: np.ndarray) -> None:
        self._gains = gains
        self._l_aw = l_aw
        self._ff = self._options.feedforward.to_array()
        self._aw_code = self._options.anti_windup_code
        self._limit = self._options.current_limit_a

    @property
    def gains(self) -> ControllerGains:
        """The gains in force (not a pending switch)."""
        return self._gains

    @property
    def latest_gains(self) -> ControllerGains:
        """The gains of a pending switch if there is one, else the gains in force."""
        return self._gains if self._pending is None else self._pending[0]

    @property
    def options(self) -> ControllerOptions:
        return self._options

    @property
    def anti_windup_gain(self) -> np.ndarray:
        """``L`` of the observer form, shape (n,) (zeros with ``anti_windup: none``)."""
        return self._l_aw.copy()

    @property
    def state(self) -> np.ndarray:
        """Copy of the controller state, shape (n,)."""
        return self._state.copy()

    @property
    def n_inputs(self) -> int:
        return self._gains.n_inputs if self._pending is None else self._pending[0].n_inputs

    @property
    def switch_pending(self) -> bool:
        return self._pending is not None

    def set_options(self, options: ControllerOptions) -> None:
        """Change limit, anti-windup or feed-forward; the state is kept.

        Raises
        ------
        ControllerError
            If the anti-windup gain cannot be built for the current gains; nothing changes.
        """
        old = self._options
        self._options = options
        try:
            l_aw = self._anti_windup_gain(self._gains)
            if self._pending is not None:
                self._pending = self._pending[:2] + (self._anti_windup_gain(self._pending[0]),)
        except ControllerError:
            self._options = old
            raise
        self._install(self._gains, l_aw)

    def switch_gains(self, gains: ControllerGains, bumpless: bool = True) -> None:
        """Use ``gains`` from the next update on.

        With ``bumpless`` the new state reproduces the last applied command (see module
        docstring); without it the new state starts at zero.

        Raises
        ------
        ControllerError
            If the anti-windup gain cannot be built for ``gains``; the old gains stay.
        """
        self._pending = (gains, bumpless, self._anti_windup_gain(gains))

    def set_state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self._gains.n_states,) or not np.all(np.isfinite(x)):
            raise ControllerError(f"controller state must be {self._gains.n_states} finite values")
        self._state[:] = x

    def reset(self) -> None:
        """Zero state and last command; a pending switch is applied without transfer."""
        if self._pending is not None:
            self._install(self._pending[0], self._pending[2])
            self._pending = None
        self._state = np.zeros(self._gains.n_states)
        self.last_command_a = 0.0

    def initialise_for(self, error: np.ndarray, reference_velocity_m_s: float,
                       command_a: float) -> None:
        """Set the state so that the next :meth:`update` with ``error`` outputs ``command_a``."""
        u_ff = kernel.friction_feedforward(reference_velocity_m_s, float(error[0]), self._ff)
        self._state = bumpless_state(self._gains, error, command_a - u_ff)

    # -- hot path -----------------------------------------------------------------------
    def update(self, error: np.ndarray, reference_velocity_m_s: float = 0.0
               ) -> Tuple[float, float, float]:
        """Advance one sample.

        Parameters
        ----------
        error : ndarray, shape (n_inputs,), float64
            ``[r - y, r_vel - y_vel]`` or ``[r - y]`` [m, m/s].
        reference_velocity_m_s : float
            Used by the friction feed-forward only [m/s].

        Returns
        -------
        u_unsat, u_sat, u_ff : float
            Command before/after the limit and its feed-forward part [A].
        """
        if self._pending is not None:
            gains, bumpless, l_aw = self._pending
            self._pending = None
            self._install(gains, l_aw)
            if bumpless:
                self.initialise_for(error, reference_velocity_m_s, self.last_command_a)
            else:
                self._state = np.zeros(gains.n_states)
        g = self._gains
        u_unsat, u_sat, u_ff = kernel.controller_step(
            self._state, g.a, g.b, g.c, g.d, self._l_aw, error, self._ff,
            reference_velocity_m_s, self._limit, self._aw_code)
        self.last_command_a = u_sat
        return u_unsat, u_sat, u_ff


@dataclass
class RuntimeCounters:
    """What the controller node reports in its diagnostics."""

    updates: int = 0
    saturated_updates: int = 0
    no_gains_updates: int = 0
    measurement_faults: int = 0
    rejected_references: int = 0
    ignored_while_holding: int = 0
    switches: int = 0


class ControllerRuntime:
    """Everything the controller node does per message, without ROS.

    Parameters
    ----------
    options : ControllerOptions
    travel_min_m, travel_max_m : float
        Valid position references [m].
    use_reference_velocity : bool
        Use received reference velocities in the velocity error; when false (or none was
        received) the velocity error is ``-y_vel``.
    bumpless : bool
        Bumpless transfer on gain changes (false: the new controller starts at zero state).

    Notes
    -----
    Before any valid reference arrives, the reference is the first measured position, so
    the table holds where it is (no jump to 0 m). ``hold(True)`` freezes the reference in
    use (velocity 0) and ignores incoming references until ``hold(False)``; the next
    reference received after that applies. ``reset()`` zeroes the controller state and
    forgets the reference, so the next measurement is held again.

    A trajectory (:meth:`set_trajectory`) is evaluated at each measurement stamp in
    :meth:`step` and replaces any Float64 reference; a later :meth:`set_reference` cancels
    it, and so do ``hold(True)`` (which freezes the value last used) and ``reset()``.
    While a trajectory is active, separate velocity references are ignored: the trajectory
    gives the velocity.
    """

    def __init__(self, options: Optional[ControllerOptions] = None, travel_min_m: float = 0.0,
                 travel_max_m: float = 0.1, use_reference_velocity: bool = True,
                 bumpless: bool = True) -> None:
        self._options = options or ControllerOptions()
        self.set_travel(travel_min_m, travel_max_m)
        self.use_reference_velocity = as_bool("use_reference_velocity", use_reference_velocity)
        self.bumpless = as_bool("bumpless", bumpless)
        self._controller: Optional[DiscreteController] = None
        self._error = np.zeros(2)
        self._error1 = np.zeros(1)
        self.counters = RuntimeCounters()
        # array.array so the node can hand it to Float64MultiArray.data without a copy.
        self.row = array.array("d", bytes(8 * len(cs.FIELDS)))
        self.holding = False
        self._reference: Optional[float] = None
        self._reference_velocity = 0.0
        self._last_command = 0.0
        self._cursor: Optional[TrajectoryCursor] = None
        # Start of the active trajectory in the stamp time base [s]; None until the first
        # measurement after a zero-stamp trajectory arrived.
        self._trajectory_start: Optional[float] = None

    # -- configuration ------------------------------------------------------------------
    def set_travel(self, travel_min_m: float, travel_max_m: float) -> None:
        lo = finite_float("travel_min_m", travel_min_m)
        hi = finite_float("travel_max_m", travel_max_m)
        if lo >= hi:
            raise ControllerConfigError(f"travel_min_m ({lo:g}) must be < travel_max_m ({hi:g})")
        self.travel_min_m, self.travel_max_m = lo, hi

    @property
    def options(self) -> ControllerOptions:
        return self._options

    def set_options(self, options: ControllerOptions) -> None:
        if self._controller is not None:
            self._controller.set_options(options)
        self._options = options

    @property
    def gains(self) -> Optional[ControllerGains]:
        """The latest accepted gains (switched in at the next update), or None."""
        return None if self._controller is None else self._controller.latest_gains

    @property
    def has_gains(self) -> bool:
        return self._controller is not None

    @property
    def controller(self) -> Optional[DiscreteController]:
        return self._controller

    def set_gains(self, gains: ControllerGains) -> None:
        """Install ``gains``; switched at the next update, bumpless unless disabled.

        Gains that arrive before the first update start from the zero state (as the offline
        closed loop does). Gains that arrive while the runtime has been commanding 0 A for
        lack of gains start bumpless from 0 A.
        """
        if self._controller is None:
            controller = DiscreteController(gains, self._options)
            if self.counters.updates > 0:
                controller.last_command_a = self._last_command
                controller.switch_gains(gains, bumpless=True)
            self._controller = controller
        else:
            self._controller.switch_gains(gains, bumpless=self.bumpless)
        self.counters.switches += 1

    def clear_gains(self) -> None:
        self._controller = None

    # -- references ---------------------------------------------------------------------
    @property
    def reference_m(self) -> Optional[float]:
        return self._reference

    @property
    def reference_velocity_m_s(self) -> float:
        return self._reference_velocity

    def set_reference(self, reference_m: float) -> Optional[str]:
        """Take a position reference [m]; returns ``None`` or why it was rejected."""
        if not math.isfinite(reference_m) or not (
                self.travel_min_m <= reference_m <= self.travel_max_m):
            self.counters.rejected_references += 1
            # A moving velocity reference without its position would make the table creep.
            self._reference_velocity = 0.0
            kept = "none yet" if self._reference is None else f"{self._reference:.9g} m"
            return (f"reference {reference_m!r} m rejected (must be finite and within "
                    f"[{self.travel_min_m:g}, {self.travel_max_m:g}] m); keeping {kept}")
        if self.holding:
            self.counters.ignored_while_holding += 1
            return None
        if self._cursor is not None:
            # The trajectory's velocity belongs to it, not to this position.
            self._cursor = None
            self._reference_velocity = 0.0
        self._reference = reference_m
        return None

    @property
    def trajectory(self) -> Optional[ReferenceTrajectory]:
        """The trajectory in use, or None (Float64 references or holding)."""
        return None if self._cursor is None else self._cursor.trajectory

    def set_trajectory(self, trajectory: ReferenceTrajectory) -> Optional[str]:
        """Follow ``trajectory`` from the next update on; returns ``None`` or why it was rejected.

        ``trajectory`` is validated against the travel in force (it may have been built
        for another one); a rejected trajectory leaves the reference in use unchanged.
        """
        if not isinstance(trajectory, ReferenceTrajectory):
            raise TypeError(f"trajectory must be a ReferenceTrajectory, got {type(trajectory).__name__}")
        lo, hi = self.travel_min_m, self.travel_max_m
        for i, p in enumerate(trajectory.positions_m):
            if not lo <= p <= hi:
                self.counters.rejected_references += 1
                return (f"trajectory rejected: points[{i}] position {p!r} m is outside the travel "
                        f"[{lo:g}, {hi:g}] m; keeping {self._describe_reference()}")
        if self.holding:
            self.counters.ignored_while_holding += 1
            return None
        self._cursor = TrajectoryCursor(trajectory)
        self._trajectory_start = (None if trajectory.starts_at_next_measurement
                                  else trajectory.start_time_s)
        return None

    def _describe_reference(self) -> str:
        if self._cursor is not None:
            return f"the trajectory of {self._cursor.trajectory.n_points} points"
        return "none yet" if self._reference is None else f"{self._reference:.9g} m"

    def set_reference_velocity(self, reference_velocity_m_s: float) -> Optional[str]:
        """Take a velocity reference [m/s]; returns ``None`` or why it was rejected."""
        if not math.isfinite(reference_velocity_m_s):
            self.counters.rejected_references += 1
            return (f"reference velocity {reference_velocity_m_s!r} m/s rejected (not finite); "
                    f"keeping {self._reference_velocity:.9g} m/s")
        if self.holding or not self.use_reference_velocity or self._cursor is not None:
            return None
        self._reference_velocity = reference_velocity_m_s
        return None

    def hold(self, on: bool) -> None:
        """Freeze (true) or release (false) the reference in use."""
        self.holding = bool(on)
        if self.holding:
            # Freeze the value the trajectory gave last (set by step()).
            self._cursor = None
            self._reference_velocity = 0.0

    def reset(self) -> None:
        """Zero the controller state and the command; hold the next measured position."""
        if self._controller is not None:
            self._controller.reset()
        self._cursor = None
        self._reference = None
        self._reference_velocity = 0.0
        self._last_command = 0.0

    def initialise_command(self, command_a: float) -> None:
        """Make the next update continue bumplessly from ``command_a`` (e.g. 0 A after a watchdog stop)."""
        self._last_command = command_a
        if self._controller is not None:
            self._controller.last_command_a = command_a
            self._controller.switch_gains(self._controller.latest_gains, bumpless=True)

    # -- hot path -----------------------------------------------------------------------
    def step(self, stamp_s: float, position_m: float, velocity_m_s: float) -> float:
        """One update for one measurement; fills :attr:`row` and returns the command [A].

        A non-finite measurement does not advance the controller: the last command is
        held and counted as a fault.
        """
        row = self.row
        counters = self.counters
        counters.updates += 1
        cursor = self._cursor
        if cursor is not None:
            start = self._trajectory_start
            if start is None:
                start = self._trajectory_start = stamp_s
            # A zero start is the stamps' own origin: no subtraction, no rounding.
            r_traj, rv_traj = cursor.evaluate(stamp_s - start if start != 0.0 else stamp_s)
            self._reference = r_traj
            self._reference_velocity = rv_traj if self.use_reference_velocity else 0.0
        elif self._reference is None and math.isfinite(position_m):
            self._reference = min(max(position_m, self.travel_min_m), self.travel_max_m)
        r = self._reference if self._reference is not None else math.nan
        rv = self._reference_velocity
        e_pos = r - position_m
        e_vel = rv - velocity_m_s
        row[cs.STAMP_S] = stamp_s
        row[cs.REFERENCE_M] = r
        row[cs.REFERENCE_VELOCITY_M_S] = rv
        row[cs.POSITION_ERROR_M] = e_pos
        row[cs.VELOCITY_ERROR_M_S] = e_vel
        controller = self._controller
        if controller is None:
            counters.no_gains_updates += 1
            u_unsat = u_sat = u_ff = 0.0
            revision = -1.0
        else:
            revision = float(controller.gains.revision)
            two_inputs = controller.n_inputs == 2
            if not (math.isfinite(e_pos) and (math.isfinite(e_vel) or not two_inputs)):
                counters.measurement_faults += 1
                u_sat = self._last_command
                u_unsat, u_ff = u_sat, 0.0
            else:
                if two_inputs:
                    error = self._error
                    error[1] = e_vel
                else:
                    error = self._error1
                error[0] = e_pos
                u_unsat, u_sat, u_ff = controller.update(error, rv)
                revision = float(controller.gains.revision)
        saturated = u_sat != u_unsat
        if saturated:
            counters.saturated_updates += 1
        row[cs.COMMAND_UNSATURATED_A] = u_unsat
        row[cs.COMMAND_A] = u_sat
        row[cs.SATURATED] = 1.0 if saturated else 0.0
        row[cs.FEEDFORWARD_A] = u_ff
        row[cs.DESIGN_REVISION] = revision
        self._last_command = u_sat
        return u_sat
