"""The ``canopen_cia402`` drive's parameters: ``config/canopen_cia402.yaml``, validated.

:func:`load_config` reads the package's defaults and a params file's ``/**/canopen_cia402``
section over them (the controller's ``drive.params_file``), with the suite's one params-file
loader; :class:`CanopenDriveConfig` checks every value and names the parameter at fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from hls_common.ament import PackageNotFound, package_config, package_share
from hls_common.can_bus import CanBusConfig
from hls_common.errors import ParameterError
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.params_file import check_known, load_ros_params
from hls_common.validation import finite_real, integer

__all__ = ["SECTION", "CanopenDriveConfig", "load_config", "resolve_package_path"]

#: The params-file section of the drive (``/**/canopen_cia402``).
SECTION = "canopen_cia402"
_PACKAGE_SCHEME = "package://"


def resolve_package_path(text: str, parameter: str) -> Path:
    """A path, or ``package://PACKAGE/PATH`` inside an installed package's share directory
    (as ROS's robot descriptions name their meshes).

    Raises
    ------
    ParameterError
        Naming ``parameter``: the package is not installed or the file is missing.
    """
    if text.startswith(_PACKAGE_SCHEME):
        package, _, inner = text[len(_PACKAGE_SCHEME) :].partition("/")
        try:
            path = (
                package_config(package, inner[len("config/") :])
                if inner.startswith("config/")
                else package_share(package) / inner
            )
        except PackageNotFound as exc:
            raise ParameterError(parameter, f"{text}: {exc}") from None
    else:
        path = Path(text)
    if not path.is_file():
        raise ParameterError(parameter, f"{text} is not a file")
    return path


def _number(
    flat: Mapping[str, Any],
    name: str,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    above: Optional[float] = None,
) -> float:
    value = finite_real(name, flat[name])
    if above is not None and not value > above:
        raise ParameterError(name, f"must be > {above:g}, got {value!r}")
    if not low <= value <= high:
        raise ParameterError(name, f"must be in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def _integer(flat: Mapping[str, Any], name: str, low: int, high: int) -> int:
    return integer(name, flat[name], minimum=low, maximum=high)


@dataclass(frozen=True)
class CanopenDriveConfig:
    """The drive's parameters (``config/canopen_cia402.yaml`` has what each one is)."""

    joint_name: str
    node_id: int
    master_node_id: int
    eds_path: Path
    bus: CanBusConfig
    max_load: float
    rated_current_a: float
    torque_constant_n_m_per_a: float
    current_limit_a: float
    increments_per_revolution: int
    screw_constant_m_per_rad: float
    software_limit_min_m: float
    software_limit_max_m: float
    drive_heartbeat_period_s: float
    drive_heartbeat_timeout_s: float
    master_heartbeat_period_s: float
    master_heartbeat_timeout_s: float
    abort_connection: int
    quick_stop: int
    fault_reaction: int
    tpdo_deadline_fraction: float
    late_tpdo_limit: int
    rpdo_transmission_type: int
    sync_counter_echo_index: int
    boot_timeout_s: float
    sdo_timeout_s: float
    state_timeout_s: float

    @property
    def increment_m(self) -> float:
        """One position increment [m]: a revolution of the screw, 2 pi R, over its increments."""
        return 2.0 * math.pi * self.screw_constant_m_per_rad / self.increments_per_revolution

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "CanopenDriveConfig":
        """From the section's dotted names.

        Raises
        ------
        ParameterError
            A value is missing, of the wrong type or out of range (named).
        """
        eds = str(flat["eds_path"])
        if not eds:
            raise ParameterError("eds_path", "give the drive's EDS file (a path or package://PACKAGE/PATH)")
        config = cls(
            joint_name=str(flat["joint_name"]) or "ballscrew",
            node_id=_integer(flat, "node_id", 1, 127),
            master_node_id=_integer(flat, "master_node_id", 1, 127),
            eds_path=resolve_package_path(eds, "eds_path"),
            bus=CanBusConfig.from_params(flat),
            max_load=_number(flat, "bus.max_load", 0.0, 1.0, above=0.0),
            rated_current_a=_number(flat, "motor.rated_current_a", above=0.0),
            torque_constant_n_m_per_a=_number(flat, "motor.torque_constant_n_m_per_a", above=0.0),
            current_limit_a=_number(flat, "motor.current_limit_a", above=0.0),
            increments_per_revolution=_integer(flat, "position.increments_per_revolution", 1, 2**31 - 1),
            screw_constant_m_per_rad=_number(flat, "position.screw_constant_m_per_rad", above=0.0),
            software_limit_min_m=_number(flat, "position.software_limit_min_m"),
            software_limit_max_m=_number(flat, "position.software_limit_max_m"),
            drive_heartbeat_period_s=_number(flat, "heartbeat.drive_period_s", 1e-3, 65.535),
            drive_heartbeat_timeout_s=_number(flat, "heartbeat.drive_timeout_s", above=0.0),
            master_heartbeat_period_s=_number(flat, "heartbeat.master_period_s", 1e-3, 60.0),
            master_heartbeat_timeout_s=_number(flat, "heartbeat.master_timeout_s", 1e-3, 65.535),
            abort_connection=_integer(flat, "reactions.abort_connection", 0, 3),
            quick_stop=_integer(flat, "reactions.quick_stop", 0, 8),
            fault_reaction=_integer(flat, "reactions.fault_reaction", 0, 4),
            tpdo_deadline_fraction=_number(flat, "cycle.tpdo_deadline_fraction", 0.0, 1.0, above=0.0),
            late_tpdo_limit=_integer(flat, "cycle.late_tpdo_limit", 0, 1_000_000),
            rpdo_transmission_type=_integer(flat, "cycle.rpdo_transmission_type", 1, 255),
            sync_counter_echo_index=_integer(flat, "cycle.sync_counter_echo_index", 0, 0xFFFF),
            boot_timeout_s=_number(flat, "timeouts.boot_s", above=0.0),
            sdo_timeout_s=_number(flat, "timeouts.sdo_s", above=0.0),
            state_timeout_s=_number(flat, "timeouts.state_s", above=0.0),
        )
        if config.node_id == config.master_node_id:
            raise ParameterError("master_node_id", f"must differ from node_id {config.node_id}")
        if not config.software_limit_min_m < config.software_limit_max_m:
            raise ParameterError(
                "position.software_limit_max_m",
                f"must be above software_limit_min_m "
                f"({config.software_limit_min_m:g} m), got {config.software_limit_max_m:g} m",
            )
        for name, value in (
            ("position.software_limit_min_m", config.software_limit_min_m),
            ("position.software_limit_max_m", config.software_limit_max_m),
        ):
            if abs(value / config.increment_m) >= 2**31:
                raise ParameterError(name, f"{value:g} m is beyond an INTEGER32 of increments")
        if config.drive_heartbeat_timeout_s <= config.drive_heartbeat_period_s:
            raise ParameterError(
                "heartbeat.drive_timeout_s",
                f"must be longer than drive_period_s ({config.drive_heartbeat_period_s:g} s)",
            )
        if config.master_heartbeat_timeout_s <= config.master_heartbeat_period_s:
            raise ParameterError(
                "heartbeat.master_timeout_s",
                f"must be longer than master_period_s ({config.master_heartbeat_period_s:g} s)",
            )
        if config.rpdo_transmission_type not in (255, 254) and config.rpdo_transmission_type > 240:
            raise ParameterError(
                "cycle.rpdo_transmission_type",
                f"must be 1..240 (at a SYNC) or 254/255 (on arrival), got {config.rpdo_transmission_type}",
            )
        return config


def load_config(params_file: Union[str, Path, None] = None) -> CanopenDriveConfig:
    """The package's ``config/canopen_cia402.yaml`` with ``params_file``'s section over it
    (it may list a subset; a ``package://`` path is resolved).

    Raises
    ------
    ParameterError
        A file is unreadable, lacks the section, names a parameter the drive does not have,
        or a value is invalid (named).
    """
    flat = load_ros_params(package_config("hls_canopen", "canopen_cia402.yaml"), SECTION)
    if params_file:
        path = resolve_package_path(str(params_file), "drive.params_file")
        overlay = load_ros_params(path, SECTION)
        check_known(
            overlay,
            [*flat, *NODE_PARAMETERS[SECTION]],
            what="parameter of the canopen_cia402 drive",
            source=str(path),
        )
        flat.update(overlay)
    return CanopenDriveConfig.from_params(with_axis_values(SECTION, flat))
