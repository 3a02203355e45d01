"""Checks that turn a raw parameter value into a typed one, or raise naming the parameter.

The nodes, commands and spec files of the suite take their values from YAML, ROS parameters
and the command line, where a number may come as an ``int``, a ``float``, a NumPy scalar, a
``bool`` or a string. These checks say what is accepted, once:

* a real number is an ``int``, a ``float`` or a NumPy real, never a ``bool`` (``True`` as a
  mass would be a silent bug) and never a string;
* an integer is an ``int`` or a NumPy integer, never a ``bool``, and never a ``float`` (a
  count of 2.5 is an error, not 2);
* a value that passes is returned as a plain ``float`` or ``int``.

Each check raises ``error(parameter, message)``: by default a
:class:`~hls_common.errors.ParameterError`, whose text is ``"<parameter>: <message>"``; a
package passes its own subclass, so that its callers see the error they expect.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Callable, Optional

import numpy as np

from .errors import ParameterError

__all__ = ["ErrorFactory", "is_real_number", "is_integer", "finite_real", "positive_real", "integer"]

#: Makes the error of a refused value from ``(parameter, message)``.
ErrorFactory = Callable[[str, str], Exception]


def is_real_number(value: Any) -> bool:
    """Whether ``value`` is a real number: an int, float or NumPy real, but not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value: Any) -> bool:
    """Whether ``value`` is an integer: an int or NumPy integer, but not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def finite_real(
    parameter: str,
    value: Any,
    *,
    minimum: Optional[float] = None,
    maximum: Optional[float] = None,
    unit: str = "",
    error: ErrorFactory = ParameterError,
) -> float:
    """``value`` as a finite float in ``[minimum, maximum]``.

    Parameters
    ----------
    parameter : str
        The name the error gives (a dotted ROS name, a spec key).
    value : object
        The raw value.
    minimum, maximum : float, optional
        Inclusive bounds (None: unbounded).
    unit : str
        Appended to the bounds in the message (``" s"``).
    error : callable
        ``error(parameter, message)`` makes the exception raised.

    Raises
    ------
    Exception
        ``error(parameter, ...)``: not a real number, NaN or infinite, or out of bounds.
    """
    if not is_real_number(value):
        raise error(parameter, f"must be a number, got {type(value).__name__} {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise error(parameter, f"must be finite, got {number!r}")
    if minimum is not None and number < minimum:
        raise error(parameter, f"must be >= {minimum:g}{unit}, got {number:g}")
    if maximum is not None and number > maximum:
        raise error(parameter, f"must be <= {maximum:g}{unit}, got {number:g}")
    return number


def positive_real(
    parameter: str,
    value: Any,
    *,
    allow_zero: bool = False,
    unit: str = "",
    error: ErrorFactory = ParameterError,
) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``); see :func:`finite_real`."""
    number = finite_real(parameter, value, unit=unit, error=error)
    if number < 0.0 or (number == 0.0 and not allow_zero):
        raise error(parameter, f"must be {'>=' if allow_zero else '>'} 0{unit}, got {number:g}")
    return number


def integer(
    parameter: str,
    value: Any,
    *,
    minimum: Optional[int] = None,
    maximum: Optional[int] = None,
    error: ErrorFactory = ParameterError,
) -> int:
    """``value`` as an int in ``[minimum, maximum]``; see :func:`finite_real`."""
    if not is_integer(value):
        raise error(parameter, f"must be an integer, got {type(value).__name__} {value!r}")
    number = int(value)
    if minimum is not None and maximum is not None and not minimum <= number <= maximum:
        raise error(parameter, f"must be an integer from {minimum} to {maximum}, got {number}")
    if minimum is not None and number < minimum:
        raise error(parameter, f"must be an integer >= {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise error(parameter, f"must be an integer <= {maximum}, got {number}")
    return number
