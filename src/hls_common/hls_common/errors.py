"""Base errors of the suite.

Every error that comes from bad input is a :class:`ParameterError` (a ``ValueError``) and
carries the dotted ROS name of the parameter at fault, so that a node can put it into a
``SetParametersResult.reason``, an executable can print it and exit, and a command can
report it, each with the same text. The packages derive their own errors from these.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

__all__ = ["HlsError", "ParameterError", "ParameterFileError"]


class HlsError(ValueError):
    """Base class of every error the suite raises.

    It is a ``ValueError``, the class of bad input and impossible requests. The errors of a
    run that failed (a node that died, a graph that did not come up) are also
    ``RuntimeError``, and those of a package or executable that is not installed also
    ``LookupError``, so that a caller can catch them by either."""


class ParameterError(HlsError):
    """A parameter is missing, of the wrong type, out of range or unknown.

    Parameters
    ----------
    parameter : str
        Dotted ROS name of the parameter at fault (``'plant.mass_kg'``), or the closest one
        when several interact; for a params file, ``'<file>:<key>'``.
    message : str
        What is wrong, with the offending value. The parameter name is prefixed.
    details : mapping, optional
        Numbers that show why (JSON-serialisable), for programs that want them.
    """

    def __init__(self, parameter: str, message: str, details: Optional[Mapping[str, Any]] = None) -> None:
        self.parameter = parameter
        self.message = message
        self.details = dict(details or {})
        super().__init__(f"{parameter}: {message}")


class ParameterFileError(ParameterError, KeyError):
    """A params file is missing, malformed, or lacks a key.

    ``parameter`` names the file (and the key, when one is missing). It is also a
    ``KeyError`` so that a missing key of :class:`hls_common.params_file.RosParams` behaves
    like a mapping lookup.
    """

    def __str__(self) -> str:  # KeyError would repr() the message
        return ValueError.__str__(self)
