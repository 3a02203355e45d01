"""The drive loop's periods compiled, off the interpreter: wait, read, update, write, record.

In the Python form of :class:`~hls_controller.realtime_loop.RealtimeLoop` each period needs
the interpreter, and waits for it while the node's executor thread runs Python (a
``loop_samples`` publish holds it for about 0.5 ms: five 10 kHz periods). Here the same
period runs as one numba ``nogil`` function, :func:`run_block`, over blocks of periods:

1. wait for ``t_k = t_0 + k Ts`` (:func:`~hls_common.compiled_clock.sleep_until_ns` to
   ``t_k - wake_ahead``, then spin on the clock); skip to the newest period due when the
   next one is due already;
2. ``read`` the drive (its C function, :mod:`hls_common.compiled_drive_io`);
3. the controller runtime's update for a runtime with gains in force and a reference: the
   trajectory at ``k Ts`` (:func:`~hls_controller.trajectory.evaluate_trajectory`) or the
   position reference, then :func:`runtime_update`, the function
   :meth:`ControllerRuntime.step <hls_controller.runtime.ControllerRuntime.step>` runs too;
4. the soft limits' braking envelope (:func:`soft_limit_cut`), the cut the controller node
   applies to a command it publishes;
5. ``write`` the drive; the period into the loop's ring and counters.

What changes the runtime (gains, references, trajectory, hold, reset, options) stays in
Python: whoever wants to change it asks through :class:`~hls_controller.realtime_loop.RuntimeLock`,
which the loop's thread holds for a block; the block ends after the period in which the
request was seen, and the loop hands the runtime back. The first period after a change
(gains switched bumplessly, the reference taken from the first measurement, a trajectory
started) runs in Python; the periods after it run compiled again. Both forms compute the
same numbers (``tests/hls_controller/test_compiled_loop.py`` checks them bit for bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from hls_common.compiled_clock import data_pointer, monotonic_ns, release_fence, sleep_until_ns
from hls_common.soft_limits import braking_cut

from . import controller_state as cs
from .kernel import controller_step_into
from .trajectory import evaluate_trajectory

__all__ = [
    "CTL_SIZE",
    "RUNTIME_COUNTER_SIZE",
    "SOFT_SIZE",
    "controller_inputs",
    "run_block",
    "runtime_update",
    "soft_limit_cut",
    "soft_vector",
]

# The runtime's scalars a block reads and writes (float64), filled by
# ControllerRuntime.export_block and read back by ControllerRuntime.import_block.
C_REFERENCE_M = 0
C_REFERENCE_VELOCITY_M_S = 1
C_LAST_COMMAND_A = 2
C_REFERENCE_ORIGIN_M = 3  # r0 of a two-degree-of-freedom controller
C_TRAJECTORY_START_S = 4  # the trajectory's start in the stamps' time base [s]
C_TRAJECTORY_INDEX = 5  # TrajectoryCursor.index
C_FOLLOW_TRAJECTORY = 6  # 1: evaluate the trajectory each period, 0: hold C_REFERENCE_M
C_USE_REFERENCE_VELOCITY = 7  # 1: the trajectory's velocity is the velocity reference
C_DESIGN_REVISION = 8
CTL_SIZE = 9

# The runtime's counters a block adds to (int64): RuntimeCounters' fields of the same name.
U_UPDATES = 0
U_SATURATED_UPDATES = 1
U_MEASUREMENT_FAULTS = 2
RUNTIME_COUNTER_SIZE = 3

# LoopTiming.counts (int64).
T_PERIODS = 0
T_SKIPPED_PERIODS = 1
T_LATE_PERIODS = 2
T_MAX_REACTION_LATENCY_NS = 3
T_SOFT_LIMIT_CUTS = 4
TIMING_SIZE = 5

# The soft limits of a drive loop (float64, :func:`soft_vector`): the limits, and the last
# finite measurement, which a period without one (a late TPDO) cuts from.
S_ENABLED = 0  # 1.0: cut; 0.0: the limits are off
S_LOWER_M = 1
S_UPPER_M = 2
S_ACCELERATION_PER_AMPERE = 3  # Kt/(R M) [m/s^2 per A]
S_LAST_POSITION_M = 4  # NaN until a finite measurement came
S_LAST_VELOCITY_M_S = 5
S_PERIODS_SINCE = 6  # periods since that measurement
SOFT_SIZE = 7

_LATENCY_CAP_NS = np.iinfo(np.uint32).max


@numba.njit(cache=True, nogil=True)
def controller_inputs(error, e_pos, e_vel, r, origin, rv):
    """Fill the controller's input ``error``, shape (m,): ``[e]``, ``[e, e_vel]`` or
    ``[e, e_vel, r - r0, r_vel]`` (gains.INPUT_LAYOUTS) [m, m/s, m, m/s]."""
    m = error.shape[0]
    error[0] = e_pos
    if m > 1:
        error[1] = e_vel
    if m == 4:
        error[2] = r - origin
        error[3] = rv


def soft_vector(limits=None) -> np.ndarray:
    """The soft-limits vector of :func:`soft_limit_cut` for ``limits``
    (:class:`~hls_common.soft_limits.SoftLimits`; None or disabled: no cut)."""
    soft = np.zeros(SOFT_SIZE)
    soft[S_LAST_POSITION_M] = soft[S_LAST_VELOCITY_M_S] = math.nan
    if limits is not None and limits.enabled:
        soft[S_ENABLED] = 1.0
        soft[S_LOWER_M] = limits.lower_m
        soft[S_UPPER_M] = limits.upper_m
        soft[S_ACCELERATION_PER_AMPERE] = limits.acceleration_per_ampere_m_s2_per_a
    return soft


@numba.njit(cache=True, nogil=True)
def soft_limit_cut(soft, command_a, position_m, velocity_m_s, current_limit_a, period_s):
    """The command [A] the soft limits allow (:func:`hls_common.soft_limits.braking_cut`).

    A period without a finite measurement (the drive's TPDOs came late: the runtime holds its
    last command) is cut from the last finite one, advanced at its velocity over the periods
    since: the held command is cut as the table nears the limit, not applied blind. Before any
    finite measurement, and with the limits off, the command is returned as it is.

    Parameters
    ----------
    soft : ndarray, shape (SOFT_SIZE,)
        :func:`soft_vector`; its last measurement is updated in place.
    command_a, position_m, velocity_m_s : float
        The update's command [A] and the measurement it answers [m, m/s].
    current_limit_a, period_s : float
        The controller's current limit [A] and the period [s].
    """
    if soft[S_ENABLED] == 0.0:
        return command_a
    if math.isfinite(position_m) and math.isfinite(velocity_m_s):
        soft[S_LAST_POSITION_M] = position_m
        soft[S_LAST_VELOCITY_M_S] = velocity_m_s
        soft[S_PERIODS_SINCE] = 0.0
    elif math.isfinite(soft[S_LAST_POSITION_M]):
        soft[S_PERIODS_SINCE] += 1.0
        velocity_m_s = soft[S_LAST_VELOCITY_M_S]
        position_m = soft[S_LAST_POSITION_M] + velocity_m_s * soft[S_PERIODS_SINCE] * period_s
    else:
        return command_a
    return braking_cut(
        command_a,
        position_m,
        velocity_m_s,
        soft[S_LOWER_M],
        soft[S_UPPER_M],
        soft[S_ACCELERATION_PER_AMPERE],
        current_limit_a,
        period_s,
    )


@numba.njit(cache=True, nogil=True)
def runtime_update(
    row,
    stamp_s,
    r,
    rv,
    position,
    velocity,
    origin,
    last_command,
    revision,
    x,
    x_next,
    a,
    b,
    c,
    d,
    l_aw,
    ff,
    current_limit_a,
    anti_windup,
    hybrid,
    error,
):
    """The update of :meth:`ControllerRuntime.step <hls_controller.runtime.ControllerRuntime.step>`
    with gains in force and the reference ``r``, ``rv`` of this period known: both forms
    of the loop run this function.

    ``e = r - y``, ``e_vel = r_vel - y_vel``; a non-finite error (the velocity's only for
    a controller that takes it) holds ``last_command`` and does not advance ``x``; else the
    controller kernel's step (:func:`~hls_controller.kernel.controller_step_into`) with
    the inputs of :func:`controller_inputs`. Fills ``row`` (``controller_state.FIELDS``
    but the compute time).

    Returns
    -------
    u_sat : float
        The command [A].
    saturated, fault : bool
        The limit cut the command; the measurement was not finite.
    """
    m = error.shape[0]
    e_pos = r - position
    e_vel = rv - velocity
    row[cs.STAMP_S] = stamp_s
    row[cs.REFERENCE_M] = r
    row[cs.REFERENCE_VELOCITY_M_S] = rv
    row[cs.POSITION_ERROR_M] = e_pos
    row[cs.VELOCITY_ERROR_M_S] = e_vel
    fault = not (math.isfinite(e_pos) and (math.isfinite(e_vel) or m == 1))
    if fault:
        u_sat = last_command
        u_unsat = u_sat
        u_ff = 0.0
    else:
        controller_inputs(error, e_pos, e_vel, r, origin, rv)
        u_unsat, u_sat, u_ff = controller_step_into(
            x, x_next, a, b, c, d, l_aw, error, ff, rv, current_limit_a, anti_windup, position, r, hybrid
        )
    saturated = u_sat != u_unsat
    row[cs.COMMAND_UNSATURATED_A] = u_unsat
    row[cs.COMMAND_A] = u_sat
    row[cs.SATURATED] = 1.0 if saturated else 0.0
    row[cs.FEEDFORWARD_A] = u_ff
    row[cs.DESIGN_REVISION] = revision
    return u_sat, saturated, fault


@numba.njit(cache=True, nogil=True)
def run_block(
    read,
    write,
    drive_state,
    io,
    first_period,
    max_periods,
    start_ns,
    period_ns,
    wake_ahead_ns,
    period_s,
    requests,
    stop,
    ctl,
    counters,
    x,
    x_next,
    a,
    b,
    c,
    d,
    l_aw,
    ff,
    current_limit_a,
    anti_windup,
    hybrid,
    error,
    times,
    positions,
    velocities,
    row,
    soft,
    timing,
    columns,
    written,
    capacity,
):
    """Run periods from ``first_period`` until a request comes or ``max_periods`` ran.

    Parameters
    ----------
    read, write
        The drive's C functions (``READ_SIGNATURE``, ``WRITE_SIGNATURE``).
    drive_state : ndarray, shape (s,)
        What they read and write.
    io : ndarray, shape (READ_OUT_SIZE,)
        Scratch for a read.
    first_period, max_periods : int
        The period to start with and the most to run (>= 1).
    start_ns, period_ns, wake_ahead_ns : int
        ``t_0`` (monotonic clock), ``Ts`` and the spin before each due time [ns].
    period_s : float
        ``Ts`` [s]: period ``k``'s stamp is ``k * period_s``, as in the Python loop.
    requests : ndarray, shape (1,), int64
        ``requests[0] > 0``: someone waits for the runtime; the block ends.
    stop : ndarray, shape (1,), int64
        ``stop[0] != 0``: the loop is to stop; the block ends.
    ctl : ndarray, shape (CTL_SIZE,)
        The runtime's scalars (``C_*``), read and written.
    counters : ndarray, shape (RUNTIME_COUNTER_SIZE,), int64
        Added to (``U_*``).
    x, x_next, a, b, c, d, l_aw, ff, current_limit_a, anti_windup, hybrid
        :meth:`DiscreteController.kernel_arguments
        <hls_controller.discrete_controller.DiscreteController.kernel_arguments>` (``x`` and
        ``hybrid`` advanced in place) and a scratch state ``x_next``.
    error : ndarray, shape (m,)
        Scratch for the controller's input (m = d.shape[1]: 1, 2 or 4).
    times, positions, velocities : ndarray
        The trajectory (:meth:`TrajectoryCursor.arrays`; unused unless
        ``ctl[C_FOLLOW_TRAJECTORY]``).
    row : ndarray, shape (len(controller_state.FIELDS),)
        The runtime's controller-state row, filled every period.
    soft : ndarray, shape (SOFT_SIZE,)
        The soft limits (:func:`soft_vector`), their last measurement advanced in place.
    timing : ndarray, shape (TIMING_SIZE,), int64
        The loop's counters (``T_*``), live.
    columns : tuple of ndarray
        The ring's columns, in ``realtime_loop.SAMPLE_FIELDS`` order.
    written : ndarray, shape (1,), int64
        Periods appended to the ring; advanced after each period's slot is filled.
    capacity : int
        The ring's length.

    Returns
    -------
    int
        The next period (the one a following block starts with).
    """
    (
        c_period,
        c_pos,
        c_vel,
        c_ref,
        c_ref_vel,
        c_unsat,
        c_cmd,
        c_ff,
        c_true_pos,
        c_true_vel,
        c_read,
        c_reaction,
        c_revision,
    ) = columns
    # A numba intrinsic: numba passes its typing context, which mypy does not see.
    drive_p = data_pointer(drive_state)  # type: ignore[call-arg,var-annotated]
    io_p = data_pointer(io)
    follow = ctl[C_FOLLOW_TRAJECTORY] != 0.0
    use_velocity = ctl[C_USE_REFERENCE_VELOCITY] != 0.0
    trajectory_start = ctl[C_TRAJECTORY_START_S]
    index = int(ctl[C_TRAJECTORY_INDEX])
    origin = ctl[C_REFERENCE_ORIGIN_M]
    revision = ctl[C_DESIGN_REVISION]
    r = ctl[C_REFERENCE_M]
    rv = ctl[C_REFERENCE_VELOCITY_M_S]
    last_command = ctl[C_LAST_COMMAND_A]
    k = first_period
    run = 0
    while run < max_periods:
        due = start_ns + k * period_ns
        now = monotonic_ns()
        if now >= due + period_ns:
            # Woke after the next period was due too: skip to the newest one due.
            newest = (now - start_ns) // period_ns
            timing[T_SKIPPED_PERIODS] += newest - k
            k = newest
            due = start_ns + k * period_ns
        else:
            if due - now - wake_ahead_ns > 0:
                sleep_until_ns(due - wake_ahead_ns)
            while monotonic_ns() < due:
                pass
        t_read = monotonic_ns()
        read(drive_p, k, io_p)
        position = io[0]
        velocity = io[1]
        # ControllerRuntime.step(k Ts, position, velocity), for a runtime with gains and a
        # reference (the only one a block is run for).
        stamp_s = k * period_s
        if follow:
            tau = stamp_s - trajectory_start if trajectory_start != 0.0 else stamp_s
            r, rv_trajectory, index = evaluate_trajectory(times, positions, velocities, index, tau)
            rv = rv_trajectory if use_velocity else 0.0
        u_sat, saturated, fault = runtime_update(
            row,
            stamp_s,
            r,
            rv,
            position,
            velocity,
            origin,
            last_command,
            revision,
            x,
            x_next,
            a,
            b,
            c,
            d,
            l_aw,
            ff,
            current_limit_a,
            anti_windup,
            hybrid,
            error,
        )
        counters[U_UPDATES] += 1
        if saturated:
            counters[U_SATURATED_UPDATES] += 1
        if fault:
            counters[U_MEASUREMENT_FAULTS] += 1
        last_command = u_sat
        # The soft limits cut what is written, not the runtime's own command (as the node's
        # topic path and the offline loop do).
        command = soft_limit_cut(soft, u_sat, position, velocity, current_limit_a, period_s)
        if command < u_sat or command > u_sat:  # a cut (never a NaN)
            timing[T_SOFT_LIMIT_CUTS] += 1
            row[cs.COMMAND_A] = command
        write(drive_p, command)
        t_written = monotonic_ns()
        reaction = t_written - due
        if reaction > period_ns:
            timing[T_LATE_PERIODS] += 1
        if reaction > timing[T_MAX_REACTION_LATENCY_NS]:
            timing[T_MAX_REACTION_LATENCY_NS] = reaction
        slot = written[0] % capacity
        c_period[slot] = k
        c_pos[slot] = position
        c_vel[slot] = velocity
        c_ref[slot] = r
        c_ref_vel[slot] = rv
        c_unsat[slot] = row[cs.COMMAND_UNSATURATED_A]
        c_cmd[slot] = command
        c_ff[slot] = row[cs.FEEDFORWARD_A]
        c_true_pos[slot] = io[2]
        c_true_vel[slot] = io[3]
        c_read[slot] = min(t_read - due, _LATENCY_CAP_NS)
        c_reaction[slot] = min(reaction, _LATENCY_CAP_NS)
        c_revision[slot] = int(revision)
        release_fence()  # the reader may take the slot once it sees the count
        written[0] += 1
        timing[T_PERIODS] += 1
        run += 1
        k += 1
        if requests[0] > 0 or stop[0] != 0:
            break
    ctl[C_REFERENCE_M] = r
    ctl[C_REFERENCE_VELOCITY_M_S] = rv
    ctl[C_LAST_COMMAND_A] = last_command
    ctl[C_TRAJECTORY_INDEX] = index
    return k
