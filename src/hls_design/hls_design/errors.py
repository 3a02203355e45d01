"""Exceptions raised by the design library.

Every error that comes from bad input is a :class:`DesignError` (a
:class:`hls_common.errors.ParameterError`) and carries the dotted ROS name of the parameter
at fault in :attr:`DesignError.parameter`, so that the design node can put it into a
``SetParametersResult.reason`` and the command line can print it. A params file that cannot be read raises the suite's
:class:`~hls_common.errors.ParameterFileError`, re-exported here.
"""

from __future__ import annotations

from hls_common.errors import ParameterError, ParameterFileError

__all__ = [
    "DesignError",
    "ParameterFileError",
    "ReductionError",
    "StabilisabilityError",
    "SampleRateError",
]


class DesignError(ParameterError):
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


class StabilisabilityError(DesignError):
    """The shaped plant Q^½ P W is not stabilisable or not detectable."""


class ReductionError(DesignError):
    """Balanced truncation to the requested order is impossible or destabilises the loop."""


class SampleRateError(DesignError):
    """The loop crosses over too fast for the sample time, or the sampled loop is unstable.

    ``details`` holds ``crossover_rad_s``, ``nyquist_rad_s``, ``max_crossover_rad_s`` and
    ``max_abs_discrete_pole``.
    """
