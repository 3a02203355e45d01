"""The tuner's errors."""

from __future__ import annotations

from ..sweep.errors import SweepError, SweepSpecError

__all__ = ["TuneError", "TuneSpecError"]


class TuneError(SweepError):
    """A tune that cannot run or a results directory that cannot be used."""


class TuneSpecError(TuneError, SweepSpecError):
    """A tune spec that cannot be run: ``parameter`` is the spec key at fault
    (``'parameters.two_dof.rho'``)."""
