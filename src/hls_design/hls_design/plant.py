"""Linear ball-screw model used for design (Eq. 1-2 of the paper).

    M y'' + Fv y' = (Kt / R) u

with y the table position [m], u the motor current [A]. States ``[y, y']``; outputs both
(``C = I``, Eq. 2) or position only. Friction other than the viscous term is a disturbance
to the design and is not modelled here.

With ``compliance.enabled`` the table is the simulator's two-mass one (its first resonance:
``hls_commission`` designs for it when the measurement shows one): the motor side ``m1``
driven by the motor, the table ``M - m1`` with the viscous term, coupled by ``k`` and
``c``; states ``[x1, x1', y, y']``, the outputs the table's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Tuple

import control as ct
import numpy as np

from hls_common import plant_constants

from .errors import DesignError
from .params import require_choice, require_float

__all__ = ["PLANT_OUTPUTS", "COMPLIANCE_PARAMETERS", "NominalPlant", "ballscrew_plant", "output_names"]

#: Output options: ``both`` = ``[position_m, velocity_m_s]``, ``position`` = ``[position_m]``.
PLANT_OUTPUTS: Tuple[str, ...] = ("both", "position")

#: The two-mass table's parameters (the simulator's and the axis file's names) -> fields.
COMPLIANCE_PARAMETERS: Dict[str, str] = {
    "compliance.enabled": "compliance_enabled",
    "compliance.motor_mass_kg": "motor_mass_kg",
    "compliance.stiffness_n_per_m": "stiffness_n_per_m",
    "compliance.damping_n_s_per_m": "damping_n_s_per_m",
}


def _compliance_from_params(params: Mapping[str, Any]) -> Dict[str, Any]:
    """The compliance fields of flat parameters (absent: the rigid table's defaults)."""
    if "compliance.enabled" not in params:
        return {}
    enabled = params["compliance.enabled"]
    if not isinstance(enabled, bool):
        raise DesignError("compliance.enabled", f"must be true or false, got {enabled!r}")
    values = {
        "compliance_enabled": enabled,
        "motor_mass_kg": require_float(params, "compliance.motor_mass_kg", lower=0.0),
        "stiffness_n_per_m": require_float(params, "compliance.stiffness_n_per_m", lower=0.0),
        "damping_n_s_per_m": require_float(
            params, "compliance.damping_n_s_per_m", lower=0.0, lower_inclusive=True
        ),
    }
    mass = require_float(params, plant_constants.MASS, lower=0.0)
    if enabled and values["motor_mass_kg"] >= mass:
        raise DesignError(
            "compliance.motor_mass_kg",
            f"the motor side's {values['motor_mass_kg']:g} kg must be less than plant.mass_kg = {mass:g} kg",
        )
    return values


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
    compliance_enabled : bool
        The two-mass table (module docstring) instead of Eq. 1.
    motor_mass_kg, stiffness_n_per_m, damping_n_s_per_m : float
        Its motor-side mass J/R² (< M), axial stiffness and damping.
    """

    torque_constant_n_m_per_a: float = 0.34
    viscous_friction_n_s_per_m: float = 5.0e3
    mass_kg: float = 0.49
    screw_constant_m_per_rad: float = 6.37e-4
    outputs: str = "both"
    compliance_enabled: bool = False
    motor_mass_kg: float = 0.2
    stiffness_n_per_m: float = 7.0e5
    damping_n_s_per_m: float = 10.0

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "NominalPlant":
        """Build from flat ``plant.*`` parameters; raises DesignError naming the bad one."""
        return cls(
            torque_constant_n_m_per_a=require_float(params, plant_constants.TORQUE_CONSTANT, lower=0.0),
            viscous_friction_n_s_per_m=require_float(
                params, plant_constants.VISCOUS_FRICTION, lower=0.0, lower_inclusive=True
            ),
            mass_kg=require_float(params, plant_constants.MASS, lower=0.0),
            screw_constant_m_per_rad=require_float(params, plant_constants.SCREW_CONSTANT, lower=0.0),
            outputs=require_choice(params, "plant.outputs", PLANT_OUTPUTS),
            **_compliance_from_params(params),
        )

    def to_params(self) -> Dict[str, Any]:
        """Flat ``plant.*`` (and ``compliance.*``) parameters."""
        values = asdict(self)
        flat = {
            f"plant.{key}": values[key]
            for key in (
                "torque_constant_n_m_per_a",
                "viscous_friction_n_s_per_m",
                "mass_kg",
                "screw_constant_m_per_rad",
                "outputs",
            )
        }
        flat.update({name: values[field] for name, field in COMPLIANCE_PARAMETERS.items()})
        return flat

    @property
    def force_per_ampere_n_per_a(self) -> float:
        """Table force per motor current Kt/R [N/A]."""
        return plant_constants.force_per_ampere(self.torque_constant_n_m_per_a, self.screw_constant_m_per_rad)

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
    if plant.compliance_enabled:
        return _two_mass_plant(plant)
    a = np.array([[0.0, 1.0], [0.0, -plant.viscous_friction_n_s_per_m / plant.mass_kg]])
    b = np.array([[0.0], [plant.force_per_ampere_n_per_a / plant.mass_kg]])
    c = np.eye(2)[: plant.n_outputs]
    d = np.zeros((plant.n_outputs, 1))
    return ct.ss(
        a,
        b,
        c,
        d,
        inputs=["current_a"],
        outputs=list(output_names(plant.outputs)),
        states=["position_m", "velocity_m_s"],
        name="ballscrew",
    )


def _two_mass_plant(plant: NominalPlant) -> ct.StateSpace:
    """The two-mass table: states ``[x1, x1', y, y']``, outputs ``[y, y']`` or ``[y]``."""
    m1 = plant.motor_mass_kg
    m2 = plant.mass_kg - m1
    k, c, fv = plant.stiffness_n_per_m, plant.damping_n_s_per_m, plant.viscous_friction_n_s_per_m
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / m1, -c / m1, k / m1, c / m1],
            [0.0, 0.0, 0.0, 1.0],
            [k / m2, c / m2, -k / m2, -(c + fv) / m2],
        ]
    )
    b = np.array([[0.0], [plant.force_per_ampere_n_per_a / m1], [0.0], [0.0]])
    c_out = np.eye(4)[2:][: plant.n_outputs]
    d = np.zeros((plant.n_outputs, 1))
    return ct.ss(
        a,
        b,
        c_out,
        d,
        inputs=["current_a"],
        outputs=list(output_names(plant.outputs)),
        states=["motor_position_m", "motor_velocity_m_s", "position_m", "velocity_m_s"],
        name="ballscrew",
    )
