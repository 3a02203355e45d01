"""The drive's status as the controller node reports it: ``drive_state`` and diagnostics.

:func:`fill_drive_state` copies a :class:`~hls_common.drive_interface.DriveStatus` into an
``hls_interfaces/DriveState`` message (the recorder writes it into the bag with the loop's
periods); :func:`diagnostic_values` gives the same as ``/diagnostics`` key-values, and
:func:`problem` the line an ERROR diagnostic says while a fault is latched. No rclpy here.
"""

from __future__ import annotations

from typing import Dict, Optional

from hls_common.drive_interface import DriveStatus, error_code_text

__all__ = ["fill_drive_state", "diagnostic_values", "problem"]


def fill_drive_state(message, status: DriveStatus, *, joint_name: str, plugin: str, stamp) -> None:
    """Fill ``message`` (hls_interfaces/DriveState) from ``status``, stamped ``stamp``."""
    message.header.stamp = stamp
    message.joint_name = joint_name
    message.plugin = plugin
    message.state = status.state
    message.enabled = status.enabled
    message.faulted = status.faulted
    message.error_code = int(status.error_code) & 0xFFFF
    message.fault = status.fault
    message.counter_names = list(status.counters)
    message.counter_values = [float(value) for value in status.counters.values()]


def diagnostic_values(status: DriveStatus) -> Dict[str, object]:
    """``drive_state``, ``drive_error_code``, ``drive_fault`` and ``drive_<counter>``."""
    values: Dict[str, object] = {
        "drive_state": status.state,
        "drive_error_code": f"0x{status.error_code:04X}",
        "drive_fault": status.fault,
    }
    values.update({f"drive_{name}": value for name, value in status.counters.items()})
    return values


def problem(status: DriveStatus) -> Optional[str]:
    """What an ERROR diagnostic says while a fault is latched (None without one)."""
    if not status.faulted:
        return None
    return (
        f"drive fault {error_code_text(status.error_code)} latched ({status.fault or status.state}); "
        "0 A until ~/fault_reset"
    )
