"""Exceptions raised by the design library.

Every error that comes from bad input is a :class:`DesignError` (a ``ValueError``) and
carries the dotted ROS name of the parameter at fault in :attr:`DesignError.parameter`,
so that the design node can put it into a ``SetParametersResult.reason`` and the command
line can print it.
"""
from __future__ import annotations

from typing import Any, Mapping, Optional

__all__ = [
    "DesignError",
    "ParameterFileError",
    "ReductionError",
    "StabilisabilityError",
    "SampleRateError",
]


class DesignError(ValueError):
    """A design input is invalid or the design it asks for cannot be made.

    Parameters
    ----------
    parameter : str
        Dotted ROS name of the parameter at fault (``'plant.mass_kg'``), or the closest one
        when several interact (``'sample_time'`` for a loop that is too fast to sample).
    message : str
        What is wrong, with the offending value. The parameter name is prefixed
        automatically.
    details : mapping, optional
        Numbers that show why (JSON-serialisable), for programs that want them.
    """

    def __init__(self, parameter: str, message: str,
                 details: Optional[Mapping[str, Any]] = None) -> None:
        self.parameter = parameter
        self.message = message
        self.details = dict(details or {})
        super().__init__(f"{parameter}: {message}")


class ParameterFileError(DesignError, KeyError):
    """A parameters YAML file is missing, malformed, or lacks a key.

    ``parameter`` names the file (and the key, when one is missing). It is also a
    ``KeyError`` so that ``params[name]`` on a :class:`~hls_design.params.RosParams`
    behaves like a mapping lookup.
    """

    def __str__(self) -> str:  # KeyError would repr() the message
        return ValueError.__str__(self)


class StabilisabilityError(DesignError):
    """The shaped plant Q^½ P W is not stabilisable or not detectable."""


class ReductionError(DesignError):
    """Balanced truncation to the requested order is impossible or destabilises the loop."""


class SampleRateError(DesignError):
    """The loop crosses over too fast for the sample time, or the sampled loop is unstable.

    ``details`` holds ``crossover_rad_s``, ``nyquist_rad_s``, ``max_crossover_rad_s`` and
    ``max_abs_discrete_pole``.
    """
