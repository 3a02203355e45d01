"""The CAN bus of a params file: python-can's interface, channel and bit rate, on loopback.

A CANopen drive and the simulated drive it is tested against meet on one bus, chosen in
YAML (``bus.*`` of each one's section):

=============  =================================================================================
``virtual``    python-can's in-process bus: every bus object of one process on the same
               ``channel`` sees the others' frames (unit tests; the simulated drive's own side
               of the bridge)
``remote``     python-can-remote: a WebSocket connection (``channel: ws://127.0.0.1:PORT/``)
               to a bridge that serves a bus of another process (the simulated drive serves
               its ``virtual`` bus, :func:`serve_bus`); TCP on the loopback range only
``socketcan``  a Linux CAN interface (``can0``, or ``vcan0`` where the kernel has vcan): a real
               drive
=============  =================================================================================

No frame goes to an address outside the loopback range: a ``remote`` channel and a bridge
host must be ``127.0.0.0/8``, ``::1`` or ``localhost`` (:func:`loopback_problem`).

python-can is imported when a bus is opened, not when this module is.
"""

from __future__ import annotations

import ipaddress
import socket
import struct
from dataclasses import dataclass
from typing import Any, Mapping, Optional
from urllib.parse import urlparse

from .errors import ParameterError

__all__ = ["BUS_INTERFACES", "CanBusConfig", "loopback_problem", "open_bus", "pdo_struct", "serve_bus"]

#: The python-can interfaces a bus may use (``bus.interface``).
BUS_INTERFACES = ("virtual", "remote", "socketcan")


def loopback_problem(host: str) -> Optional[str]:
    """Why ``host`` is not on the loopback range (None when it is)."""
    if host == "localhost":
        return None
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return f"{host!r} is not an IP address of the loopback range (127.0.0.0/8, ::1) or localhost"
    if not address.is_loopback:
        return f"{host} is not on the loopback range (127.0.0.0/8, ::1)"
    return None


@dataclass(frozen=True)
class CanBusConfig:
    """``bus.*`` of a drive's section, validated.

    Attributes
    ----------
    interface : str
        One of :data:`BUS_INTERFACES`.
    channel : str
        ``virtual``: any name shared by the bus objects of one process; ``remote``: the
        bridge's URL ``ws://127.0.0.1:PORT/``; ``socketcan``: the interface (``can0``).
    bitrate_bit_s : int
        The bus's bit rate [bit/s]: what the cycle's load is computed against (``socketcan``
        sets the interface up at it outside this program, with ``ip link``).
    """

    interface: str
    channel: str
    bitrate_bit_s: int

    def __post_init__(self) -> None:
        if self.interface not in BUS_INTERFACES:
            raise ParameterError(
                "bus.interface", f"must be one of {'|'.join(BUS_INTERFACES)}, got {self.interface!r}"
            )
        if not self.channel:
            raise ParameterError("bus.channel", "must not be empty")
        if (
            isinstance(self.bitrate_bit_s, bool)
            or not isinstance(self.bitrate_bit_s, int)
            or not 10_000 <= self.bitrate_bit_s <= 1_000_000
        ):
            raise ParameterError(
                "bus.bitrate_bit_s",
                f"must be an integer from 10000 to 1000000 (CAN's bit rates), got {self.bitrate_bit_s!r}",
            )
        if self.interface == "remote":
            url = urlparse(self.channel)
            if url.scheme != "ws" or not url.hostname or url.port is None:
                raise ParameterError(
                    "bus.channel", f"a remote bus is a bridge URL ws://127.0.0.1:PORT/, got {self.channel!r}"
                )
            problem = loopback_problem(url.hostname)
            if problem:
                raise ParameterError("bus.channel", f"{problem}: the bridge runs on this machine")

    @classmethod
    def from_params(cls, flat: Mapping[str, Any]) -> "CanBusConfig":
        """From a section's dotted names (``bus.interface``, ``bus.channel``, ``bus.bitrate_bit_s``)."""
        for name in ("bus.interface", "bus.channel", "bus.bitrate_bit_s"):
            if name not in flat:
                raise ParameterError(name, "missing")
        return cls(str(flat["bus.interface"]), str(flat["bus.channel"]), flat["bus.bitrate_bit_s"])


def open_bus(config: CanBusConfig, **options: Any):
    """A python-can bus of ``config`` (``options`` go to ``can.Bus``, e.g. ``can_filters``).

    A ``remote`` bus gets TCP_NODELAY: a SYNC sent right after an RPDO would otherwise wait
    for the RPDO's acknowledgement (Nagle's algorithm against delayed ACKs, up to 40 ms).

    Raises
    ------
    ParameterError
        Naming ``bus.channel``: the bus does not open (no bridge there, no such interface).
    """
    import can

    try:
        bus = can.Bus(interface=config.interface, channel=config.channel, **options)
    except (OSError, can.CanError, ValueError, AssertionError) as exc:
        raise ParameterError(
            "bus.channel",
            f"the {config.interface} bus {config.channel!r} does not open: {type(exc).__name__}: {exc}",
        ) from exc
    if config.interface == "remote":
        # python-can-remote's bus keeps its WebSocket's socket (not part of can.BusABC).
        remote_socket = bus.socket  # type: ignore[attr-defined]
        remote_socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return bus


def serve_bus(config: CanBusConfig, host: str, port: int):
    """Serve the ``virtual`` bus of ``config`` to other processes over python-can-remote's
    WebSocket bridge on ``host:port`` (loopback only); returns the server, already running in
    a daemon thread (``server.shutdown()`` stops it).

    Each client gets a bus of its own on the channel, so every client and every bus of this
    process on it see each other's frames.

    Raises
    ------
    ParameterError
        ``bus.serve_host`` is not on the loopback range, or ``bus.serve_port`` is taken.
    """
    import threading

    from can_remote.server import RemoteServer

    if config.interface != "virtual":
        raise ParameterError("bus.interface", f"only a virtual bus is served, got {config.interface!r}")
    problem = loopback_problem(host)
    if problem:
        raise ParameterError("bus.serve_host", f"{problem}: the bridge serves this machine only")
    try:
        server = RemoteServer(host, port, channel=config.channel, interface="virtual")
    except OSError as exc:
        raise ParameterError("bus.serve_port", f"the bridge cannot listen on {host}:{port}: {exc}") from exc
    thread = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.2}, name="can_bridge", daemon=True
    )
    thread.start()
    return server


def pdo_struct(pdo_map) -> "struct.Struct":
    """A ``struct.Struct`` of a ``canopen`` PDO map's variables, in order (little-endian, as
    CANopen sends them): packing and unpacking a period's PDO in one call, where ``canopen``'s
    variables take one encode or decode each (tens of microseconds a PDO).

    Raises
    ------
    ValueError
        A variable that is not an 8, 16 or 32-bit integer on a byte boundary.
    """
    from canopen import objectdictionary as od

    formats = {
        od.INTEGER8: "b",
        od.UNSIGNED8: "B",
        od.INTEGER16: "h",
        od.UNSIGNED16: "H",
        od.INTEGER32: "i",
        od.UNSIGNED32: "I",
    }
    text = "<"
    for variable in pdo_map:
        code = formats.get(variable.od.data_type)
        if code is None or variable.offset % 8 or variable.length != 8 * struct.calcsize(code):
            raise ValueError(
                f"0x{variable.index:04X} in {pdo_map.name}: only whole 8/16/32-bit integers are packed"
            )
        text += code
    return struct.Struct(text)
