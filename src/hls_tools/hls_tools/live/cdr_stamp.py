"""The header stamp of a message read from its CDR bytes, without deserialising it.

The live view stamps what it sends with the sample's own time, so that a live graph and a
recorded bag put the same sample at the same time (in lockstep both are sim time). Only
types whose first field is a ``std_msgs/Header`` have one; for them the stamp is the first
8 bytes after the 4-byte CDR encapsulation header (``int32 sec, uint32 nanosec``; both
aligned at offset 0 of the body).
"""

from __future__ import annotations

import struct
from typing import Optional

__all__ = ["starts_with_header", "header_stamp_ns"]

_LITTLE = struct.Struct("<iI")
_BIG = struct.Struct(">iI")


def starts_with_header(msgtype: str, typestore) -> bool:
    """True when the first field of ``msgtype`` (``pkg/msg/Name``) is a ``std_msgs/Header``.

    Parameters
    ----------
    typestore : rosbags Typestore
        A store that knows ``msgtype`` (after :func:`hls_tools.bag.message_definition`).
    """
    fielddefs = typestore.fielddefs.get(msgtype)
    if not fielddefs or not fielddefs[1]:
        return False
    _name, (kind, rest) = fielddefs[1][0]
    from rosbags.typesys.base import Nodetype

    return kind == Nodetype.NAME and rest == "std_msgs/msg/Header"


def header_stamp_ns(data: bytes) -> Optional[int]:
    """The header stamp [ns] of a CDR message that starts with a header; None if too short.

    The encapsulation's second byte says the byte order (``0x01``: little endian).
    """
    if len(data) < 12:
        return None
    sec, nanosec = (_LITTLE if data[1] & 0x01 else _BIG).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec
