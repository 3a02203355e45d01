"""The design and controller records of a bag, in both formats the suite has written.

Format 2 (the one written now): ``<axis>/design_record`` (``hls_interfaces/msg/DesignRecord``) and
``<axis>/controller_record`` (``hls_interfaces/msg/ControllerRecord``), typed messages with
a ``schema_version``. Format 1 (older bags): ``/hls/design`` and
``/hls/controller``, JSON in ``std_msgs/String``, one axis in ``/ballscrew``. Older bags still
matter (the regression bags of users' machines), so both are read, into one plain form:

* a design record is a dict with ``revision``, ``weight`` (``{'preset': ...}``), ``inputs``
  (the design node's input parameters), ``two_dof`` (truthy for a 2-DOF design) and the
  analysis figures (``gamma``, ``ncf_margin``, ``crossover_rad_s``, ``phase_margin_deg``,
  ``gain_margin_db``, ...);
* a controller record is ``(parameters, gains)``: the controller node's flat parameters and
  its :class:`~hls_controller.gains.ControllerGains` (None without gains).

Messages are read with rosbags, whose objects have the fields as attributes, as rclpy's do;
:func:`parameter_value` decodes an ``rcl_interfaces/ParameterValue`` of either.
"""

from __future__ import annotations

import json
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from hls_common import topics

from .errors import BagError

__all__ = [
    "LEGACY_DESIGN_TOPIC",
    "LEGACY_CONTROLLER_TOPIC",
    "DESIGN_RECORD_TYPE",
    "CONTROLLER_RECORD_TYPE",
    "SCHEMA_VERSION",
    "parameter_value",
    "parameters_of",
    "design_record",
    "controller_record",
    "design_topics",
    "controller_topics",
]

#: Format 1 topics (one axis, in /ballscrew).
LEGACY_DESIGN_TOPIC = topics.LEGACY_DESIGN
LEGACY_CONTROLLER_TOPIC = topics.LEGACY_CONTROLLER_RECORD
DESIGN_RECORD_TYPE = "hls_interfaces/msg/DesignRecord"
CONTROLLER_RECORD_TYPE = "hls_interfaces/msg/ControllerRecord"
#: The schema version this reader understands (``DesignRecord.SCHEMA_VERSION``).
SCHEMA_VERSION = 1

# rcl_interfaces/ParameterType constants -> the ParameterValue field holding the value.
_VALUE_FIELDS = {
    1: "bool_value",
    2: "integer_value",
    3: "double_value",
    4: "string_value",
    5: "byte_array_value",
    6: "bool_array_value",
    7: "integer_array_value",
    8: "double_array_value",
    9: "string_array_value",
}


def parameter_value(value: Any) -> Any:
    """The Python value of an ``rcl_interfaces/ParameterValue`` (None when unset).

    Arrays become lists; a NaN or infinite double stays a float.
    """
    field = _VALUE_FIELDS.get(int(value.type))
    if field is None:
        return None
    raw = getattr(value, field)
    if isinstance(raw, (str, bool, int, float)):
        return raw
    return [v.item() if hasattr(v, "item") else v for v in raw]


def parameters_of(parameters: Sequence[Any]) -> Dict[str, Any]:
    """``{name: value}`` of an ``rcl_interfaces/Parameter[]``."""
    return {str(p.name): parameter_value(p.value) for p in parameters}


def design_topics(namespace: str) -> Tuple[str, ...]:
    """Topics that may hold the design records of axis ``namespace``, newest format first."""
    found = (topics.qualify(topics.DESIGN_RECORD, namespace),)
    return found + ((LEGACY_DESIGN_TOPIC,) if namespace == topics.DEFAULT_NAMESPACE else ())


def controller_topics(namespace: str) -> Tuple[str, ...]:
    """Topics that may hold the controller records of axis ``namespace``, newest format first."""
    found = (topics.qualify(topics.CONTROLLER_RECORD, namespace),)
    return found + ((LEGACY_CONTROLLER_TOPIC,) if namespace == topics.DEFAULT_NAMESPACE else ())


def _check_schema(msg: Any, what: str) -> None:
    version = int(msg.schema_version)
    if version != SCHEMA_VERSION:
        raise BagError(
            f"{what} has schema_version {version}; this reader reads version "
            f"{SCHEMA_VERSION} (and the JSON records of older bags)"
        )


def _finite_or_none(value: float) -> Optional[float]:
    value = float(value)
    return value if math.isfinite(value) else None


def design_record(msgtype: str, msg: Any) -> Dict[str, Any]:
    """A design record of either format as a dict (see the module docstring).

    Raises
    ------
    BagError
        A JSON record that is not an object, or a typed record of another schema version.
    """
    if msgtype == DESIGN_RECORD_TYPE:
        _check_schema(msg, "DesignRecord")
        record = {
            name: _finite_or_none(getattr(msg, name))
            for name in (
                "gamma_min",
                "gamma",
                "ncf_margin",
                "ncf_margin_reduced",
                "crossover_rad_s",
                "phase_margin_deg",
                "gain_margin_db",
                "discrete_crossover_rad_s",
                "discrete_phase_margin_deg",
                "discrete_gain_margin_db",
                "design_time_s",
            )
        }
        record.update(
            schema=f"hls_interfaces/DesignRecord/{int(msg.schema_version)}",
            revision=int(msg.revision),
            design_revision=int(msg.revision),
            weight={"preset": str(msg.weight_preset)},
            inputs=parameters_of(msg.parameters),
            discrete_closed_loop_stable=bool(msg.discrete_closed_loop_stable),
            reduced_order=int(msg.reduced_order),
            full_order=int(msg.full_order),
            two_dof=(
                {
                    "rho": float(msg.two_dof_rho),
                    "gamma": float(msg.two_dof_gamma),
                    "model_matching_error": float(msg.model_matching_error),
                }
                if msg.two_dof
                else None
            ),
        )
        return record
    try:
        parsed = json.loads(str(msg.data))
    except json.JSONDecodeError as err:
        raise BagError(f"a {LEGACY_DESIGN_TOPIC} message is not JSON: {err}") from None
    if not isinstance(parsed, dict):
        raise BagError(f"a {LEGACY_DESIGN_TOPIC} message is JSON but not an object")
    parsed.setdefault("revision", parsed.get("design_revision"))
    return parsed


def controller_record(msgtype: str, msg: Any):
    """A controller record of either format: ``(flat parameters, ControllerGains or None)``.

    Raises
    ------
    BagError
        A typed record of another schema version.
    """
    from hls_controller.controller_record import parse_controller_record
    from hls_controller.gains import ControllerGains

    if msgtype != CONTROLLER_RECORD_TYPE:
        return parse_controller_record(str(msg.data))
    _check_schema(msg, "ControllerRecord")
    gains = None
    if msg.has_gains:
        ss = msg.gains
        n, m, p = int(ss.n_states), int(ss.n_inputs), int(ss.n_outputs)
        gains = ControllerGains(
            np.asarray(ss.a, float).reshape(n, n),
            np.asarray(ss.b, float).reshape(n, m),
            np.asarray(ss.c, float).reshape(p, n),
            np.asarray(ss.d, float).reshape(p, m),
            float(ss.sample_time_s),
            int(msg.revision),
            str(msg.source),
        )
    return parameters_of(msg.parameters), gains


def records_in(reader, wanted: Sequence[str], decode) -> List[Tuple[float, Any]]:
    """``(bag time [s], decoded record)`` of every message on the first of ``wanted`` topics
    the bag has (an open rosbags ``AnyReader``), in bag order."""
    for topic in wanted:
        conns = [c for c in reader.connections if c.topic == topic]
        if conns:
            return [
                (timestamp * 1e-9, decode(conn.msgtype, reader.deserialize(raw, conn.msgtype)))
                for conn, timestamp, raw in reader.messages(connections=conns)
            ]
    return []
