"""The simulated drive's period, compiled: what :class:`~ballscrew_sim.drive.SimulatedDrive` does
on read and write, on one float64 array, callable from Python and from a compiled loop.

The drive's whole state is one array (``DRIVE_STATE_SIZE``)::

    [0, STATE_SIZE)                       the plant state (kernel.S_*)
    [D_PARAMS, D_PARAMS + PARAM_SIZE)     the plant's parameter vector (kernel.P_*)
    D_HELD_A                              the current held over skipped periods [A]
    D_ENABLED                             1.0: the currents written are applied; 0.0: 0 A
    D_NOISE_STD_M                         position noise std [m] (0: none)
    D_NOISE_NEXT, D_NOISE_END             noise draws used / drawn so far (counts)
    [D_NOISE, D_NOISE + NOISE_RING)       the noise drawn ahead, draw i at i % NOISE_RING

Period ``k`` (:func:`read_period`): advance through any periods before ``k`` at the held
current (as an amplifier holds its set point while the loop skips), then measure with the
next noise draw. :func:`write_period` holds a finite current and advances one period (a
non-finite one holds the last: :func:`~ballscrew_sim.kernel.advance_period`); a drive that
is not enabled applies 0 A instead, as an amplifier without its power stage does. The draws are
numpy's ``default_rng(noise_seed)``, made ahead in Python (``SimulatedDrive.prepare``): the
same sequence, one draw per measurement, as :class:`~ballscrew_sim.plant.BallscrewPlant`.

``read_cfunc`` and ``write_cfunc`` are the same two functions with the C signatures of
:mod:`hls_common.compiled_drive_io`.
"""

from __future__ import annotations

import math

import numba
from hls_common.compiled_drive_io import READ_OUT_SIZE, READ_SIGNATURE, WRITE_SIGNATURE
from numba import carray, cfunc

from . import kernel

__all__ = ["DRIVE_STATE_SIZE", "NOISE_RING", "read_cfunc", "read_period", "write_cfunc", "write_period"]

D_PARAMS = kernel.STATE_SIZE
D_HELD_A = D_PARAMS + kernel.PARAM_SIZE
D_NOISE_STD_M = D_HELD_A + 1
D_NOISE_NEXT = D_HELD_A + 2
D_NOISE_END = D_HELD_A + 3
D_ENABLED = D_HELD_A + 4
D_NOISE = D_HELD_A + 5
#: Noise draws kept ahead: more than the compiled loop's longest block.
NOISE_RING = 4096
DRIVE_STATE_SIZE = D_NOISE + NOISE_RING


@numba.njit(cache=True, nogil=True)
def read_period(drive, period, out):
    """Measure period ``period`` into ``out[0:4]``: position, velocity, true position and
    velocity [m, m/s] (module docstring). The caller has made a noise draw ready."""
    state = drive[: kernel.STATE_SIZE]
    p = drive[D_PARAMS:D_HELD_A]
    while state[kernel.S_STEP] < period:  # periods the loop skipped: the current is held
        kernel.advance_period(state, drive[D_HELD_A], p)
    noise = 0.0
    if drive[D_NOISE_STD_M] > 0.0:
        draw = int(drive[D_NOISE_NEXT])
        noise = drive[D_NOISE + draw % NOISE_RING]
        drive[D_NOISE_NEXT] = draw + 1
    out[2] = state[kernel.S_POSITION]
    out[3] = state[kernel.S_VELOCITY]
    out[0], out[1] = kernel.measure(state, p, noise)


@numba.njit(cache=True, nogil=True)
def write_period(drive, current_a):
    """Apply ``current_a`` [A] over the period just read (the plant advances one period);
    0 A while the drive is not enabled."""
    if drive[D_ENABLED] == 0.0:
        current_a = 0.0
    if math.isfinite(current_a):
        drive[D_HELD_A] = current_a
    kernel.advance_period(drive[: kernel.STATE_SIZE], current_a, drive[D_PARAMS:D_HELD_A])


@cfunc(READ_SIGNATURE, cache=True, nopython=True)
def read_cfunc(drive_p, period, out_p):
    read_period(carray(drive_p, (DRIVE_STATE_SIZE,)), period, carray(out_p, (READ_OUT_SIZE,)))


@cfunc(WRITE_SIGNATURE, cache=True, nopython=True)
def write_cfunc(drive_p, current_a):
    write_period(carray(drive_p, (DRIVE_STATE_SIZE,)), current_a)
