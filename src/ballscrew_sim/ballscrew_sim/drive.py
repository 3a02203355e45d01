"""The simulated table as a drive of the controller's in-process loop (plugin ``simulated``).

``hls_controller`` runs a 10 kHz loop in one process with its drive, as ros2_control runs a
hardware interface (:mod:`hls_controller.drive`). :class:`SimulatedDrive` is this package's
plant behind that interface: the controller package never imports it; it finds it by the
entry point ``simulated`` of the group ``hls_controller.drives`` (``setup.py``).

Period ``k`` is ``[k Ts, (k+1) Ts)`` of sim time, so sim time keeps pace with the loop's wall
clock: :meth:`SimulatedDrive.read` first advances through any periods the loop skipped,
holding the last current written, as an amplifier holds its set point.

Its states are three of CiA 402's (``hls_controller.drive.DRIVE_STATES``): it starts in
``switch_on_disabled`` (0 A whatever is written), :meth:`SimulatedDrive.enable` takes it to
``operation_enabled``, and :meth:`SimulatedDrive.inject_fault` latches a ``fault`` (as a
test or a simulated envelope breach would), which :meth:`SimulatedDrive.fault_reset` clears.
"""

from __future__ import annotations

import math

from typing import Optional, Tuple

import numpy as np
from hls_common.axis import AXIS_KEY
from hls_common.compiled_drive_io import CompiledDriveIO
from hls_common.params_file import read_yaml_mapping
from hls_common.drive_interface import DriveError, DriveStatus

from . import drive_kernel as dk
from . import kernel
from .params import load_sim_params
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
        self.plant = BallscrewPlant(
            params, arrays=(self._state[: kernel.STATE_SIZE], self._state[dk.D_PARAMS : dk.D_HELD_A])
        )
        self.control_period_s = params.control_period_s
        self._state[dk.D_NOISE_STD_M] = params.noise_std_m
        # One draw per measurement from default_rng(noise_seed), as the plant draws them.
        self._rng = np.random.default_rng(params.noise_seed)
        self._out = np.zeros(4)
        self._fault: Optional[Tuple[int, str]] = None  # (0x603F code, reason) while latched
        self.prepare()
        # numba loads the kernels from its cache at the first call: here, on a scratch copy.
        scratch = self._state.copy()
        dk.read_period(scratch, 0, self._out)
        dk.write_period(scratch, 0.0)

    def prepare(self) -> int:
        """Draw the noise of the next measurements ahead; how many reads are ready (>= 1)."""
        state = self._state
        if state[dk.D_NOISE_STD_M] == 0.0:
            return 2**62
        used, drawn = int(state[dk.D_NOISE_NEXT]), int(state[dk.D_NOISE_END])
        missing = dk.NOISE_RING - (drawn - used)
        if missing > 0:
            draws = self._rng.normal(0.0, state[dk.D_NOISE_STD_M], missing)
            slots = (drawn + np.arange(missing)) % dk.NOISE_RING
            state[dk.D_NOISE + slots] = draws
            state[dk.D_NOISE_END] = drawn + missing
        return dk.NOISE_RING

    def read(self, period: int) -> Tuple[float, float]:
        """Encoder position [m] and velocity [m/s] at the start of ``period``.

        Raises
        ------
        DriveError
            A fault is latched (:meth:`inject_fault`); the drive holds 0 A.
        """
        self._raise_fault()
        state = self._state
        if state[dk.D_NOISE_STD_M] > 0.0 and state[dk.D_NOISE_NEXT] >= state[dk.D_NOISE_END]:
            self.prepare()
        out = self._out
        dk.read_period(state, period, out)
        return float(out[0]), float(out[1])

    def write(self, current_a: float) -> None:
        """Apply ``current_a`` [A] over the period just read (the plant advances one period);
        0 A unless the drive is enabled."""
        dk.write_period(self._state, current_a)

    def hold(self) -> None:
        """0 A from now on (the plant is not advanced: nothing steps it)."""
        self._state[dk.D_HELD_A] = 0.0

    # -- the states (hls_common.drive_interface) ----------------------------------------------
    def enable(self) -> None:
        """``operation_enabled``: the currents written from now on are applied.

        Raises
        ------
        DriveError
            A fault is latched: :meth:`fault_reset` first.
        """
        self._raise_fault()
        self._state[dk.D_ENABLED] = 1.0

    def disable(self) -> None:
        """0 A and ``switch_on_disabled``."""
        self._state[dk.D_ENABLED] = 0.0
        self.hold()

    def fault_reset(self) -> None:
        """Clear a latched fault; the drive stays disabled."""
        self._fault = None

    def inject_fault(self, error_code: int, reason: str) -> None:
        """Latch a fault, as a drive's own protection does: 0 A and disabled at once, and
        :meth:`read` and :meth:`enable` raise :class:`DriveError` with ``error_code`` (CiA
        402's 0x603F) until :meth:`fault_reset`."""
        self.disable()
        self._fault = (int(error_code), str(reason))

    def status(self) -> DriveStatus:
        """The drive's state now (no bus: no counters)."""
        if self._fault is not None:
            return DriveStatus("fault", error_code=self._fault[0], fault=self._fault[1])
        return DriveStatus("operation_enabled" if self._state[dk.D_ENABLED] != 0.0 else "switch_on_disabled")

    def _raise_fault(self) -> None:
        if self._fault is not None:
            code, reason = self._fault
            raise DriveError(
                f"simulated drive: fault 0x{code:04X} latched ({reason}); reset it to go on", error_code=code
            )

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

    ``params_file`` is a simulator params file, or an axis file (:mod:`hls_common.axis`, a
    top-level ``axis``: ``hls commission``'s ``identified.yaml`` is one), whose axis it
    simulates. At a ``control_period_s`` other than the file's, ``substeps`` grows with the
    period so that the sub-step is no longer than the file's (a 4 ms drive loop on a plant
    set up for 0.1 ms would otherwise integrate in steps past its mechanical time constant).

    Raises
    ------
    PlantParameterError
        A plant parameter is invalid (named), e.g. ``substeps`` too few for the period.
    """
    if params_file and AXIS_KEY in read_yaml_mapping(params_file):
        params = PlantParameters.from_ros_params(load_sim_params(axis_file=params_file), strict=True)
    else:
        params = PlantParameters.from_file(params_file or None)
    if params.control_period_s != control_period_s:
        # Within M/Fv (PlantParameters' own check); a period that was valid keeps its substeps.
        fewest = math.ceil(control_period_s / params.mechanical_time_constant_s * (1.0 - 1e-12))
        params = params.replace(control_period_s=control_period_s, substeps=max(params.substeps, fewest))
    return SimulatedDrive(params)
