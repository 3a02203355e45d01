"""One discrete controller on the compiled kernel: options, bumpless gain switching, the update.

No ROS here. :class:`DiscreteController` runs ``C = W·C∞·Q^½`` (or the PID baseline) as a
discrete state-space system through :mod:`hls_controller.kernel`, with the observer
anti-windup of :mod:`hls_controller.anti_windup`, the friction feed-forward of
:mod:`hls_controller.feedforward` and the hybrid integrator of
:mod:`hls_controller.hybrid_integrator`.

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

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from . import kernel
from .anti_windup import ANTI_WINDUP_CODES, ANTI_WINDUP_MODES, observer_gain
from .errors import ControllerConfigError, ControllerError
from .feedforward import FrictionFeedforward
from .gains import ControllerGains
from .hybrid_integrator import HybridIntegrator, clear_state
from .validation import as_choice, positive_float

__all__ = ["ControllerOptions", "DiscreteController", "bumpless_state"]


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
    hybrid_integrator : HybridIntegrator
        Integral action that does not hunt against stiction (off by default).
    """

    current_limit_a: float = 2.0
    anti_windup: str = "observer"
    anti_windup_bandwidth_rad_s: float = 300.0
    feedforward: FrictionFeedforward = field(default_factory=FrictionFeedforward)
    hybrid_integrator: HybridIntegrator = field(default_factory=HybridIntegrator)

    def __post_init__(self) -> None:
        object.__setattr__(self, "current_limit_a", positive_float("current_limit_a", self.current_limit_a))
        as_choice("anti_windup", self.anti_windup, ANTI_WINDUP_MODES)
        object.__setattr__(
            self,
            "anti_windup_bandwidth_rad_s",
            positive_float("anti_windup_bandwidth_rad_s", self.anti_windup_bandwidth_rad_s),
        )
        if not isinstance(self.feedforward, FrictionFeedforward):
            raise ControllerConfigError("feedforward must be a FrictionFeedforward")
        if not isinstance(self.hybrid_integrator, HybridIntegrator):
            raise ControllerConfigError("hybrid_integrator must be a HybridIntegrator")

    @property
    def anti_windup_code(self) -> int:
        return ANTI_WINDUP_CODES[self.anti_windup]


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
        self._pending: Optional[Tuple[ControllerGains, bool, np.ndarray, np.ndarray]] = None
        self._install(gains, *self._derived(gains))
        self._state = np.zeros(gains.n_states)
        self.last_command_a = 0.0
        # numba loads the kernel from its cache at the first call (~0.1 s): here, on scratch
        # arrays, rather than in the first control period after the gains arrive.
        kernel.controller_step(
            np.zeros(gains.n_states),
            gains.a,
            gains.b,
            gains.c,
            gains.d,
            self._l_aw,
            np.zeros(gains.n_inputs),
            self._ff,
            0.0,
            self._limit,
            self._aw_code,
            0.0,
            0.0,
            self._hybrid.copy(),
        )

    # -- configuration ------------------------------------------------------------------
    def _anti_windup_gain(self, gains: ControllerGains) -> np.ndarray:
        if self._options.anti_windup == "observer":
            return observer_gain(gains, self._options.anti_windup_bandwidth_rad_s)
        return np.zeros(gains.n_states)

    def _derived(self, gains: ControllerGains) -> Tuple[np.ndarray, np.ndarray]:
        """``(L, hybrid vector)`` of ``gains`` under the options in force.

        Raises
        ------
        ControllerError
            The anti-windup gain cannot be built, or the hybrid integrator is on and the
            gains have no integrator.
        """
        return self._anti_windup_gain(gains), self._options.hybrid_integrator.vector(gains)

    def _install(self, gains: ControllerGains, l_aw: np.ndarray, hybrid: np.ndarray) -> None:
        self._gains = gains
        self._l_aw = l_aw
        self._hybrid = hybrid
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
    def hybrid_vector(self) -> np.ndarray:
        """The hybrid integrator's packed vector in force (its state live; do not modify)."""
        return self._hybrid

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

    def kernel_arguments(
        self,
    ) -> Tuple[
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        float,
        int,
        np.ndarray,
    ]:
        """``(x, a, b, c, d, l_aw, ff, current_limit_a, anti_windup_code, hybrid)`` of the
        gains in force, as :func:`~hls_controller.kernel.controller_step_into` takes them;
        ``x`` and ``hybrid`` are live (advanced in place by whoever steps them: the compiled
        loop)."""
        g = self._gains
        return (
            self._state,
            g.a,
            g.b,
            g.c,
            g.d,
            self._l_aw,
            self._ff,
            self._limit,
            self._aw_code,
            self._hybrid,
        )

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
            derived = self._derived(self._gains)
            if self._pending is not None:
                self._pending = self._pending[:2] + self._derived(self._pending[0])
        except ControllerError:
            self._options = old
            raise
        if options.hybrid_integrator == old.hybrid_integrator:
            derived = (derived[0], self._hybrid)  # the integrator keeps its own state
        self._install(self._gains, *derived)

    def switch_gains(self, gains: ControllerGains, bumpless: bool = True) -> None:
        """Use ``gains`` from the next update on.

        With ``bumpless`` the new state reproduces the last applied command (see module
        docstring); without it the new state starts at zero.

        Raises
        ------
        ControllerError
            If the anti-windup gain cannot be built for ``gains``, or the hybrid integrator
            is on and ``gains`` have no integrator; the old gains stay.
        """
        self._pending = (gains, bumpless, *self._derived(gains))

    def set_state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self._gains.n_states,) or not np.all(np.isfinite(x)):
            raise ControllerError(f"controller state must be {self._gains.n_states} finite values")
        self._state[:] = x

    def reset(self) -> None:
        """Zero state and last command; a pending switch is applied without transfer."""
        if self._pending is not None:
            self._install(self._pending[0], *self._pending[2:])
            self._pending = None
        self._state = np.zeros(self._gains.n_states)
        clear_state(self._hybrid)
        self.last_command_a = 0.0

    def initialise_for(self, error: np.ndarray, reference_velocity_m_s: float, command_a: float) -> None:
        """Set the state so that the next :meth:`update` with ``error`` outputs ``command_a``."""
        u_ff = kernel.friction_feedforward(reference_velocity_m_s, float(error[0]), self._ff)
        self._state = bumpless_state(self._gains, error, command_a - u_ff)

    def apply_pending_switch(self, error: np.ndarray, reference_velocity_m_s: float) -> None:
        """Install a pending switch for an update with ``error`` (see :meth:`update`); none
        pending: nothing changes. Bumpless: the new state reproduces :attr:`last_command_a`."""
        if self._pending is None:
            return
        gains, bumpless, l_aw, hybrid = self._pending
        self._pending = None
        self._install(gains, l_aw, hybrid)
        if bumpless:
            self.initialise_for(error, reference_velocity_m_s, self.last_command_a)
        else:
            self._state = np.zeros(gains.n_states)

    # -- hot path -----------------------------------------------------------------------
    def update(
        self,
        error: np.ndarray,
        reference_velocity_m_s: float = 0.0,
        position_m: float = math.nan,
        reference_m: float = math.nan,
    ) -> Tuple[float, float, float]:
        """Advance one sample.

        Parameters
        ----------
        error : ndarray, shape (n_inputs,), float64
            ``[r - y, r_vel - y_vel]`` or ``[r - y]`` [m, m/s].
        reference_velocity_m_s : float
            Used by the friction feed-forward and the hybrid integrator [m/s].
        position_m, reference_m : float
            The encoder reading and the reference [m], for the hybrid integrator (NaN: it
            sees no standstill).

        Returns
        -------
        u_unsat, u_sat, u_ff : float
            Command before/after the limit and its feed-forward part [A].
        """
        self.apply_pending_switch(error, reference_velocity_m_s)
        g = self._gains
        u_unsat, u_sat, u_ff = kernel.controller_step(
            self._state,
            g.a,
            g.b,
            g.c,
            g.d,
            self._l_aw,
            error,
            self._ff,
            reference_velocity_m_s,
            self._limit,
            self._aw_code,
            position_m,
            reference_m,
            self._hybrid,
        )
        self.last_command_a = u_sat
        return u_unsat, u_sat, u_ff
