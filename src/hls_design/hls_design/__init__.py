"""H∞ loop-shaping (McFarlane–Glover) design of the ball-screw positioning controller.

Functional core: no module here imports rclpy except :mod:`hls_design.design_node`.

>>> from hls_design import design_from_params
>>> result = design_from_params({"weight.preset": "case2"})   # doctest: +SKIP
>>> result.gamma_min, result.continuous_margins.crossover_rad_s  # doctest: +SKIP
"""
from .design import (OUTPUT_PARAMETER_NAMES, PARAMETER_NAMES, DesignResult, DesignSpec, design,
                     design_from_params, final_controller)
from .errors import (DesignError, ParameterFileError, ReductionError, SampleRateError,
                     StabilisabilityError)
from .params import default_params, default_params_path, load_ros_params

__all__ = [
    "DesignError", "ParameterFileError", "ReductionError", "SampleRateError",
    "StabilisabilityError",
    "DesignSpec", "DesignResult", "design", "design_from_params", "final_controller",
    "PARAMETER_NAMES", "OUTPUT_PARAMETER_NAMES",
    "default_params", "default_params_path", "load_ros_params",
]
