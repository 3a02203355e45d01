"""Compiled controller update shared by the controller node and the offline closed loop.

Every function here is ``numba.njit(cache=True)`` on float64 arrays and is written with
explicit loops. The node calls them through numba's dispatcher, ``closed_loop`` calls them
from its own compiled loop; both run the same machine code, so a ROS lockstep run and an
offline run fed the same references give bit-identical commands. No BLAS call is used,
because a BLAS kernel may sum in a different order depending on sizes and threads.

Array layout
------------
x : (n,)      controller state, updated in place
a : (n, n)    discrete state matrix
b : (n, m)    input matrix, inputs ``[position_error_m, velocity_error_m_s]`` or
              ``[position_error_m]``
c : (1, n)    output matrix, output current [A]
d : (1, m)    feedthrough
l_aw : (n,)   anti-windup (observer) gain, A/A -> state units
error : (m,)  controller input of this update
ff : (FF_SIZE,)  friction feed-forward parameters, see ``FF_*`` indices below
hybrid : (k,)  the hybrid integrator's packed vector (``hls_controller.hybrid_integrator``)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hls_common.friction import stribeck_level

from .hybrid_integrator import (
    HI_ENABLED,
    HS_BRAKE_COMMAND_A,
    MODE_BRAKE,
    hybrid_finish,
    hybrid_prepare,
    hybrid_shift_command,
)

#: ``anti_windup`` codes understood by :func:`controller_update`.
ANTI_WINDUP_NONE = 0
ANTI_WINDUP_OBSERVER = 1

# Friction feed-forward parameter vector (see hls_controller.feedforward for the rule).
FF_ENABLED = 0  # 1.0 on, 0.0 off
FF_STATIC_FRICTION_N = 1  # Fs [N]
FF_COULOMB_FRICTION_N = 2  # Fc [N]
FF_STRIBECK_VELOCITY_M_S = 3  # ws [m/s]
FF_FORCE_PER_AMPERE_N_PER_A = 4  # Kt/R [N/A]
FF_VELOCITY_THRESHOLD_M_S = 5  # |r_vel| above this counts as a moving reference [m/s]
FF_ERROR_BAND_M = 6  # |e| below this gives no standstill term [m]
FF_GAIN = 7  # scale of the whole term [-]
FF_SIZE = 8


@njit(cache=True, inline="always")
def controller_update_into(x, x_next, a, b, c, d, l_aw, error, u_ff, current_limit_a, anti_windup):
    """One sample of ``u = C x + D e + u_ff`` and ``x+ = A x + B e [+ L (u_sat - u)]``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Controller state; overwritten with the next state.
    x_next : ndarray, shape (n,)
        Scratch buffer (its contents are overwritten): the next state is built there
        before it replaces ``x``, so a compiled loop allocates nothing per step.
    a, b, c, d : ndarray, shapes (n, n), (n, m), (1, n), (1, m)
        Discrete controller in negative-feedback form, output in A.
    l_aw : ndarray, shape (n,)
        Observer anti-windup gain. Used only when ``anti_windup`` is
        ``ANTI_WINDUP_OBSERVER``.
    error : ndarray, shape (m,)
        Reference minus measurement, m and m/s.
    u_ff : float
        Feed-forward current added before the limit [A].
    current_limit_a : float
        Symmetric limit of the applied current [A], > 0.
    anti_windup : int
        ``ANTI_WINDUP_NONE`` or ``ANTI_WINDUP_OBSERVER``.

    Returns
    -------
    u_unsat : float
        Command before the limit [A].
    u_sat : float
        Command after the limit [A].
    """
    n = x.shape[0]
    m = error.shape[0]
    u = 0.0
    for j in range(n):
        u += c[0, j] * x[j]
    for j in range(m):
        u += d[0, j] * error[j]
    u_unsat = u + u_ff
    u_sat = u_unsat
    if u_sat > current_limit_a:
        u_sat = current_limit_a
    elif u_sat < -current_limit_a:
        u_sat = -current_limit_a
    # With the observer form the state sees the command that was really applied, so the
    # integrator in W stops charging while the limit is active.
    correction = u_sat - u_unsat if anti_windup == ANTI_WINDUP_OBSERVER else 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += a[i, j] * x[j]
        for j in range(m):
            acc += b[i, j] * error[j]
        x_next[i] = acc + l_aw[i] * correction
    for i in range(n):
        x[i] = x_next[i]
    return u_unsat, u_sat


@njit(cache=True)
def controller_update(x, a, b, c, d, l_aw, error, u_ff, current_limit_a, anti_windup):
    """:func:`controller_update_into` with a freshly allocated buffer (shapes as there).

    Returns
    -------
    u_unsat, u_sat : float
        Command before and after the limit [A].
    """
    return controller_update_into(
        x, np.empty(x.shape[0]), a, b, c, d, l_aw, error, u_ff, current_limit_a, anti_windup
    )


@njit(cache=True)
def controller_output(x, c, d, error):
    """Output ``C x + D e`` [A] of the controller without changing its state."""
    u = 0.0
    for j in range(x.shape[0]):
        u += c[0, j] * x[j]
    for j in range(error.shape[0]):
        u += d[0, j] * error[j]
    return u


@njit(cache=True, inline="always")
def friction_feedforward(reference_velocity_m_s, position_error_m, ff):
    """Model-based friction compensation current [A] (0 when disabled).

    While the reference moves (``|r_vel| > FF_VELOCITY_THRESHOLD_M_S``) the term is the
    Tustin Coulomb/Stribeck force at the reference velocity
    (:func:`hls_common.friction.stribeck_level`, the simulator's law). While it rests, it is the
    Coulomb level in the direction of the position error once the error leaves the band
    ``FF_ERROR_BAND_M``. Viscous friction is part of the nominal plant the controller was
    designed for and is left to the feedback.

    Parameters
    ----------
    reference_velocity_m_s : float
        Reference velocity [m/s].
    position_error_m : float
        Reference minus measured position [m].
    ff : ndarray, shape (FF_SIZE,)
        Feed-forward parameters.

    Returns
    -------
    float
        Feed-forward current [A].
    """
    if ff[FF_ENABLED] == 0.0:
        return 0.0
    v = reference_velocity_m_s
    if v > ff[FF_VELOCITY_THRESHOLD_M_S] or v < -ff[FF_VELOCITY_THRESHOLD_M_S]:
        level = stribeck_level(
            abs(v), ff[FF_STATIC_FRICTION_N], ff[FF_COULOMB_FRICTION_N], ff[FF_STRIBECK_VELOCITY_M_S]
        )
        force = level if v > 0.0 else -level
    elif position_error_m > ff[FF_ERROR_BAND_M]:
        force = ff[FF_COULOMB_FRICTION_N]
    elif position_error_m < -ff[FF_ERROR_BAND_M]:
        force = -ff[FF_COULOMB_FRICTION_N]
    else:
        force = 0.0
    return ff[FF_GAIN] * force / ff[FF_FORCE_PER_AMPERE_N_PER_A]


@njit(cache=True)
def controller_step(
    x,
    a,
    b,
    c,
    d,
    l_aw,
    error,
    ff,
    reference_velocity_m_s,
    current_limit_a,
    anti_windup,
    position_m,
    reference_m,
    hybrid,
):
    """Feed-forward, the hybrid integrator and :func:`controller_update`, as one call for the
    node's hot path.

    ``error[0]`` is the position error used by the feed-forward rule.

    Returns
    -------
    u_unsat, u_sat, u_ff : float
        Command before and after the limit, and the feed-forward part [A].
    """
    return controller_step_into(
        x,
        np.empty(x.shape[0]),
        a,
        b,
        c,
        d,
        l_aw,
        error,
        ff,
        reference_velocity_m_s,
        current_limit_a,
        anti_windup,
        position_m,
        reference_m,
        hybrid,
    )


@njit(cache=True, inline="always")
def controller_step_into(
    x,
    x_next,
    a,
    b,
    c,
    d,
    l_aw,
    error,
    ff,
    reference_velocity_m_s,
    current_limit_a,
    anti_windup,
    position_m,
    reference_m,
    hybrid,
):
    """:func:`controller_step` with a scratch buffer ``x_next``, shape (n,), for the next
    state (see :func:`controller_update_into`): a compiled loop allocates nothing per step.

    Parameters
    ----------
    position_m, reference_m : float
        The encoder reading and the reference of this update [m]: what the hybrid
        integrator (``hybrid``, off: the linear controller exactly) judges standstill and
        the reference's jumps by.

    Returns
    -------
    u_unsat, u_sat, u_ff : float
        Command before and after the limit, and the feed-forward part [A].
    """
    u_ff = friction_feedforward(reference_velocity_m_s, error[0], ff)
    if hybrid[HI_ENABLED] == 0.0:
        u_unsat, u_sat = controller_update_into(
            x, x_next, a, b, c, d, l_aw, error, u_ff, current_limit_a, anti_windup
        )
        return u_unsat, u_sat, u_ff
    xi, mode = hybrid_prepare(hybrid, x, error, position_m, reference_m, reference_velocity_m_s)
    if mode == MODE_BRAKE:
        # This period's command is the brake: the integrator takes what makes C x + D e +
        # u_ff equal to it (and keeps it, until the release of the next update).
        hybrid_shift_command(hybrid, x, hybrid[HS_BRAKE_COMMAND_A] - controller_output(x, c, d, error) - u_ff)
    u_unsat, u_sat = controller_update_into(
        x, x_next, a, b, c, d, l_aw, error, u_ff, current_limit_a, anti_windup
    )
    hybrid_finish(hybrid, x, xi, mode, error[0])
    return u_unsat, u_sat, u_ff
