"""Offline closed loop: plant and controller fused in one compiled loop, no ROS.

For sweeps, benchmarks and tests. Each step does what the lockstep graph does, in the
same order and with the same kernels:

1. ``ballscrew_sim.kernel.measure`` at ``t_k`` (encoder, differenced velocity, noise k);
2. error ``[r_k - y, r_vel_k - y_vel]`` (or ``[r_k - y]``), friction feed-forward and
   ``hls_controller.kernel.controller_update`` (the kernel the controller node runs; here
   its ``_into`` form with a preallocated buffer);
3. the controller's soft limits, then the simulator's (``hls_common.soft_limits``, the
   braking envelope both nodes apply, when given);
4. ``ballscrew_sim.kernel.advance_period`` with that command over ``[t_k, t_k+1)`` (its
   ``advance_period_with`` form, the per-period constants computed once per run).

Given the per-step references a ROS lockstep run used (its ``/ballscrew/controller_state``
records them), the commands and positions are bit-identical to that run.
"""

from __future__ import annotations

from typing import Any, Dict, NamedTuple, Optional

import numpy as np
from numba import njit

from ballscrew_sim import kernel as plant_kernel
from ballscrew_sim.plant import PlantParameters, new_state, noise_sequence
from hls_common.soft_limits import SoftLimits, braking_cut

from hls_controller import kernel
from hls_controller.errors import ControllerError
from hls_controller.discrete_controller import ControllerOptions, DiscreteController
from hls_controller.gains import ControllerGains

__all__ = ["simulate_closed_loop", "loop_arguments", "LoopArguments", "OUTPUTS"]

# Columns of the compiled loop's record.
_T, _Y, _V, _XT, _VT, _FRICTION, _UNSAT, _SAT, _FF, _APPLIED, _EP, _EV, _AT_LIMIT, _CMD = range(14)
_RECORD_SIZE = 14
#: A soft-limits vector: enabled (1.0/0.0), lower [m], upper [m], acceleration per ampere.
_NO_SOFT_LIMITS = np.zeros(4)

#: Keys of the result of :func:`simulate_closed_loop` (all arrays of shape (N,)).
OUTPUTS = (
    "t_s",
    "reference_m",
    "reference_velocity_m_s",
    "position_m",
    "velocity_m_s",
    "true_position_m",
    "true_velocity_m_s",
    "friction_n",
    "position_error_m",
    "velocity_error_m_s",
    "command_unsaturated_a",
    "command_a",
    "saturated",
    "feedforward_a",
    "applied_current_a",
    "at_limit",
)


@njit(cache=True)
def _run(
    plant_state,
    p,
    noise_m,
    x,
    a,
    b,
    c,
    d,
    l_aw,
    ff,
    current_limit_a,
    anti_windup,
    hybrid,
    reference_m,
    reference_velocity_m_s,
    record,
    controller_soft,
    drive_soft,
):
    n_inputs = d.shape[1]
    error = np.zeros(n_inputs)
    # Allocated once: the controller kernel builds the next state here (no per-step
    # allocation), and the plant's per-period constants are the same expressions of p
    # that advance_period evaluates, computed once (bit-identical results).
    x_next = np.empty(x.shape[0])
    n_sub, h, tau, decay_h = plant_kernel.period_constants(p)
    ts = p[plant_kernel.P_CONTROL_PERIOD]
    for k in range(reference_m.shape[0]):
        record[k, _T] = plant_state[plant_kernel.S_STEP] * ts
        record[k, _XT] = plant_state[plant_kernel.S_POSITION]
        record[k, _VT] = plant_state[plant_kernel.S_VELOCITY]
        record[k, _FRICTION] = plant_state[plant_kernel.S_FRICTION]
        record[k, _AT_LIMIT] = plant_state[plant_kernel.S_AT_LIMIT]
        y, v = plant_kernel.measure(plant_state, p, noise_m[k])
        rv = reference_velocity_m_s[k]
        e_pos = reference_m[k] - y
        e_vel = rv - v
        error[0] = e_pos
        if n_inputs > 1:
            error[1] = e_vel
        if n_inputs == 4:  # a two-degree-of-freedom controller sees the reference too
            error[2] = reference_m[k] - reference_m[0]  # r - r0 (gains.INPUT_LAYOUTS)
            error[3] = rv
        u_unsat, u_sat, u_ff = kernel.controller_step_into(
            x,
            x_next,
            a,
            b,
            c,
            d,
            l_aw,
            error,
            ff,
            rv,
            current_limit_a,
            anti_windup,
            y,
            reference_m[k],
            hybrid,
        )
        record[k, _Y] = y
        record[k, _V] = v
        record[k, _EP] = e_pos
        record[k, _EV] = e_vel
        record[k, _UNSAT] = u_unsat
        record[k, _SAT] = u_sat
        record[k, _FF] = u_ff
        # The soft limits, as the controller node and then the simulator apply them.
        u_cmd = u_sat
        if controller_soft[0] != 0.0:
            u_cmd = braking_cut(
                u_sat, y, v, controller_soft[1], controller_soft[2], controller_soft[3], current_limit_a, ts
            )
        record[k, _CMD] = u_cmd
        u_plant = u_cmd
        if drive_soft[0] != 0.0:
            u_plant = braking_cut(
                u_cmd, y, v, drive_soft[1], drive_soft[2], drive_soft[3], p[plant_kernel.P_CURRENT_LIMIT], ts
            )
        record[k, _APPLIED] = plant_kernel.advance_period_with(
            plant_state, u_plant, p, n_sub, h, tau, decay_h
        )


def _soft_vector(limits: Optional[SoftLimits]) -> np.ndarray:
    if limits is None or not limits.enabled:
        return _NO_SOFT_LIMITS
    return np.array([1.0, limits.lower_m, limits.upper_m, limits.acceleration_per_ampere_m_s2_per_a])


def _per_step(name: str, values, n: Optional[int]) -> np.ndarray:
    array = np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(-1))
    if n is not None and array.size != n:
        raise ControllerError(f"{name} must have one value per step ({n}), got {array.size}")
    if not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ControllerError(f"{name}[{bad}] is {array[bad]!r}; references must be finite")
    return array


class LoopArguments(NamedTuple):
    """The arguments of the fused loop ``_run``, in its order (``_run(*arguments)``).

    The loop writes ``plant_state``, ``controller_state``, ``hybrid_vector`` and ``record``
    in place: after a run they hold the final states and the per-step record, shape
    (N, ``_RECORD_SIZE``).
    """

    plant_state: np.ndarray
    plant_vector: np.ndarray
    noise_m: np.ndarray
    controller_state: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    anti_windup_gain: np.ndarray
    feedforward: np.ndarray
    current_limit_a: float
    anti_windup_code: int
    hybrid_vector: np.ndarray
    reference_m: np.ndarray
    reference_velocity_m_s: np.ndarray
    record: np.ndarray
    controller_soft_limits: np.ndarray
    drive_soft_limits: np.ndarray


def loop_arguments(
    gains: ControllerGains,
    plant: PlantParameters,
    reference_m,
    reference_velocity_m_s=None,
    options: Optional[ControllerOptions] = None,
    *,
    controller_state: Optional[np.ndarray] = None,
    plant_state: Optional[np.ndarray] = None,
    noise_m: Optional[np.ndarray] = None,
    anti_windup_gain: Optional[np.ndarray] = None,
    hybrid_vector: Optional[np.ndarray] = None,
    controller_soft_limits: Optional[SoftLimits] = None,
    drive_soft_limits: Optional[SoftLimits] = None,
) -> "LoopArguments":
    """The arguments of the fused loop ``_run`` for :func:`simulate_closed_loop`'s, checked.

    For a benchmark that times the loop itself (``bench.offline``, ``bench.nogil``), built
    exactly as :func:`simulate_closed_loop` builds them. Parameters, defaults and errors are
    that function's; the record, shape (N, ``_RECORD_SIZE``), is zeros.
    """
    options = options or ControllerOptions()
    if not isinstance(plant, PlantParameters):
        raise ControllerError("plant must be a ballscrew_sim.plant.PlantParameters")
    if abs(gains.sample_time_s - plant.control_period_s) > 1e-12 * plant.control_period_s:
        raise ControllerError(
            f"controller.sample_time = {gains.sample_time_s:g} s differs from the plant's "
            f"control_period_s = {plant.control_period_s:g} s"
        )
    reference = _per_step("reference_m", reference_m, None)
    n = reference.size
    velocity = (
        np.zeros(n)
        if reference_velocity_m_s is None
        else _per_step("reference_velocity_m_s", reference_velocity_m_s, n)
    )
    noise = noise_sequence(plant, n) if noise_m is None else _per_step("noise_m", noise_m, n)
    # DiscreteController builds the anti-windup gain and feed-forward vector exactly as the
    # node does.
    if anti_windup_gain is None:
        controller = DiscreteController(gains, options)
        if controller_state is not None:
            controller.set_state(controller_state)
        x = controller.state
        anti_windup_gain = controller.anti_windup_gain
    else:
        anti_windup_gain = np.ascontiguousarray(anti_windup_gain, dtype=np.float64)
        if anti_windup_gain.shape != (gains.n_states,):
            raise ControllerError(
                f"anti_windup_gain must have shape ({gains.n_states},), got {anti_windup_gain.shape}"
            )
        x = (
            np.zeros(gains.n_states)
            if controller_state is None
            else np.array(controller_state, dtype=np.float64).reshape(gains.n_states)
        )
    state = new_state(plant) if plant_state is None else np.array(plant_state, dtype=np.float64)
    hybrid = (
        options.hybrid_integrator.vector(gains)
        if hybrid_vector is None
        else np.array(hybrid_vector, dtype=np.float64)
    )
    return LoopArguments(
        state,
        plant.to_array(),
        noise,
        x,
        gains.a,
        gains.b,
        gains.c,
        gains.d,
        anti_windup_gain,
        options.feedforward.to_array(),
        options.current_limit_a,
        options.anti_windup_code,
        hybrid,
        reference,
        velocity,
        np.zeros((n, _RECORD_SIZE)),
        _soft_vector(controller_soft_limits),
        _soft_vector(drive_soft_limits),
    )


def simulate_closed_loop(
    gains: ControllerGains,
    plant: PlantParameters,
    reference_m,
    reference_velocity_m_s=None,
    options: Optional[ControllerOptions] = None,
    **initial: Any,
) -> Dict[str, np.ndarray]:
    """Run the closed loop for ``len(reference_m)`` control periods.

    The arguments from ``controller_state`` on are keyword-only (``**initial``, checked by
    :func:`loop_arguments`: an unknown keyword is a ``TypeError`` that names it).

    Parameters
    ----------
    gains : ControllerGains
        Discrete controller; its sample time must equal ``plant.control_period_s``.
    plant : ballscrew_sim.plant.PlantParameters
    reference_m : array_like, shape (N,)
        Position reference used at step k [m].
    reference_velocity_m_s : array_like, shape (N,), optional
        Velocity reference at step k [m/s]; zeros when omitted (velocity error ``-y_vel``).
    options : ControllerOptions, optional
        Current limit, anti-windup, feed-forward.
    controller_state : ndarray, shape (n,), optional
        Initial controller state (default zeros, as a freshly started controller node).
    plant_state : ndarray, shape (ballscrew_sim.kernel.STATE_SIZE,), optional
        Initial plant state (default ``new_state(plant)``); not modified.
    noise_m : ndarray, shape (N,), optional
        Measurement noise per step [m]; default ``noise_sequence(plant, N)``, the sequence
        the simulator node draws.
    anti_windup_gain : ndarray, shape (n,), optional
        ``DiscreteController(gains, options).anti_windup_gain``, when the caller has it (a
        sweep runs many cases on one design: the gain takes longer than a short run).
    hybrid_vector : ndarray, optional
        ``options.hybrid_integrator.vector(gains)``, when the caller has it (copied: the run
        starts with the integrator's own state as given).
    controller_soft_limits, drive_soft_limits : SoftLimits, optional
        The controller's and the simulator's soft limits (``ControllerNodeConfig.soft_limits``,
        ``ballscrew_sim.simulator.drive_soft_limits``); none by default. A loop that stays
        clear of them is not changed by them.

    Returns
    -------
    dict of ndarray, shape (N,)
        Keys :data:`OUTPUTS`: ``t_s`` (t_k), the references used, measured ``position_m``
        and ``velocity_m_s``, the true state and friction at t_k, the errors, the command
        before/after the controller's limit (``saturated`` 1.0 where they differ), the
        feed-forward part, the current the plant applied over ``[t_k, t_k+1)`` and the
        end-stop flag. Also ``final_controller_state``, shape (n,), the controller state
        after the last step (to continue a run).

    Raises
    ------
    ControllerError
        Mismatched sample time, wrong sizes, or non-finite references.
    """
    arguments = loop_arguments(gains, plant, reference_m, reference_velocity_m_s, options, **initial)
    _run(*arguments)
    record = arguments.record
    return {
        "t_s": record[:, _T].copy(),
        "reference_m": arguments.reference_m,
        "reference_velocity_m_s": arguments.reference_velocity_m_s,
        "position_m": record[:, _Y].copy(),
        "velocity_m_s": record[:, _V].copy(),
        "true_position_m": record[:, _XT].copy(),
        "true_velocity_m_s": record[:, _VT].copy(),
        "friction_n": record[:, _FRICTION].copy(),
        "position_error_m": record[:, _EP].copy(),
        "velocity_error_m_s": record[:, _EV].copy(),
        "command_unsaturated_a": record[:, _UNSAT].copy(),
        "command_a": record[:, _CMD].copy(),
        "saturated": (record[:, _UNSAT] != record[:, _SAT]).astype(np.float64),
        "feedforward_a": record[:, _FF].copy(),
        "applied_current_a": record[:, _APPLIED].copy(),
        "at_limit": record[:, _AT_LIMIT].copy(),
        "final_controller_state": arguments.controller_state,
        "final_hybrid_vector": arguments.hybrid_vector,
    }
