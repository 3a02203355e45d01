"""What a drive reports and raises: the types a drive plugin and the controller share.

The controller's in-process loop (``hls_controller.drive``) runs any drive that implements
its ``Drive`` protocol; the drives live in other packages (``ballscrew_sim``'s simulated
table, a CANopen amplifier's). The types both sides use are here, beside the C interface of a
compiled drive (:mod:`hls_common.compiled_drive_io`), so that neither side imports the other,
as ros2_control keeps its hardware interface apart from controllers and hardware.

States are CiA 402's (its power drive system finite state automaton), whatever the bus: only
``operation_enabled`` applies a current. A fault latches until an explicit reset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from .errors import HlsError

__all__ = ["DRIVE_STATES", "ERROR_CODES", "DriveError", "DriveStatus", "error_code_text"]

#: The states of CiA 402's drive state machine (its power drive system FSA), by the names of
#: the profile in lower case. Only ``operation_enabled`` applies a current.
DRIVE_STATES = (
    "not_ready_to_switch_on",
    "switch_on_disabled",
    "ready_to_switch_on",
    "switched_on",
    "operation_enabled",
    "quick_stop_active",
    "fault_reaction_active",
    "fault",
)

#: The fault codes the suite's drives latch, CiA 301's emergency codes (which CiA 402's error
#: code 0x603F uses): what the drive reports, and what a master latches for a fault of the
#: bus (its receive PDO deadline, a heartbeat, a boot-up, bus-off).
ERROR_CODES = {
    0x2310: "overcurrent",
    0x8100: "communication (SYNC lost, unexpected boot-up, receive thread failed)",
    0x8130: "heartbeat lost",
    0x8140: "bus-off",
    0x8150: "CAN-ID collision (another master sends this drive's RPDO or this master's heartbeat)",
    0x8250: "receive PDO deadline missed (late or missing TPDOs)",
    0x8612: "software position limit (0x607D) exceeded",
}


def error_code_text(code: int) -> str:
    """``'0x2310 (overcurrent)'``: a fault code with what it means, where the suite knows it."""
    name = ERROR_CODES.get(int(code))
    return f"0x{int(code):04X}" + (f" ({name})" if name else "")


class DriveError(HlsError):
    """A drive could not be found or built (the message names the parameter), or it faulted.

    Parameters
    ----------
    message : str
    error_code : int
        The drive's error code (CiA 402's object 0x603F, e.g. 0x2310 for overcurrent); 0 when
        the error is not a drive fault (a parameter, a missing plugin).
    """

    def __init__(self, message: str, error_code: int = 0) -> None:
        super().__init__(message)
        self.error_code = int(error_code)


@dataclass(frozen=True)
class DriveStatus:
    """What a drive reports of itself besides its measurement.

    Attributes
    ----------
    state : str
        One of :data:`DRIVE_STATES`.
    error_code : int
        The latched fault's code (0x603F), 0 without a fault.
    fault : str
        Why the drive faulted ("" without a fault).
    counters : mapping of str to float
        The drive's and its bus's statistics, by name with the unit in it (a simulated
        drive: none; CANopen: late TPDOs, EMCY messages, bus load, ...).
    """

    state: str
    error_code: int = 0
    fault: str = ""
    counters: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.state not in DRIVE_STATES:
            raise ValueError(f"state must be one of {'|'.join(DRIVE_STATES)}, got {self.state!r}")

    @property
    def enabled(self) -> bool:
        """The drive applies the currents written (``operation_enabled``)."""
        return self.state == "operation_enabled"

    @property
    def faulted(self) -> bool:
        """A fault is latched: the drive's own (``fault`` or ``fault_reaction_active``), or one
        its master latched (``fault`` set: a bus or deadline fault leaves the amplifier in
        another state, e.g. ``quick_stop_active``, until :meth:`Drive.fault_reset`)."""
        return self.state in ("fault", "fault_reaction_active") or bool(self.fault)
