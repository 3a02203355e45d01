"""Errors raised by the ballscrew_sim package.

Every error is a :class:`ValueError` whose message names the offending parameter, file
key or argument, so a caller can report it without knowing the package.
"""
from __future__ import annotations

__all__ = ["BallscrewSimError", "PlantParameterError", "ParameterFileError", "SpectrumError",
           "IdentificationError"]


class BallscrewSimError(ValueError):
    """Base class of the package's errors."""


class PlantParameterError(BallscrewSimError):
    """A plant, friction, encoder or timing parameter is missing, of the wrong type or
    non-physical. ``parameter`` holds its dotted ROS name."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


class ParameterFileError(BallscrewSimError):
    """A ROS params-file could not be read or does not have the expected layout."""


class SpectrumError(BallscrewSimError):
    """The signal given to the spectrum tool cannot be analysed (sizes, stamps, NaN)."""


class IdentificationError(BallscrewSimError):
    """The recorded run does not allow the friction identification (sizes, too few
    breakaways or sliding samples, non-uniform sampling)."""
