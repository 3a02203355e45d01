"""The controller in force as JSON, so that a bag explains the commands it holds.

The controller node publishes :func:`controller_record` on ``/hls/controller``
(std_msgs/String, transient local) whenever its gains or parameters change; the recorder
stores it like any topic, and :mod:`hls_tools.replay` rebuilds the exact controller
from it (the PID baseline and standalone gains are not on ``design_record``).
"""

from __future__ import annotations

import json
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from .gains import ControllerGains

__all__ = ["controller_record", "parse_controller_record", "controller_record_message"]


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def controller_record(parameters: Mapping[str, Any], gains: Optional[ControllerGains]) -> str:
    """JSON with the node's flat parameters and the gains in force (None without gains)."""
    record: Dict[str, Any] = {"parameters": {k: _plain(v) for k, v in parameters.items()}, "gains": None}
    if gains is not None:
        record["gains"] = {
            "a": gains.a.tolist(),
            "b": gains.b.tolist(),
            "c": gains.c.tolist(),
            "d": gains.d.tolist(),
            "sample_time_s": gains.sample_time_s,
            "revision": int(gains.revision),
            "source": gains.source,
        }
    return json.dumps(record)


def controller_record_message(parameters: Mapping[str, Any], gains: Optional[ControllerGains], stamp=None):
    """The ``hls_interfaces/ControllerRecord`` of the controller in force: its flat
    parameters and the gains (``has_gains`` False without), schema version 1.

    The controller node publishes it on ``controller_record`` (transient local);
    :func:`hls_tools.bag.records.controller_record` reads it back, and
    :func:`controller_record` / :func:`parse_controller_record` remain for the JSON records
    of older bags.
    """
    from hls_interfaces.msg import ControllerRecord

    from hls_common.interfaces import parameter_messages, state_space_message

    msg = ControllerRecord(
        schema_version=ControllerRecord.SCHEMA_VERSION, parameters=parameter_messages(parameters)
    )
    if stamp is not None:
        msg.header.stamp = stamp
    msg.has_gains = gains is not None
    msg.revision = -1 if gains is None else int(gains.revision)
    if gains is not None:
        msg.source = str(gains.source)
        msg.gains = state_space_message(
            gains.a, gains.b, gains.c, gains.d, gains.sample_time_s, output_names=["current_a"]
        )
    return msg


def parse_controller_record(text: str) -> Tuple[Dict[str, Any], Optional[ControllerGains]]:
    """Inverse of :func:`controller_record`: (flat parameters, gains or None)."""
    record = json.loads(text)
    g = record.get("gains")
    gains = None
    if g is not None:
        gains = ControllerGains(
            np.asarray(g["a"], float),
            np.asarray(g["b"], float),
            np.asarray(g["c"], float),
            np.asarray(g["d"], float),
            float(g["sample_time_s"]),
            int(g["revision"]),
            str(g["source"]),
        )
    return dict(record["parameters"]), gains
