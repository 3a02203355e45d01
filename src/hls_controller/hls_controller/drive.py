"""The drive a controller runs in one process with: what it reads and writes, found by name.

A 10 kHz current-loop controller does not take its measurements from a topic: it runs in the
process that talks to the drive, as ros2_control's controller manager runs the hardware
interfaces and the controllers in one real-time loop (read, update, write). This module is
that loop's hardware interface:

* :class:`Drive`, the protocol: ``read() -> (position_m, velocity_m_s)``,
  ``write(current_a)``, ``hold()`` (0 A, the safe state) and ``true_state()`` (what a
  simulated drive knows beyond its encoder; NaN for hardware);
* :func:`load_drive`, which builds one by its plugin name from the entry-point group
  ``hls_controller.drives`` (ros2_control's pluginlib), so that this package never imports an
  implementation: ``ballscrew_sim`` registers ``simulated`` (its plant, in this process), a
  machine's package registers its amplifier the same way.

A drive factory is called as ``factory(control_period_s=..., params_file=...)`` and raises
:class:`DriveError` naming the parameter at fault.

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

from .errors import ControllerConfigError

__all__ = ["DRIVE_ENTRY_POINT_GROUP", "Drive", "DriveError", "drive_plugins", "load_drive"]

#: Entry-point group of drive factories (``name = module:factory``).
DRIVE_ENTRY_POINT_GROUP = "hls_controller.drives"


class DriveError(ControllerConfigError):
    """A drive could not be found or built; the message names the parameter."""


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

    def read(self) -> Tuple[float, float]:
        """The measurement of this period: position [m] and velocity [m/s]."""

    def write(self, current_a: float) -> None:
        """Apply ``current_a`` [A] until the next write (a simulated drive advances one period)."""

    def hold(self) -> None:
        """The safe state: 0 A (the loop stopped, or the controller was deactivated)."""

    def true_state(self) -> Tuple[float, float]:
        """Position [m] and velocity [m/s] beyond the encoder (a simulator's); NaN otherwise.

        Called right after :meth:`read`: the state at the measurement's instant."""


def drive_plugins() -> Dict[str, str]:
    """The installed drive plugins: ``{name: "module:factory"}``."""
    return {ep.name: ep.value for ep in entry_points(group=DRIVE_ENTRY_POINT_GROUP)}


def _factory(name: str) -> Callable[..., Drive]:
    found = [ep for ep in entry_points(group=DRIVE_ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        installed = ", ".join(sorted(drive_plugins())) or "none"
        raise DriveError(f"drive.plugin: no drive {name!r} is installed (entry-point group "
                         f"{DRIVE_ENTRY_POINT_GROUP}; installed: {installed})")
    try:
        return found[0].load()
    except Exception as exc:  # noqa: BLE001 - a broken plugin is a configuration error here
        raise DriveError(f"drive.plugin: {name!r} ({found[0].value}) could not be loaded: "
                         f"{type(exc).__name__}: {exc}") from exc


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
        raise DriveError(f"drive.params_file: the {name!r} drive refused its parameters: "
                         f"{exc}") from exc
    if not isinstance(drive, Drive):
        raise DriveError(f"drive.plugin: {name!r} built a {type(drive).__name__}, which lacks "
                         "the Drive methods (read, write, hold, true_state)")
    return drive
