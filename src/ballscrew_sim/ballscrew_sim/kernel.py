"""Compiled plant kernel: Eq. 1 with Tustin friction, stick/slip, end stops and encoder.

All functions are ``numba.njit(cache=True)`` on float64 arrays, so the node (through
:class:`ballscrew_sim.plant.BallscrewPlant`), the offline open-loop runs and other
packages' njit loops (``hls_tools.closed_loop``) execute the same machine code.

Model
-----
``M dv/dt = (Kt/R) i - Fn(v)`` and ``dx/dt = v`` with the Tustin friction of Eq. 3,
``Fn(v) = (Fc + (Fs - Fc) exp(-|v|/ws)) sgn(v) + Fv v``, evaluated by the suite's one
implementation of the law (:mod:`hls_common.friction`). The viscous term ``Fv v`` is the
``Fv`` of Eq. 1: it is counted once.

Integration (one control period ``Ts`` = ``substeps`` sub-steps of ``h``)
-------------------------------------------------------------------------
Within a sub-step the Coulomb/Stribeck level is held at its start value, which leaves a
linear ODE that is solved exactly (``tau = M/Fv``, ``v_inf = (F - s level)/Fv``)::

    v(t) = v_inf + (v - v_inf) exp(-t/tau)
    x(t) = x + v_inf t + (v - v_inf) tau (1 - exp(-t/tau))

Stick/slip is event based rather than a bare ``sgn(v)``:

* stuck (``v == 0.0`` exactly): the table stays stuck, friction balancing the applied
  force, while ``|F| <= Fs``; otherwise it slips in the direction of ``F`` with the level
  ``Fs`` (breakaway);
* slipping: if the exact solution would change sign inside the sub-step, the zero time
  ``t0 = -tau ln(-v_inf / (v - v_inf))`` is located, the table moves to it and sticks if
  ``|F| <= Fs`` (no chattering: ``v`` becomes exactly 0), or slips the other way for the
  rest of the sub-step;
* end stops: a table that reaches ``travel_min_m``/``travel_max_m`` stops there (``v = 0``),
  the limit flag is set and a hit counted; pushed into the stop it stays, friction taking
  at most ``Fs`` and the stop the rest; pulled away with more than ``Fs`` it leaves.

The LuGre model (``P_FRICTION_MODEL`` = ``FRICTION_LUGRE``)
-----------------------------------------------------------
The switch model above has no motion at all below ``Fs``. LuGre (Canudas de Wit et al.,
IEEE TAC 40(3), 1995) models the contact as bristles of deflection ``z`` that bend before
the table slides (pre-sliding, of about ``Fs/σ0``)::

    dz/dt = v - σ0 |v| z / g(v),    g(v) = Fc + (Fs - Fc) exp(-|v|/ws)
    F_friction = σ0 z + σ1 dz/dt + Fv v

``g`` is the same Stribeck level (:func:`hls_common.friction.stribeck_level`), so that in
steady sliding (``z = g(v) sgn(v)/σ0``) both models give Eq. 3; they differ at and near rest,
which is where hunting happens (Hensen et al., Automatica 2003). The bristles are stiff
(``σ0 |v| / g`` reaches 10⁵ 1/s), so each sub-step, of at most ``LUGRE_MAX_SUBSTEP_S``, is a
backward-Euler step of the linear system in ``(v, z)`` with ``|v|`` and ``g`` taken at its
start: stable at any step, first order. The end stops act as above.

Parameter vector ``p`` (float64, length ``PARAM_SIZE``; build it with
``PlantParameters.to_array()``)
--------------------------------------------------------------------------------------
=====================  ==========================================================
``P_MASS``             table mass M [kg]
``P_FORCE_PER_AMPERE``   Kt/R [N/A]
``P_VISCOUS``          Fv [N s/m]
``P_STATIC``           Fs [N]
``P_COULOMB``          Fc [N]
``P_STRIBECK``         Stribeck velocity ws [m/s]
``P_CURRENT_LIMIT``    |i| saturation [A]
``P_TRAVEL_MIN``       lower end stop [m]
``P_TRAVEL_MAX``       upper end stop [m]
``P_INITIAL_POSITION`` position after reset [m]
``P_RESOLUTION``       encoder resolution [m] (0: no quantisation)
``P_VELOCITY_SOURCE``  ``VELOCITY_ENCODER`` (0.0) or ``VELOCITY_IDEAL`` (1.0)
``P_CONTROL_PERIOD``   Ts [s]
``P_SUBSTEPS``         sub-steps per period (integer stored as float)
``P_FRICTION_MODEL``   ``FRICTION_SWITCH`` (0.0) or ``FRICTION_LUGRE`` (1.0)
``P_LUGRE_STIFFNESS``  σ0, the bristles' stiffness [N/m] (LuGre)
``P_LUGRE_DAMPING``    σ1, the bristles' damping [N s/m] (LuGre)
``P_COMPLIANT``        1.0: the two-mass compliant mode (:func:`advance_period_drive`)
``P_MOTOR_MASS``       motor-side mass J/R^2 of the compliant mode [kg]
``P_STIFFNESS``        axial stiffness k between motor side and table [N/m]
``P_DAMPING``          damping c of that stiffness [N s/m]
``P_CURRENT_TAU``      time constant of the drive's current loop [s] (0: ideal)
``P_CURRENT_DECAY``    ``exp(-h/tau_i)`` of one sub-step (0 for an ideal current loop)
``P_SLIP_PHI``..       ``P_SLIP_PHI`` (16, row-major 4x4), ``P_SLIP_GAMMA`` (8, 4x2),
                       ``P_STUCK_PHI`` (4, 2x2), ``P_STUCK_GAMMA`` (2): the compliant
                       mode's exact sub-step matrices (``PlantParameters.to_array``)
=====================  ==========================================================

State vector ``state`` (float64, length ``STATE_SIZE``; build it with ``new_state``)
----------------------------------------------------------------------------------
=====================  ==========================================================
``S_POSITION``         true position x [m]
``S_VELOCITY``         true velocity v [m/s] (exactly 0.0 while stuck)
``S_FRICTION``         friction force at the end of the last period [N]
``S_MOTOR_FORCE``      motor force (Kt/R) i over the last period [N]
``S_CURRENT``          saturated current applied over the last period [A]
``S_STEP``             number of periods advanced since reset
``S_PREV_COUNT``       last encoder reading (counts, or m without quantisation)
``S_HAS_PREV``         1.0 once a measurement was taken (velocity differencing)
``S_AT_LIMIT``         -1.0 / 0.0 / +1.0: at the lower stop / free / at the upper stop
``S_LIMIT_HITS``       number of arrivals at an end stop since reset
``S_BRISTLE``          LuGre's bristle deflection z [m] (0 for the switch model)
``S_MOTOR_POSITION``   motor-side position of the compliant mode [m] (the table's otherwise)
``S_MOTOR_VELOCITY``   motor-side velocity [m/s]
``S_DRIVE_CURRENT``    the current loop's output at the end of the period [A]
=====================  ==========================================================

The table of ``S_POSITION``/``S_VELOCITY`` is what the encoder reads in either mode.
"""

from __future__ import annotations

import math
import types
from typing import Callable

import numba

from hls_common.friction import stribeck_level, tustin_friction

__all__ = [
    "P_MASS",
    "P_FORCE_PER_AMPERE",
    "P_VISCOUS",
    "P_STATIC",
    "P_COULOMB",
    "P_STRIBECK",
    "P_CURRENT_LIMIT",
    "P_TRAVEL_MIN",
    "P_TRAVEL_MAX",
    "P_INITIAL_POSITION",
    "P_RESOLUTION",
    "P_VELOCITY_SOURCE",
    "P_CONTROL_PERIOD",
    "P_SUBSTEPS",
    "P_FRICTION_MODEL",
    "P_LUGRE_STIFFNESS",
    "P_LUGRE_DAMPING",
    "P_COMPLIANT",
    "P_MOTOR_MASS",
    "P_STIFFNESS",
    "P_DAMPING",
    "P_CURRENT_TAU",
    "P_CURRENT_DECAY",
    "P_SLIP_PHI",
    "P_SLIP_GAMMA",
    "P_STUCK_PHI",
    "P_STUCK_GAMMA",
    "PARAM_SIZE",
    "VELOCITY_ENCODER",
    "VELOCITY_IDEAL",
    "FRICTION_SWITCH",
    "FRICTION_LUGRE",
    "LUGRE_MAX_SUBSTEP_S",
    "S_POSITION",
    "S_VELOCITY",
    "S_FRICTION",
    "S_MOTOR_FORCE",
    "S_CURRENT",
    "S_STEP",
    "S_PREV_COUNT",
    "S_HAS_PREV",
    "S_AT_LIMIT",
    "S_LIMIT_HITS",
    "S_BRISTLE",
    "S_MOTOR_POSITION",
    "S_MOTOR_VELOCITY",
    "S_DRIVE_CURRENT",
    "STATE_SIZE",
    "R_TIME",
    "R_POSITION",
    "R_VELOCITY",
    "R_TRUE_POSITION",
    "R_TRUE_VELOCITY",
    "R_FRICTION",
    "R_MOTOR_FORCE",
    "R_CURRENT",
    "R_AT_LIMIT",
    "RECORD_SIZE",
    "tustin_friction",
    "friction_at_rest",
    "substep",
    "advance_period",
    "measure",
    "period_constants",
    "advance_period_with",
    "advance_period_drive",
    "reset_state",
    "run_open_loop",
    "interpreted",
]

# --- parameter vector layout -------------------------------------------------------------
P_MASS = 0
P_FORCE_PER_AMPERE = 1
P_VISCOUS = 2
P_STATIC = 3
P_COULOMB = 4
P_STRIBECK = 5
P_CURRENT_LIMIT = 6
P_TRAVEL_MIN = 7
P_TRAVEL_MAX = 8
P_INITIAL_POSITION = 9
P_RESOLUTION = 10
P_VELOCITY_SOURCE = 11
P_CONTROL_PERIOD = 12
P_SUBSTEPS = 13
P_FRICTION_MODEL = 14
P_LUGRE_STIFFNESS = 15
P_LUGRE_DAMPING = 16
# The drive's current loop and the compliant two-mass mode (advance_period_drive).
P_COMPLIANT = 17
P_MOTOR_MASS = 18
P_STIFFNESS = 19
P_DAMPING = 20
P_CURRENT_TAU = 21
P_CURRENT_DECAY = 22
P_SLIP_PHI = 23  # 16 entries, row-major 4x4, states [x_motor, v_motor, x_table, v_table]
P_SLIP_GAMMA = 39  # 8 entries, row-major 4x2, inputs [motor force, friction force]
P_STUCK_PHI = 47  # 4 entries, row-major 2x2, states [x_motor - x_table, v_motor]
P_STUCK_GAMMA = 51  # 2 entries, input the motor force
PARAM_SIZE = 53

VELOCITY_ENCODER = 0.0
VELOCITY_IDEAL = 1.0
FRICTION_SWITCH = 0.0
FRICTION_LUGRE = 1.0
#: The longest LuGre sub-step [s]: a tenth of the bristles' time constant at 10 mm/s.
LUGRE_MAX_SUBSTEP_S = 1.0e-6

# --- state vector layout -----------------------------------------------------------------
S_POSITION = 0
S_VELOCITY = 1
S_FRICTION = 2
S_MOTOR_FORCE = 3
S_CURRENT = 4
S_STEP = 5
S_PREV_COUNT = 6
S_HAS_PREV = 7
S_AT_LIMIT = 8
S_LIMIT_HITS = 9
S_BRISTLE = 10
S_MOTOR_POSITION = 11
S_MOTOR_VELOCITY = 12
S_DRIVE_CURRENT = 13
STATE_SIZE = 14

# --- open-loop record columns (one row per measurement k, taken at t_k) ------------------
R_TIME = 0  # t_k [s]
R_POSITION = 1  # encoder position [m]
R_VELOCITY = 2  # measured velocity [m/s]
R_TRUE_POSITION = 3  # [m]
R_TRUE_VELOCITY = 4  # [m/s]
R_FRICTION = 5  # friction at t_k (end of period k-1) [N]
R_MOTOR_FORCE = 6  # motor force over period k-1 [N]
R_CURRENT = 7  # saturated current applied over period k, [t_k, t_k+1) [A]
R_AT_LIMIT = 8  # end-stop flag at t_k
RECORD_SIZE = 9

_MAX_SEGMENTS = 3  # stuck->slip, or slip->zero->slip: a sub-step never needs more


@numba.njit(cache=True, inline="always")
def friction_at_rest(applied_n, static_n):
    """Friction on a table at rest: it balances the applied force, up to ``Fs`` [N]."""
    return min(max(applied_n, -static_n), static_n)


@numba.njit(cache=True)
def _limit_of(position_m, p):
    """End-stop flag of a position: +1.0 at or past the upper stop, -1.0 at or past the lower."""
    if position_m >= p[P_TRAVEL_MAX]:
        return 1.0
    if position_m <= p[P_TRAVEL_MIN]:
        return -1.0
    return 0.0


@numba.njit(cache=True, inline="always")
def _substep(x, v, force_n, h_s, decay_h, tau, viscous, static, coulomb, stribeck, travel_min, travel_max):
    """:func:`substep` with the per-period constants already computed (the hot path).

    ``tau = M / Fv`` and ``decay_h = exp(-h_s / tau)`` are the same expressions
    :func:`substep` evaluates, computed once per period instead of once per sub-step: the
    results are bit-identical, and one ``exp`` and one division leave the sub-step.
    """
    remaining = h_s
    for _ in range(_MAX_SEGMENTS):
        if v == 0.0:
            if abs(force_n) <= static:
                return x, 0.0
            direction = 1.0 if force_n > 0.0 else -1.0
            if (direction > 0.0 and x >= travel_max) or (direction < 0.0 and x <= travel_min):
                return x, 0.0  # pushed into an end stop
            level = static  # breakaway: the friction level starts at Fs
        else:
            direction = 1.0 if v > 0.0 else -1.0
            level = stribeck_level(abs(v), static, coulomb, stribeck)
        v_inf = (force_n - direction * level) / viscous
        # A whole sub-step (every segment but the one after a stop inside it) decays by
        # the precomputed factor; exp(-remaining / tau) would give the same bits.
        decay = decay_h if remaining == h_s else math.exp(-remaining / tau)
        v_end = v_inf + (v - v_inf) * decay
        if v != 0.0 and v_end * direction <= 0.0:
            # The velocity reaches zero inside the sub-step: stop there, then decide.
            ratio = -v_inf / (v - v_inf)
            t_zero = min(-tau * math.log(ratio), remaining)
            x = x + v_inf * t_zero + (v - v_inf) * tau * (1.0 - ratio)
            v = 0.0
            remaining -= t_zero
            if x >= travel_max:
                return travel_max, 0.0
            if x <= travel_min:
                return travel_min, 0.0
            continue
        x_end = x + v_inf * remaining + (v - v_inf) * tau * (1.0 - decay)
        if x_end >= travel_max and direction > 0.0:
            return travel_max, 0.0
        if x_end <= travel_min and direction < 0.0:
            return travel_min, 0.0
        return x_end, v_end
    return x, v


@numba.njit(cache=True, inline="always")
def _lugre_substep(
    x, v, z, force_n, h_s, mass, viscous, static, coulomb, stribeck, sigma0, sigma1, travel_min, travel_max
):
    """One backward-Euler sub-step of the LuGre model (module docstring).

    Returns
    -------
    (x, v, z, friction_n) : tuple of float
        Position, velocity, bristle deflection and friction force at the end of the
        sub-step.
    """
    level = stribeck_level(abs(v), static, coulomb, stribeck)
    relax = sigma0 * abs(v) / level  # the bristles' relaxation rate [1/s]
    # (1 + h relax) z1 - h v1 = z0;  h (σ0 - σ1 relax) z1 + (M + h (σ1 + Fv)) v1 = M v0 + h F
    a11 = 1.0 + h_s * relax
    a21 = h_s * (sigma0 - sigma1 * relax)
    a22 = mass + h_s * (sigma1 + viscous)
    momentum = mass * v + h_s * force_n
    det = a11 * a22 + h_s * a21
    z_end = (z * a22 + h_s * momentum) / det
    v_end = (a11 * momentum - a21 * z) / det
    x_end = x + h_s * v_end
    if (x_end >= travel_max and v_end > 0.0) or (x_end <= travel_min and v_end < 0.0):
        x_end = travel_max if v_end > 0.0 else travel_min
        v_end = 0.0
    friction = sigma0 * z_end + sigma1 * (v_end - relax * z_end) + viscous * v_end
    return x_end, v_end, z_end, friction


@numba.njit(cache=True)
def substep(position_m, velocity_m_s, force_n, h_s, p):
    """Advance the table by one sub-step of length ``h_s`` under a constant motor force.

    Parameters
    ----------
    position_m, velocity_m_s : float
        State at the start of the sub-step.
    force_n : float
        Motor force (Kt/R) i [N], held over the sub-step.
    h_s : float
        Sub-step length [s].
    p : ndarray, shape (PARAM_SIZE,)
        Parameter vector.

    Returns
    -------
    (position_m, velocity_m_s) : tuple of float
        State at the end of the sub-step; the velocity is exactly 0.0 if the table stuck
        or hit an end stop.
    """
    tau = p[P_MASS] / p[P_VISCOUS]
    return _substep(
        position_m,
        velocity_m_s,
        force_n,
        h_s,
        math.exp(-h_s / tau),
        tau,
        p[P_VISCOUS],
        p[P_STATIC],
        p[P_COULOMB],
        p[P_STRIBECK],
        p[P_TRAVEL_MIN],
        p[P_TRAVEL_MAX],
    )


@numba.njit(cache=True, inline="always")
def period_constants(p):
    """The sub-step length and the constants of :func:`_substep` for a parameter vector.

    Parameters
    ----------
    p : ndarray, shape (PARAM_SIZE,)

    Returns
    -------
    (n_sub, h_s, tau_s, decay_h) : (int, float, float, float)
        Sub-steps per period, their length ``Ts / n_sub``, ``tau = M / Fv`` and
        ``exp(-h_s / tau)``. A loop over many periods computes them once
        (:func:`advance_period_with`).
    """
    n_sub = int(p[P_SUBSTEPS])
    h = p[P_CONTROL_PERIOD] / n_sub
    tau = p[P_MASS] / p[P_VISCOUS]
    return n_sub, h, tau, math.exp(-h / tau)


@numba.njit(cache=True)
def advance_period(state, current_a, p):
    """Apply a current over one control period and advance ``state`` in place.

    Parameters
    ----------
    state : ndarray, shape (STATE_SIZE,)
        Plant state, updated in place.
    current_a : float
        Commanded motor current [A]. A NaN or inf command is ignored: the current applied
        over the previous period is held.
    p : ndarray, shape (PARAM_SIZE,)
        Parameter vector.

    Returns
    -------
    float
        The current actually applied (saturated to ``+-P_CURRENT_LIMIT``) [A].
    """
    n_sub, h, tau, decay_h = period_constants(p)
    return advance_period_with(state, current_a, p, n_sub, h, tau, decay_h)


@numba.njit(cache=True, inline="always")
def advance_period_with(state, current_a, p, n_sub, h, tau, decay_h):
    """:func:`advance_period` given :func:`period_constants` ``(n_sub, h, tau, decay_h)``.

    For compiled loops over many periods (``hls_tools.closed_loop``, :func:`run_open_loop`):
    the constants are the same expressions of ``p``, so the result is bit-identical.
    """
    if p[P_COMPLIANT] != 0.0 or p[P_CURRENT_TAU] > 0.0:
        return advance_period_drive(state, current_a, p)
    if math.isfinite(current_a):
        current = current_a
    else:
        current = state[S_CURRENT]
    limit = p[P_CURRENT_LIMIT]
    current = min(max(current, -limit), limit)
    force = p[P_FORCE_PER_AMPERE] * current
    viscous = p[P_VISCOUS]
    static = p[P_STATIC]
    coulomb = p[P_COULOMB]
    stribeck = p[P_STRIBECK]
    travel_min = p[P_TRAVEL_MIN]
    travel_max = p[P_TRAVEL_MAX]
    x = state[S_POSITION]
    v = state[S_VELOCITY]
    at_limit = state[S_AT_LIMIT]
    hits = state[S_LIMIT_HITS]
    if p[P_FRICTION_MODEL] == FRICTION_LUGRE:
        return _advance_lugre(state, p, current, force, x, v, at_limit, hits)
    for _ in range(n_sub):
        x, v = _substep(
            x, v, force, h, decay_h, tau, viscous, static, coulomb, stribeck, travel_min, travel_max
        )
        # _limit_of(x, p), inline: the sub-step loop is the simulator's hot path.
        if x >= travel_max:
            now_at = 1.0
        elif x <= travel_min:
            now_at = -1.0
        else:
            now_at = 0.0
        if now_at != 0.0 and at_limit == 0.0:
            hits += 1.0
        at_limit = now_at
    if v == 0.0:
        friction = friction_at_rest(force, static)
    else:
        friction = tustin_friction(v, static, coulomb, stribeck, viscous)
    _store_period(state, x, v, friction, force, current, at_limit, hits)
    return current


@numba.njit(cache=True, inline="always")
def _store_period(state, x, v, friction, force, current, at_limit, hits):
    """The end of a period into ``state``: position, velocity, friction, motor force, the
    current applied, the step count and the end-stop flag and hits."""
    state[S_POSITION] = x
    state[S_VELOCITY] = v
    state[S_FRICTION] = friction
    state[S_MOTOR_FORCE] = force
    state[S_CURRENT] = current
    state[S_STEP] += 1.0
    state[S_AT_LIMIT] = at_limit
    state[S_LIMIT_HITS] = hits


@numba.njit(cache=True)
def _advance_lugre(state, p, current, force, x, v, at_limit, hits):
    """The period of :func:`advance_period_with` under the LuGre model."""
    ts = p[P_CONTROL_PERIOD]
    n_sub = max(int(p[P_SUBSTEPS]), int(math.ceil(ts / LUGRE_MAX_SUBSTEP_S - 1e-9)))
    h = ts / n_sub
    z = state[S_BRISTLE]
    friction = 0.0
    travel_min = p[P_TRAVEL_MIN]
    travel_max = p[P_TRAVEL_MAX]
    for _ in range(n_sub):
        x, v, z, friction = _lugre_substep(
            x,
            v,
            z,
            force,
            h,
            p[P_MASS],
            p[P_VISCOUS],
            p[P_STATIC],
            p[P_COULOMB],
            p[P_STRIBECK],
            p[P_LUGRE_STIFFNESS],
            p[P_LUGRE_DAMPING],
            travel_min,
            travel_max,
        )
        now_at = _limit_of(x, p)
        if now_at != 0.0 and at_limit == 0.0:
            hits += 1.0
        at_limit = now_at
    state[S_BRISTLE] = z
    _store_period(state, x, v, friction, force, current, at_limit, hits)
    return current


@numba.njit(cache=True, inline="always")
def measure(state, p, noise_m):
    """Encoder reading of the current state.

    Parameters
    ----------
    state : ndarray, shape (STATE_SIZE,)
        Plant state; the reading is stored in it for velocity differencing.
    p : ndarray, shape (PARAM_SIZE,)
        Parameter vector.
    noise_m : float
        Position noise added before quantisation [m] (0.0 for none).

    Returns
    -------
    (position_m, velocity_m_s) : tuple of float
        Quantised position, and the velocity: the difference of successive readings over
        ``Ts`` (0.0 for the first reading after reset) or the true velocity, by
        ``P_VELOCITY_SOURCE``.
    """
    reading = state[S_POSITION] + noise_m
    resolution = p[P_RESOLUTION]
    if resolution > 0.0:
        count = float(math.floor(reading / resolution + 0.5))
        position = count * resolution
    else:
        count = reading
        position = reading
    if p[P_VELOCITY_SOURCE] == VELOCITY_IDEAL:
        velocity = state[S_VELOCITY]
    elif state[S_HAS_PREV] != 0.0:
        delta = count - state[S_PREV_COUNT]
        if resolution > 0.0:
            delta *= resolution
        velocity = delta / p[P_CONTROL_PERIOD]
    else:
        velocity = 0.0
    state[S_PREV_COUNT] = count
    state[S_HAS_PREV] = 1.0
    return position, velocity


@numba.njit(cache=True)
def reset_state(state, p):
    """Put the table at rest at ``P_INITIAL_POSITION`` with zeroed counters (in place)."""
    for i in range(STATE_SIZE):
        state[i] = 0.0
    state[S_POSITION] = p[P_INITIAL_POSITION]
    state[S_AT_LIMIT] = _limit_of(p[P_INITIAL_POSITION], p)
    state[S_MOTOR_POSITION] = p[P_INITIAL_POSITION]


@numba.njit(cache=True)
def run_open_loop(state, p, current_a, noise_m, record):
    """Run ``len(current_a)`` periods open loop, in the node's order: measure, then apply.

    Parameters
    ----------
    state : ndarray, shape (STATE_SIZE,)
        Start state, advanced in place.
    p : ndarray, shape (PARAM_SIZE,)
        Parameter vector.
    current_a : ndarray, shape (N,)
        Current commanded over period k, ``[t_k, t_k+1)`` [A].
    noise_m : ndarray, shape (N,)
        Position noise of measurement k [m].
    record : ndarray, shape (N, RECORD_SIZE)
        Filled with one row per measurement (columns ``R_*``).
    """
    ts = p[P_CONTROL_PERIOD]
    n_sub, h, tau, decay_h = period_constants(p)
    for k in range(current_a.shape[0]):
        record[k, R_TIME] = (state[S_STEP]) * ts
        position, velocity = measure(state, p, noise_m[k])
        record[k, R_POSITION] = position
        record[k, R_VELOCITY] = velocity
        record[k, R_TRUE_POSITION] = state[S_POSITION]
        record[k, R_TRUE_VELOCITY] = state[S_VELOCITY]
        record[k, R_FRICTION] = state[S_FRICTION]
        record[k, R_MOTOR_FORCE] = state[S_MOTOR_FORCE]
        record[k, R_AT_LIMIT] = state[S_AT_LIMIT]
        record[k, R_CURRENT] = advance_period_with(state, current_a[k], p, n_sub, h, tau, decay_h)


# --- the drive's current loop and the compliant two-mass mode -----------------------------
# Off by default (P_COMPLIANT = 0, P_CURRENT_TAU = 0): advance_period_with then never calls
# these, and the rigid table above is integrated as it always was, bit for bit.


@numba.njit(cache=True, inline="always")
def _drive_current(current_a, applied_a, decay):
    """The current loop over one sub-step: ``(mean current over it, current at its end)``.

    First order, ``tau_i di/dt = i_cmd - i``, solved exactly; ``decay = exp(-h/tau_i)``
    (0.0 for an ideal loop: the command at once). The mean is the sub-step's force.
    """
    if decay == 0.0:
        return current_a, current_a
    end = current_a + (applied_a - current_a) * decay
    # mean of i over [0, h] = i_cmd + (i0 - i_cmd) (1 - decay) tau/h, tau/h = -1/ln(decay)
    mean = current_a + (applied_a - current_a) * (1.0 - decay) / (-math.log(decay))
    return mean, end


@numba.njit(cache=True, inline="always")
def _slip_row(p, row, x1, v1, x2, v2, force_n, friction_n):
    """Row ``row`` of ``exp(A h) x + Gamma u`` for the sliding two-mass table."""
    phi = P_SLIP_PHI + 4 * row
    gamma = P_SLIP_GAMMA + 2 * row
    return (
        p[phi] * x1
        + p[phi + 1] * v1
        + p[phi + 2] * x2
        + p[phi + 3] * v2
        + p[gamma] * force_n
        + p[gamma + 1] * friction_n
    )


@numba.njit(cache=True)
def _compliant_substep(state, force_n, p):
    """One sub-step of the two-mass table under a constant motor force (in place).

    Motor side ``m1`` (rotor and screw, ``P_MOTOR_MASS``) driven by the motor force, the
    table ``m2 = M - m1`` carrying the viscous and Tustin friction, coupled by the axial
    stiffness ``k`` and its damping ``c``::

        m1 x1'' = F - k (x1 - x2) - c (x1' - x2')
        m2 x2'' = k (x1 - x2) + c (x1' - x2') - Fv x2' - Fn(x2')

    With the Coulomb/Stribeck level held over the sub-step the system is linear and is
    advanced exactly by the precomputed ``exp(A h)`` (``P_SLIP_*``). Stick/slip is the rigid
    table's rule applied to the force the stiffness puts on the table: at rest the table
    stays while ``|k (x1 - x2) + c x1'| <= Fs`` (the motor side moves alone, ``P_STUCK_*``),
    else it breaks away with the level ``Fs``; a table whose velocity would reverse inside a
    sub-step stops at its end (the rule then decides at the next sub-step). End stops hold
    the table as in the rigid mode.
    """
    x1 = state[S_MOTOR_POSITION]
    v1 = state[S_MOTOR_VELOCITY]
    x2 = state[S_POSITION]
    v2 = state[S_VELOCITY]
    static = p[P_STATIC]
    if v2 == 0.0:
        spring = p[P_STIFFNESS] * (x1 - x2) + p[P_DAMPING] * v1
        direction = 1.0 if spring > 0.0 else -1.0
        blocked = (direction > 0.0 and x2 >= p[P_TRAVEL_MAX]) or (direction < 0.0 and x2 <= p[P_TRAVEL_MIN])
        if abs(spring) <= static or blocked:
            e = x1 - x2
            g = P_STUCK_PHI
            e_next = p[g] * e + p[g + 1] * v1 + p[P_STUCK_GAMMA] * force_n
            v1_next = p[g + 2] * e + p[g + 3] * v1 + p[P_STUCK_GAMMA + 1] * force_n
            state[S_MOTOR_POSITION] = x2 + e_next
            state[S_MOTOR_VELOCITY] = v1_next
            return
        level = static
    else:
        direction = 1.0 if v2 > 0.0 else -1.0
        level = stribeck_level(abs(v2), static, p[P_COULOMB], p[P_STRIBECK])
    friction = -direction * level
    x1_next = _slip_row(p, 0, x1, v1, x2, v2, force_n, friction)
    v1_next = _slip_row(p, 1, x1, v1, x2, v2, force_n, friction)
    x2_next = _slip_row(p, 2, x1, v1, x2, v2, force_n, friction)
    v2_next = _slip_row(p, 3, x1, v1, x2, v2, force_n, friction)
    x2, v2 = x2_next, v2_next
    if v2 * direction < 0.0:
        v2 = 0.0
    if x2 >= p[P_TRAVEL_MAX] and v2 >= 0.0:
        x2, v2 = p[P_TRAVEL_MAX], 0.0
    elif x2 <= p[P_TRAVEL_MIN] and v2 <= 0.0:
        x2, v2 = p[P_TRAVEL_MIN], 0.0
    state[S_MOTOR_POSITION] = x1_next
    state[S_MOTOR_VELOCITY] = v1_next
    state[S_POSITION] = x2
    state[S_VELOCITY] = v2


@numba.njit(cache=True)
def advance_period_drive(state, current_a, p):
    """:func:`advance_period` with the drive's current loop and/or the compliant mode.

    The saturated command goes through the first-order current loop (``P_CURRENT_TAU``;
    each sub-step's force is the loop's mean current over it times Kt/R), and the table is
    the rigid one of :func:`_substep` or, with ``P_COMPLIANT``, the two-mass table of
    :func:`_compliant_substep`. ``S_MOTOR_FORCE`` is the mean force over the period,
    ``S_CURRENT`` the saturated command, ``S_DRIVE_CURRENT`` the loop's current at its end.
    """
    # As advance_period_with: a non-finite command holds the last one; then the limit.
    held = current_a if math.isfinite(current_a) else state[S_CURRENT]
    current = max(-p[P_CURRENT_LIMIT], min(held, p[P_CURRENT_LIMIT]))
    n_sub, h, tau, decay_h = period_constants(p)
    k_f = p[P_FORCE_PER_AMPERE]
    decay_i = p[P_CURRENT_DECAY]
    compliant = p[P_COMPLIANT] != 0.0
    applied = state[S_DRIVE_CURRENT]
    force_sum = 0.0
    at_limit = state[S_AT_LIMIT]
    hits = state[S_LIMIT_HITS]
    travel_min = p[P_TRAVEL_MIN]
    travel_max = p[P_TRAVEL_MAX]
    for _ in range(n_sub):
        mean, applied = _drive_current(current, applied, decay_i)
        force = k_f * mean
        force_sum += force
        if compliant:
            _compliant_substep(state, force, p)
        else:
            x, v = _substep(
                state[S_POSITION],
                state[S_VELOCITY],
                force,
                h,
                decay_h,
                tau,
                p[P_VISCOUS],
                p[P_STATIC],
                p[P_COULOMB],
                p[P_STRIBECK],
                travel_min,
                travel_max,
            )
            state[S_POSITION] = x
            state[S_VELOCITY] = v
            state[S_MOTOR_POSITION] = x
            state[S_MOTOR_VELOCITY] = v
        flag = _limit_of(state[S_POSITION], p)
        hits += 1.0 if (flag != 0.0 and at_limit == 0.0) else 0.0  # an arrival at a stop
        at_limit = flag
    v = state[S_VELOCITY]
    if v != 0.0:
        friction = tustin_friction(v, p[P_STATIC], p[P_COULOMB], p[P_STRIBECK], p[P_VISCOUS])
    elif compliant:  # at rest, friction balances what the stiffness puts on the table
        friction = friction_at_rest(
            p[P_STIFFNESS] * (state[S_MOTOR_POSITION] - state[S_POSITION])
            + p[P_DAMPING] * state[S_MOTOR_VELOCITY],
            p[P_STATIC],
        )
    else:
        friction = friction_at_rest(k_f * applied, p[P_STATIC])
    _store_period(
        state, state[S_POSITION], state[S_VELOCITY], friction, force_sum / n_sub, current, at_limit, hits
    )
    state[S_DRIVE_CURRENT] = applied
    return current


_INTERPRETED_MODULES = (__name__, stribeck_level.py_func.__module__)


def interpreted(kernel: Callable) -> Callable:
    """The same kernel function run by the Python interpreter, helpers included.

    ``kernel.py_func`` (numba's attribute) still calls the *compiled* helpers it uses;
    this returns a copy whose helpers are interpreted too, for benchmarks and debugging.

    Parameters
    ----------
    kernel : numba dispatcher
        One of this module's njit functions, e.g. ``advance_period``.

    Returns
    -------
    callable
        A pure-Python function with the same signature and results.
    """
    if not hasattr(kernel, "py_func"):
        raise TypeError(f"{kernel!r} is not a numba-compiled kernel function")
    namespace = dict(globals())
    python_functions = {}
    for name, value in list(namespace.items()):
        # The kernel's own functions and the friction law it calls (hls_common.friction).
        if hasattr(value, "py_func") and getattr(value.py_func, "__module__", None) in _INTERPRETED_MODULES:
            function = value.py_func
            python_functions[name] = types.FunctionType(
                function.__code__, namespace, name, function.__defaults__, function.__closure__
            )
    namespace.update(python_functions)
    name = kernel.py_func.__name__
    if name not in python_functions:
        raise TypeError(f"{name!r} is not a kernel of {__name__}")
    return python_functions[name]
