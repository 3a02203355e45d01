"""``canopen_cia402``: a CiA 402 servo drive on CANopen, in cyclic synchronous torque mode.

The controller's in-process loop (``hls_controller.drive``) closes the position loop; the
drive closes its current loop on the target torque 0x6071 it gets every period.
:class:`CanopenCia402Drive` is the CANopen master's side, built on the ``canopen`` package
(the SDO client, NMT, EMCY, the PDO maps and CiA 402's state tables) over python-can.

Bring-up (the constructor), each step refused with a :class:`DriveError` that names the
object: NMT reset and the boot-up; 0x1000 (profile 402) and 0x6502 (CST supported); 0x608F
against ``position.increments_per_revolution``; then written and read back: 0x6060 = 10
(and 0x6061), the cycle period 0x60C2 and 0x1006, the heartbeats 0x1017 and 0x1016, the
reactions 0x6007, 0x605A and 0x605E, 0x6072, 0x6075 and 0x6076, the software position
limits 0x607D, and the PDOs (RPDO1: controlword and target torque; TPDO1: statusword and
position actual value; TPDO2: velocity actual value; every other PDO disabled), read back
map by map; 0x6071 = 0; NMT start. The drive is then *Switch on disabled*. The period is
checked against the bus first: its cycle's frames (:mod:`hls_canopen.bus_load`) may take at
most ``bus.max_load``; a period the bus cannot carry is refused naming ``control_period_s``.

The cycle, one period ``k``: :meth:`read` sends the SYNC and waits for the TPDOs answering
it until the deadline (``cycle.tpdo_deadline_fraction`` of the period); :meth:`write` sends
the RPDO. A TPDO that comes after its deadline, or answers another SYNC, is never used: it
is counted, the period's measurement is NaN (the controller holds its command), and more
than ``cycle.late_tpdo_limit`` periods in a row without one is a fault. Which SYNC a TPDO
answers: the SYNC carries CiA 301's counter (0x1019 = 240) and the drive echoes it in each
TPDO (``cycle.sync_counter_echo_index``, a drive's object mapped last); a drive without
such an object (index 0) leaves only the deadline, and a TPDO later than a whole period
that arrives before the next period's own one cannot be told from it (CANopen's PDOs carry
no SYNC counter of their own).

One master per drive, as ros2_control gives a command interface to one controller: before
its NMT reset the bring-up listens to the bus (2.5 heartbeat periods of the master, at least
10 control periods) and refuses, naming ``node_id``, when another master is driving the node:
its RPDO (0x200 + node id), a heartbeat with this master's node id (0x700 +
``master_node_id``) or the drive's TPDOs answering someone else's SYNC. So a second
controller started by mistake does not reset the drive under the first. Afterwards, one of
the first two from another sender (a bus does not hand a node its own frames) latches a
CAN-ID collision (0x8150): the master puts the drive in NMT *Pre-operational*, where it takes
no PDO from anyone, and quick-stops it by SDO; the reset repeats the bring-up, which listens
again.

The state machine moves one step per period, as ethercat_driver_ros2's generic CiA 402
drive does, never with ``canopen``'s ``BaseNode402`` state setters (they block for 0.4 to
0.8 s). :meth:`enable` steps it to *Operation enabled*, :meth:`disable` to *Switch on
disabled*; a state it stays in longer than ``timeouts.state_s`` is refused, naming the
state. :meth:`fault_reset` raises controlword bit 7 from 0 to 1 (``BaseNode402``'s
``reset_from_fault`` does not: canopen issue 261), or repeats the bring-up when the drive
lost its configuration.

Faults latch: a statusword fault, an EMCY, the drive's heartbeat lost, an unexpected boot-up,
a bus-off error frame, a failed send or receive thread, or the TPDO deadline missed too often
(:data:`~hls_common.drive_interface.ERROR_CODES`). The master then sends 0 A with a quick
stop, and :meth:`read` and :meth:`write` raise :class:`DriveError` with the code (0x603F,
the EMCY's, or the master's own) until :meth:`fault_reset`, which only an explicit request
calls. ``canopen``'s callbacks swallow what they raise and its notifier thread fails
silently, so every callback here catches its own errors and :meth:`read` polls
``network.check()``.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from typing import Deque, Dict, List, Optional, Tuple

from hls_common.can_bus import pdo_struct
from hls_common.drive_interface import DriveError, DriveStatus, error_code_text

from . import bus_load
from .config import CanopenDriveConfig, load_config

__all__ = ["CanopenCia402Drive", "canopen_cia402", "pdo_layout", "cycle_frames", "OBJECTS"]

#: The PDOs the cycle uses: (map, CANopen objects mapped, bits each).
_PDO_LAYOUT: Tuple[Tuple[str, int, Tuple[Tuple[int, int], ...]], ...] = (
    ("rpdo", 1, ((0x6040, 16), (0x6071, 16))),
    ("tpdo", 1, ((0x6041, 16), (0x6064, 32))),
    ("tpdo", 2, ((0x606C, 32),)),
)
#: SYNC counter overflow (0x1019): SYNCs count 1..240 when the drive echoes the counter.
SYNC_COUNTER_OVERFLOW = 240


def pdo_layout(echo_index: int = 0):
    """The PDOs the cycle uses; with ``echo_index`` (the drive's object that echoes the SYNC
    counter, ``cycle.sync_counter_echo_index``) it ends each TPDO."""
    return tuple(
        (kind, number, objects + (((echo_index, 8),) if kind == "tpdo" and echo_index else ()))
        for kind, number, objects in _PDO_LAYOUT
    )


def cycle_frames(echo_index: int = 0) -> Tuple[List[int], int]:
    """The PDOs' sizes [bytes] and the SYNC's (1 with its counter) of one period."""
    return (
        [sum(bits for _, bits in objects) // 8 for _, _, objects in pdo_layout(echo_index)],
        1 if echo_index else 0,
    )


#: Every object the master reads or writes, with its name (for the refusals).
OBJECTS: Dict[int, str] = {
    0x1000: "device type",
    0x1006: "communication cycle period",
    0x1016: "consumer heartbeat time",
    0x1017: "producer heartbeat time",
    0x603F: "error code",
    0x6007: "abort connection option code",
    0x6040: "controlword",
    0x6041: "statusword",
    0x605A: "quick stop option code",
    0x605E: "fault reaction option code",
    0x6060: "modes of operation",
    0x6061: "modes of operation display",
    0x6064: "position actual value",
    0x606C: "velocity actual value",
    0x6071: "target torque",
    0x6072: "max torque",
    0x6075: "motor rated current",
    0x6076: "motor rated torque",
    0x607D: "software position limit",
    0x60C2: "interpolation time period",
    0x6502: "supported drive modes",
    0x1400: "RPDO1 communication parameter",
    0x1600: "RPDO1 mapping parameter",
    0x1800: "TPDO1 communication parameter",
    0x1A00: "TPDO1 mapping parameter",
    0x1801: "TPDO2 communication parameter",
    0x1A01: "TPDO2 mapping parameter",
}
CST_MODE = 10
_CST_SUPPORTED_BIT = 1 << 9
#: Controlword commands (CiA 402 table 28) beyond canopen's State402 table.
_CW_FAULT_RESET = 0x0080
_CW_QUICK_STOP = 0x0002
_CW_ENABLE_OPERATION = 0x000F
#: The master's own fault codes (hls_common.drive_interface.ERROR_CODES).
_COMMUNICATION, _HEARTBEAT, _BUS_OFF, _DEADLINE = 0x8100, 0x8130, 0x8140, 0x8250
_COLLISION = 0x8150
#: Faults after which the drive's configuration is not to be trusted: the reset repeats the
#: bring-up (an NMT reset and every object written again; after a collision, only once the
#: other master is gone).
_RECONFIGURE = (_COMMUNICATION, _HEARTBEAT, _BUS_OFF, _COLLISION)
_CAN_ERR_BUSOFF = 0x40
_LATENCY_WINDOW = 1000


def _state_name(statusword: int) -> str:
    """The CiA 402 state of a statusword, by canopen's table, as a DRIVE_STATES name."""
    from canopen.profiles.p402 import State402

    for name, (mask, bits) in State402.SW_MASK.items():
        if statusword & mask == bits:
            return name.lower().replace(" ", "_")
    return "not_ready_to_switch_on"


def _controlword_towards(state: str, target: str) -> int:
    """The controlword of the one transition from ``state`` towards ``target`` (canopen's
    State402 transition table and its path through the states)."""
    from canopen.profiles.p402 import State402

    here, there = state.upper().replace("_", " "), target.upper().replace("_", " ")
    if (here, there) not in State402.TRANSITIONTABLE:
        there = State402.next_state_indirect(here)
    return State402.TRANSITIONTABLE[(here, there)]


def _object(index: int, subindex: Optional[int] = None) -> str:
    where = f"0x{index:04X}" + (f":{subindex:02X}" if subindex else "")
    name = OBJECTS.get(index)
    return f"{where} {name}" if name else where


def _interpolation_period(period_s: float) -> Optional[Tuple[int, int]]:
    """0x60C2's (value 1..255, index) with value x 10^index = ``period_s``, if there is one:
    the largest index, so that the value written first (0x60C2:01, read with the drive's
    index until :02 follows) stays within the drive's range (2 ms is 2 x 10^-3, not
    200 x 10^-5, which a drive at 10^-3 would read as 0.2 s)."""
    for exponent in range(0, -7, -1):
        value = period_s / 10.0**exponent
        if 1 <= round(value) <= 255 and abs(round(value) - value) < 1e-6 * value:
            return round(value), exponent
    return None


class CanopenCia402Drive:
    """The CANopen master of one CiA 402 drive (see the module docstring).

    Parameters
    ----------
    config : CanopenDriveConfig
    control_period_s : float
        The loop's period [s]: the SYNC period.
    bus : can.BusABC, optional
        An open bus to use (default: opened from ``config.bus``); closed by :meth:`close`.

    Raises
    ------
    DriveError
        The bus cannot carry the period (``control_period_s``), the bus does not open, or a
        bring-up step failed (the message names the object).
    """

    def __init__(self, config: CanopenDriveConfig, control_period_s: float, bus=None) -> None:
        import canopen

        self.config = config
        self.joint_name = config.joint_name
        self.control_period_s = float(control_period_s)
        self._echo = config.sync_counter_echo_index
        self._layout = pdo_layout(self._echo)
        pdo_bytes, sync_bytes = cycle_frames(self._echo)
        heartbeat = min(config.drive_heartbeat_period_s, config.master_heartbeat_period_s)
        self.computed_bus_load = bus_load.bus_load(
            pdo_bytes, self.control_period_s, config.bus.bitrate_bit_s, heartbeat, sync_bytes
        )
        if (
            not (math.isfinite(self.control_period_s) and self.control_period_s > 0.0)
            or self.computed_bus_load > config.max_load
        ):
            shortest = bus_load.shortest_period_s(
                pdo_bytes, config.bus.bitrate_bit_s, config.max_load, sync_bytes
            )
            raise DriveError(
                f"control_period_s: {control_period_s:g} s is too short for the CANopen bus: one "
                f"cycle (SYNC, RPDO, {len(pdo_bytes) - 1} TPDOs: "
                f"{bus_load.cycle_bits(pdo_bytes, sync_bytes)} "
                f"bits) with the heartbeats takes {100 * self.computed_bus_load:.0f} % of "
                f"{config.bus.bitrate_bit_s / 1e6:g} Mbit/s, above bus.max_load "
                f"{100 * config.max_load:.0f} % (periods from {shortest * 1e3:.3g} ms fit)"
            )
        self._interpolation = _interpolation_period(self.control_period_s)
        if self._interpolation is None:
            raise DriveError(
                f"control_period_s: {control_period_s:g} s is not a value 1..255 "
                "times a power of ten seconds, which 0x60C2 interpolation time "
                "period can hold"
            )
        self._deadline_ns = int(config.tpdo_deadline_fraction * self.control_period_s * 1e9)
        self._period_ns = int(round(self.control_period_s * 1e9))
        self._cycle = threading.RLock()  # one cycle at a time (loop, service, stop)
        self._rx = threading.Condition()
        self._window: Optional[Dict[int, Tuple[int, bytes]]] = None  # TPDOs of the open SYNC
        self._window_deadline_ns = 0
        self._sync_counter = 0
        self._last_exchange_ns = 0
        self._fault: Optional[Tuple[int, str]] = None
        self._pending_fault: Optional[Tuple[int, str]] = None  # latched by a callback
        self._last_emcy = 0
        self._enabled = False
        self._state = "not_ready_to_switch_on"
        self._statusword = 0
        self._controlword = 0
        self._expect_boot = threading.Event()
        self._booted = threading.Event()
        self._drive_heartbeat_ns: Optional[int] = None
        self._heartbeat_task = None
        self._latencies_ns: Deque[int] = collections.deque(maxlen=_LATENCY_WINDOW)
        self._counts = collections.Counter()
        self._load_window = [time.monotonic(), 0]  # start, bits since
        self._closed = False
        # Whether this master took the drive over (it listened and found no other master):
        # only then does close() send the drive to pre-operational. A refused second master
        # leaves the drive to the master that runs it.
        self._took_over = False
        # Another master's frames (the module docstring): what each COB-ID means, the ones the
        # bring-up listens for, and the last one seen.
        node_id, master = config.node_id, config.master_node_id
        self._foreign_ids = {
            0x200 + node_id: f"RPDO1 0x{0x200 + node_id:03X} to node {node_id} (controlword, target torque)",
            0x700 + master: f"the heartbeat 0x{0x700 + master:03X} of node {master}, this "
            "master's node id (master_node_id)",
        }
        self._listen_ids = {
            **self._foreign_ids,
            **{
                cob: f"TPDO 0x{cob:03X} of node {node_id}, answering a SYNC this master did not send"
                for cob in (0x180 + node_id, 0x280 + node_id)
            },
        }
        self._listening = False
        self._watching = False
        self._foreign_seen: Dict[int, str] = {}
        if bus is None:
            from hls_common.can_bus import open_bus
            from hls_common.errors import ParameterError

            try:
                bus = open_bus(config.bus)
            except ParameterError as exc:
                raise DriveError(str(exc)) from exc
        self.bus = bus
        self.network = canopen.Network(bus)
        self.network.listeners.append(_FrameListener(self))
        self.network.connect()
        try:
            self.node = canopen.RemoteNode(config.node_id, str(config.eds_path))
            self._check_eds()
            self.network.add_node(self.node)
            self.node.sdo.RESPONSE_TIMEOUT = config.sdo_timeout_s
            self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
            self.node.emcy.add_callback(self._on_emcy)
            self._tpdo_ids: List[int] = []
            # Listened for before this master's heartbeat starts: a refused second master
            # leaves no frame behind that the first would take for a collision.
            self._listen_for_another_master()
            self._took_over = True
            self._start_master_heartbeat()
            self._bring_up(listen=False)
        except BaseException:
            self.close()
            raise

    # -- bring-up ---------------------------------------------------------------------------
    def _check_eds(self) -> None:
        od = self.node.object_dictionary
        needed = list(OBJECTS) + ([0x1019, self._echo] if self._echo else [])
        missing = [index for index in needed if index not in od]
        if missing:
            raise DriveError(
                f"eds_path: {self.config.eds_path} has no {_object(missing[0])}, "
                "which a CiA 402 drive in CST mode needs "
                f"(missing: {', '.join(f'0x{i:04X}' for i in missing)})"
            )

    def _sdo(self, index: int, subindex: Optional[int] = None):
        variable = self.node.sdo[index]
        return variable if subindex is None else variable[subindex]

    def _transfer(self, index: int, subindex: Optional[int], value: Optional[int] = None):
        """One SDO upload (``value`` None) or download; its failure names the object."""
        from canopen.sdo import SdoAbortedError, SdoCommunicationError

        try:
            variable = self._sdo(index, subindex)
            if value is None:
                return variable.raw
            variable.raw = value
            return value
        except SdoAbortedError as exc:
            refused = "to read it" if value is None else str(value)
            raise DriveError(f"{_object(index, subindex)}: the drive refused {refused} ({exc})") from exc
        except SdoCommunicationError as exc:
            raise DriveError(
                f"{_object(index, subindex)}: no SDO answer from node {self.config.node_id} ({exc})"
            ) from exc

    def _read(self, index: int, subindex: Optional[int] = None) -> int:
        return self._transfer(index, subindex)

    def _write(self, index: int, subindex: Optional[int], value: int, *, read_back: bool = True) -> None:
        """Write an object and read it back; a refusal or another value names the object."""
        self._transfer(index, subindex, value)
        if read_back:
            back = self._read(index, subindex)
            if back != value:
                raise DriveError(f"{_object(index, subindex)}: wrote {value}, the drive kept {back}")

    def _listen_for_another_master(self) -> None:
        """Refuse to reset a drive that another master drives (the module docstring)."""
        config = self.config
        listen_s = max(2.5 * config.master_heartbeat_period_s, 10.0 * self.control_period_s)
        self._watching = False
        self._foreign_seen = {}
        self._listening = True
        try:
            time.sleep(listen_s)
        finally:
            self._listening = False
        if self._foreign_seen:
            seen = "; ".join(self._foreign_seen[cob] for cob in sorted(self._foreign_seen))
            raise DriveError(
                f"node_id: another CANopen master drives node {config.node_id} on the "
                f"{config.bus.interface} bus {config.bus.channel!r}: {seen}, heard within "
                f"{listen_s:g} s of listening; this master does not reset a drive someone else "
                "runs (stop the other controller first)"
            )

    def _bring_up(self, listen: bool = True) -> None:
        config = self.config
        node_id = config.node_id
        if listen:
            self._listen_for_another_master()
        self._booted.clear()
        self._expect_boot.set()
        self.node.nmt.send_command(0x81)  # reset node
        if not self._booted.wait(config.boot_timeout_s):
            raise DriveError(
                f"node_id: no boot-up from node {node_id} within "
                f"{config.boot_timeout_s:g} s of an NMT reset on the "
                f"{config.bus.interface} bus {config.bus.channel!r}"
            )
        self._expect_boot.clear()
        device_type = self._read(0x1000)
        if device_type & 0xFFFF != 402:
            raise DriveError(
                f"{_object(0x1000)}: 0x{device_type:08X} is not a CiA 402 drive "
                "(profile 402 = 0x0192 in the low 16 bits)"
            )
        modes = self._read(0x6502)
        if not modes & _CST_SUPPORTED_BIT:
            raise DriveError(f"{_object(0x6502)}: 0x{modes:08X} lacks cyclic synchronous torque (bit 9)")
        if 0x608F in self.node.object_dictionary:
            increments, revolutions = self._read(0x608F, 1), self._read(0x608F, 2)
            if revolutions <= 0 or increments / revolutions != config.increments_per_revolution:
                raise DriveError(
                    f"position.increments_per_revolution: "
                    f"{config.increments_per_revolution}, but the drive's 0x608F "
                    f"position encoder resolution is {increments} increments per "
                    f"{revolutions} revolutions"
                )
        self._write(0x6060, None, CST_MODE)
        display = self._read(0x6061)
        if display != CST_MODE:
            raise DriveError(f"{_object(0x6061)}: {display} after 0x6060 = {CST_MODE} (CST)")
        value, exponent = self._interpolation
        self._write(0x60C2, 1, value)
        self._write(0x60C2, 2, exponent)
        self._write(0x1006, None, round(self.control_period_s * 1e6))
        if self._echo:
            self._write(0x1019, None, SYNC_COUNTER_OVERFLOW)
        self._write(0x1017, None, round(config.drive_heartbeat_period_s * 1e3))
        self._write(0x1016, 1, (config.master_node_id << 16) | round(config.master_heartbeat_timeout_s * 1e3))
        self._write(0x6007, None, config.abort_connection)
        self._write(0x605A, None, config.quick_stop)
        self._write(0x605E, None, config.fault_reaction)
        self._write(0x6075, None, round(config.rated_current_a * 1e3))
        self._write(0x6076, None, round(config.torque_constant_n_m_per_a * config.rated_current_a * 1e3))
        self._write(0x6072, None, self._max_torque)
        self._write(0x607D, 1, math.ceil(config.software_limit_min_m / config.increment_m))
        self._write(0x607D, 2, math.floor(config.software_limit_max_m / config.increment_m))
        self._configure_pdos()
        self._write(0x6071, None, 0)
        self._drive_heartbeat_ns = time.monotonic_ns()
        self.node.nmt.send_command(0x01)  # start: Operational
        self._fault = self._pending_fault = None
        self._last_emcy = 0
        self._enabled = False
        self._state = _state_name(self._read(0x6041))
        self._watching = True

    @property
    def _max_torque(self) -> int:
        return min(0xFFFF, round(1000.0 * self.config.current_limit_a / self.config.rated_current_a))

    def _configure_pdos(self) -> None:
        """RPDO1 and TPDO1/2 as :data:`PDO_LAYOUT`, every other PDO disabled, read back."""
        node = self.node
        wanted = {(kind, number): objects for kind, number, objects in self._layout}
        for kind in ("rpdo", "tpdo"):
            maps = getattr(node, kind).map
            for number, pdo in maps.items():
                pdo.read()
                objects = wanted.get((kind, number))
                pdo.clear()
                pdo.enabled = objects is not None
                pdo.cob_id = pdo.predefined_cob_id or pdo.cob_id
                if objects is not None:
                    for index, bits in objects:
                        pdo.add_variable(index, 0, bits)
                    pdo.trans_type = self.config.rpdo_transmission_type if kind == "rpdo" else 1
                try:
                    pdo.save()
                except Exception as exc:  # noqa: BLE001 - an SDO abort or timeout, named
                    what = f"{kind.upper()}{number}"
                    raise DriveError(
                        f"{what} ({_object((0x1600 if kind == 'rpdo' else 0x1A00) + number - 1)}): "
                        f"the drive refused the mapping "
                        f"{[f'0x{i:04X}' for i, _ in objects or ()]}: {exc}"
                    ) from exc
        for (kind, number), objects in wanted.items():
            pdo = getattr(node, kind).map[number]
            pdo.read()  # back from the drive
            got = tuple((variable.index, variable.length) for variable in pdo)
            base = 0x1600 if kind == "rpdo" else 0x1A00
            if got != objects or not pdo.enabled:
                raise DriveError(
                    f"{_object(base + number - 1)}: {kind.upper()}{number} reads back "
                    f"{[(f'0x{i:04X}', b) for i, b in got]} "
                    f"({'enabled' if pdo.enabled else 'disabled'}), not "
                    f"{[(f'0x{i:04X}', b) for i, b in objects]}"
                )
            if kind == "tpdo":
                self.network.unsubscribe(pdo.cob_id, pdo.on_message)
        self._rpdo = node.rpdo.map[1]
        self._rpdo_codec = pdo_struct(self._rpdo)
        self._tpdos = [node.tpdo.map[number] for kind, number, _ in self._layout if kind == "tpdo"]
        self._tpdo_codecs = {pdo.cob_id: (pdo_struct(pdo), [v.index for v in pdo]) for pdo in self._tpdos}
        for cob_id in self._tpdo_ids:
            self.network.unsubscribe(cob_id, self._on_tpdo)
        self._tpdo_ids = [pdo.cob_id for pdo in self._tpdos]
        for cob_id in self._tpdo_ids:
            self.network.subscribe(cob_id, self._on_tpdo)

    def _start_master_heartbeat(self) -> None:
        import can
        from can.broadcastmanager import ThreadBasedCyclicSendTask

        message = can.Message(
            arbitration_id=0x700 + self.config.master_node_id, data=[0x05], is_extended_id=False
        )
        self._heartbeat_task = ThreadBasedCyclicSendTask(
            self.bus, self.network.send_lock, message, self.config.master_heartbeat_period_s
        )

    def stop_master_heartbeat(self) -> None:
        """Stop this master's heartbeat (as a crashed master would; tests use it)."""
        if self._heartbeat_task is not None:
            self._heartbeat_task.stop()
            self._heartbeat_task = None

    # -- callbacks (canopen's notifier thread) ----------------------------------------------
    def _latch(self, code: int, reason: str) -> None:
        if self._pending_fault is None:
            self._pending_fault = (code, reason)

    def _on_heartbeat(self, state: int) -> None:
        self._drive_heartbeat_ns = time.monotonic_ns()
        if state == 0:
            if self._expect_boot.is_set():
                self._booted.set()
            else:
                self._latch(
                    _COMMUNICATION,
                    f"unexpected boot-up of node {self.config.node_id}: it reset, its configuration is gone",
                )

    def _on_emcy(self, entry) -> None:
        self._counts["emcy_messages"] += 1
        if entry.code & 0xFF00:
            self._last_emcy = entry.code
            self._latch(entry.code, f"EMCY {entry}")

    def _on_tpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        now = time.monotonic_ns()
        with self._rx:
            window = self._window
            if (
                window is None
                or now > self._window_deadline_ns
                or can_id in window
                or (self._echo and data[-1] != self._sync_counter)
            ):
                self._counts["tpdo_stale"] += 1  # after its deadline, or another SYNC's
                return
            window[can_id] = (now, bytes(data))
            if len(window) == len(self._tpdo_ids):
                self._rx.notify()

    def on_frame(self, message) -> None:
        """Every frame received (the network's listener): bus-off error frames, the count."""
        self._counts["frames_received"] += 1
        self._load_window[1] += bus_load.frame_bits(min(message.dlc, 8))
        if message.is_error_frame:
            if message.arbitration_id & _CAN_ERR_BUSOFF:
                self._latch(_BUS_OFF, "bus-off (error frame)")
            return
        # A bus does not hand a node its own frames: these came from another sender.
        what = (self._listen_ids if self._listening else self._foreign_ids).get(message.arbitration_id)
        if what is not None:
            self._counts["foreign_frames"] += 1
            self._foreign_seen[message.arbitration_id] = what
            if self._watching:
                self._latch(_COLLISION, f"another master on the bus: {what} came from another sender")

    # -- the cycle --------------------------------------------------------------------------
    def _send(self, cob_id: int, data: bytes) -> None:
        try:
            self.network.send_message(cob_id, data)
        except Exception as exc:  # noqa: BLE001 - a send or a dead notifier: a fault
            self._latch(_COMMUNICATION, f"send of 0x{cob_id:03X} failed: {type(exc).__name__}: {exc}")
            return
        self._counts["frames_sent"] += 1
        self._load_window[1] += bus_load.frame_bits(len(data))

    def _send_rpdo(self, controlword: int, torque_per_mille: int) -> None:
        self._controlword = controlword
        self._send(self._rpdo.cob_id, self._rpdo_codec.pack(controlword, torque_per_mille))

    def _exchange(self) -> Optional[Tuple[int, int, int]]:
        """SYNC, then the TPDOs answering it before the deadline: (statusword, position
        [increments], velocity [increments/s]), or None when they came late or not at all."""
        with self._rx:
            self._window = {}
            if self._echo:
                self._sync_counter = self._sync_counter % SYNC_COUNTER_OVERFLOW + 1
            start = time.monotonic_ns()
            self._window_deadline_ns = start + self._deadline_ns
        self._send(0x80, bytes([self._sync_counter]) if self._echo else b"")
        with self._rx:
            remaining = (self._window_deadline_ns - time.monotonic_ns()) * 1e-9
            if len(self._window) < len(self._tpdo_ids) and remaining > 0:
                self._rx.wait_for(lambda: len(self._window) == len(self._tpdo_ids), remaining)
            window, self._window = self._window, None
        self._counts["cycles"] += 1
        self._last_exchange_ns = time.monotonic_ns()
        if len(window) < len(self._tpdo_ids):
            self._counts["tpdo_late"] += 1
            return None
        self._latencies_ns.append(max(t for t, _ in window.values()) - start)
        values: Dict[int, int] = {}
        for cob_id, (codec, indices) in self._tpdo_codecs.items():  # the echo is checked
            values.update(zip(indices, codec.unpack_from(window[cob_id][1])))
        self._statusword = values[0x6041]
        self._state = _state_name(self._statusword)
        return values[0x6041], values[0x6064], values[0x606C]

    def _check(self) -> None:
        """Latch what the callbacks, the notifier and the heartbeat tell; raise a latched fault."""
        if self._fault is None:
            try:
                self.network.check()
            except Exception as exc:  # noqa: BLE001 - the notifier's thread died
                self._latch(_COMMUNICATION, f"the CANopen receive thread failed: {exc}")
            heard = self._drive_heartbeat_ns
            silent_s = (time.monotonic_ns() - heard) * 1e-9 if heard is not None else 0.0
            if silent_s > self.config.drive_heartbeat_timeout_s:
                self._latch(
                    _HEARTBEAT,
                    f"no heartbeat from node {self.config.node_id} for "
                    f"{silent_s:.3f} s (heartbeat.drive_timeout_s "
                    f"{self.config.drive_heartbeat_timeout_s:g} s)",
                )
            if self._pending_fault is not None:
                self._react(*self._pending_fault)
        if self._fault is not None:
            code, reason = self._fault
            raise DriveError(
                f"canopen_cia402 node {self.config.node_id}: fault "
                f"{error_code_text(code)} latched: {reason}; the drive holds 0 A, "
                "reset it to go on",
                error_code=code,
            )

    def _react(self, code: int, reason: str) -> None:
        """Latch the fault: 0 A and a quick stop, at once (after a collision, the drive in
        NMT pre-operational first, so that it takes no PDO from the other master either, and
        the quick stop by SDO)."""
        self._fault = (code, reason)
        self._enabled = False
        self._counts["faults"] += 1
        if code == _COLLISION:
            try:
                self.node.nmt.send_command(0x80)
                self._transfer(0x6040, None, _CW_QUICK_STOP)
            except Exception:  # noqa: BLE001 - the fault is latched whatever the drive answers
                self._counts["collision_stop_failures"] += 1
            return
        self._send_rpdo(_CW_QUICK_STOP, 0)
        # One more SYNC: an RPDO a drive applies at SYNC takes effect now, and its answer
        # tells the drive's state after the fault (for status()).
        self._exchange()

    def read(self, period: int) -> Tuple[float, float]:
        """Period ``period``'s measurement: position [m] and velocity [m/s]; NaN when the
        TPDOs did not come before the deadline.

        Raises
        ------
        DriveError
            A fault is latched (now or before); the drive holds 0 A.
        """
        with self._cycle:
            self._check()
            measured = self._exchange()
            if measured is None:
                self._counts["late_in_a_row"] += 1
                if self._counts["late_in_a_row"] > self.config.late_tpdo_limit:
                    self._react(
                        _DEADLINE,
                        f"{self._counts['late_in_a_row']} periods in a row "
                        "without the TPDOs before their deadline "
                        f"({self.config.tpdo_deadline_fraction:g} of "
                        f"{self.control_period_s:g} s; cycle.late_tpdo_limit "
                        f"{self.config.late_tpdo_limit})",
                    )
                    self._check()
                return math.nan, math.nan
            self._counts["late_in_a_row"] = 0
            statusword, position, velocity = measured
            if self._state != "operation_enabled" and self._enabled:
                self._drive_left(statusword)
            increment = self.config.increment_m
            return position * increment, velocity * increment

    def _drive_left(self, statusword: int) -> None:
        """The drive left *Operation enabled* by itself: a fault with its code."""
        code = self._last_emcy or (self._pending_fault or (0, ""))[0]
        if not code:
            try:
                code = self._read(0x603F)
            except DriveError:
                code = 0
        self._react(
            code or _COMMUNICATION,
            f"the drive left operation_enabled: it is {self._state} (statusword 0x{statusword:04X})",
        )
        self._check()

    def write(self, current_a: float) -> None:
        """Send ``current_a`` [A] as the target torque (0 unless enabled); a non-finite one
        holds 0 A.

        Raises
        ------
        DriveError
            A fault is latched; the drive holds 0 A.
        """
        with self._cycle:
            if self._fault is not None or self._pending_fault is not None:
                self._check()
            if not self._enabled or not math.isfinite(current_a):
                self._send_rpdo(self._controlword, 0)
                return
            limit = min(self._max_torque, 32767)
            torque = round(1000.0 * current_a / self.config.rated_current_a)
            self._send_rpdo(_CW_ENABLE_OPERATION, max(-limit, min(limit, torque)))

    def hold(self) -> None:
        """0 A from now on (the state is kept)."""
        with self._cycle:
            if self._closed:
                return
            self._send_rpdo(self._controlword, 0)

    def true_state(self) -> Tuple[float, float]:
        """Hardware: nothing beyond the encoder (NaN, NaN)."""
        return math.nan, math.nan

    # -- the state machine ------------------------------------------------------------------
    def _step_to(self, target: str, what: str, first_controlword: Optional[int] = None) -> None:
        """Cycle at the period, one transition per cycle, until the drive is in ``target``."""
        config = self.config
        since, state_seen = time.monotonic(), None
        due = time.monotonic()
        controlword = first_controlword
        while True:
            self._send_rpdo(self._controlword if controlword is None else controlword, 0)
            due += self.control_period_s
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            measured = self._exchange()
            if self._pending_fault is not None and target != "switch_on_disabled":
                self._check()
            state = self._state
            if state != state_seen:
                since, state_seen = time.monotonic(), state
            if measured is not None and state == target:
                return
            if state in ("fault", "fault_reaction_active") and target != "switch_on_disabled":
                raise DriveError(
                    f"{what}: the drive is in {state} (0x603F = "
                    f"{error_code_text(self._read(0x603F))}); reset it first",
                    error_code=self._read(0x603F),
                )
            if time.monotonic() - since > config.state_timeout_s:
                raise DriveError(
                    f"{what}: the drive stayed in {state} for more than "
                    f"timeouts.state_s {config.state_timeout_s:g} s (controlword "
                    f"0x{self._controlword:04X} sent every period, statusword "
                    f"0x{self._statusword:04X})"
                )
            if measured is not None and state == "fault" and target == "switch_on_disabled":
                # A rising edge of bit 7 every second period: 0, then fault reset.
                controlword = 0x0000 if self._controlword & _CW_FAULT_RESET else _CW_FAULT_RESET
            elif measured is not None and state not in (
                "fault",
                "fault_reaction_active",
                "not_ready_to_switch_on",
            ):
                controlword = _controlword_towards(state, target)

    def enable(self) -> None:
        """Step the drive to *Operation enabled* (0x6071 = 0 first), one transition a period.

        Raises
        ------
        DriveError
            A fault is latched (reset it first), or the drive stayed in a state longer than
            ``timeouts.state_s`` (the message names it).
        """
        with self._cycle:
            self._check()
            if self._enabled and self._state == "operation_enabled":
                return
            self._write(0x6071, None, 0, read_back=False)
            self._counts["late_in_a_row"] = 0
            self._step_to("operation_enabled", "enable")
            self._enabled = True

    def disable(self) -> None:
        """0 A and *Switch on disabled* (disable voltage); a faulted drive stays in *Fault*."""
        with self._cycle:
            self._enabled = False
            if self._closed:
                return
            if self._fault is not None or self._state in ("fault", "fault_reaction_active"):
                self._send_rpdo(_CW_QUICK_STOP, 0)
                return
            try:
                self._step_to("switch_on_disabled", "disable", first_controlword=0x0000)
            except DriveError as exc:
                self._counts["disable_failures"] += 1
                self._latch(_COMMUNICATION, f"disable: {exc}")

    def fault_reset(self) -> None:
        """Clear a latched fault: bit 7 of the controlword from 0 to 1, or the whole bring-up
        again after a fault of the connection; the drive is left *Switch on disabled*.

        Raises
        ------
        DriveError
            The cause persists: the drive stays in *Fault*, or the bring-up fails.
        """
        with self._cycle:
            cause = self._fault or self._pending_fault
            if cause is None and self._state not in ("fault", "fault_reaction_active"):
                return
            self._enabled = False
            if cause is not None and cause[0] in _RECONFIGURE:
                self._bring_up()
            else:
                self._fault = self._pending_fault = None
                # Bit 7 low first (the drive's state is read meanwhile), then its rising edge
                # while the drive is in Fault; disable voltage from any other state.
                self._step_to("switch_on_disabled", "fault_reset", first_controlword=0x0000)
            self._fault = self._pending_fault = None
            self._last_emcy = 0
            self._counts["late_in_a_row"] = 0
            self._counts["resets"] += 1

    # -- status, close ----------------------------------------------------------------------
    def status(self) -> DriveStatus:
        """The drive's state (its last statusword; while a fault stops the cycle, read by SDO
        at most every 0.1 s), the latched fault and the counters."""
        fault = self._fault or self._pending_fault
        if (
            fault is not None
            and not self._closed
            and time.monotonic_ns() - self._last_exchange_ns > 100_000_000
            and self._cycle.acquire(blocking=False)
        ):
            try:
                self._last_exchange_ns = time.monotonic_ns()
                self._statusword = self._read(0x6041)
                self._state = _state_name(self._statusword)
            except DriveError:
                pass
            finally:
                self._cycle.release()
        latencies = sorted(self._latencies_ns)
        now = time.monotonic()
        start, bits = self._load_window
        elapsed = now - start
        counters = {
            name: float(self._counts[name])
            for name in (
                "cycles",
                "tpdo_late",
                "tpdo_stale",
                "emcy_messages",
                "frames_sent",
                "frames_received",
                "foreign_frames",
                "faults",
                "resets",
            )
        }
        counters["tpdo_late_in_a_row"] = float(self._counts["late_in_a_row"])
        if latencies:
            counters["tpdo_latency_p50_s"] = latencies[len(latencies) // 2] * 1e-9
            counters["tpdo_latency_p99_s"] = (
                latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))] * 1e-9
            )
            counters["tpdo_latency_max_s"] = latencies[-1] * 1e-9
        counters["bus_load_computed"] = self.computed_bus_load
        if elapsed > 0.5:
            counters["bus_load_measured"] = bits / elapsed / self.config.bus.bitrate_bit_s
            self._load_window[:] = [now, 0]
        heard = self._drive_heartbeat_ns
        if heard is not None:
            counters["heartbeat_age_s"] = (time.monotonic_ns() - heard) * 1e-9
        return DriveStatus(
            self._state,
            error_code=fault[0] if fault else 0,
            fault=fault[1] if fault else "",
            counters=counters,
        )

    def latencies_s(self) -> List[float]:
        """The last TPDO latencies, SYNC sent to the last TPDO received [s] (benchmarks)."""
        return [value * 1e-9 for value in self._latencies_ns]

    def close(self) -> None:
        """NMT pre-operational (the PDOs stop) if this master took the drive over, the
        heartbeat stopped, the bus closed."""
        with self._cycle:
            if self._closed:
                return
            self._closed = True
            try:
                if (
                    self._took_over
                    and getattr(self, "node", None) is not None
                    and self.network.bus is not None
                ):
                    self.node.nmt.send_command(0x80)
            except Exception:  # noqa: BLE001 - closing: the bus may be gone already
                pass
            self.stop_master_heartbeat()
            try:
                self.network.disconnect()
            except Exception:  # noqa: BLE001
                pass


class _FrameListener:
    """A python-can listener beside canopen's: every received frame goes to the drive."""

    def __init__(self, drive: CanopenCia402Drive) -> None:
        self._drive = drive

    def on_message_received(self, message) -> None:
        try:
            self._drive.on_frame(message)
        except Exception:  # noqa: BLE001 - never stop the notifier
            pass

    __call__ = on_message_received

    def on_error(self, exc: Exception) -> None:
        self._drive._latch(_COMMUNICATION, f"the CAN bus failed: {type(exc).__name__}: {exc}")

    def stop(self) -> None:
        pass


def canopen_cia402(*, control_period_s: float, params_file: str = "") -> CanopenCia402Drive:
    """The ``canopen_cia402`` plugin: the package's ``config/canopen_cia402.yaml`` overlaid
    by the ``/**/canopen_cia402`` section of ``params_file`` (a path or ``package://``), for
    a loop of ``control_period_s`` [s].

    Raises
    ------
    DriveError
        A parameter is invalid or a bring-up step failed (the message names it).
    """
    from hls_common.errors import ParameterError

    try:
        config = load_config(params_file or None)
    except ParameterError as exc:
        raise DriveError(f"drive.params_file: {exc}") from exc
    return CanopenCia402Drive(config, control_period_s)
