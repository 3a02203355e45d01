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

__all__ = ["DRIVE_STATES", "DriveError", "DriveStatus"]

#: The states of CiA 402's drive state machine (its power drive system FSA), by the names of
#: the profile in lower case. Only ``operation_enabled`` applies a current.
DRIVE_STATES = ("not_ready_to_switch_on", "switch_on_disabled", "ready_to_switch_on",
                "switched_on", "operation_enabled", "quick_stop_active",
                "fault_reaction_active", "fault")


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
        """A fault is latched (``fault`` or ``fault_reaction_active``)."""
        return self.state in ("fault", "fault_reaction_active")
