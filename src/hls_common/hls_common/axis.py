"""One description of an axis: the file the design, the simulator, the feed-forward and
``hls commission`` all read (its one loader and writer).

An axis file is YAML with one top-level mapping, ``axis``, of groups::

    axis:
      plant:      {mass_kg, torque_constant_n_m_per_a, screw_constant_m_per_rad,
                   viscous_friction_n_s_per_m}                      Eq. 1
      friction:   {static_n, coulomb_n, stribeck_velocity_m_s}     Eq. 3 (hls_common.friction)
      compliance: {enabled, motor_mass_kg, stiffness_n_per_m, damping_n_s_per_m}
      drive:      {plugin, params_file, control_period_s, current_limit_a,
                   current_loop_bandwidth_hz}
      encoder:    {resolution_m, noise_std_m}
      travel:     {min_m, max_m}
      envelope:   {travel_min_m, travel_max_m, current_a, velocity_m_s}

The suite's default axis is ``config/axis.yaml`` of this package (the paper's table); its
comments describe every field. A file may list a subset: the rest are the default axis's.
Other top-level keys are left to their readers (``hls commission`` keeps its settings under
``commission``). Values follow the params files' rules (``1e-4`` is a float; no nulls).

Nodes take the values through :data:`NODE_PARAMETERS`: each node that describes the axis has
an ``axis_file`` parameter ("" = the default axis) and the parameters listed there, whose
defaults come from that file (:func:`with_axis_values`). A value a node is given explicitly
(a params file, ``-p``, a sweep's case) wins for that node alone.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterator, Mapping, Optional, Tuple, Union

from .ament import package_config
from .errors import ParameterError
from .params_file import check_known, flatten_parameters, parameter_comments, read_yaml_mapping
from .plant_constants import force_per_ampere
from .validation import finite_real

__all__ = [
    "AXIS_KEY",
    "AXIS_FIELDS",
    "NODE_PARAMETERS",
    "AXIS_FILE_PARAMETER",
    "Axis",
    "AxisError",
    "axis_comments",
    "axis_from_document",
    "default_axis_path",
    "load_axis",
    "node_parameter_comments",
    "with_axis_values",
]

PathLike = Union[str, Path]

#: The top-level key of an axis file.
AXIS_KEY = "axis"
#: The parameter of a node that names its axis file ("" = the default axis).
AXIS_FILE_PARAMETER = "axis_file"

#: Every field of an axis, in the file's order: dotted name -> type.
AXIS_FIELDS: Dict[str, type] = {
    "plant.mass_kg": float,
    "plant.torque_constant_n_m_per_a": float,
    "plant.screw_constant_m_per_rad": float,
    "plant.viscous_friction_n_s_per_m": float,
    "friction.static_n": float,
    "friction.coulomb_n": float,
    "friction.stribeck_velocity_m_s": float,
    "compliance.enabled": bool,
    "compliance.motor_mass_kg": float,
    "compliance.stiffness_n_per_m": float,
    "compliance.damping_n_s_per_m": float,
    "drive.plugin": str,
    "drive.params_file": str,
    "drive.control_period_s": float,
    "drive.current_limit_a": float,
    "drive.current_loop_bandwidth_hz": float,
    "encoder.resolution_m": float,
    "encoder.noise_std_m": float,
    "travel.min_m": float,
    "travel.max_m": float,
    "envelope.travel_min_m": float,
    "envelope.travel_max_m": float,
    "envelope.current_a": float,
    "envelope.velocity_m_s": float,
}

_POSITIVE = (
    "plant.mass_kg",
    "plant.torque_constant_n_m_per_a",
    "plant.screw_constant_m_per_rad",
    "plant.viscous_friction_n_s_per_m",
    "friction.stribeck_velocity_m_s",
    "compliance.motor_mass_kg",
    "compliance.stiffness_n_per_m",
    "drive.control_period_s",
    "drive.current_limit_a",
    "envelope.current_a",
    "envelope.velocity_m_s",
)
_NON_NEGATIVE = (
    "friction.static_n",
    "friction.coulomb_n",
    "compliance.damping_n_s_per_m",
    "drive.current_loop_bandwidth_hz",
    "encoder.resolution_m",
    "encoder.noise_std_m",
)

#: Which parameter of which node takes which axis field (node name -> {parameter: field}).
NODE_PARAMETERS: Dict[str, Dict[str, str]] = {
    "design_node": {
        "plant.mass_kg": "plant.mass_kg",
        "plant.torque_constant_n_m_per_a": "plant.torque_constant_n_m_per_a",
        "plant.screw_constant_m_per_rad": "plant.screw_constant_m_per_rad",
        "plant.viscous_friction_n_s_per_m": "plant.viscous_friction_n_s_per_m",
        "compliance.enabled": "compliance.enabled",
        "compliance.motor_mass_kg": "compliance.motor_mass_kg",
        "compliance.stiffness_n_per_m": "compliance.stiffness_n_per_m",
        "compliance.damping_n_s_per_m": "compliance.damping_n_s_per_m",
    },
    "ballscrew_sim": {
        "plant.mass_kg": "plant.mass_kg",
        "plant.torque_constant_n_m_per_a": "plant.torque_constant_n_m_per_a",
        "plant.screw_constant_m_per_rad": "plant.screw_constant_m_per_rad",
        "plant.viscous_friction_n_s_per_m": "plant.viscous_friction_n_s_per_m",
        "plant.current_limit_a": "drive.current_limit_a",
        "plant.current_loop_bandwidth_hz": "drive.current_loop_bandwidth_hz",
        "plant.travel_min_m": "travel.min_m",
        "plant.travel_max_m": "travel.max_m",
        "friction.static_n": "friction.static_n",
        "friction.coulomb_n": "friction.coulomb_n",
        "friction.stribeck_velocity_m_s": "friction.stribeck_velocity_m_s",
        "compliance.enabled": "compliance.enabled",
        "compliance.motor_mass_kg": "compliance.motor_mass_kg",
        "compliance.stiffness_n_per_m": "compliance.stiffness_n_per_m",
        "compliance.damping_n_s_per_m": "compliance.damping_n_s_per_m",
        "encoder.resolution_m": "encoder.resolution_m",
        "encoder.noise_std_m": "encoder.noise_std_m",
    },
    "hls_controller": {
        "feedforward.static_n": "friction.static_n",
        "feedforward.coulomb_n": "friction.coulomb_n",
        "feedforward.stribeck_velocity_m_s": "friction.stribeck_velocity_m_s",
        "feedforward.torque_constant_n_m_per_a": "plant.torque_constant_n_m_per_a",
        "feedforward.screw_constant_m_per_rad": "plant.screw_constant_m_per_rad",
    },
    # The drive's scaling: Kt for the rated torque 0x6076, R for the position increments.
    "canopen_cia402": {
        "motor.torque_constant_n_m_per_a": "plant.torque_constant_n_m_per_a",
        "position.screw_constant_m_per_rad": "plant.screw_constant_m_per_rad",
    },
}


class AxisError(ParameterError):
    """An axis file, or one of its values, that cannot describe an axis (named
    ``<file>:axis.<group>.<name>``)."""


def default_axis_path() -> Path:
    """The suite's default axis, ``config/axis.yaml`` of ``hls_common``."""
    return package_config("hls_common", "axis.yaml")


def _check_fields(names, source: str) -> None:
    """Refuse a name that is no field, as ``<source>:axis.<name>`` with the closest field."""
    check_known(
        [f"{AXIS_KEY}.{name}" for name in names],
        [f"{AXIS_KEY}.{name}" for name in AXIS_FIELDS],
        what="field of an axis file",
        source=source,
        error=AxisError,
    )


def _typed(name: str, value: Any, where: str) -> Any:
    kind = AXIS_FIELDS[name]
    if kind is bool:
        if not isinstance(value, bool):
            raise AxisError(where, f"must be true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise AxisError(where, f"must be a string, got {value!r}")
        return value
    return finite_real(where, value, error=AxisError)


@dataclass(frozen=True)
class Axis(Mapping[str, Any]):
    """A validated axis: ``axis["plant.mass_kg"]`` (dotted names of :data:`AXIS_FIELDS`).

    Attributes
    ----------
    fields : dict
        Every field, typed.
    source : str
        Where it was read (a file, or ``<what>`` for one built in memory), for messages.
    """

    fields: Mapping[str, Any]
    source: str = "<axis>"

    def __post_init__(self) -> None:
        missing = [name for name in AXIS_FIELDS if name not in self.fields]
        if missing:
            raise AxisError(self._where(missing[0]), "is missing")
        _check_fields(self.fields, self.source)
        typed = {name: _typed(name, self.fields[name], self._where(name)) for name in AXIS_FIELDS}
        object.__setattr__(self, "fields", typed)
        self._check()

    def _where(self, name: str) -> str:
        return f"{self.source}:{AXIS_KEY}.{name}"

    def _check(self) -> None:
        v = self.fields
        for name in _POSITIVE:
            if v[name] <= 0.0:
                raise AxisError(self._where(name), f"must be > 0, got {v[name]!r}")
        for name in _NON_NEGATIVE:
            if v[name] < 0.0:
                raise AxisError(self._where(name), f"must be >= 0, got {v[name]!r}")
        if v["friction.static_n"] < v["friction.coulomb_n"]:
            raise AxisError(
                self._where("friction.static_n"),
                f"Fs = {v['friction.static_n']!r} N must be >= Fc = {v['friction.coulomb_n']!r} N",
            )
        if v["compliance.enabled"] and v["compliance.motor_mass_kg"] >= v["plant.mass_kg"]:
            raise AxisError(
                self._where("compliance.motor_mass_kg"),
                f"{v['compliance.motor_mass_kg']!r} kg must be less than plant.mass_kg "
                f"= {v['plant.mass_kg']!r} kg (the table carries the rest)",
            )
        if v["travel.min_m"] >= v["travel.max_m"]:
            raise AxisError(
                self._where("travel.min_m"),
                f"{v['travel.min_m']!r} m must be < travel.max_m = {v['travel.max_m']!r} m",
            )
        low, high = v["envelope.travel_min_m"], v["envelope.travel_max_m"]
        if not v["travel.min_m"] <= low < high <= v["travel.max_m"]:
            raise AxisError(
                self._where("envelope.travel_min_m"),
                f"the window [{low!r}, {high!r}] m must be a non-empty part of the "
                f"travel [{v['travel.min_m']!r}, {v['travel.max_m']!r}] m",
            )
        if v["envelope.current_a"] > v["drive.current_limit_a"]:
            raise AxisError(
                self._where("envelope.current_a"),
                f"{v['envelope.current_a']!r} A is above the drive's limit "
                f"drive.current_limit_a = {v['drive.current_limit_a']!r} A",
            )

    # -- Mapping ----------------------------------------------------------------------------
    def __getitem__(self, name: str) -> Any:
        return self.fields[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.fields)

    def __len__(self) -> int:
        return len(self.fields)

    # -- derived ----------------------------------------------------------------------------
    @property
    def force_per_ampere_n_per_a(self) -> float:
        """Kt/R [N/A]."""
        return force_per_ampere(
            self["plant.torque_constant_n_m_per_a"], self["plant.screw_constant_m_per_rad"]
        )

    def replace(self, changes: Mapping[str, Any], source: Optional[str] = None) -> "Axis":
        """A validated copy with some fields changed (dotted names)."""
        _check_fields(changes, self.source)
        return Axis({**self.fields, **changes}, source or self.source)

    def to_document(self) -> Dict[str, Any]:
        """``{"axis": {group: {name: value}}}``, the file's structure."""
        groups: Dict[str, Dict[str, Any]] = {}
        for name, value in self.fields.items():
            group, leaf = name.split(".", 1)
            groups.setdefault(group, {})[leaf] = value
        return {AXIS_KEY: groups}

    def write(
        self, path: PathLike, *, comments: Optional[Mapping[str, str]] = None, header: str = ""
    ) -> Path:
        """Write the axis file; ``comments`` (dotted name -> text) go on the values' lines,
        ``header`` (lines) above. It reads back with :func:`load_axis` to the same values."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        comments = comments or {}
        lines = [f"# {line}".rstrip() for line in header.splitlines()]
        lines.append(f"{AXIS_KEY}:")
        group = None
        for name, value in self.fields.items():
            this_group, leaf = name.split(".", 1)
            if this_group != group:
                lines.append(f"  {this_group}:")
                group = this_group
            text = f"    {leaf}: {_yaml_scalar(value)}"
            if comments.get(name):
                text += f"  # {comments[name]}"
            lines.append(text)
        path.write_text("\n".join(lines) + "\n")
        return path


def _yaml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        # 1e-07 reads back as a float with the params files' rules; keep a dot for others.
        return text if ("." in text or "e" in text) else text + ".0"
    return json.dumps(value)


def axis_from_document(document: Mapping[Any, Any], source: str, defaults: Optional["Axis"] = None) -> Axis:
    """The axis of a document already read (its ``axis`` mapping over ``defaults``, the
    default axis when None).

    Raises
    ------
    AxisError
        No ``axis`` mapping, an unknown or mistyped field, or values that cannot be an axis.
    """
    body = document.get(AXIS_KEY)
    if not isinstance(body, Mapping) or not body:
        raise AxisError(
            source,
            f"an axis file has a top-level mapping {AXIS_KEY!r}; found {sorted(str(k) for k in document)}",
        )
    flat = flatten_parameters(body, source, AXIS_KEY)
    flat = {name[len(AXIS_KEY) + 1 :]: value for name, value in flat.items()}
    _check_fields(flat, source)
    base = defaults if defaults is not None else load_axis()
    return Axis({**base.fields, **flat}, source)


_CACHE: Dict[Tuple[str, int], Axis] = {}


def load_axis(path: Optional[PathLike] = None) -> Axis:
    """Read an axis file (None or "": the default axis).

    Raises
    ------
    ParameterFileError
        The file is missing, unreadable or not YAML.
    AxisError
        It holds no ``axis`` mapping, an unknown or mistyped field (with the closest known
        name), or values that cannot describe an axis.
    """
    default = default_axis_path()
    chosen = Path(path) if path else default
    try:
        key = (str(chosen.resolve()), os.stat(chosen).st_mtime_ns)
    except OSError:
        key = None
    if key is not None and key in _CACHE:
        return _CACHE[key]
    document = read_yaml_mapping(chosen)
    if chosen == default:
        body = document.get(AXIS_KEY)
        if not isinstance(body, Mapping):
            raise AxisError(str(chosen), f"has no {AXIS_KEY!r} mapping")
        flat = flatten_parameters(body, str(chosen), "")
        axis = Axis(flat, str(chosen))
    else:
        axis = axis_from_document(document, str(chosen), load_axis())
    if key is not None:
        _CACHE[key] = axis
    return axis


def axis_comments() -> Dict[str, str]:
    """``{field: description}`` from the default axis file's comments."""
    return parameter_comments(default_axis_path(), root=AXIS_KEY)


def node_parameter_comments(node: str) -> Dict[str, str]:
    """``{parameter: description}`` of the axis parameters of ``node`` (for its descriptors)."""
    comments = axis_comments()
    return {
        parameter: f"{comments.get(field, '')} (axis file: {field})".strip()
        for parameter, field in NODE_PARAMETERS[node].items()
    }


def with_axis_values(node: str, flat: Mapping[str, Any], axis_file: Optional[str] = None) -> Dict[str, Any]:
    """``flat`` with the node's axis parameters that it does not set taken from its axis file.

    Parameters
    ----------
    node : str
        A key of :data:`NODE_PARAMETERS` (the node's default name: ``ballscrew_sim``, ...).
    flat : mapping
        The node's parameters (dotted names): its defaults file (which sets none of its
        axis parameters) overlaid by whatever sets them explicitly.
    axis_file : str, optional
        The axis file to use; None takes ``flat["axis_file"]`` ("" = the default axis).

    Raises
    ------
    ParameterFileError, AxisError
        The axis file cannot be read, or is no axis (named).
    """
    path = flat.get(AXIS_FILE_PARAMETER, "") if axis_file is None else axis_file
    if not isinstance(path, str):
        raise AxisError(AXIS_FILE_PARAMETER, f"must be a string (a path), got {path!r}")
    axis = load_axis(path or None)
    values = {parameter: axis[field] for parameter, field in NODE_PARAMETERS[node].items()}
    values.update(flat)
    if path:
        values[AXIS_FILE_PARAMETER] = path
    return values
