"""Ball-screw table simulator: Eq. 1 of the paper with Tustin/Stribeck friction.

The numeric core (``kernel``, ``plant``, ``openloop``, ``spectrum``, ``identification``)
never imports ``rclpy``; only ``sim_node`` does. Import the submodules you need, e.g.::

    from ballscrew_sim.plant import PlantParameters, BallscrewPlant
    from ballscrew_sim.openloop import simulate_open_loop
"""
from ballscrew_sim.errors import (BallscrewSimError, IdentificationError, ParameterFileError,
                                  PlantParameterError, SpectrumError)

__all__ = ["BallscrewSimError", "PlantParameterError", "ParameterFileError", "SpectrumError",
           "IdentificationError"]
