"""ROS 2 params-file loading and typed access to flat (dotted-name) parameters.

The design's inputs live in one place, ``config/design_node.yaml`` in the ROS 2 params-file
format. The node declares its parameters from it and the command line reads it with
:func:`load_ros_params`, so both see the same values. Values are checked here, at the
boundary, and every error names the parameter.
"""
from __future__ import annotations

import difflib
import math
import numbers
import re
from functools import lru_cache
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Union

import numpy as np
import yaml

from .errors import DesignError, ParameterFileError

__all__ = [
    "PACKAGE_NAME",
    "DESIGN_NODE_NAME",
    "RosParams",
    "package_config_dir",
    "default_params_path",
    "default_params",
    "load_ros_params",
    "flatten_parameters",
    "check_known",
    "require_float",
    "require_int",
    "require_choice",
    "require_float_list",
    "parse_ros_value",
]

PACKAGE_NAME = "hls_design"
DESIGN_NODE_NAME = "design_node"

PathLike = Union[str, Path]


class RosParams(dict):
    """Flat ``{dotted_name: value}`` parameters read from a file.

    A plain ``dict`` except that a missing key raises :class:`ParameterFileError` naming
    the file and the key, instead of a bare ``KeyError``.
    """

    def __init__(self, values: Mapping[str, Any], source: str) -> None:
        super().__init__(values)
        self.source = source

    def __missing__(self, key: str) -> Any:
        raise ParameterFileError(
            f"{self.source}:{key}", f"the parameters file has no key {key!r}")


class _RosYamlLoader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-4`` as a float, as the ROS params parser does.

    PyYAML follows YAML 1.1, where a float needs a dot, so ``1e-4`` would be a string and
    the CLI and the node would disagree about the same file.
    """


_RosYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def parse_ros_value(text: str) -> Any:
    """Parse one parameter value written in YAML, with the ROS reading of ``1e-4``.

    Raises
    ------
    yaml.YAMLError
        Malformed YAML.
    """
    return yaml.load(text, Loader=_RosYamlLoader)  # noqa: S506 (SafeLoader subclass)


def package_config_dir() -> Path:
    """Directory holding ``design_node.yaml``.

    The ament index share directory (``share/hls_design/config``) when the package is
    installed there, else ``config/`` next to the sources (development install).
    """
    try:
        from ament_index_python.packages import get_package_share_directory

        share_config = Path(get_package_share_directory(PACKAGE_NAME)) / "config"
        if (share_config / f"{DESIGN_NODE_NAME}.yaml").is_file():
            return share_config
    except (ImportError, LookupError, OSError, ValueError):
        # No ament index (AMENT_PREFIX_PATH unset) or package not in it: development tree.
        pass
    return Path(__file__).resolve().parents[1] / "config"


def default_params_path() -> Path:
    """Path of the package's ``config/design_node.yaml``."""
    return package_config_dir() / f"{DESIGN_NODE_NAME}.yaml"


@lru_cache(maxsize=1)
def _default_params_cached() -> Dict[str, Any]:
    return dict(load_ros_params(default_params_path(), DESIGN_NODE_NAME))


def default_params() -> Dict[str, Any]:
    """The design node's defaults, flat dotted names (a fresh copy)."""
    return {k: (list(v) if isinstance(v, list) else v)
            for k, v in _default_params_cached().items()}


def flatten_parameters(tree: Mapping[str, Any], source: str, prefix: str = "") -> Dict[str, Any]:
    """Flatten nested ``ros__parameters`` mappings into dotted names.

    Parameters
    ----------
    tree : mapping
        The content of a ``ros__parameters`` section.
    source : str
        Where ``tree`` came from, for error messages.
    prefix : str
        Dotted prefix of ``tree`` (used in recursion).

    Returns
    -------
    dict
        ``{'plant.mass_kg': 0.49, ...}``. Lists stay lists.

    Raises
    ------
    ParameterFileError
        A key is not a string, or a value is not a ROS parameter value (nested lists,
        mappings inside lists, null).
    """
    flat: Dict[str, Any] = {}
    for key, value in tree.items():
        if not isinstance(key, str) or not key:
            raise ParameterFileError(f"{source}:{prefix or '<root>'}",
                                     f"parameter names must be non-empty strings, got {key!r}")
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            flat.update(flatten_parameters(value, source, name))
        elif isinstance(value, list):
            if any(isinstance(item, (list, dict)) or item is None for item in value):
                raise ParameterFileError(
                    f"{source}:{name}",
                    "ROS parameter arrays hold scalars of one type; nested lists, mappings "
                    "and nulls are not allowed")
            flat[name] = list(value)
        elif value is None:
            raise ParameterFileError(f"{source}:{name}", "has no value (null)")
        else:
            flat[name] = value
    return flat


def _matching_sections(document: Mapping[str, Any], node_name: str) -> Iterable[str]:
    """Keys of ``document`` that apply to ``node_name``, wildcards first so they lose."""
    bare = node_name.lstrip("/")
    wildcards = [key for key in document if key in ("/**", "**")]
    specific = [key for key in document
                if isinstance(key, str) and key not in wildcards
                and (key.lstrip("/") == bare or key.endswith("/" + bare))]
    return wildcards + specific


def load_ros_params(path: PathLike, node_name: str) -> RosParams:
    """Read a ROS 2 params file and return the parameters of one node, flattened.

    Parameters
    ----------
    path : str or Path
        A params file: ``<node_name>: {ros__parameters: {...}}``. Sections named
        ``node_name``, ``/node_name``, ``/<ns>/node_name`` and the wildcard ``/**`` apply;
        wildcard values are overridden by the node's own section.
    node_name : str
        Node name without namespace, e.g. ``'design_node'``.

    Returns
    -------
    RosParams
        ``{dotted_name: value}``; looking up a missing key raises
        :class:`ParameterFileError` naming the file and the key.

    Raises
    ------
    ParameterFileError
        The file is missing or unreadable, is not valid YAML, has no section for the node,
        or a section lacks ``ros__parameters`` or holds values ROS cannot represent.
    """
    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ParameterFileError(source, f"cannot read the parameters file ({exc.strerror})") from exc
    try:
        document = yaml.load(text, Loader=_RosYamlLoader)  # noqa: S506 (SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise ParameterFileError(source, f"is not valid YAML: {exc}") from exc
    if not isinstance(document, Mapping):
        raise ParameterFileError(
            source, "must be a mapping of node names to {ros__parameters: ...} sections, "
                    f"got {type(document).__name__}")
    sections = list(_matching_sections(document, node_name))
    if not sections:
        raise ParameterFileError(
            source, f"has no section for node {node_name!r} (or '/**'); "
                    f"found {sorted(map(str, document))}")
    flat: Dict[str, Any] = {}
    for section in sections:
        body = document[section]
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParameterFileError(f"{source}:{section}",
                                     "section must contain a 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if params is None:
            continue
        if not isinstance(params, Mapping):
            raise ParameterFileError(f"{source}:{section}.ros__parameters",
                                     f"must be a mapping, got {type(params).__name__}")
        flat.update(flatten_parameters(params, source))
    return RosParams(flat, source)


def check_known(params: Mapping[str, Any], known: Iterable[str]) -> None:
    """Raise if ``params`` holds a name not in ``known`` (typos would otherwise be ignored).

    Raises
    ------
    DesignError
        Naming the first unknown parameter and the closest known one.
    """
    known = list(known)
    for name in params:
        if name not in known:
            close = difflib.get_close_matches(str(name), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise DesignError(str(name), f"is not a design parameter{hint}")


def _is_real_number(value: Any) -> bool:
    # bool is an int subclass; True as a mass would be a silent bug.
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def require_float(params: Mapping[str, Any], name: str, *, lower: Optional[float] = None,
                  lower_inclusive: bool = False, upper: Optional[float] = None,
                  upper_inclusive: bool = True) -> float:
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
    if not _is_real_number(value):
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
    if not _is_real_number(value) or not math.isfinite(float(value)) \
            or float(value) != int(value):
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


def require_float_list(params: Mapping[str, Any], name: str, *,
                       min_length: int = 1) -> np.ndarray:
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
        if not _is_real_number(item):
            raise DesignError(name, f"entry {index} must be a number, got {item!r}")
        if not math.isfinite(float(item)):
            raise DesignError(name, f"entry {index} must be finite, got {float(item)}")
        out[index] = float(item)
    return out
