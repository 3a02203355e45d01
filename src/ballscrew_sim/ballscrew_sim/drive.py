"""The simulated table as a drive of the controller's in-process loop (plugin ``simulated``).

``hls_controller`` runs a 10 kHz loop in one process with its drive, as ros2_control runs a
hardware interface (:mod:`hls_controller.drive`). :class:`SimulatedDrive` is this package's
plant behind that interface: the controller package never imports it; it finds it by the
entry point ``simulated`` of the group ``hls_controller.drives`` (``setup.py``).

Period ``k`` is ``[k Ts, (k+1) Ts)`` of sim time, so sim time keeps pace with the loop's wall
clock: :meth:`SimulatedDrive.read` first advances through any periods the loop skipped,
holding the last current written, as an amplifier holds its set point.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np
from hls_common.compiled_drive_io import CompiledDriveIO

from . import drive_kernel as dk
from . import kernel
from .plant import BallscrewPlant, PlantParameters

__all__ = ["SimulatedDrive", "simulated_drive"]


class SimulatedDrive:
    """:class:`~ballscrew_sim.plant.BallscrewPlant` behind the ``hls_controller`` Drive protocol.

    Parameters
    ----------
    params : PlantParameters
        The plant; its ``control_period_s`` is the loop's.

    Notes
    -----
    The plant lives in one array (:mod:`ballscrew_sim.drive_kernel`), which :meth:`read` and
    :meth:`write` advance with the same compiled functions that :meth:`compiled_io` hands to
    a compiled loop as C functions: the two forms are one period, and the loop may switch
    between them at any period.
    """

    joint_name = "ballscrew"

    def __init__(self, params: PlantParameters) -> None:
        self._state = np.zeros(dk.DRIVE_STATE_SIZE)
        self.plant = BallscrewPlant(params, arrays=(self._state[:kernel.STATE_SIZE],
                                                    self._state[dk.D_PARAMS:dk.D_HELD_A]))
        self.control_period_s = params.control_period_s
        self._state[dk.D_NOISE_STD_M] = params.noise_std_m
        # One draw per measurement from default_rng(noise_seed), as the plant draws them.
        self._rng = np.random.default_rng(params.noise_seed)
        self._out = np.zeros(4)
        self.prepare()
        # numba loads the kernels from its cache at the first call: here, on a scratch copy.
        scratch = self._state.copy()
        dk.read_period(scratch, 0, self._out)
        dk.write_period(scratch, 0.0)

    def prepare(self) -> int:
        """Draw the noise of the next measurements ahead; how many reads are ready (>= 1)."""
        state = self._state
        if state[dk.D_NOISE_STD_M] == 0.0:
            return 2 ** 62
        used, drawn = int(state[dk.D_NOISE_NEXT]), int(state[dk.D_NOISE_END])
        missing = dk.NOISE_RING - (drawn - used)
        if missing > 0:
            draws = self._rng.normal(0.0, state[dk.D_NOISE_STD_M], missing)
            slots = (drawn + np.arange(missing)) % dk.NOISE_RING
            state[dk.D_NOISE + slots] = draws
            state[dk.D_NOISE_END] = drawn + missing
        return dk.NOISE_RING

    def read(self, period: int) -> Tuple[float, float]:
        """Encoder position [m] and velocity [m/s] at the start of ``period``."""
        state = self._state
        if state[dk.D_NOISE_STD_M] > 0.0 and state[dk.D_NOISE_NEXT] >= state[dk.D_NOISE_END]:
            self.prepare()
        out = self._out
        dk.read_period(state, period, out)
        return float(out[0]), float(out[1])

    def write(self, current_a: float) -> None:
        """Apply ``current_a`` [A] over the period just read (the plant advances one period)."""
        dk.write_period(self._state, current_a)

    def hold(self) -> None:
        """0 A from now on (the plant is not advanced: nothing steps it)."""
        self._state[dk.D_HELD_A] = 0.0

    def true_state(self) -> Tuple[float, float]:
        """True position [m] and velocity [m/s] now: at the start of the period just read
        (the loop records it with the measurement), at its end after the write."""
        state = self.plant
        return state.position_m, state.velocity_m_s

    def compiled_io(self) -> CompiledDriveIO:
        """The period as C functions on this drive's state, for a compiled loop."""
        return CompiledDriveIO(dk.read_cfunc, dk.write_cfunc, self._state, self.prepare)


def simulated_drive(*, control_period_s: float, params_file: str = "") -> SimulatedDrive:
    """The ``simulated`` plugin: the package's ``config/sim_node.yaml`` (its ``/**/ballscrew_sim``
    plant parameters), overlaid by ``params_file``, at the loop's ``control_period_s`` [s].

    Raises
    ------
    PlantParameterError
        A plant parameter is invalid (named), e.g. ``substeps`` too few for the period.
    """
    params = PlantParameters.from_file(params_file or None)
    if params.control_period_s != control_period_s:
        params = params.replace(control_period_s=control_period_s)  # re-validated (substeps)
    return SimulatedDrive(params)
