"""The rigid-body constants of the ball-screw table (Eq. 1, Table 1): one name each.

    M y'' + Fv y' = (Kt / R) u

The design's nominal plant, the simulator, the friction feed-forward and the PID rule all
read these constants under the same dotted ROS names, and compute the force per ampere
with the same function.
"""

from __future__ import annotations

__all__ = ["MASS", "TORQUE_CONSTANT", "SCREW_CONSTANT", "VISCOUS_FRICTION", "NAMES", "force_per_ampere"]

#: Table mass M [kg].
MASS = "plant.mass_kg"
#: Motor torque constant Kt [N·m/A].
TORQUE_CONSTANT = "plant.torque_constant_n_m_per_a"
#: Ball-screw constant R [m/rad]: table travel per motor radian (the paper's name).
SCREW_CONSTANT = "plant.screw_constant_m_per_rad"
#: Viscous friction Fv [N·s/m] of Eq. 1, also the viscous term of the friction law (Eq. 3).
VISCOUS_FRICTION = "plant.viscous_friction_n_s_per_m"

NAMES = (MASS, TORQUE_CONSTANT, SCREW_CONSTANT, VISCOUS_FRICTION)


def force_per_ampere(torque_constant_n_m_per_a: float, screw_constant_m_per_rad: float) -> float:
    """Table force per motor current, ``Kt / R`` [N/A] (≈ 534 N/A for Table 1)."""
    return torque_constant_n_m_per_a / screw_constant_m_per_rad
