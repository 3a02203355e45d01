"""Small checks that turn a raw parameter value into a typed one or raise naming it."""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence, Type

from .errors import ControllerConfigError, ControllerError

__all__ = ["finite_float", "positive_float", "as_bool", "as_int", "as_choice", "as_str"]


def finite_float(name: str, value: Any, *, minimum: Optional[float] = None,
                 maximum: Optional[float] = None, error: Type[ControllerError] = ControllerConfigError
                 ) -> float:
    """``value`` as a finite float in ``[minimum, maximum]``; ``error`` naming ``name`` if not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{name} must be finite, got {number!r}")
    if minimum is not None and number < minimum:
        raise error(f"{name} must be >= {minimum:g}, got {number:g}")
    if maximum is not None and number > maximum:
        raise error(f"{name} must be <= {maximum:g}, got {number:g}")
    return number


def positive_float(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError
                   ) -> float:
    """``value`` as a finite float > 0."""
    number = finite_float(name, value, error=error)
    if number <= 0.0:
        raise error(f"{name} must be > 0, got {number:g}")
    return number


def as_bool(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError) -> bool:
    """``value`` if it is a bool (no truthiness of strings or numbers)."""
    if not isinstance(value, bool):
        raise error(f"{name} must be true or false, got {value!r} ({type(value).__name__})")
    return value


def as_int(name: str, value: Any, *, minimum: Optional[int] = None,
           error: Type[ControllerError] = ControllerConfigError) -> int:
    """``value`` as an int (a float with an integral value is accepted)."""
    if isinstance(value, bool):
        raise error(f"{name} must be an integer, got {value!r}")
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int):
        raise error(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if minimum is not None and value < minimum:
        raise error(f"{name} must be >= {minimum}, got {value}")
    return value


def as_str(name: str, value: Any, *, error: Type[ControllerError] = ControllerConfigError) -> str:
    """``value`` if it is a string."""
    if not isinstance(value, str):
        raise error(f"{name} must be a string, got {value!r} ({type(value).__name__})")
    return value


def as_choice(name: str, value: Any, choices: Sequence[str], *,
              error: Type[ControllerError] = ControllerConfigError) -> str:
    """``value`` if it is one of ``choices``."""
    text = as_str(name, value, error=error)
    if text not in choices:
        raise error(f"{name} must be one of {'|'.join(choices)}, got {text!r}")
    return text
