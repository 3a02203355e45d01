"""The design node's parameters: its defaults file and typed access to flat parameters.

The design's inputs live in one place, ``config/design_node.yaml`` in the ROS 2 params-file
format, read with the suite's one loader (:mod:`hls_common.params_file`). The node declares
its parameters from it and ``hls design`` reads it too, so both see the same values.
Values are checked here, at the boundary, and every error names the parameter.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence

import numpy as np

from hls_common.ament import package_config
from hls_common.axis import with_axis_values
from hls_common.params_file import check_known as _check_known
from hls_common.validation import is_real_number
from hls_common.params_file import load_ros_params

from .errors import DesignError

__all__ = [
    "PACKAGE_NAME",
    "DESIGN_NODE_NAME",
    "default_params_path",
    "default_params",
    "check_known",
    "is_real_number",
    "require_float",
    "require_int",
    "require_choice",
    "require_float_list",
]

PACKAGE_NAME = "hls_design"
DESIGN_NODE_NAME = "design_node"


def default_params_path() -> Path:
    """Path of the package's ``config/design_node.yaml``."""
    return package_config(PACKAGE_NAME, f"{DESIGN_NODE_NAME}.yaml")


@lru_cache(maxsize=1)
def _default_params_cached() -> Dict[str, Any]:
    return dict(load_ros_params(default_params_path(), DESIGN_NODE_NAME))


def default_params(axis_file: Optional[str] = None) -> Dict[str, Any]:
    """The design node's defaults, flat dotted names (a fresh copy): ``config/design_node.yaml``
    with the plant of the axis file ``axis_file`` (None or "": the suite's default axis)."""
    base = {k: (list(v) if isinstance(v, list) else v) for k, v in _default_params_cached().items()}
    return with_axis_values(DESIGN_NODE_NAME, base, axis_file or "")


def check_known(params: Iterable[str], known: Iterable[str]) -> None:
    """Raise if ``params`` (names, or a mapping's keys) holds a name not in ``known`` (typos would otherwise be ignored).

    Raises
    ------
    DesignError
        Naming the first unknown parameter and the closest known one.
    """
    _check_known(params, known, what="design parameter", error=DesignError)


def require_float(
    params: Mapping[str, Any],
    name: str,
    *,
    lower: Optional[float] = None,
    lower_inclusive: bool = False,
    upper: Optional[float] = None,
    upper_inclusive: bool = True,
) -> float:
    """A finite real parameter, optionally bounded.

    Parameters
    ----------
    params : mapping
        Flat parameters.
    name : str
        Dotted name.
    lower, upper : float, optional
        Bounds; ``lower_inclusive`` / ``upper_inclusive`` say whether equality is allowed.

    Raises
    ------
    DesignError
        Missing, not a number (bools and strings are rejected), NaN/inf, or out of range.
    """
    if name not in params:
        raise DesignError(name, "is missing")
    value = params[name]
    if not is_real_number(value):
        raise DesignError(name, f"must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise DesignError(name, f"must be finite, got {value}")
    if lower is not None and (value < lower or (value == lower and not lower_inclusive)):
        relation = ">=" if lower_inclusive else ">"
        raise DesignError(name, f"must be {relation} {lower:g}, got {value:g}")
    if upper is not None and (value > upper or (value == upper and not upper_inclusive)):
        relation = "<=" if upper_inclusive else "<"
        raise DesignError(name, f"must be {relation} {upper:g}, got {value:g}")
    return value


def require_int(params: Mapping[str, Any], name: str, *, lower: Optional[int] = None) -> int:
    """An integer parameter (an integral float such as ``2.0`` is accepted).

    Raises
    ------
    DesignError
        Missing, not an integer, or below ``lower``.
    """
    if name not in params:
        raise DesignError(name, "is missing")
    value = params[name]
    if not is_real_number(value) or not math.isfinite(float(value)) or float(value) != int(value):
        raise DesignError(name, f"must be an integer, got {value!r}")
    value = int(value)
    if lower is not None and value < lower:
        raise DesignError(name, f"must be >= {lower}, got {value}")
    return value


def require_choice(params: Mapping[str, Any], name: str, choices: Sequence[str]) -> str:
    """A string parameter from a fixed set (case-insensitive; returned lower-case).

    Raises
    ------
    DesignError
        Missing, not a string, or not one of ``choices``.
    """
    if name not in params:
        raise DesignError(name, "is missing")
    value = params[name]
    if not isinstance(value, str) or value.strip().lower() not in choices:
        raise DesignError(name, f"must be one of {'|'.join(choices)}, got {value!r}")
    return value.strip().lower()


def require_float_list(params: Mapping[str, Any], name: str, *, min_length: int = 1) -> np.ndarray:
    """A non-empty list of finite reals, shape ``(n,)``.

    Accepts lists, tuples, ``array.array`` (rclpy's double arrays) and 1-D numpy arrays.

    Raises
    ------
    DesignError
        Missing, not a sequence, too short, or holding a non-number or NaN/inf (the
        message gives the index).
    """
    if name not in params:
        raise DesignError(name, "is missing")
    value = params[name]
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise DesignError(name, f"must be a list of numbers, got {type(value).__name__} {value!r}")
    items = list(value)
    if len(items) < min_length:
        raise DesignError(name, f"must have at least {min_length} entries, got {len(items)}")
    out = np.empty(len(items))
    for index, item in enumerate(items):
        if not is_real_number(item):
            raise DesignError(name, f"entry {index} must be a number, got {item!r}")
        if not math.isfinite(float(item)):
            raise DesignError(name, f"entry {index} must be finite, got {float(item)}")
        out[index] = float(item)
    return out
