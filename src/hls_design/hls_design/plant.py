"""Linear ball-screw model used for design (Eq. 1-2 of the paper).

    M y'' + Fv y' = (Kt / R) u

with y the table position [m], u the motor current [A]. States ``[y, y']``; outputs both
(``C = I``, Eq. 2) or position only. Friction other than the viscous term is a disturbance
to the design and is not modelled here.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Tuple

import control as ct
import numpy as np

from hls_common import plant_constants

from .params import require_choice, require_float

__all__ = ["PLANT_OUTPUTS", "NominalPlant", "ballscrew_plant", "output_names"]

#: Output options: ``both`` = ``[position_m, velocity_m_s]``, ``position`` = ``[position_m]``.
PLANT_OUTPUTS: Tuple[str, ...] = ("both", "position")


@dataclass(frozen=True)
class NominalPlant:
    """The nominal linear model the design is made for: Table 1 of the paper.

    The same constants, under the same ROS names (:mod:`hls_common.plant_constants`), are
    the simulator's rigid-body parameters (:class:`ballscrew_sim.plant.PlantParameters`,
    which adds friction, limits and the encoder).

    Attributes
    ----------
    torque_constant_n_m_per_a : float
        Motor torque constant Kt [N·m/A].
    viscous_friction_n_s_per_m : float
        Viscous friction coefficient Fv [N·s/m].
    mass_kg : float
        Table mass M [kg].
    screw_constant_m_per_rad : float
        Ball-screw constant R [m/rad] (table travel per motor radian).
    outputs : str
        ``'both'`` (position and velocity measured) or ``'position'``.
    """

    torque_constant_n_m_per_a: float = 0.34
    viscous_friction_n_s_per_m: float = 5.0e3
    mass_kg: float = 0.49
    screw_constant_m_per_rad: float = 6.37e-4
    outputs: str = "both"

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "NominalPlant":
        """Build from flat ``plant.*`` parameters; raises DesignError naming the bad one."""
        return cls(
            torque_constant_n_m_per_a=require_float(
                params, plant_constants.TORQUE_CONSTANT, lower=0.0),
            viscous_friction_n_s_per_m=require_float(
                params, plant_constants.VISCOUS_FRICTION, lower=0.0, lower_inclusive=True),
            mass_kg=require_float(params, plant_constants.MASS, lower=0.0),
            screw_constant_m_per_rad=require_float(params, plant_constants.SCREW_CONSTANT,
                                                   lower=0.0),
            outputs=require_choice(params, "plant.outputs", PLANT_OUTPUTS),
        )

    def to_params(self) -> Dict[str, Any]:
        """Flat ``plant.*`` parameters."""
        return {f"plant.{key}": value for key, value in asdict(self).items()}

    @property
    def force_per_ampere_n_per_a(self) -> float:
        """Table force per motor current Kt/R [N/A]."""
        return plant_constants.force_per_ampere(self.torque_constant_n_m_per_a,
                                                self.screw_constant_m_per_rad)

    @property
    def n_outputs(self) -> int:
        """Number of measured outputs (2 for ``both``, 1 for ``position``)."""
        return 2 if self.outputs == "both" else 1


def output_names(outputs: str) -> Tuple[str, ...]:
    """Signal names of the plant outputs for an ``outputs`` option."""
    return ("position_m", "velocity_m_s") if outputs == "both" else ("position_m",)


def ballscrew_plant(plant: NominalPlant) -> ct.StateSpace:
    """State-space model of Eq. 2.

    Parameters
    ----------
    plant : NominalPlant

    Returns
    -------
    StateSpace
        States ``[y (m), y' (m/s)]``, input current ``u`` (A), outputs ``[y, y']`` (p = 2)
        or ``[y]`` (p = 1). A is 2×2, B 2×1, C p×2, D p×1 (zero).
    """
    a = np.array([[0.0, 1.0],
                  [0.0, -plant.viscous_friction_n_s_per_m / plant.mass_kg]])
    b = np.array([[0.0],
                  [plant.force_per_ampere_n_per_a / plant.mass_kg]])
    c = np.eye(2)[: plant.n_outputs]
    d = np.zeros((plant.n_outputs, 1))
    return ct.ss(a, b, c, d, inputs=["current_a"], outputs=list(output_names(plant.outputs)),
                 states=["position_m", "velocity_m_s"], name="ballscrew")
