"""What one control period costs the CAN bus: the bits of its frames against the bit rate.

A classical CAN data frame with an 11-bit identifier and ``n`` data bytes is

    1 (SOF) + 11 (identifier) + 1 (RTR) + 1 (IDE) + 1 (r0) + 4 (DLC) + 8 n (data)
    + 15 (CRC) + 1 (CRC delimiter) + 1 (ACK slot) + 1 (ACK delimiter) + 7 (EOF)
    + 3 (intermission)  =  47 + 8 n  bits,

and bit stuffing (a complement bit after five equal ones, from SOF through the CRC, the
34 + 8 n bits before the delimiter) adds at most ``floor((34 + 8 n - 1) / 4)`` bits.
:func:`frame_bits` is the worst case, which a bus must carry. One period of the loop is one
SYNC (no data), the RPDO and the TPDOs: at 1 Mbit/s and 1 ms with a 4-byte RPDO (controlword,
target torque) and TPDOs of 6 and 4 bytes (statusword and position, velocity) that is
55 + 95 + 115 + 95 = 360 bits, 36 % of the bus; with the SYNC's counter and its echo in
each TPDO (how the master tells which SYNC a TPDO answers) 65 + 95 + 125 + 105 = 390 bits,
39 %. The heartbeats add two 1-byte frames per heartbeat period.
"""

from __future__ import annotations

from typing import Sequence

__all__ = ["frame_bits", "cycle_bits", "bus_load", "shortest_period_s"]


def frame_bits(data_bytes: int) -> int:
    """Worst-case length of a classical CAN frame (11-bit identifier) with ``data_bytes``
    (0..8) bytes, interframe space included [bit]."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"a classical CAN frame carries 0..8 bytes, got {data_bytes}")
    return 47 + 8 * data_bytes + (34 + 8 * data_bytes - 1) // 4


def cycle_bits(pdo_bytes: Sequence[int], sync_bytes: int = 0) -> int:
    """One period: a SYNC of ``sync_bytes`` (1 with its counter) and one frame per PDO of
    ``pdo_bytes`` bytes [bit]."""
    return frame_bits(sync_bytes) + sum(frame_bits(n) for n in pdo_bytes)


def bus_load(
    pdo_bytes: Sequence[int],
    period_s: float,
    bitrate_bit_s: int,
    heartbeat_period_s: float = 0.0,
    sync_bytes: int = 0,
) -> float:
    """The fraction of the bus one axis takes: its cycle every ``period_s`` [s], and the
    drive's and the master's 1-byte heartbeats every ``heartbeat_period_s`` [s] (0: none)."""
    bits_per_s = cycle_bits(pdo_bytes, sync_bytes) / period_s
    if heartbeat_period_s > 0.0:
        bits_per_s += 2 * frame_bits(1) / heartbeat_period_s
    return bits_per_s / bitrate_bit_s


def shortest_period_s(
    pdo_bytes: Sequence[int], bitrate_bit_s: int, max_load: float, sync_bytes: int = 0
) -> float:
    """The shortest period whose cycle takes at most ``max_load`` of the bus [s]."""
    return cycle_bits(pdo_bytes, sync_bytes) / (max_load * bitrate_bit_s)
