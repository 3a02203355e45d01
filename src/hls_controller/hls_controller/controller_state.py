"""The controller runtime's row of one update, field by field.

:class:`~hls_controller.runtime.ControllerRuntime` fills one row per update; the node
copies it into an ``hls_interfaces/ControllerState`` message (same field names, the stamp
in the header). Bags of earlier releases carry the row itself, as a
``std_msgs/Float64MultiArray`` whose ``layout.dim[0].label`` holds these names joined by
``'|'`` (:func:`field_indices`).
"""

from __future__ import annotations

from typing import Dict, Tuple

__all__ = ["FIELDS", "LABEL", "INDEX", "field_indices", "state_row"]

#: Field names, in order (docs/architecture.md).
FIELDS: Tuple[str, ...] = (
    "stamp_s",  # sample time of the measurement used [s]
    "reference_m",  # position reference actually used [m]
    "reference_velocity_m_s",  # velocity reference actually used [m/s]
    "position_error_m",  # reference_m - measured position [m]
    "velocity_error_m_s",  # reference_velocity_m_s - measured velocity [m/s]
    "command_unsaturated_a",  # controller output plus feed-forward, before the limit [A]
    "command_a",  # command sent to the motor [A]
    "saturated",  # 1.0 when the limit was active, else 0.0
    "feedforward_a",  # friction feed-forward part of the command [A]
    "compute_time_s",  # wall time from measurement receipt to command publication [s]
    "design_revision",  # design_node revision of the gains in force; 0 for gains from
    # parameters or a file, -1 while the controller has no gains
)

#: The ``layout.dim[0].label`` string.
LABEL: str = "|".join(FIELDS)

#: Position of each field in a row.
INDEX: Dict[str, int] = {name: i for i, name in enumerate(FIELDS)}

STAMP_S = INDEX["stamp_s"]
REFERENCE_M = INDEX["reference_m"]
REFERENCE_VELOCITY_M_S = INDEX["reference_velocity_m_s"]
POSITION_ERROR_M = INDEX["position_error_m"]
VELOCITY_ERROR_M_S = INDEX["velocity_error_m_s"]
COMMAND_UNSATURATED_A = INDEX["command_unsaturated_a"]
COMMAND_A = INDEX["command_a"]
SATURATED = INDEX["saturated"]
FEEDFORWARD_A = INDEX["feedforward_a"]
COMPUTE_TIME_S = INDEX["compute_time_s"]
DESIGN_REVISION = INDEX["design_revision"]


def field_indices(label: str) -> Dict[str, int]:
    """Map field name -> column from a ``layout.dim[0].label`` string.

    Parameters
    ----------
    label : str
        ``'|'``-separated field names.

    Returns
    -------
    dict
        Column index of every field named in ``label``.

    Raises
    ------
    ValueError
        If ``label`` is empty or names a field twice.
    """
    names = [name.strip() for name in label.split("|")] if label else []
    if not names or any(not name for name in names):
        raise ValueError(f"controller_state label {label!r} has an empty field name")
    if len(set(names)) != len(names):
        raise ValueError(f"controller_state label {label!r} names a field twice")
    return {name: i for i, name in enumerate(names)}


def state_row(msg) -> list:
    """The runtime row (:data:`FIELDS` order) of an ``hls_interfaces/ControllerState``: the
    header stamp as ``stamp_s``, ``saturated`` as 0.0/1.0; for tools and tests that work on
    rows."""
    from hls_common.stamps import stamp_to_s

    stamp = msg.header.stamp
    return [stamp_to_s(stamp.sec, stamp.nanosec), *(float(getattr(msg, name)) for name in FIELDS[1:])]
