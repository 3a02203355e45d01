"""``cia402_drive``: the simulated CiA 402 servo drive as a process on a CAN bus.

``ros2 run ballscrew_sim cia402_drive --ros-args --params-file FILE`` (node name
``cia402_drive``): a CANopen slave (:class:`~ballscrew_sim.cia402_slave.Cia402Slave`), not
a ROS node, as a real amplifier is not; it takes the same ``--ros-args`` a node does
(``--params-file``, ``-p NAME:=VALUE``, ``-r __node:=`` / ``-r __ns:=`` for the sections it
reads). Its parameters: ``config/cia402_drive.yaml`` (section ``/**/cia402_drive``); its
plant: ``config/sim_node.yaml`` overlaid by the ``/**/ballscrew_sim`` sections of the same
files. With ``bus.interface: virtual`` and ``bus.serve_port`` it serves its bus to other
processes over python-can-remote's bridge on ``bus.serve_host`` (loopback only).

It logs its state changes and faults, and a status line every ``status_period_s``; SIGINT or
SIGTERM stops it (exit 0), after a last line with its state.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hls_common.ament import package_config
from hls_common.axis import NODE_PARAMETERS, with_axis_values
from hls_common.can_bus import CanBusConfig
from hls_common.errors import HlsError, ParameterError
from hls_common.params_file import RosParams, check_known, load_ros_params, parse_ros_value
from hls_common.topics import DEFAULT_NAMESPACE
from hls_common.validation import finite_real, integer as checked_integer

from .params import NODE_NAME as PLANT_SECTION
from .params import default_params_path as plant_defaults_path
from .plant import PlantParameters

__all__ = ["Cia402DriveConfig", "EXECUTABLE", "load_config", "main", "parse_ros_arguments"]

EXECUTABLE = "cia402_drive"


def parse_ros_arguments(argv: Sequence[str]) -> Tuple[List[str], Dict[str, Any], Dict[str, str]]:
    """``--ros-args`` of a node's command line: params files, ``-p`` overrides, ``-r`` remaps.

    Raises
    ------
    ParameterError
        An argument this process does not take (named).
    """
    files: List[str] = []
    overrides: Dict[str, Any] = {}
    remaps: Dict[str, str] = {}
    args = list(argv)
    if args and args[0] == "--ros-args":
        args = args[1:]
    elif args:
        raise ParameterError(
            args[0],
            "unknown argument (usage: cia402_drive --ros-args "
            "[--params-file FILE] [-p NAME:=VALUE] [-r __node:=NAME])",
        )
    i = 0
    while i < len(args):
        flag = args[i]
        if flag == "--ros-args":
            i += 1
            continue
        if flag not in ("--params-file", "-p", "--param", "-r", "--remap") or i + 1 >= len(args):
            raise ParameterError(flag, "unknown or incomplete --ros-args argument")
        value = args[i + 1]
        if flag == "--params-file":
            files.append(value)
        else:
            name, sep, text = value.partition(":=")
            if not sep:
                raise ParameterError(value, f"{flag} takes NAME:=VALUE")
            if flag in ("-p", "--param"):
                overrides[name] = parse_ros_value(text)
            else:
                remaps[name] = text
        i += 2
    return files, overrides, remaps


@dataclass(frozen=True)
class Cia402DriveConfig:
    """The drive's parameters (``config/cia402_drive.yaml``), validated; see its comments."""

    node_id: int
    eds_path: str
    bus: CanBusConfig
    serve_host: str
    serve_port: int
    sync_timeout_s: float
    bus_off_s: float
    realtime_priority: int
    status_period_s: float
    plant: PlantParameters

    @classmethod
    def from_params(cls, flat: RosParams, plant: PlantParameters) -> "Cia402DriveConfig":
        def integer(name: str, low: int, high: int) -> int:
            return checked_integer(name, flat[name], minimum=low, maximum=high)

        def seconds(name: str, low: float) -> float:
            return finite_real(name, flat[name], minimum=low, unit=" s")

        eds = str(flat["eds_path"])
        if eds and not Path(eds).is_file():
            raise ParameterError("eds_path", f"{eds} is not a file")
        return cls(
            node_id=integer("node_id", 1, 127),
            eds_path=eds,
            bus=CanBusConfig.from_params(flat),
            serve_host=str(flat["bus.serve_host"]),
            serve_port=integer("bus.serve_port", 0, 65535),
            sync_timeout_s=seconds("sync_timeout_s", 1e-3),
            bus_off_s=seconds("bus_off_s", 0.0),
            realtime_priority=integer("realtime_priority", 0, 99),
            status_period_s=seconds("status_period_s", 0.0),
            plant=plant,
        )


def load_config(
    params_files: Sequence[str] = (),
    overrides: Optional[Dict[str, Any]] = None,
    node_name: str = EXECUTABLE,
    namespace: str = DEFAULT_NAMESPACE,
) -> Cia402DriveConfig:
    """The package's ``config/cia402_drive.yaml`` overlaid by ``params_files`` (their
    sections for this node, where they have one) and ``overrides``; the plant likewise from
    ``config/sim_node.yaml`` and the files' simulator sections, and the axis parameters
    they do not set from their ``axis_file`` (the default axis when none is named), as the
    simulator node reads them.

    Raises
    ------
    ParameterError
        A file is unreadable, names a parameter the drive does not have, or a value is
        invalid (named).
    """
    flat = load_ros_params(package_config("ballscrew_sim", "cia402_drive.yaml"), node_name, namespace)
    plant = load_ros_params(plant_defaults_path(), PLANT_SECTION, namespace)
    plant_names = [*plant, *NODE_PARAMETERS[PLANT_SECTION]]
    for path in params_files:
        mine = load_ros_params(path, node_name, namespace, required=False)
        check_known(mine, flat, what="parameter of the simulated drive", source=str(path))
        flat.update(mine)
        theirs = load_ros_params(path, PLANT_SECTION, namespace, required=False)
        check_known(theirs, plant_names, what="simulator parameter", source=str(path))
        plant.update(theirs)
    plant = with_axis_values(PLANT_SECTION, plant)
    check_known(overrides or {}, flat, what="parameter of the simulated drive", source="-p")
    flat.update(overrides or {})
    return Cia402DriveConfig.from_params(flat, PlantParameters.from_ros_params(plant, strict=True))


def _log(level: str, text: str) -> None:
    print(f"[{level}] [{time.time():.6f}] [{EXECUTABLE}]: {text}", flush=True)


def main(argv: Optional[List[str]] = None) -> int:
    """Console script ``cia402_drive``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(
            f"usage: {EXECUTABLE} [--ros-args [--params-file FILE] [-p NAME:=VALUE] "
            "[-r __node:=NAME] [-r __ns:=NAMESPACE]]\n\n" + __doc__.split("\n\n")[1]
        )
        return 0
    try:
        files, overrides, remaps = parse_ros_arguments(argv)
        config = load_config(
            files, overrides, remaps.get("__node", EXECUTABLE), remaps.get("__ns", DEFAULT_NAMESPACE)
        )
        return _run(config)
    except HlsError as exc:
        print(f"{EXECUTABLE}: error: {exc}", file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        return 130


def _run(config: Cia402DriveConfig) -> int:
    import canopen

    from hls_common.can_bus import open_bus, serve_bus
    from hls_common.realtime import freeze_start_up_heap, set_realtime_priority
    from hls_common.signals import ShutdownSignals

    from .cia402_slave import Cia402Slave

    # Five threads hand each SYNC on (the bridge's, the notifier's, the TPDO's way back):
    # a short switch interval keeps one that computes from holding the others up for 5 ms.
    sys.setswitchinterval(1e-4)
    refused = set_realtime_priority(config.realtime_priority)
    if refused:
        _log("WARN", refused)
    server = None
    network = canopen.Network(open_bus(config.bus))
    network.connect()
    try:
        if config.bus.interface == "virtual" and config.serve_port:
            server = serve_bus(config.bus, config.serve_host, config.serve_port)
            _log(
                "INFO",
                f"serving the bus {config.bus.channel!r} on "
                f"ws://{config.serve_host}:{config.serve_port}/ (python-can-remote)",
            )

        def log(text: str) -> None:
            _log("ERROR" if text.startswith("error in") else "INFO", text)

        slave = Cia402Slave(
            network,
            config.node_id,
            config.plant,
            eds_path=config.eds_path or None,
            sync_timeout_s=config.sync_timeout_s,
            bus_off_s=config.bus_off_s,
            log=log,
        )
        with ShutdownSignals() as signals:
            slave.start()
            freeze_start_up_heap()  # no full collection walks the start-up heap mid-cycle
            _log(
                "INFO",
                f"node {config.node_id} on the {config.bus.interface} bus "
                f"{config.bus.channel!r}: {slave.state}",
            )
            shown = time.monotonic()
            while not signals.received:
                time.sleep(0.05)
                network.check()  # the notifier's thread, which would otherwise fail silently
                if config.status_period_s and time.monotonic() - shown >= config.status_period_s:
                    shown = time.monotonic()
                    _log("INFO", _status(slave))
            _log("INFO", f"stopping ({signals.name}): {_status(slave)}")
        slave.close()
    finally:
        if server is not None:
            server.shutdown()
            server.server_close()
        network.disconnect()
    return 0


def _status(slave) -> str:
    plant = slave.plant
    where = (
        f", position {plant.position_m:.7f} m, {slave.applied_current_a:+.4f} A" if plant is not None else ""
    )
    return (
        f"state {slave.state}, error 0x{slave.error_code:04X}, {slave.sync_count} SYNCs, "
        f"{slave.tpdos_sent} TPDOs{where}"
    )
