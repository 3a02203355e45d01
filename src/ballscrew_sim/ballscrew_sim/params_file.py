"""Read the package's ROS params-files (the single source of truth for defaults).

The files are in the ROS 2 params-file format::

    ballscrew_sim:
      ros__parameters:
        plant:
          mass_kg: 0.49

Nested mappings become dotted ROS parameter names (``plant.mass_kg``). The node declares
its parameters with these values as defaults; the command-line tools read the same file.
"""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

import yaml

from ballscrew_sim.errors import ParameterFileError

__all__ = ["PACKAGE", "NODE_NAME", "config_dir", "default_params_path", "load_ros_params",
           "load_sim_params", "flatten_parameters", "merge_overrides"]

PACKAGE = "ballscrew_sim"
NODE_NAME = "ballscrew_sim"
_WILDCARD = "/**"


class _ParamsLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``5.0e3`` (PyYAML's YAML 1.1
    resolver would return the string '5.0e3', while ROS's params parser reads a double)."""


_ParamsLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)?\.?[0-9]+(?:[eE][-+]?[0-9]+)$|^[-+]?[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


def config_dir() -> Path:
    """Directory holding the package's ``*.yaml`` params-files.

    The ament share directory ``share/ballscrew_sim/config`` is preferred (a colcon
    install, or the project venv laid out as an ament prefix); a development checkout
    falls back to the ``config`` directory next to the sources.
    """
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory(PACKAGE)) / "config"
        if share.is_dir():
            return share
    except Exception:  # noqa: BLE001 - any lookup failure means "not installed there"
        pass
    venv_share = Path(sys.prefix) / "share" / PACKAGE / "config"
    if venv_share.is_dir():
        return venv_share
    return Path(__file__).resolve().parents[1] / "config"


def default_params_path(node_file: str = "sim_node") -> Path:
    """Path of ``config/<node_file>.yaml``."""
    return config_dir() / f"{node_file}.yaml"


def flatten_parameters(tree: Mapping[str, Any], prefix: str = "",
                       source: str = "<mapping>") -> Dict[str, Any]:
    """Flatten nested mappings into dotted parameter names.

    Parameters
    ----------
    tree : mapping
        Nested ``{name: value | mapping}``; values are scalars or lists.
    prefix : str
        Dotted prefix prepended to every key.
    source : str
        Used in error messages (the file name).

    Returns
    -------
    dict
        ``{"plant.mass_kg": 0.49, ...}``.
    """
    flat: Dict[str, Any] = {}
    for key, value in tree.items():
        if not isinstance(key, str) or not key:
            raise ParameterFileError(f"{source}: parameter key {key!r} under {prefix or '<root>'!r} "
                                     "is not a non-empty string")
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            if not value:
                raise ParameterFileError(f"{source}: {name!r} is an empty mapping")
            flat.update(flatten_parameters(value, f"{name}.", source))
        elif value is None:
            raise ParameterFileError(f"{source}: {name!r} has no value")
        else:
            if isinstance(value, float) and not math.isfinite(value):
                raise ParameterFileError(f"{source}: {name!r} is {value!r}; values must be finite")
            flat[name] = value
    return flat


def load_ros_params(path: Union[str, Path, None] = None,
                    node_name: str = NODE_NAME) -> Dict[str, Any]:
    """Read a ROS 2 params-file and return the flattened parameters of one node.

    Sections ``/**`` (all nodes) and ``<node_name>`` (also accepted as ``/<node_name>``)
    are merged, the node's own section winning.

    Parameters
    ----------
    path : str or Path, optional
        The YAML file. Default: this package's ``config/sim_node.yaml``.
    node_name : str
        Section to read.

    Returns
    -------
    dict
        Dotted parameter name -> value.

    Raises
    ------
    ParameterFileError
        Missing or malformed file, no section for the node, no ``ros__parameters``.
    """
    path = Path(path) if path is not None else default_params_path()
    try:
        text = path.read_text()
    except OSError as err:
        raise ParameterFileError(f"cannot read params-file {path}: {err.strerror or err}") from None
    try:
        document = yaml.load(text, Loader=_ParamsLoader)
    except yaml.YAMLError as err:
        raise ParameterFileError(f"params-file {path} is not valid YAML: {err}") from None
    if not isinstance(document, Mapping):
        raise ParameterFileError(f"params-file {path}: top level must be a mapping of node names")
    sections = [key for key in (_WILDCARD, node_name, f"/{node_name}") if key in document]
    if not sections:
        raise ParameterFileError(f"params-file {path}: no section {node_name!r} or {_WILDCARD!r} "
                                 f"(found {sorted(map(str, document))})")
    flat: Dict[str, Any] = {}
    for key in sections:
        section = document[key]
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterFileError(f"params-file {path}: section {key!r} has no 'ros__parameters'")
        params = section["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ParameterFileError(f"params-file {path}: {key}.ros__parameters must be a mapping")
        flat.update(flatten_parameters(params, source=str(path)))
    return flat


def merge_overrides(base: Mapping[str, Any], overrides: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """``base`` updated with ``overrides``; unknown names are refused."""
    merged = dict(base)
    for name, value in (overrides or {}).items():
        if name not in merged:
            raise ParameterFileError(f"unknown parameter {name!r} (known: {', '.join(sorted(merged))})")
        merged[name] = value
    return merged


def load_sim_params(path: Union[str, Path, None] = None) -> Dict[str, Any]:
    """The simulator's parameters: the package's ``config/sim_node.yaml``, with the values
    of ``path`` (a params-file that may list only some parameters) replacing them.

    Raises
    ------
    ParameterFileError
        A file is unreadable or malformed, or ``path`` names an unknown parameter.
    """
    flat = load_ros_params(default_params_path(), NODE_NAME)
    if path is not None:
        flat = merge_overrides(flat, load_ros_params(path, NODE_NAME))
    return flat
