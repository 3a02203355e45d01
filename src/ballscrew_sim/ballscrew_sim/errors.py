"""Errors raised by the ballscrew_sim package.

Every error is a :class:`~hls_common.errors.HlsError` (a ``ValueError``) whose message names
the offending parameter or argument, so a caller can report it without knowing the
package. Params files that cannot be read raise the suite's
:class:`~hls_common.errors.ParameterFileError`.
"""

from __future__ import annotations

from hls_common.errors import HlsError, ParameterError

__all__ = ["BallscrewSimError", "PlantParameterError", "SpectrumError", "IdentificationError"]


class BallscrewSimError(HlsError):
    """Base class of the package's errors."""


class PlantParameterError(BallscrewSimError, ParameterError):
    """A plant, friction, encoder or timing parameter is missing, of the wrong type or
    non-physical. ``parameter`` holds its dotted ROS name."""


class SpectrumError(BallscrewSimError):
    """The signal given to the spectrum tool cannot be analysed (sizes, stamps, NaN)."""


class IdentificationError(BallscrewSimError):
    """The recorded run does not allow the friction identification (sizes, too few
    breakaways or sliding samples, non-uniform sampling)."""
