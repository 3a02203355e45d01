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

import math
from typing import Tuple

from .plant import BallscrewPlant, PlantParameters

__all__ = ["SimulatedDrive", "simulated_drive"]


class SimulatedDrive:
    """:class:`~ballscrew_sim.plant.BallscrewPlant` behind the ``hls_controller`` Drive protocol.

    Parameters
    ----------
    params : PlantParameters
        The plant; its ``control_period_s`` is the loop's.
    """

    joint_name = "ballscrew"

    def __init__(self, params: PlantParameters) -> None:
        self.plant = BallscrewPlant(params)
        self.control_period_s = params.control_period_s
        self._held_a = 0.0

    def read(self, period: int) -> Tuple[float, float]:
        """Encoder position [m] and velocity [m/s] at the start of ``period``."""
        plant = self.plant
        while plant.step < period:  # periods the loop skipped: the current is held
            plant.advance(self._held_a)
        return plant.measure()

    def write(self, current_a: float) -> None:
        """Apply ``current_a`` [A] over the period just read (the plant advances one period)."""
        if math.isfinite(current_a):
            self._held_a = current_a
        self.plant.advance(current_a)

    def hold(self) -> None:
        """0 A from now on (the plant is not advanced: nothing steps it)."""
        self._held_a = 0.0

    def true_state(self) -> Tuple[float, float]:
        """True position [m] and velocity [m/s] now: at the start of the period just read
        (the loop records it with the measurement), at its end after the write."""
        state = self.plant
        return state.position_m, state.velocity_m_s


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
