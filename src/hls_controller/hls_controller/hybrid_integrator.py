"""Integral action that does not hunt against stiction: a hybrid integrator around ``C = W·C∞·Q^½``.

No ROS here. Off by default (the paper's linear controller); the ``robust`` case turns it on.

Why
---
A loop with integral action on a mass with Stribeck friction (``Fs > Fc``) has a stick-slip
limit cycle, *hunting*, for every stabilising set of linear gains (Armstrong-Hélouvry & Amin,
Automatica 32(5), 1996): stuck short of the target, the integrator winds the force up to
``Fs``; the table breaks away, the friction drops to ``Fc``, and the excess ``Fs - Fc``
carries it a distance of about ``(Fs - Fc)/k`` (``k`` the loop's stiffness, about 10⁷ N/m
for Case 2: 5–12 µm over the friction box), past the target, where it sticks again. No choice
of loop-shaping weights removes that; the integral action itself must change (Beerens et al.,
IEEE TCST 2021; Bisoffi et al., Annu. Rev. Control 2020). Industrial drives ship the same as
parameters: a dead band of position deviation, standstill stiction compensation.

The integrator mode
-------------------
W's ``1/s`` is an eigenvalue 1 of the discrete controller's ``A`` (Tustin maps ``s = 0`` to
``z = 1``). With ``v`` its right and ``w`` its left eigenvector (``A v = v``, ``wᵀA = wᵀ``,
``wᵀv = 1``) the integrator's coordinate ``ξ = wᵀx`` obeys

    ξ⁺ = ξ + wᵀB e + wᵀL (u_sat - u)

whatever the other modes do, and adds ``(C v) ξ`` to the command; ``x ← x + v (ξ' - ξ)``
changes the integral action alone. ``ξ₀``, the value at which the integral action holds no
force at rest, is 0 for the error-only layouts; a two-degree-of-freedom controller also sees
the reference, and ``ξ₀ = -g·[r - r0, r_vel] / (C v)`` with ``g`` the DC gain of its other
modes from those inputs.

Rules, per update (``e = r - y`` of the encoder)
-------------------------------------------------
* **Standstill**: the encoder reading stays within ``standstill_band_m`` of where it last
  moved for ``standstill_time_s``.
* **In position** (freeze): at standstill with ``|e| <= in_position_window_m`` while the
  reference rests, ``ξ`` is held (``ξ⁺ = ξ``) until ``|e| > release_window_m`` (a hysteresis of
  at least one encoder count) or the reference moves. The table rests anywhere in the window.
* **Zero-crossing reset** (Beerens et al.): when ``e`` changes sign while the reference rests,
  ``ξ ← ξ₀``: the integral force built up to break away no longer pushes the table past the
  target.
* **Breakaway ramp**: at standstill outside the window, and ``holdoff_s`` after the last jump
  of the reference (a 2-DOF controller's reference model is still moving then), ``ξ`` grows so
  that the command ramps at ``breakaway_ramp_a_per_s`` toward the error: the table breaks
  away within ``(Fs - F)/rate`` instead of the seconds the linear integrator of W takes near
  the target (its corner is at 2 rad/s). With ``tracking`` also while the reference moves.
* **Breakaway brake**: the first update that sees the encoder move more than
  ``breakaway_step_m`` in one period after a ramp (gross sliding; a pre-sliding contact
  creeps by counts under the ramp, LuGre's bristles) commands
  ``-sgn(motion)·breakaway_brake_a`` for one period, then ``ξ ← ξ₀``. The brake stops the
  table; chosen below the lowest static friction, it cannot push a stopped table back. A
  breakaway then travels about ``(Fs - Fc)/Fv · Ts`` (0.1–2.4 µm at 10 kHz over the box)
  instead of ``(Fs - Fc)/k``: the final approach is a few such nudges (van de Wouw & Leine's
  impulsive control, with the impulse's height found by the ramp). The cost: a nudge's size
  grows with the control period, and ±1 µm needs ``(Fs - Fc)/Fv · Ts`` below about 1 µm.

Switching the integrator on or off while running is bumpless: it leaves ``x`` as it is, and
its own state starts afresh. Its parameters are the ``hybrid_integrator.*`` block of
``config/controller_node.yaml``.

Packed vector
-------------
The compiled loops get one float64 vector (:meth:`HybridIntegrator.vector`): the options in
periods and amperes (``HI_*``), the integrator's own state (``HS_*``), then ``v`` (n), ``w``
(n) and ``g`` (m).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Tuple

import numpy as np
from numba import njit

from .errors import ControllerConfigError, ControllerError
from .validation import as_bool, finite_float

__all__ = [
    "HybridIntegrator",
    "integrator_mode",
    "hybrid_prepare",
    "hybrid_finish",
    "hybrid_shift_command",
    "clear_state",
    "mode_name",
    "counts",
    "MODE_LINEAR",
    "MODE_IN_POSITION",
    "MODE_RAMP",
    "MODE_BRAKE",
    "MODE_NAMES",
]

PREFIX = "hybrid_integrator."

# -- options (written by HybridIntegrator.vector) --------------------------------------------
HI_ENABLED = 0
HI_IN_POSITION_WINDOW_M = 1
HI_RELEASE_WINDOW_M = 2
HI_STANDSTILL_PERIODS = 3
HI_STANDSTILL_BAND_M = 4
HI_RESET_ON_ZERO_CROSSING = 5
HI_RAMP_A_PER_PERIOD = 6
HI_BRAKE_A = 7
HI_HOLDOFF_PERIODS = 8
HI_TRACKING = 9
HI_OUTPUT_PER_XI = 10  # C v [A per unit of ξ]
HI_N_STATES = 11
HI_N_INPUTS = 12
HI_BREAKAWAY_STEP_M = 13
# -- the integrator's own state (zero at the start) ---------------------------------------------
HS_FROZEN = 14
HS_ANCHOR_M = 15  # the encoder reading where the table last moved (NaN: none yet)
HS_STILL_PERIODS = 16
HS_MODE = 17  # MODE_* of the last update
HS_BRAKE_RELEASE = 18  # 1: the next update sets ξ to ξ₀ (after a brake)
HS_SINCE_JUMP_PERIODS = 19
HS_PREVIOUS_ERROR_M = 20
HS_PREVIOUS_REFERENCE_M = 21  # NaN: none yet
HS_BRAKE_COMMAND_A = 22
HS_RAMPED = 23  # 1: the ramp has acted since the last brake, hold or jump
HS_PREVIOUS_POSITION_M = 24  # NaN: none yet
# counters since the state was cleared
HS_RESETS = 25
HS_BREAKAWAYS = 26
HS_FREEZES = 27
HEADER_SIZE = 28
STATE_FIELDS = (
    HS_FROZEN,
    HS_STILL_PERIODS,
    HS_MODE,
    HS_BRAKE_RELEASE,
    HS_SINCE_JUMP_PERIODS,
    HS_PREVIOUS_ERROR_M,
    HS_BRAKE_COMMAND_A,
    HS_RAMPED,
    HS_RESETS,
    HS_BREAKAWAYS,
    HS_FREEZES,
)

#: Modes of an update, as ``HS_MODE`` holds them.
MODE_LINEAR = 0
MODE_IN_POSITION = 1
MODE_RAMP = 2
MODE_BRAKE = 3
MODE_NAMES = ("linear", "in_position", "ramp", "brake")

#: An eigenvalue of A this close to 1 is W's integrator.
INTEGRATOR_TOLERANCE = 1e-8


@dataclass(frozen=True)
class HybridIntegrator:
    """The ``hybrid_integrator.*`` parameters (module docstring for the rules).

    Parameters
    ----------
    enabled : bool
    in_position_window_m : float
        ``|e|`` at standstill within which the integrator is held [m], > 0.
    release_window_m : float
        ``|e|`` beyond which a held integrator runs again [m], > ``in_position_window_m``.
    standstill_time_s : float
        How long the encoder must stay still to count as standstill [s], > 0.
    standstill_band_m : float
        Changes of the encoder reading within this band count as still [m], >= 0 (half a
        count: any count is motion; more with a noisy encoder).
    reset_on_zero_crossing : bool
    breakaway_ramp_a_per_s : float
        Ramp of the command at standstill outside the window [A/s], >= 0 (0: no ramp).
    breakaway_brake_a : float
        Counter-command for one period at breakaway [A], >= 0 (0: no brake). Keep its force
        below the lowest static friction expected.
    breakaway_step_m : float
        The encoder moving more than this in one period after a ramp is a breakaway [m],
        > 0: gross sliding, not the creep of a pre-sliding contact under the ramp.
    holdoff_s : float
        After a jump of the reference the ramp waits this long [s], >= 0.
    tracking : bool
        Ramp and brake while the reference moves too.
    """

    enabled: bool = False
    in_position_window_m: float = 0.8e-6
    release_window_m: float = 0.9e-6
    standstill_time_s: float = 0.5e-3
    standstill_band_m: float = 0.05e-6
    reset_on_zero_crossing: bool = True
    breakaway_ramp_a_per_s: float = 375.0
    breakaway_brake_a: float = 0.15
    breakaway_step_m: float = 0.25e-6
    holdoff_s: float = 0.025
    tracking: bool = True

    def __post_init__(self) -> None:
        p = PREFIX
        as_bool(p + "enabled", self.enabled)
        as_bool(p + "reset_on_zero_crossing", self.reset_on_zero_crossing)
        as_bool(p + "tracking", self.tracking)
        window = finite_float(p + "in_position_window_m", self.in_position_window_m, minimum=0.0)
        if window <= 0.0:
            raise ControllerConfigError(f"{p}in_position_window_m must be > 0, got {window:g}")
        release = finite_float(p + "release_window_m", self.release_window_m, minimum=0.0)
        if release <= window:
            raise ControllerConfigError(
                f"{p}release_window_m ({release:g} m) must be > {p}in_position_window_m "
                f"({window:g} m): the hysteresis keeps a held integrator from toggling"
            )
        standstill = finite_float(p + "standstill_time_s", self.standstill_time_s, minimum=0.0)
        if standstill <= 0.0:
            raise ControllerConfigError(f"{p}standstill_time_s must be > 0, got {standstill:g}")
        for name in ("standstill_band_m", "breakaway_ramp_a_per_s", "breakaway_brake_a", "holdoff_s"):
            finite_float(p + name, getattr(self, name), minimum=0.0)
        if finite_float(p + "breakaway_step_m", self.breakaway_step_m, minimum=0.0) <= 0.0:
            raise ControllerConfigError(f"{p}breakaway_step_m must be > 0, got {self.breakaway_step_m:g}")

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "HybridIntegrator":
        """From flattened ROS parameters (``hybrid_integrator.enabled``, ...); missing names
        keep their defaults.

        Raises
        ------
        ControllerConfigError
            Naming the first invalid parameter.
        """
        defaults = asdict(cls())
        kwargs: Dict[str, Any] = {}
        for name, default in defaults.items():
            if PREFIX + name in flat:
                value = flat[PREFIX + name]
                # Integral numbers from YAML or `-p` are fine for float fields.
                if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                kwargs[name] = value
        return cls(**kwargs)

    def vector(self, gains) -> np.ndarray:
        """The packed vector of the compiled loops for ``gains`` (a
        :class:`~hls_controller.gains.ControllerGains`), its own state cleared.

        Raises
        ------
        ControllerError
            Enabled, and ``gains`` have no integrator mode (:func:`integrator_mode`).
        """
        n, m = gains.n_states, gains.n_inputs
        if not self.enabled:
            out = np.zeros(HEADER_SIZE)
            out[HI_N_STATES], out[HI_N_INPUTS] = n, m
            clear_state(out)
            return out
        v, w, output_per_xi, g = integrator_mode(gains)
        ts = gains.sample_time_s
        out = np.zeros(HEADER_SIZE + 2 * n + m)
        out[HI_ENABLED] = 1.0
        out[HI_IN_POSITION_WINDOW_M] = self.in_position_window_m
        out[HI_RELEASE_WINDOW_M] = self.release_window_m
        out[HI_STANDSTILL_PERIODS] = max(1, int(round(self.standstill_time_s / ts)))
        out[HI_STANDSTILL_BAND_M] = self.standstill_band_m
        out[HI_RESET_ON_ZERO_CROSSING] = 1.0 if self.reset_on_zero_crossing else 0.0
        out[HI_RAMP_A_PER_PERIOD] = self.breakaway_ramp_a_per_s * ts
        out[HI_BRAKE_A] = self.breakaway_brake_a
        out[HI_HOLDOFF_PERIODS] = int(round(self.holdoff_s / ts))
        out[HI_TRACKING] = 1.0 if self.tracking else 0.0
        out[HI_OUTPUT_PER_XI] = output_per_xi
        out[HI_N_STATES], out[HI_N_INPUTS] = n, m
        out[HI_BREAKAWAY_STEP_M] = self.breakaway_step_m
        out[HEADER_SIZE : HEADER_SIZE + n] = v
        out[HEADER_SIZE + n : HEADER_SIZE + 2 * n] = w
        out[HEADER_SIZE + 2 * n :] = g
        clear_state(out)
        return out


def clear_state(vector: np.ndarray) -> None:
    """Start the integrator's own state afresh in a packed vector (in place)."""
    for index in STATE_FIELDS:
        vector[index] = 0.0
    vector[HS_ANCHOR_M] = math.nan
    vector[HS_PREVIOUS_REFERENCE_M] = math.nan
    vector[HS_PREVIOUS_POSITION_M] = math.nan


def integrator_mode(gains) -> Tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """W's integrator in a discrete controller (module docstring).

    Parameters
    ----------
    gains : ControllerGains
        ``A`` of shape (n, n), ``B`` (n, m), ``C`` (1, n), ``D`` (1, m).

    Returns
    -------
    v, w : ndarray, shape (n,)
        Right and left eigenvectors of ``A`` at 1, ``wᵀv = 1``.
    output_per_xi : float
        ``C v``: the command per unit of ``ξ = wᵀx`` [A].
    g : ndarray, shape (m,)
        DC gain of the other modes from each input, ``C P (I - A + v wᵀ)⁻¹ P B + D`` with
        ``P = I - v wᵀ`` (only the reference inputs of a 2-DOF controller are used).

    Raises
    ------
    ControllerError
        No eigenvalue of ``A`` within ``INTEGRATOR_TOLERANCE`` of 1, more than one, or one
        that the command does not see (``C v = 0``).
    """
    name = PREFIX + "enabled"
    n = gains.n_states
    a = np.asarray(gains.a, dtype=np.float64)
    if n == 0:
        raise ControllerError(f"{name}: a static controller has no integrator to act on")
    values, right = np.linalg.eig(a)
    near = np.flatnonzero(np.abs(values - 1.0) <= INTEGRATOR_TOLERANCE)
    if near.size != 1:
        closest = values[int(np.argmin(np.abs(values - 1.0)))]
        raise ControllerError(
            f"{name}: the controller needs exactly one integrator (an eigenvalue of A at 1), "
            f"it has {near.size} (closest eigenvalue {complex(closest):.9g})"
        )
    v = np.real(right[:, near[0]])
    left_values, left = np.linalg.eig(a.T)
    w = np.real(left[:, int(np.argmin(np.abs(left_values - 1.0)))])
    w = w / float(w @ v)
    output_per_xi = float(gains.c[0] @ v)
    if abs(output_per_xi) < 1e-12 * max(1.0, float(np.abs(gains.c).max())):
        raise ControllerError(f"{name}: the controller's integrator does not reach its command (C v = 0)")
    rest = np.eye(n) - np.outer(v, w)
    steady = np.linalg.solve(np.eye(n) - a + np.outer(v, w), rest @ gains.b)
    g = (gains.c @ rest @ steady + gains.d)[0]
    return (np.ascontiguousarray(v), np.ascontiguousarray(w), output_per_xi, np.ascontiguousarray(g))


@njit(cache=True, inline="always")
def _xi(hv, x):
    n = x.shape[0]
    total = 0.0
    for j in range(n):
        total += hv[HEADER_SIZE + n + j] * x[j]
    return total


@njit(cache=True, inline="always")
def _shift(hv, x, amount):
    """``x ← x + v · amount``: the integrator's coordinate moves by ``amount``."""
    for j in range(x.shape[0]):
        x[j] += hv[HEADER_SIZE + j] * amount


@njit(cache=True)
def hybrid_prepare(hv, x, error, position_m, reference_m, reference_velocity_m_s):
    """The integrator's rules before the controller's update (module docstring).

    Parameters
    ----------
    hv : ndarray, shape (HEADER_SIZE + 2n + m,)
        The packed vector; its state is advanced in place.
    x : ndarray, shape (n,)
        The controller state; the integrator's coordinate is reset in place where a rule
        says so.
    error : ndarray, shape (m,)
        This update's inputs (``error[0] = r - y`` [m]).
    position_m, reference_m, reference_velocity_m_s : float
        The encoder reading [m], the reference [m] and its velocity [m/s] of this update.

    Returns
    -------
    xi : float
        The integrator's coordinate after the resets (what :func:`hybrid_finish` holds).
    mode : int
        ``MODE_*`` of this update; with ``MODE_BRAKE`` the command is
        ``hv[HS_BRAKE_COMMAND_A]``.
    """
    n = x.shape[0]
    m = error.shape[0]
    e = error[0]
    # Standstill: the encoder within the band of where it last moved.
    delta = position_m - hv[HS_ANCHOR_M]
    moved = not (abs(delta) <= hv[HI_STANDSTILL_BAND_M])  # a NaN anchor: moved
    if moved:
        hv[HS_ANCHOR_M] = position_m
        hv[HS_STILL_PERIODS] = 0.0
    elif hv[HS_STILL_PERIODS] < hv[HI_STANDSTILL_PERIODS]:
        hv[HS_STILL_PERIODS] += 1.0
    still = hv[HS_STILL_PERIODS] >= hv[HI_STANDSTILL_PERIODS]
    # The reference: resting (no change, no velocity), or jumped (a step).
    previous_reference = hv[HS_PREVIOUS_REFERENCE_M]
    resting = reference_velocity_m_s == 0.0 and previous_reference == reference_m
    if reference_velocity_m_s == 0.0 and not previous_reference == reference_m:
        hv[HS_SINCE_JUMP_PERIODS] = 0.0
        hv[HS_RAMPED] = 0.0
    elif hv[HS_SINCE_JUMP_PERIODS] < hv[HI_HOLDOFF_PERIODS]:
        hv[HS_SINCE_JUMP_PERIODS] += 1.0
    # ξ₀: where the integral action holds no force (the 2-DOF's reference inputs).
    xi_zero = 0.0
    for j in range(2, m):
        xi_zero -= hv[HEADER_SIZE + 2 * n + j] * error[j]
    xi_zero /= hv[HI_OUTPUT_PER_XI]
    xi = _xi(hv, x)
    target = xi
    # In position, with hysteresis.
    if not resting:
        hv[HS_FROZEN] = 0.0
    elif hv[HS_FROZEN] != 0.0:
        if abs(e) > hv[HI_RELEASE_WINDOW_M]:
            hv[HS_FROZEN] = 0.0
    elif still and abs(e) <= hv[HI_IN_POSITION_WINDOW_M]:
        hv[HS_FROZEN] = 1.0
        hv[HS_FREEZES] += 1.0
        hv[HS_RAMPED] = 0.0
    if hv[HI_RESET_ON_ZERO_CROSSING] != 0.0 and resting and e * hv[HS_PREVIOUS_ERROR_M] < 0.0:
        target = xi_zero
        hv[HS_RESETS] += 1.0
    if hv[HS_BRAKE_RELEASE] != 0.0:
        target = xi_zero
        hv[HS_BRAKE_RELEASE] = 0.0
    mode = MODE_LINEAR
    step = position_m - hv[HS_PREVIOUS_POSITION_M]
    if hv[HI_BRAKE_A] > 0.0 and hv[HS_RAMPED] != 0.0 and abs(step) > hv[HI_BREAKAWAY_STEP_M]:
        # Broke away after the ramp (gross sliding, not the creep of pre-sliding contacts):
        # stop it this period, release the integral after.
        mode = MODE_BRAKE
        hv[HS_BRAKE_COMMAND_A] = -hv[HI_BRAKE_A] if step > 0.0 else hv[HI_BRAKE_A]
        hv[HS_BRAKE_RELEASE] = 1.0
        hv[HS_BREAKAWAYS] += 1.0
        hv[HS_RAMPED] = 0.0
    elif hv[HS_FROZEN] != 0.0:
        mode = MODE_IN_POSITION
    elif (
        hv[HI_RAMP_A_PER_PERIOD] > 0.0
        and still
        and abs(e) > hv[HI_IN_POSITION_WINDOW_M]
        and (resting or hv[HI_TRACKING] != 0.0)
        and hv[HS_SINCE_JUMP_PERIODS] >= hv[HI_HOLDOFF_PERIODS]
    ):
        mode = MODE_RAMP
        hv[HS_RAMPED] = 1.0
    hv[HS_MODE] = mode
    hv[HS_PREVIOUS_ERROR_M] = e
    hv[HS_PREVIOUS_REFERENCE_M] = reference_m
    hv[HS_PREVIOUS_POSITION_M] = position_m
    if target != xi:
        _shift(hv, x, target - xi)
    return target, mode


@njit(cache=True)
def hybrid_shift_command(hv, x, amount_a):
    """Move the integrator's coordinate so that the command changes by ``amount_a`` [A]."""
    _shift(hv, x, amount_a / hv[HI_OUTPUT_PER_XI])


@njit(cache=True)
def hybrid_finish(hv, x, xi, mode, position_error_m):
    """The integrator's rules after the update (``x`` is the next state, in place): held
    in position (``ξ⁺ = ξ``), or ramped toward the error (module docstring)."""
    if mode == MODE_IN_POSITION:
        _shift(hv, x, xi - _xi(hv, x))
    elif mode == MODE_RAMP:
        step = hv[HI_RAMP_A_PER_PERIOD] / hv[HI_OUTPUT_PER_XI]
        _shift(hv, x, step if position_error_m > 0.0 else -step)


def mode_name(vector: np.ndarray) -> str:
    """The mode of the last update in a packed vector (``linear`` when disabled)."""
    if vector[HI_ENABLED] == 0.0:
        return "off"
    return MODE_NAMES[int(vector[HS_MODE])]


def counts(vector: np.ndarray) -> Dict[str, int]:
    """The integrator's counters since its state was cleared."""
    return {
        "resets": int(vector[HS_RESETS]),
        "breakaways": int(vector[HS_BREAKAWAYS]),
        "freezes": int(vector[HS_FREEZES]),
    }
