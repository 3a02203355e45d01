"""The sweep's errors."""

from __future__ import annotations

from hls_common.errors import HlsError, ParameterError

__all__ = ["SweepError", "SweepSpecError"]


class SweepError(HlsError):
    """A case or a results directory that cannot be used; the message names the parameter
    or the file."""


class SweepSpecError(SweepError, ParameterError):
    """A sweep spec that cannot be run: ``parameter`` is the spec key at fault
    (``'grid.ballscrew_sim.friction.static_n'``)."""
