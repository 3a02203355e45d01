"""The simulator node's parameters: its defaults file, read with the suite's one loader.

``config/sim_node.yaml`` is the single source of truth: the node declares its parameters
with these defaults, and ``hls openloop/identify`` read the same file
(:mod:`hls_common.params_file` has the rules).
"""
from __future__ import annotations

from pathlib import Path
from typing import Union

from hls_common.ament import package_config
from hls_common.params_file import RosParams, load_node_params

__all__ = ["PACKAGE", "NODE_NAME", "default_params_path", "load_sim_params"]

PACKAGE = "ballscrew_sim"
NODE_NAME = "ballscrew_sim"


def default_params_path() -> Path:
    """Path of the package's ``config/sim_node.yaml``."""
    return package_config(PACKAGE, "sim_node.yaml")


def load_sim_params(*params_files: Union[str, Path, None]) -> RosParams:
    """The simulator's parameters: ``config/sim_node.yaml`` with the values of ``params_files``
    (each may list a subset) replacing them, in order.

    Raises
    ------
    ParameterFileError
        A file is unreadable or malformed, or has no section for the simulator.
    ParameterError
        A file names a parameter the simulator does not have ("did you mean ...?").
    """
    return load_node_params(default_params_path(), NODE_NAME,
                            [p for p in params_files if p is not None],
                            what="simulator parameter")
