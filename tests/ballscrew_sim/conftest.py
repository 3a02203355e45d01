"""Shared helpers of the ballscrew_sim tests."""

from __future__ import annotations

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters


@pytest.fixture
def params() -> PlantParameters:
    """The package defaults, read from config/sim_node.yaml."""
    return PlantParameters.from_file()


def pi_step_response(
    params: PlantParameters,
    step_m: float = 1e-4,
    duration_s: float = 0.08,
    kp_a_per_m: float = 4700.0,
    ki_per_s: float = 400.0,
) -> np.ndarray:
    """True displacement of a discrete PI position loop (written here, not the project's
    controller) after a reference step; one sample per control period."""
    from ballscrew_sim.plant import BallscrewPlant

    plant = BallscrewPlant(params)
    ts = params.control_period_s
    reference = params.initial_position_m + step_m
    integral = 0.0
    displacement = np.empty(int(round(duration_s / ts)))
    for k in range(displacement.size):
        position, _ = plant.measure()
        displacement[k] = plant.position_m - params.initial_position_m
        error = reference - position
        integral += error * ts
        plant.advance(kp_a_per_m * (error + ki_per_s * integral))
    return displacement
