"""The simulator node's parameters: its defaults file, read with the suite's one loader.

``config/sim_node.yaml`` is the single source of truth of the simulator's settings, and the
axis file (:mod:`hls_common.axis`) of the axis it simulates: the node declares its
parameters with these defaults, and ``hls openloop/identify`` read the same files
(:mod:`hls_common.params_file` has the rules).
"""

from __future__ import annotations

import math

from pathlib import Path
from typing import Optional, Union

from hls_common.ament import package_config
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.observation_batch import MAX_BATCH_STEPS
from hls_common.params_file import RosParams, load_node_params

__all__ = ["PACKAGE", "NODE_NAME", "default_params_path", "load_sim_params"]

PACKAGE = "ballscrew_sim"
NODE_NAME = "ballscrew_sim"


def default_params_path() -> Path:
    """Path of the package's ``config/sim_node.yaml``."""
    return package_config(PACKAGE, "sim_node.yaml")


def load_sim_params(*params_files: Union[str, Path, None], axis_file: Optional[str] = None) -> RosParams:
    """The simulator's parameters: ``config/sim_node.yaml`` with the values of ``params_files``
    (each may list a subset) replacing them, in order, and the axis parameters they do not
    set from the axis file (``axis_file``, else the files' ``axis_file``, else the default).

    Raises
    ------
    ParameterFileError
        A file is unreadable or malformed, or has no section for the simulator.
    ParameterError
        A file names a parameter the simulator does not have ("did you mean ...?"), or the
        axis file is no axis (:class:`hls_common.axis.AxisError`).
    """
    flat = load_node_params(
        default_params_path(),
        NODE_NAME,
        [p for p in params_files if p is not None],
        extra_names=tuple(NODE_PARAMETERS[NODE_NAME]),
        what="simulator parameter",
    )
    return RosParams(with_axis_values(NODE_NAME, flat, axis_file), flat.source)


#: Ranges of the simulator's parameters for their ROS descriptors (inclusive; the node's own
#: checks add what a range cannot say, such as > 0 or Fs >= Fc).
PARAMETER_RANGES = {
    "control_period_s": (0.0, 1.0),
    "substeps": (1, 100_000),
    "stop_time_s": (0.0, math.inf),
    "lockstep_timeout_s": (0.0, math.inf),
    "command_timeout_s": (0.0, math.inf),
    "diagnostics_period_s": (0.0, math.inf),
    "realtime_priority": (0, 99),
    "plant.mass_kg": (0.0, math.inf),
    "plant.torque_constant_n_m_per_a": (0.0, math.inf),
    "plant.screw_constant_m_per_rad": (0.0, math.inf),
    "plant.viscous_friction_n_s_per_m": (0.0, math.inf),
    "plant.current_limit_a": (0.0, math.inf),
    "friction.static_n": (0.0, math.inf),
    "friction.coulomb_n": (0.0, math.inf),
    "friction.stribeck_velocity_m_s": (0.0, math.inf),
    "friction.lugre_stiffness_n_per_m": (0.0, math.inf),
    "friction.lugre_damping_n_s_per_m": (0.0, math.inf),
    "encoder.resolution_m": (0.0, math.inf),
    "encoder.noise_std_m": (0.0, math.inf),
    "encoder.noise_seed": (0, 2**63 - 1),
    "command_window": (1, 1_000_000),
    "observation_batch_steps": (1, MAX_BATCH_STEPS),
    "command_claim.check_period_s": (0.0, math.inf),
    "plant.current_loop_bandwidth_hz": (0.0, math.inf),
    "compliance.motor_mass_kg": (0.0, math.inf),
    "compliance.stiffness_n_per_m": (0.0, math.inf),
    "compliance.damping_n_s_per_m": (0.0, math.inf),
}
