"""The drive a controller runs in one process with: what it reads and writes, found by name.

A 10 kHz current-loop controller does not take its measurements from a topic: it runs in the
process that talks to the drive, as ros2_control's controller manager runs the hardware
interfaces and the controllers in one real-time loop (read, update, write). This module is
that loop's hardware interface:

* :class:`Drive`, the protocol: ``read(period) -> (position_m, velocity_m_s)``,
  ``write(current_a)``, ``hold()`` (0 A, the safe state) and ``true_state()`` (what a
  simulated drive knows beyond its encoder; NaN for hardware); and what hardware needs
  around them: ``enable()``, ``disable()``, ``fault_reset()`` and ``status()``
  (:class:`DriveStatus`: the CiA 402 state, the latched fault and its code, the bus's
  counters);
* :func:`load_drive`, which builds one by its plugin name from the entry-point group
  ``hls_controller.drives`` (ros2_control's pluginlib), so that this package never imports an
  implementation: ``ballscrew_sim`` registers ``simulated`` (its plant, in this process), a
  machine's package registers its amplifier the same way.

A drive that holds a bus or threads also offers ``close()``, which the node calls when it
drops the drive (cleanup, destroy); the loop never calls it.

A drive factory is called as ``factory(control_period_s=..., params_file=...)`` and raises
:class:`DriveError` naming the parameter at fault.

States and faults
-----------------
A drive's states are CiA 402's (:data:`DRIVE_STATES`), whatever its bus: a simulated drive
uses three of them (``switch_on_disabled``, ``operation_enabled``, ``fault``). Only
``operation_enabled`` applies a current; every other state holds 0 A. A fault latches:
``read`` or ``write`` raises :class:`DriveError` with the drive's error code (CiA 402's
0x603F), the drive goes to 0 A, and only an explicit :meth:`Drive.fault_reset` (a rising
edge the controller node's user asks for, never the loop) clears it, leaving the drive
disabled until :meth:`Drive.enable`.

Compiled period
---------------
A drive may also offer its read and write as C functions (``compiled_io() ->``
:class:`~hls_common.compiled_drive_io.CompiledDriveIO`, numba ``cfunc`` over one float64
state array). The loop then runs whole periods compiled, off the interpreter
(:mod:`hls_controller.compiled_loop`): no other Python thread can delay them. A drive without it (``compiled_io`` missing or returning None) runs in the
Python loop. The C functions must do exactly what :meth:`Drive.read` / :meth:`Drive.write`
do on the same state: the loop switches between the two forms from period to period.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Callable, Dict, Protocol, Tuple, runtime_checkable

from hls_common.drive_interface import DRIVE_STATES, DriveError, DriveStatus

__all__ = [
    "DRIVE_ENTRY_POINT_GROUP",
    "DRIVE_STATES",
    "Drive",
    "DriveError",
    "DriveStatus",
    "drive_plugins",
    "load_drive",
]

#: Entry-point group of drive factories (``name = module:factory``).
DRIVE_ENTRY_POINT_GROUP = "hls_controller.drives"


@runtime_checkable
class Drive(Protocol):
    """What the in-process loop needs of a drive.

    Attributes
    ----------
    joint_name : str
        The joint the drive moves (``ballscrew``).
    control_period_s : float
        The period [s] the drive is stepped at; the loop's.
    """

    joint_name: str
    control_period_s: float

    def read(self, period: int) -> Tuple[float, float]:
        """The measurement of period ``period`` (``k``, due at ``t_0 + k Ts``): position [m]
        and velocity [m/s].

        Raises
        ------
        DriveError
            The drive faulted (``error_code`` set); it holds 0 A.
        """

    def write(self, current_a: float) -> None:
        """Apply ``current_a`` [A] until the next write (a simulated drive advances one
        period); a drive that is not enabled applies 0 A.

        Raises
        ------
        DriveError
            The drive faulted (``error_code`` set); it holds 0 A.
        """

    def hold(self) -> None:
        """The safe state: 0 A (the loop stopped, or the controller was deactivated)."""

    def true_state(self) -> Tuple[float, float]:
        """Position [m] and velocity [m/s] beyond the encoder (a simulator's); NaN otherwise.

        Called right after :meth:`read`: the state at the measurement's instant."""

    def enable(self) -> None:
        """Go to ``operation_enabled``: the currents written from now on are applied.

        Raises
        ------
        DriveError
            A fault is latched (reset it first), or the drive did not get there.
        """

    def disable(self) -> None:
        """0 A and ``switch_on_disabled``: the currents written are not applied."""

    def fault_reset(self) -> None:
        """Clear a latched fault (the drive stays disabled); nothing without one.

        Raises
        ------
        DriveError
            The cause persists and the drive faults again.
        """

    def status(self) -> DriveStatus:
        """The drive's state, latched fault and counters now."""


def drive_plugins() -> Dict[str, str]:
    """The installed drive plugins: ``{name: "module:factory"}``."""
    return {ep.name: ep.value for ep in entry_points(group=DRIVE_ENTRY_POINT_GROUP)}


def _factory(name: str) -> Callable[..., Drive]:
    found = [ep for ep in entry_points(group=DRIVE_ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        installed = ", ".join(sorted(drive_plugins())) or "none"
        raise DriveError(
            f"drive.plugin: no drive {name!r} is installed (entry-point group "
            f"{DRIVE_ENTRY_POINT_GROUP}; installed: {installed})"
        )
    try:
        return found[0].load()
    except Exception as exc:  # noqa: BLE001 - a broken plugin is a configuration error here
        raise DriveError(
            f"drive.plugin: {name!r} ({found[0].value}) could not be loaded: {type(exc).__name__}: {exc}"
        ) from exc


def load_drive(name: str, *, control_period_s: float, params_file: str = "") -> Drive:
    """Build the drive plugin ``name`` for a loop of period ``control_period_s`` [s].

    Parameters
    ----------
    name : str
        The plugin's entry-point name (``drive.plugin``).
    control_period_s : float
        The loop's period [s], > 0.
    params_file : str
        The drive's own parameters (``drive.params_file``; "" for its package's defaults).

    Raises
    ------
    DriveError
        No such plugin, it does not load, or it refuses its parameters (the message names
        the parameter).
    """
    factory = _factory(name)
    try:
        drive = factory(control_period_s=control_period_s, params_file=params_file)
    except DriveError:
        raise
    except Exception as exc:  # noqa: BLE001 - the plugin's own error, kept and attributed
        raise DriveError(f"drive.params_file: the {name!r} drive refused its parameters: {exc}") from exc
    if not isinstance(drive, Drive):
        raise DriveError(
            f"drive.plugin: {name!r} built a {type(drive).__name__}, which lacks "
            "the Drive methods (read, write, hold, true_state, enable, disable, "
            "fault_reset, status)"
        )
    return drive
