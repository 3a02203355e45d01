"""A simulated CiA 402 servo drive on a CANopen bus, in cyclic synchronous torque mode.

:class:`Cia402Slave` is a CANopen slave (``canopen.LocalNode`` with the package's
``config/cia402_drive.eds``) that drives the ball-screw plant (:class:`~ballscrew_sim.plant.
BallscrewPlant`) as a servo amplifier does a motor: the master closes the position loop, the
drive applies the target torque 0x6071 (per mille of the rated torque, that is of the rated
current 0x6075) in *Operation enabled* and 0 A in every other state.

The cycle
---------
Once per SYNC (in NMT *Operational*): the plant advances one period (0x60C2) at the torque
in force over the period that just ended, the encoder is read, and the TPDOs go out with
the statusword, position actual value 0x6064 [increments] and velocity actual value 0x606C
[increments/s] (their mapping is whatever the master configured), and the manufacturer
object 0x2F01, the SYNC's counter (CiA 301's SYNC counter, with 0x1019 set), so that a
master can tell which SYNC a TPDO answers. An RPDO (controlword
0x6040, target torque 0x6071) takes effect when it arrives. ``canopen.LocalNode`` does
neither by itself: it sends no TPDO on SYNC and consumes no heartbeat, so this class does.

The CiA 402 state machine
-------------------------
Every state and transition of CiA 402's power drive system automaton, commanded by the
controlword (from an RPDO or an SDO): shutdown, switch on, enable and disable operation,
disable voltage, quick stop, and fault reset on the rising edge of bit 7. The reactions:

* quick stop (0x605A) and fault reaction (0x605E): the drive has no speed loop to brake
  with, so every option applies 0 A at once and friction stops the table; quick stop
  options 1-4 then go to *Switch on disabled*, 5-8 stay in *Quick stop active*;
* abort connection (0x6007), on the master's heartbeat lost (0x1016) or SYNC lost
  (``sync_timeout_s`` without one in *Operation enabled*): 0 nothing, 1 fault, 2 disable
  voltage, 3 quick stop;
* software position limit 0x607D: a position beyond it in *Operation enabled* is a fault
  (0x8612).

A fault sends an EMCY with its code, which 0x603F holds until the reset.

Fault injection
---------------
For testing a master: :meth:`inject` (or an SDO write of 0x2F00, sub 1: the fault, sub 2:
a count, sub 3: a delay [us]) with one of :data:`INJECTIONS`: an overcurrent EMCY, dropped or
late TPDOs, the heartbeat stopped (and resumed), an unexpected boot-up (the drive resets:
*Switch on disabled*, its configuration back to the EDS defaults), and a bus-off (a bus-off
error frame, as SocketCAN reports one to every socket, then the drive off the bus for
``bus_off_s``).

Threads: the CANopen notifier's (SYNC, RPDO, NMT, SDO, heartbeat), a supervisor's (the
master's heartbeat, SYNC loss, injections) and timers for late TPDOs, all under one lock.
canopen's notifier swallows what a callback raises (it logs one line), so every callback
here catches its own errors and reports them through ``log``.
"""

from __future__ import annotations

import collections
import math
import struct
import threading
import time
import traceback
from pathlib import Path
from typing import Callable, Deque, Dict, List, Optional, Tuple, Union

import numpy as np

from hls_common.can_bus import pdo_struct
from hls_common.drive_interface import error_code_text

from .plant import BallscrewPlant, PlantParameters

__all__ = ["Cia402Slave", "INJECTIONS", "STATUSWORD_BITS", "default_eds_path"]

#: Fault injections, by name and by their code in 0x2F00 sub 1.
INJECTIONS = {
    "overcurrent": 1,
    "drop_tpdo": 2,
    "late_tpdo": 3,
    "stop_heartbeat": 4,
    "boot_up": 5,
    "bus_off": 6,
    "resume_heartbeat": 7,
}

#: Statusword (0x6041) bits of each state (CiA 402 table 30), with bit 9 (remote) and bit 4
#: (voltage enabled) where the power stage has voltage.
STATUSWORD_BITS = {
    "not_ready_to_switch_on": 0x0000,
    "switch_on_disabled": 0x0040,
    "ready_to_switch_on": 0x0031,
    "switched_on": 0x0033,
    "operation_enabled": 0x0037,
    "quick_stop_active": 0x0017,
    "fault_reaction_active": 0x001F,
    "fault": 0x0008,
}
_REMOTE = 0x0200
_SDO_VALUE_RANGE = 0x06090030  # SDO abort: value range of parameter exceeded
_SDO_NOT_MAPPABLE = 0x06040041  # SDO abort: object cannot be mapped to the PDO
_SDO_PDO_TOO_LONG = 0x06040042  # SDO abort: the mapping exceeds the PDO length
_SDO_WRONG_STATE = 0x08000022  # SDO abort: not in this device state
_CAN_ERR_BUSOFF = 0x40  # SocketCAN error class of a bus-off
_NMT_OPERATIONAL, _NMT_PRE_OPERATIONAL = 5, 127
#: The power stage has voltage in these states (0x6007's reactions apply).
_POWERED = ("ready_to_switch_on", "switched_on", "operation_enabled", "quick_stop_active")
#: SYNCs the drive keeps a record of (:attr:`Cia402Slave.history`): 200 s at 1 kHz.
HISTORY_SYNCS = 200_000


def default_eds_path() -> Path:
    """The package's ``config/cia402_drive.eds``."""
    from hls_common.ament import package_config

    return package_config("ballscrew_sim", "cia402_drive.eds")


class Cia402Slave:
    """The simulated drive on ``network`` (see the module docstring).

    Parameters
    ----------
    network : canopen.Network
        Connected (its notifier running).
    node_id : int
        1..127.
    plant_params : PlantParameters
        The table; its period and encoder resolution are replaced by the drive's (0x60C2,
        and the screw's revolution over 0x608F's increments).
    eds_path : str or Path, optional
        Default: :func:`default_eds_path`.
    sync_timeout_s : float
        SYNC lost after this long without one in *Operation enabled* [s].
    bus_off_s : float
        How long an injected bus-off keeps the drive off the bus [s].
    log : callable
        ``log(text)`` for state changes and faults (the executable prints them).
    """

    SUPERVISOR_PERIOD_S = 0.002

    def __init__(
        self,
        network,
        node_id: int,
        plant_params: PlantParameters,
        *,
        eds_path: Union[str, Path, None] = None,
        sync_timeout_s: float = 0.1,
        bus_off_s: float = 0.05,
        log: Callable[[str], None] = print,
    ) -> None:
        import canopen

        self.network = network
        self.node = canopen.LocalNode(node_id, str(eds_path or default_eds_path()))
        self._plant_params = plant_params
        self.sync_timeout_s = float(sync_timeout_s)
        self.bus_off_s = float(bus_off_s)
        self._log = log
        self._lock = threading.RLock()
        self.state = "not_ready_to_switch_on"
        self.error_code = 0
        self._controlword = 0
        self._target_torque = 0  # per mille of the rated torque
        self._applied_a = 0.0  # over the period now running
        self._synced = False  # a SYNC came since Operational: the next one steps
        self._last_sync: Optional[float] = None
        self._sync_lost = False
        self._master_id = 0
        self._master_timeout_s = 0.0
        self._master_heartbeat: Optional[float] = None
        self._master_lost = False
        self._drop_tpdos = 0
        self._late_tpdos = 0
        self._late_s = 0.0
        self._bus_off_until = 0.0
        self._pending: Deque[Tuple[str, int, float]] = collections.deque()
        self._nmt_state = 0
        self._rpdo_subscriptions: list = []
        self._values: Dict[Tuple[int, int], int] = {}
        self._tpdo_codecs: list = []
        self._rpdo_codecs: dict = {}
        # Each SYNC answered, in a ring of arrays (:attr:`history`): tuples by the hundred
        # thousand would make every full garbage collection of the process a long pause.
        self._record = np.zeros((HISTORY_SYNCS, 4), dtype=np.int64)
        self._record_current = np.zeros(HISTORY_SYNCS)
        self._recorded = 0
        self.sync_count = 0
        self.tpdos_sent = 0
        self.failures = 0
        # The plant at the EDS's period (numba loads its kernels here, not in a callback), and
        # only then the bus's callbacks: a master on a served bus may reset the node while
        # this process still starts. Until start() (power on) the node answers nothing.
        self.plant = BallscrewPlant(self._plant_at(self.cycle_period_s))
        self._powered = False
        network.add_node(self.node)
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(self._cob_id(0x1005), self._on_sync)
        network.subscribe(0, self._on_nmt)
        self._stop = threading.Event()
        self._supervisor = threading.Thread(target=self._supervise, name="cia402_supervisor", daemon=True)

    # -- life cycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Power on: boot-up, *Pre-operational* with its heartbeat, *Switch on disabled*."""
        self._boot()
        self._powered = True
        self._supervisor.start()

    def close(self) -> None:
        """Stop the supervisor and the heartbeat (the network is the caller's)."""
        self._stop.set()
        if self._supervisor.is_alive():
            self._supervisor.join(1.0)
        self.node.nmt.stop_heartbeat()

    def _boot(self) -> None:
        with self._lock:
            self.node.data_store.clear()  # the EDS defaults, as after power-on
            self._values.clear()
            self._unsubscribe_pdos()
            self._set_state("not_ready_to_switch_on", "power on")
            self._applied_a = 0.0
            self._target_torque = 0
            self._controlword = 0
            self.error_code = 0
            self._synced = False
            self._last_sync = None
            self._arm_master_heartbeat(0)
            self._nmt_state = 0
            self.node.nmt.send_command(0x81)  # boot-up message
            self.node.nmt.send_command(0x80)  # Pre-operational, heartbeat 0x1017
            self._nmt_state = _NMT_PRE_OPERATIONAL
            self._set_state("switch_on_disabled", "initialised")

    @property
    def history(self) -> List[Tuple[int, int, int, float, bool]]:
        """The last :data:`HISTORY_SYNCS` SYNCs answered, oldest first: (SYNC count, position
        [increments], velocity [increments/s], the current applied over the period that ended
        [A], TPDOs sent (False: dropped))."""
        with self._lock:
            n = min(self._recorded, HISTORY_SYNCS)
            slots = (np.arange(self._recorded - n, self._recorded)) % HISTORY_SYNCS
            rows, currents = self._record[slots], self._record_current[slots]
        return [(int(r[0]), int(r[1]), int(r[2]), float(c), bool(r[3])) for r, c in zip(rows, currents)]

    # -- the objects --------------------------------------------------------------------
    def _raw(self, index: int, subindex: int = 0):
        """An object's value now (data store, else the EDS default), cached: every write
        goes through :meth:`_on_write`, which updates the cache."""
        key = (index, subindex)
        value = self._values.get(key)
        if value is None:
            obj = self.node.object_dictionary[index]
            if not hasattr(obj, "data_type"):
                obj = obj[subindex]
            value = self._values[key] = obj.decode_raw(self.node.get_data(index, subindex))
        return value

    def _cob_id(self, index: int, subindex: int = 0) -> int:
        value = self._raw(index, subindex)
        return value & 0x7FF

    @property
    def cycle_period_s(self) -> float:
        """0x60C2: value x 10^index [s]."""
        return self._raw(0x60C2, 1) * 10.0 ** self._raw(0x60C2, 2)

    @property
    def increment_m(self) -> float:
        """One position increment [m]: a screw revolution (2 pi R) over 0x608F's increments."""
        increments = self._raw(0x608F, 1) / self._raw(0x608F, 2)
        return 2.0 * math.pi * self._plant_params.screw_constant_m_per_rad / increments

    @property
    def statusword(self) -> int:
        return STATUSWORD_BITS[self.state] | _REMOTE

    @property
    def applied_current_a(self) -> float:
        """The current the power stage applies now [A] (0 unless *Operation enabled*)."""
        return self._applied_a

    def _on_read(self, index: int, subindex: int, od) -> Optional[int]:
        if index == 0x6041:
            return self.statusword
        if index == 0x603F:
            return self.error_code
        if index == 0x6061:
            return self._raw(0x6060)
        if index in (0x6064, 0x606C) and self.plant is not None:
            position, velocity = self.plant.measure()
            return round((position if index == 0x6064 else velocity) / self.increment_m)
        if index == 0x6077:
            return self._torque_per_mille(self._applied_a)
        return None

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        """Check a write before the node stores it (an ``SdoAbortedError`` refuses it)."""
        value = od.decode_raw(data)
        self._check_write(index, subindex, value)
        self._values[(index, subindex)] = value

    def _check_write(self, index: int, subindex: int, value: int) -> None:
        from canopen.sdo import SdoAbortedError

        ranges = {
            0x1019: (0, 240),
            0x6060: (10, 10),
            0x605A: (0, 8),
            0x605E: (0, 4),
            0x6007: (0, 3),
            0x6072: (1, 0xFFFF),
            0x6075: (1, 2**32 - 1),
            0x6076: (1, 2**32 - 1),
        }
        if index in ranges and not ranges[index][0] <= value <= ranges[index][1]:
            raise SdoAbortedError(_SDO_VALUE_RANGE)
        if (
            0x1400 <= index <= 0x1BFF and subindex != 0 or index == 0x1019
        ) and self._nmt_state == _NMT_OPERATIONAL:
            raise SdoAbortedError(_SDO_WRONG_STATE)  # PDOs are configured in Pre-operational
        if (0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF) and subindex >= 1 and value:
            self._check_mappable(index, value)
        if (0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF) and subindex == 0 and value:
            bits = sum(self._raw(index, k) & 0xFF for k in range(1, value + 1))
            if value > 8 or bits > 64:
                raise SdoAbortedError(_SDO_PDO_TOO_LONG)
        if index == 0x60C2:
            exponent = value if subindex == 2 else self._raw(0x60C2, 2)
            mantissa = value if subindex == 1 else self._raw(0x60C2, 1)
            if mantissa < 1 or not 1e-4 <= mantissa * 10.0**exponent <= 0.1:
                raise SdoAbortedError(_SDO_VALUE_RANGE)
        if index == 0x1016 and subindex == 1:
            with self._lock:
                self._arm_master_heartbeat(value)
        if index == 0x6040:
            with self._lock:
                self._command(value)
                self._applied_a = self._commanded_current_a()
        if index == 0x6071:
            with self._lock:
                self._target_torque = value
                self._applied_a = self._commanded_current_a()
        if index == 0x2F00 and subindex == 1 and value:
            name = next((n for n, code in INJECTIONS.items() if code == value), None)
            if name is None:
                raise SdoAbortedError(_SDO_VALUE_RANGE)
            count, delay_us = self._raw(0x2F00, 2), self._raw(0x2F00, 3)
            self._pending.append((name, count, delay_us * 1e-6))  # after the SDO answer

    def _check_mappable(self, index: int, entry: int) -> None:
        from canopen.sdo import SdoAbortedError

        target, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        try:
            obj = self.node.object_dictionary[target]
            obj = obj if hasattr(obj, "data_type") else obj[sub]
        except KeyError:
            raise SdoAbortedError(_SDO_NOT_MAPPABLE) from None
        receive = index < 0x1A00
        if not obj.pdo_mappable or len(obj) != bits or (receive and not obj.writable):
            raise SdoAbortedError(_SDO_NOT_MAPPABLE)

    # -- the state machine ----------------------------------------------------------------
    def _set_state(self, state: str, why: str) -> None:
        if state != self.state:
            self._log(f"state {self.state} -> {state} ({why})")
            self.state = state
        if state != "operation_enabled":
            self._applied_a = 0.0

    def _command(self, controlword: int) -> None:
        """One controlword (CiA 402 table 28): the transition it asks for, if any."""
        previous, self._controlword = self._controlword, controlword
        state = self.state
        if state == "fault":
            if controlword & 0x80 and not previous & 0x80:
                self.error_code = 0
                self._set_state("switch_on_disabled", "fault reset")
            return
        if state in ("not_ready_to_switch_on", "fault_reaction_active"):
            return
        if controlword & 0x02 == 0:  # disable voltage
            self._set_state("switch_on_disabled", "disable voltage")
        elif controlword & 0x04 == 0:  # quick stop
            if state == "operation_enabled":
                self._quick_stop("quick stop commanded")
            elif state in ("ready_to_switch_on", "switched_on"):
                self._set_state("switch_on_disabled", "quick stop")
        elif controlword & 0x87 == 0x06:  # shutdown
            if state in ("switch_on_disabled", "switched_on", "operation_enabled"):
                self._set_state("ready_to_switch_on", "shutdown")
        elif controlword & 0x8F == 0x07:  # switch on / disable operation
            if state in ("ready_to_switch_on", "operation_enabled"):
                self._set_state("switched_on", "switch on")
        elif controlword & 0x8F == 0x0F:  # enable operation
            if state == "ready_to_switch_on":
                self._set_state("switched_on", "switch on")
            elif state == "switched_on" or (state == "quick_stop_active" and self._raw(0x605A) >= 5):
                self._set_state("operation_enabled", "enable operation")

    def _quick_stop(self, why: str) -> None:
        self._set_state("quick_stop_active", why)  # 0 A: friction stops the table
        if self._raw(0x605A) <= 4:
            self._set_state("switch_on_disabled", f"quick stop done (0x605A = {self._raw(0x605A)})")

    def _fault(self, code: int, why: str) -> None:
        """Fault reaction (0 A), *Fault* with ``code`` in 0x603F, and its EMCY."""
        if self.state in ("fault", "fault_reaction_active"):
            return
        self.error_code = code
        self._set_state("fault_reaction_active", f"{error_code_text(code)}: {why}")
        self._set_state("fault", f"fault reaction done (0x605E = {self._raw(0x605E)})")
        try:
            self.node.emcy.send(code, 0x01)
        except Exception as exc:  # noqa: BLE001 - the bus may be gone; the fault stands
            self._log(f"EMCY 0x{code:04X} not sent: {exc}")

    def _abort_connection(self, code: int, why: str) -> None:
        """0x6007's reaction to a lost connection, in the states with voltage."""
        option = self._raw(0x6007)
        self._log(f"{why}: abort connection option 0x6007 = {option}")
        if self.state not in _POWERED or option == 0:
            return
        if option == 1:
            self._fault(code, why)
        elif option == 2:
            self._set_state("switch_on_disabled", why)
        elif self.state == "operation_enabled":
            self._quick_stop(why)
        else:
            self._set_state("switch_on_disabled", why)

    def _torque_per_mille(self, current_a: float) -> int:
        return round(1000.0 * current_a / (self._raw(0x6075) * 1e-3))

    def _commanded_current_a(self) -> float:
        if self.state != "operation_enabled":
            return 0.0
        limit = self._raw(0x6072)
        torque = max(-limit, min(limit, self._target_torque))
        return torque * 1e-3 * self._raw(0x6075) * 1e-3

    # -- NMT, PDOs, SYNC --------------------------------------------------------------------
    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            command, node_id = struct.unpack_from("BB", data)
            if node_id not in (0, self.node.id) or self._off_bus() or not self._powered:
                return
            if command in (0x81, 0x82):
                self._log(f"NMT reset ({'node' if command == 0x81 else 'communication'})")
                self._boot()
            elif command == 0x01:
                self._enter_operational()
            elif command in (0x02, 0x80):
                with self._lock:
                    self._nmt_state = 4 if command == 0x02 else _NMT_PRE_OPERATIONAL
                    self._unsubscribe_pdos()
        except Exception:  # noqa: BLE001 - canopen's notifier would swallow it
            self._failure("NMT")

    def _enter_operational(self) -> None:
        with self._lock:
            if self._nmt_state == _NMT_OPERATIONAL:
                return
            period = self.cycle_period_s
            params = self._plant_at(period)
            if params != self.plant.params:  # the table stays where it is, at the new period
                state = self.plant.state.copy()
                self.plant = BallscrewPlant(params)
                self.plant.state[:] = state
            self._unsubscribe_pdos()
            self.node.rpdo.read()
            self.node.tpdo.read()
            for pdo in self.node.rpdo.map.values():
                if pdo.enabled:
                    self.network.subscribe(pdo.cob_id, self._on_rpdo)
                    self._rpdo_subscriptions.append(pdo)
            self._tpdo_codecs = []
            for pdo in self.node.tpdo.map.values():  # their own COB-IDs: nothing to receive
                if pdo.enabled:
                    self.network.unsubscribe(pdo.cob_id, pdo.on_message)
                    if 1 <= pdo.trans_type <= 240 and len(pdo.map):
                        self._tpdo_codecs.append(
                            (pdo.cob_id, pdo_struct(pdo), [(v.index, v.subindex) for v in pdo])
                        )
            self._rpdo_codecs = {
                pdo.cob_id: (pdo_struct(pdo), [v.index for v in pdo]) for pdo in self._rpdo_subscriptions
            }
            self._synced = False
            self._nmt_state = _NMT_OPERATIONAL
            self._log(
                f"NMT operational: cycle {period:g} s, {params.substeps} plant sub-steps, "
                f"increment {params.encoder_resolution_m:.6g} m"
            )

    def _plant_at(self, period_s: float) -> PlantParameters:
        """The plant at the cycle ``period_s`` [s] with this drive's encoder."""
        base = self._plant_params
        substeps = max(base.substeps, math.ceil(period_s / base.mechanical_time_constant_s))
        return base.replace(
            control_period_s=period_s, substeps=substeps, encoder_resolution_m=self.increment_m
        )

    def _unsubscribe_pdos(self) -> None:
        for pdo in self._rpdo_subscriptions:
            for callback in (self._on_rpdo, pdo.on_message):
                try:
                    self.network.unsubscribe(pdo.cob_id, callback)
                except (KeyError, ValueError):
                    pass
        self._rpdo_subscriptions = []

    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            with self._lock:
                if self._nmt_state != _NMT_OPERATIONAL or self._off_bus():
                    return
                codec, indices = self._rpdo_codecs[can_id]
                for index, value in zip(indices, codec.unpack_from(data)):
                    if index == 0x6040:
                        self._command(value)
                    elif index == 0x6071:
                        self._target_torque = value
                self._applied_a = self._commanded_current_a()
        except Exception:  # noqa: BLE001
            self._failure("RPDO")

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self._powered:
            return
        try:
            send = self._step(data[0] if data else 0)
            if send is None:
                return
            frames, delay_s = send
            if delay_s > 0.0:
                threading.Timer(delay_s, self._transmit, (frames,)).start()
            else:
                self._transmit(frames)
        except Exception:  # noqa: BLE001
            self._failure("SYNC")

    def _step(self, counter: int = 0):
        """One SYNC (its counter, 0 without): the plant over the period that ended, the
        encoder, the TPDOs' data (0x2F01 echoes the counter)."""
        with self._lock:
            if self._nmt_state != _NMT_OPERATIONAL or self._off_bus() or self.plant is None:
                return None
            self._last_sync = time.monotonic()
            self._sync_lost = False
            self.sync_count += 1
            applied = self._applied_a
            if self._synced:
                self.plant.advance(applied)
            self._synced = True
            position_m, velocity_m_s = self.plant.measure()
            increment = self.increment_m
            position, velocity = round(position_m / increment), round(velocity_m_s / increment)
            if self.state == "operation_enabled" and not (
                self._raw(0x607D, 1) <= position <= self._raw(0x607D, 2)
            ):
                self._fault(
                    0x8612,
                    f"position {position} outside 0x607D [{self._raw(0x607D, 1)}, {self._raw(0x607D, 2)}]",
                )
            values = {
                0x6041: self.statusword,
                0x6064: position,
                0x606C: velocity,
                0x603F: self.error_code,
                0x6061: self._raw(0x6060),
                0x6077: self._torque_per_mille(self._applied_a),
                0x2F01: counter,
            }
            frames = [
                (
                    cob_id,
                    codec.pack(
                        *(
                            values[index] if index in values else self._raw(index, subindex)
                            for index, subindex in entries
                        )
                    ),
                )
                for cob_id, codec, entries in self._tpdo_codecs
            ]
            sent = self._drop_tpdos == 0
            slot = self._recorded % HISTORY_SYNCS
            self._record[slot] = (self.sync_count, position, velocity, sent)
            self._record_current[slot] = applied
            self._recorded += 1
            if not sent:
                self._drop_tpdos -= 1
                return None
            delay = 0.0
            if self._late_tpdos > 0:
                self._late_tpdos -= 1
                delay = self._late_s
            return frames, delay

    def _transmit(self, frames) -> None:
        try:
            for cob_id, data in frames:
                self.network.send_message(cob_id, data)
                self.tpdos_sent += 1
        except Exception:  # noqa: BLE001
            self._failure("TPDO")

    # -- the master's heartbeat, SYNC loss, injections --------------------------------------
    def _arm_master_heartbeat(self, entry: int) -> None:
        master, timeout_ms = (entry >> 16) & 0x7F, entry & 0xFFFF
        if self._master_id:
            try:
                self.network.unsubscribe(0x700 + self._master_id, self._on_master_heartbeat)
            except (KeyError, ValueError):
                pass
        self._master_id, self._master_timeout_s = master, timeout_ms * 1e-3
        self._master_heartbeat, self._master_lost = None, False
        if master and timeout_ms:
            self.network.subscribe(0x700 + master, self._on_master_heartbeat)

    def _on_master_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self._off_bus():
            return
        self._master_heartbeat = time.monotonic()  # monitoring starts with the first one
        if self._master_lost:
            self._master_lost = False
            self._log("master heartbeat back")

    def _supervise(self) -> None:
        while not self._stop.wait(self.SUPERVISOR_PERIOD_S):
            try:
                now = time.monotonic()
                with self._lock:
                    heard = self._master_heartbeat
                    if (
                        heard is not None
                        and not self._master_lost
                        and not self._off_bus()
                        and now - heard > self._master_timeout_s
                    ):
                        self._master_lost = True
                        self._send_emcy(0x8130)
                        self._abort_connection(
                            0x8130,
                            f"master heartbeat lost ({now - heard:.3f} s > {self._master_timeout_s:g} s)",
                        )
                    last = self._last_sync
                    if (
                        self.state == "operation_enabled"
                        and last is not None
                        and not self._sync_lost
                        and now - last > self.sync_timeout_s
                    ):
                        self._sync_lost = True
                        self._abort_connection(
                            0x8100,
                            f"SYNC lost ({now - last:.3f} s > sync_timeout_s {self.sync_timeout_s:g} s)",
                        )
                    if self._bus_off_until and now >= self._bus_off_until:
                        self._bus_off_until = 0.0
                        self._log("bus-off: back on the bus")
                        self._send_emcy(0x8140)
                while self._pending:
                    self.inject(*self._pending.popleft())
            except Exception:  # noqa: BLE001
                self._failure("supervisor")

    def _send_emcy(self, code: int) -> None:
        try:
            self.node.emcy.send(code, 0x10)
        except Exception as exc:  # noqa: BLE001
            self._log(f"EMCY 0x{code:04X} not sent: {exc}")

    def _off_bus(self) -> bool:
        return self._bus_off_until > 0.0

    def inject(self, fault: str, count: int = 1, delay_s: float = 0.0) -> None:
        """Inject ``fault`` (one of :data:`INJECTIONS`): ``count`` TPDO cycles to drop or to
        delay by ``delay_s`` [s]; the other faults take effect at once."""
        import can

        if fault not in INJECTIONS:
            raise ValueError(f"fault must be one of {'|'.join(INJECTIONS)}, got {fault!r}")
        self._log(
            f"injected: {fault}"
            + (f" x{count}" if fault in ("drop_tpdo", "late_tpdo") else "")
            + (f", {delay_s * 1e3:g} ms" if fault == "late_tpdo" else "")
        )
        with self._lock:
            if fault == "overcurrent":
                self._fault(0x2310, "overcurrent (injected)")
            elif fault == "drop_tpdo":
                self._drop_tpdos = int(count)
            elif fault == "late_tpdo":
                self._late_tpdos, self._late_s = int(count), float(delay_s)
            elif fault == "stop_heartbeat":
                self.node.nmt.stop_heartbeat()
            elif fault == "resume_heartbeat":
                self.node.nmt.start_heartbeat(self._raw(0x1017))
        if fault == "boot_up":
            self._boot()
        elif fault == "bus_off":
            self.network.bus.send(
                can.Message(
                    arbitration_id=_CAN_ERR_BUSOFF,
                    is_error_frame=True,
                    is_extended_id=False,
                    dlc=8,
                    data=bytes(8),
                )
            )
            with self._lock:
                self.node.nmt.stop_heartbeat()
                self._bus_off_until = time.monotonic() + self.bus_off_s
                self._set_state("switch_on_disabled", "bus-off: the power stage is off")

    def _failure(self, where: str) -> None:
        self.failures += 1
        self._log(f"error in the {where} callback:\n{traceback.format_exc()}")
