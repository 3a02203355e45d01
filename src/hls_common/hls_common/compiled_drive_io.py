"""The C interface of a compiled drive: what a drive hands the controller's compiled loop.

A drive of ``hls_controller``'s in-process loop (``hls_controller.drive``) may offer its
period as two C functions over one float64 state array (numba ``cfunc``), so that the loop
runs whole periods off the interpreter (``hls_controller.compiled_loop``). This is the
interface between the controller and a drive's package (the simulator's, an amplifier's),
kept here so that neither imports the other, as ros2_control keeps its hardware interface
apart from both controllers and hardware.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import types

__all__ = ["CompiledDriveIO", "READ_SIGNATURE", "READ_OUT_SIZE", "WRITE_SIGNATURE"]

#: ``read(state, period, out)``: the measurement of ``period`` (advancing through periods the
#: loop skipped, as the drive's ``read`` does), ``out[0:4]`` = position [m], velocity [m/s],
#: and the true position [m] and velocity [m/s] at that instant (NaN for hardware).
READ_SIGNATURE = types.void(types.CPointer(types.float64), types.int64, types.CPointer(types.float64))
READ_OUT_SIZE = 4
#: ``write(state, current_a)``: apply ``current_a`` [A] until the next write.
WRITE_SIGNATURE = types.void(types.CPointer(types.float64), types.float64)


@dataclass(frozen=True)
class CompiledDriveIO:
    """A drive's period as C functions, for the compiled loop.

    Attributes
    ----------
    read, write
        numba ``cfunc`` objects of :data:`READ_SIGNATURE` and :data:`WRITE_SIGNATURE`. They
        must do what the drive's Python ``read``/``write`` do on the same state: the loop
        switches between the two forms from period to period.
    state : ndarray, shape (n,), float64, C-contiguous
        What they read and write in place.
    prepare : callable
        ``() -> int``, called with the interpreter before each compiled block: readies the
        state (e.g. draws noise ahead) and returns how many reads it allows, >= 1.
    """

    read: object
    write: object
    state: np.ndarray
    prepare: Callable[[], int]
