"""Errors of the controller side of ``hls_controller``.

Every error names the parameter (or input) it is about, so that a node can pass the message
straight into a rejected ``SetParametersResult`` or a log line. They are the suite's
:class:`~hls_common.errors.HlsError`, so that a node, an executable or a command that takes
bad input (``run_node``, ``hls run``) reports them as it reports any other.
"""

from __future__ import annotations

from hls_common.errors import HlsError

__all__ = [
    "ControllerError",
    "ControllerConfigError",
    "ReferenceProfileError",
    "PidTuningError",
    "SampleTimeMismatch",
]


class ControllerError(HlsError):
    """Invalid controller gains, options or runtime input."""


class ControllerConfigError(ControllerError):
    """An invalid controller-node or reference-node parameter."""


class ReferenceProfileError(ControllerError):
    """An invalid reference-profile parameter."""


class PidTuningError(ControllerError):
    """The PID tuning rule cannot meet its targets with the given parameters."""


class SampleTimeMismatch(ControllerError):
    """Gains discretised for another sample time than the controller's period.

    On a machine this is a wrong controller at full current, so the gains are refused
    whatever their source.
    """
