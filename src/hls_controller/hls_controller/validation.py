"""Small checks that turn a raw parameter value into a typed one or raise naming it."""

from __future__ import annotations

from typing import Any, Optional, Sequence, Type

from hls_common.validation import ErrorFactory, finite_real, integer, positive_real

from .errors import ControllerConfigError, ControllerError

__all__ = ["finite_float", "positive_float", "as_bool", "as_int", "as_choice", "as_str"]


def _naming(error: Type[ControllerError]) -> ErrorFactory:
    """The controller's errors carry one message, which starts with the name."""
    return lambda name, message: error(f"{name} {message}")


def finite_float(
    name: str,
    value: Any,
    *,
    minimum: Optional[float] = None,
    maximum: Optional[float] = None,
    error: Type[ControllerError] = ControllerConfigError,
) -> float:
    """``value`` as a finite float in ``[minimum, maximum]``; ``error`` naming ``name`` if not
    (:func:`hls_common.validation.finite_real`)."""
    return finite_real(name, value, minimum=minimum, maximum=maximum, error=_naming(error))


def positive_float(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError) -> float:
    """``value`` as a finite float > 0."""
    return positive_real(name, value, error=_naming(error))


def as_bool(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError) -> bool:
    """``value`` if it is a bool (no truthiness of strings or numbers)."""
    if not isinstance(value, bool):
        raise error(f"{name} must be true or false, got {value!r} ({type(value).__name__})")
    return value


def as_int(
    name: str,
    value: Any,
    *,
    minimum: Optional[int] = None,
    maximum: Optional[int] = None,
    error: Type[ControllerError] = ControllerConfigError,
) -> int:
    """``value`` as an int in ``[minimum, maximum]`` (a float with an integral value is
    accepted: a ROS parameter set from the command line as ``5.0``)."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return integer(name, value, minimum=minimum, maximum=maximum, error=_naming(error))


def as_str(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError) -> str:
    """``value`` if it is a string."""
    if not isinstance(value, str):
        raise error(f"{name} must be a string, got {value!r} ({type(value).__name__})")
    return value


def as_choice(
    name: str, value: Any, choices: Sequence[str], *, error: Type[ControllerError] = ControllerConfigError
) -> str:
    """``value`` if it is one of ``choices``."""
    text = as_str(name, value, error=error)
    if text not in choices:
        raise error(f"{name} must be one of {'|'.join(choices)}, got {text!r}")
    return text
