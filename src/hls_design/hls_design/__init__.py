"""H∞ loop-shaping (McFarlane–Glover) design of the ball-screw positioning controller.

Functional core: no module here imports rclpy except :mod:`hls_design.design_node`.
Importing the package loads nothing of the design stack; the names below are loaded on
first use (PEP 562), so ``import hls_design.params`` stays light.

>>> from hls_design import design_from_params
>>> result = design_from_params({"weight.preset": "case2"})   # doctest: +SKIP
>>> result.gamma_min, result.continuous_margins.crossover_rad_s  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> module that defines it.
_EXPORTS = {
    "DesignError": "errors",
    "ParameterFileError": "errors",
    "ReductionError": "errors",
    "SampleRateError": "errors",
    "StabilisabilityError": "errors",
    "DesignSpec": "design",
    "DesignResult": "design",
    "design": "design",
    "design_from_params": "design",
    "final_controller": "design",
    "PARAMETER_NAMES": "design",
    "OUTPUT_PARAMETER_NAMES": "design",
    "default_params": "params",
    "default_params_path": "params",
    "load_ros_params": "_loader",
}

__all__ = sorted(_EXPORTS)  # noqa: PLE0605 (the lazy exports above are the list)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hls_design' has no attribute {name!r}")
    if module == "_loader":  # the suite's one params-file loader
        value = importlib.import_module("hls_common.params_file").load_ros_params
    else:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
