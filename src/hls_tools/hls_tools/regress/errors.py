"""The errors of ``hls regress``."""

from __future__ import annotations

from hls_common.errors import HlsError, ParameterError

__all__ = ["RegressError", "ToleranceError"]


class RegressError(HlsError):
    """Runs that cannot be compared as asked: a path with no run, runs that cannot be
    paired, metrics computed with other options, a baseline that cannot be written. The
    message names the path or the run."""


class ToleranceError(RegressError, ParameterError):
    """A tolerances file that cannot be used: ``parameter`` is ``'<file>:<key>'``
    (``'tol.yaml:metrics.overshoot_pct.abs'``)."""
