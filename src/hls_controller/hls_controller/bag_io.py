"""rosbag2 bags of the ball-screw graph: writing (MCAP, metadata v9), recovery and reading.

Everything here works with ``rosbags`` alone; nothing imports ``rclpy``, so reports and
analysis run on a machine without ROS.

Writing
    :class:`BagWriter` wraps ``rosbags.rosbag2.Writer`` (MCAP storage, rosbag2 metadata
    version 9) and closes MCAP chunks early (by size and on :meth:`BagWriter.flush`) so that
    a recorder killed with SIGKILL leaves every completed chunk on disk.
Recovery
    rosbag2 writes ``metadata.yaml`` and the MCAP summary/footer only on close. A killed
    bag therefore has neither; :func:`recover_bag` rebuilds a complete bag from the
    chunks that reached the disk (everything up to the last complete chunk).
Reading
    :func:`read_bag` opens a bag with ``rosbags.highlevel.AnyReader`` and returns the
    topics the analysis needs as NumPy arrays (:class:`BagData`).

Time bases: a bag's message timestamps are the recorder's node clock at receipt (sim time
when the recorder runs with ``use_sim_time``). Where a message has a header or a stamp
field (JointState, controller state), that stamp is the precise sample time and the
analysis uses it; receipt times are kept next to it.
"""
from __future__ import annotations

import functools
import json
import math
import os
import shutil
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import yaml

__all__ = [
    "BagError", "BagWriter", "MessageDefinitionInfo", "RecoveryReport", "BagMetadata",
    "JointStateSeries", "ScalarSeries", "ControllerStateSeries", "BagData",
    "jazzy_typestore", "message_definition", "share_prefixes", "recover_bag", "read_bag_metadata", "read_bag",
    "DEFAULT_CHUNK_SIZE_BYTES", "MAX_CHUNK_SIZE_BYTES", "MIN_CHUNK_SIZE_BYTES",
    "JOINT_STATES_TOPIC", "TRUE_STATE_TOPIC", "CURRENT_COMMAND_TOPIC", "REFERENCE_TOPIC",
    "REFERENCE_VELOCITY_TOPIC", "CONTROLLER_STATE_TOPIC", "DESIGN_TOPIC", "CLOCK_TOPIC",
]

PathLike = Union[str, "os.PathLike[str]"]

JOINT_STATES_TOPIC = "/ballscrew/joint_states"
TRUE_STATE_TOPIC = "/ballscrew/true_state"
CURRENT_COMMAND_TOPIC = "/ballscrew/current_command"
REFERENCE_TOPIC = "/ballscrew/reference"
REFERENCE_VELOCITY_TOPIC = "/ballscrew/reference_velocity"
CONTROLLER_STATE_TOPIC = "/ballscrew/controller_state"
DESIGN_TOPIC = "/hls/design"
CLOCK_TOPIC = "/clock"

#: Default MCAP chunk size [bytes]: small enough that a SIGKILL loses little, large enough
#: that the per-chunk index stays a small fraction of the file.
DEFAULT_CHUNK_SIZE_BYTES = 256 * 1024
MIN_CHUNK_SIZE_BYTES = 1024
#: rosbags' MCAP writer closes a chunk by itself once it exceeds 1 MiB.
MAX_CHUNK_SIZE_BYTES = 2 ** 20

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F
_NS_PER_S = 1_000_000_000


class BagError(ValueError):
    """A bag that cannot be written, recovered or read as asked; the message names the bag
    path, topic or parameter concerned."""


# --------------------------------------------------------------------------------------
# Message definitions
# --------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def jazzy_typestore():
    """The rosbags typestore of ROS 2 Jazzy (built once per process)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class MessageDefinitionInfo:
    """What a bag connection needs to describe a message type.

    Attributes
    ----------
    msgtype : str
        ``pkg/msg/Name``.
    msgdef : str
        ros2msg text (the type followed by its dependencies); ``''`` when unknown.
    rihs01 : str
        Type hash ``RIHS01_<hex>`` computed from ``msgdef``.
    source : str
        ``'typestore'`` (rosbags' Jazzy store), ``'share'`` (``.msg`` files found in the
        installed packages' share directories) or ``'unknown'`` (no definition: the raw
        CDR bytes are still recorded, but readers cannot decode the topic).
    """

    msgtype: str
    msgdef: str
    rihs01: str
    source: str


def _split_msgtype(msgtype: str) -> Tuple[str, str, str]:
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"message type {msgtype!r} is not of the form 'pkg/msg/Name'")
    return parts[0], parts[1], parts[2]


def share_prefixes() -> List[Path]:
    """Install prefixes whose ``share/`` holds ROS package files: ``AMENT_PREFIX_PATH``, then
    ``sys.prefix`` (the venv, where the PyPI ROS wheels put ``share/``)."""
    env = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*env, Path(sys.prefix)]


def _share_msg_file(msgtype: str, share_dirs: Sequence[Path]) -> Optional[Path]:
    package, kind, name = _split_msgtype(msgtype)
    candidates = [*share_dirs, *(prefix / "share" for prefix in share_prefixes())]
    for share in candidates:
        candidate = share / package / kind / f"{name}.msg"
        if candidate.is_file():
            return candidate
    return None


def _referenced_types(fielddefs: Mapping[str, Any]) -> set:
    """Names of the complex types that the fields of a typesdict refer to."""
    from rosbags.typesys.base import Nodetype

    found = set()

    def visit(desc: Any) -> None:
        kind, rest = desc
        if kind == Nodetype.NAME:
            found.add(rest)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            visit(rest[0])

    for _consts, fields in fielddefs.values():
        for _name, desc in fields:
            visit(desc)
    return found


def _register_from_share(msgtype: str, typestore, share_dirs: Sequence[Path]) -> bool:
    """Register ``msgtype`` and its unknown dependencies from ``.msg`` files; True on success."""
    from rosbags.typesys import get_types_from_msg

    pending, collected = [msgtype], {}
    while pending:
        name = pending.pop()
        if name in collected or name in typestore.fielddefs:
            continue
        path = _share_msg_file(name, share_dirs)
        if path is None:
            return False
        types = get_types_from_msg(path.read_text(), name)
        collected.update(types)
        pending.extend(_referenced_types(types))
    typestore.register(collected)
    return True


def _hash_of_definition(msgtype: str, msgdef: str) -> str:
    """rihs01 of a ros2msg definition, as rosbags' reader recomputes it when opening a bag."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, msgtype))
    return store.hash_rihs01(msgtype)


def message_definition(msgtype: str, typestore=None,
                       share_dirs: Sequence[PathLike] = ()) -> MessageDefinitionInfo:
    """The ros2msg definition and type hash of ``msgtype`` for a bag connection.

    Looks in rosbags' Jazzy typestore first, then for ``<Name>.msg`` in
    ``<share>/<pkg>/msg/`` for ``share_dirs`` and the :func:`share_prefixes` (and registers what it finds, so later calls are
    fast). When both fail the definition is empty and :attr:`MessageDefinitionInfo.source`
    is ``'unknown'``: the caller should warn and may still record the raw bytes.

    Parameters
    ----------
    msgtype : str
        ``pkg/msg/Name`` (``pkg/Name`` is accepted).
    typestore : rosbags Typestore, optional
        Store to use and extend; default :func:`jazzy_typestore`.
    share_dirs : sequence of path
        Extra share directories to search before the ament index.

    Raises
    ------
    BagError
        ``msgtype`` is not a message type name.
    """
    package, kind, name = _split_msgtype(msgtype)
    msgtype = f"{package}/{kind}/{name}"
    store = jazzy_typestore() if typestore is None else typestore
    source = "typestore"
    if msgtype not in store.fielddefs:
        source = "share"
        if not _register_from_share(msgtype, store, [Path(p) for p in share_dirs]):
            return MessageDefinitionInfo(msgtype, "", _hash_of_definition(msgtype, ""), "unknown")
    msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
    return MessageDefinitionInfo(msgtype, msgdef, store.hash_rihs01(msgtype), source)


# --------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------

def _check_chunk_size(chunk_size_bytes: Any) -> int:
    if isinstance(chunk_size_bytes, bool) or not isinstance(chunk_size_bytes, (int, np.integer)):
        raise BagError(f"chunk_size_bytes must be an integer, got {chunk_size_bytes!r}")
    if not MIN_CHUNK_SIZE_BYTES <= int(chunk_size_bytes) <= MAX_CHUNK_SIZE_BYTES:
        raise BagError(f"chunk_size_bytes must be in [{MIN_CHUNK_SIZE_BYTES}, "
                       f"{MAX_CHUNK_SIZE_BYTES}] (rosbags closes chunks at 1 MiB itself), "
                       f"got {chunk_size_bytes}")
    return int(chunk_size_bytes)


class BagWriter:
    """A rosbag2 bag (MCAP storage, metadata version 9) whose completed chunks reach the disk.

    rosbags buffers a chunk in memory until it exceeds 1 MiB and writes ``metadata.yaml``
    only on :meth:`close`. This wrapper closes the pending chunk as soon as it holds
    ``chunk_size_bytes`` and on every :meth:`flush`, and flushes the file object, so a
    process killed without warning loses at most the pending chunk (see
    :func:`recover_bag`).

    Parameters
    ----------
    path : path
        Bag directory to create; it must not exist.
    chunk_size_bytes : int
        Uncompressed size [bytes] at which a chunk is closed, in [1 KiB, 1 MiB].
    typestore : rosbags Typestore, optional
        Source of message definitions; default :func:`jazzy_typestore`.

    Raises
    ------
    BagError
        ``path`` exists already, or ``chunk_size_bytes`` is out of range.
    """

    def __init__(self, path: PathLike, *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 typestore=None) -> None:
        self.path = Path(path)
        self.chunk_size_bytes = _check_chunk_size(chunk_size_bytes)
        if self.path.exists():
            raise BagError(f"bag_path {str(self.path)!r} exists already; refusing to overwrite "
                           "a bag (choose a new path or remove the old one)")
        self._typestore = typestore
        self._writer = None
        self._storage = None
        self._connections: Dict[str, Any] = {}
        self._definitions: Dict[str, MessageDefinitionInfo] = {}
        self.chunks_written = 0

    # -- lifecycle -----------------------------------------------------------------
    def open(self) -> "BagWriter":
        """Create the bag directory and the MCAP file."""
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError

        writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            writer.open()
        except WriterError as err:
            raise BagError(f"bag_path {str(self.path)!r}: {err}") from None
        except OSError as err:
            raise BagError(f"bag_path {str(self.path)!r} cannot be created: {err.strerror}") from None
        self._writer = writer
        # rosbags exposes no hook to close a chunk early; the storage object is its MCAP writer.
        self._storage = writer.storage
        self._storage.bio.flush()  # the MCAP header, so even an immediate kill leaves MCAP
        return self

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def _require_open(self) -> None:
        if self._writer is None:
            raise BagError(f"bag {str(self.path)!r} is not open")

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and ``metadata.yaml``. Idempotent."""
        if self._writer is None:
            return
        writer, self._writer, self._storage = self._writer, None, None
        writer.close()

    def __enter__(self) -> "BagWriter":
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- topics --------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, *, offered_qos: Sequence[Any] = (),
                  definition: Optional[MessageDefinitionInfo] = None):
        """Add a connection for ``topic``; returns the rosbags ``Connection`` for :meth:`write`.

        Parameters
        ----------
        topic : str
            Absolute topic name.
        msgtype : str
            ``pkg/msg/Name``.
        offered_qos : sequence of rosbags ``Qos``
            QoS of the publishers, stored in the bag's metadata like ``ros2 bag record`` does.
        definition : MessageDefinitionInfo, optional
            Precomputed definition (e.g. from :func:`message_definition`).

        Raises
        ------
        BagError
            Bag not open, or ``topic`` already added.
        """
        self._require_open()
        if topic in self._connections:
            raise BagError(f"topic {topic!r} is already recorded in {str(self.path)!r}")
        info = definition or message_definition(msgtype, self._typestore)
        connection = self._writer.add_connection(
            topic, info.msgtype, msgdef=info.msgdef, rihs01=info.rihs01,
            offered_qos_profiles=list(offered_qos))
        self._connections[topic] = connection
        self._definitions[topic] = info
        return connection

    @property
    def topics(self) -> Dict[str, str]:
        """``{topic: msgtype}`` of the connections added so far."""
        return {t: c.msgtype for t, c in self._connections.items()}

    def definition(self, topic: str) -> MessageDefinitionInfo:
        return self._definitions[topic]

    # -- messages ------------------------------------------------------------------
    def write(self, connection, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized (CDR) message; the hot path of the recorder.

        Parameters
        ----------
        connection : rosbags Connection
            From :meth:`add_topic`.
        timestamp_ns : int
            Receipt time [ns] (node clock; sim time under ``use_sim_time``).
        data : bytes
            The message exactly as received.
        """
        self._writer.write(connection, timestamp_ns, data)
        if self._storage.chunk.bio.tell() >= self.chunk_size_bytes:
            self._close_chunk()

    def _close_chunk(self) -> None:
        self._storage.close_chunk()
        self._storage.bio.flush()
        self.chunks_written += 1

    def flush(self) -> bool:
        """Close the pending chunk (if it holds anything) and hand it to the OS.

        Returns
        -------
        bool
            True when a chunk was written.
        """
        if self._writer is None or not self._storage.chunk.bio.tell():
            return False
        self._close_chunk()
        return True

    def message_counts(self) -> Dict[str, int]:
        """``{topic: messages written}``."""
        if self._writer is None:
            return {}
        counts = self._writer.counts
        return {t: counts[c.id] for t, c in self._connections.items()}

    def set_custom_data(self, key: str, value: str) -> None:
        """Store ``key: value`` (strings) in ``custom_data`` of ``metadata.yaml`` (written on close)."""
        self._require_open()
        if not isinstance(key, str) or not isinstance(value, str):
            raise BagError(f"custom_data {key!r}: keys and values must be strings, "
                           f"got {type(key).__name__} and {type(value).__name__}")
        self._writer.set_custom_data(key, value)


# --------------------------------------------------------------------------------------
# Recovery of a bag whose writer was killed
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RecoveryReport:
    """Outcome of :func:`recover_bag`.

    Attributes
    ----------
    path : Path
        The bag directory.
    was_complete : bool
        The bag already had ``metadata.yaml``; nothing was changed.
    chunks : int
        Complete chunks found and kept.
    messages : int
        Messages recovered.
    message_counts : dict
        ``{topic: messages recovered}``.
    discarded_bytes : int
        Bytes after the last complete record (the chunk being written when the writer died).
    original : Path or None
        Where the damaged MCAP file was kept (``None`` if deleted or nothing to do).
    """

    path: Path
    was_complete: bool
    chunks: int = 0
    messages: int = 0
    message_counts: Dict[str, int] = field(default_factory=dict)
    discarded_bytes: int = 0
    original: Optional[Path] = None


_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")


def _read_string(buf: memoryview, pos: int) -> Tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise ValueError("string runs past its record")
    return bytes(buf[pos:pos + n]).decode(), pos + n


def _records(buf: memoryview) -> Iterator[Tuple[int, int, memoryview]]:
    """(opcode, offset, body) of every complete record; stops at the first incomplete one."""
    pos = 0
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = _U64.unpack_from(buf, pos + 1)
        end = pos + 9 + length
        if end > len(buf):
            return
        yield op, pos, buf[pos + 9:end]
        pos = end


@dataclass
class _ScanState:
    schemas: Dict[int, Tuple[str, str, str]] = field(default_factory=dict)
    channels: Dict[int, Tuple[int, str, str, bytes]] = field(default_factory=dict)


def _scan_record(op: int, body: memoryview, state: _ScanState,
                 messages: List[Tuple[int, int, bytes]]) -> None:
    if op == _OP_SCHEMA:
        (sid,) = _U16.unpack_from(body, 0)
        name, pos = _read_string(body, 2)
        encoding, pos = _read_string(body, pos)
        data, _ = _read_string(body, pos)
        state.schemas[sid] = (name, encoding, data)
    elif op == _OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, pos = _read_string(body, 4)
        encoding, pos = _read_string(body, pos)
        (n,) = _U32.unpack_from(body, pos)
        state.channels[cid] = (sid, topic, encoding, bytes(body[pos + 4:pos + 4 + n]))
    elif op == _OP_MESSAGE:
        cid, _seq, log_time, _pub = _MESSAGE_HEAD.unpack_from(body, 0)
        messages.append((cid, log_time, bytes(body[_MESSAGE_HEAD.size:])))


def _chunk_messages(body: memoryview, state: _ScanState) -> List[Tuple[int, int, bytes]]:
    """Schemas/channels into ``state``; messages of one chunk. Raises ValueError if damaged."""
    from rosbags.rosbag2.storage_mcap import decompress

    _start, _end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, pos = _read_string(body, _CHUNK_HEAD.size)
    (compressed_size,) = _U64.unpack_from(body, pos)
    pos += 8
    if pos + compressed_size > len(body):
        raise ValueError("chunk data runs past its record")
    raw = decompress(bytes(body[pos:pos + compressed_size]), compression, size, crc)
    inner = memoryview(raw)
    messages: List[Tuple[int, int, bytes]] = []
    consumed = 0
    for op, offset, record in _records(inner):
        _scan_record(op, record, state, messages)
        consumed = offset + 9 + len(record)
    if consumed != len(inner):
        raise ValueError("chunk ends inside a record")
    return messages


def _mcap_file(path: Path) -> Path:
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"bag {str(path)!r}: expected exactly one .mcap file to recover, "
                       f"found {[f.name for f in files]}")
    return files[0]


def recover_bag(path: PathLike, *, keep_original: bool = True) -> RecoveryReport:
    """Make a bag whose writer was killed (SIGKILL, power loss) readable again.

    A killed rosbag2/MCAP writer leaves the MCAP header, the chunks closed so far (each
    followed by its message index) and possibly part of the chunk it was writing, but no
    summary, no footer and no ``metadata.yaml``; readers refuse such a bag. This function
    keeps every complete chunk, drops the incomplete tail, and writes a new complete bag
    (same directory, same MCAP file name, same connections, QoS and timestamps) with
    ``rosbags``. The result is readable up to the last complete chunk.

    Parameters
    ----------
    path : path
        The bag directory (holding one ``.mcap`` file).
    keep_original : bool
        Keep the damaged file as ``<name>.mcap.killed`` next to the recovered one.

    Returns
    -------
    RecoveryReport
        ``was_complete=True`` (and nothing changed) when ``metadata.yaml`` exists already.

    Raises
    ------
    BagError
        No such directory, not exactly one ``.mcap`` file, or a file that is not MCAP.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import get_qos

    path = Path(path)
    if not path.is_dir():
        raise BagError(f"bag {str(path)!r} is not a directory")
    if (path / "metadata.yaml").exists():
        return RecoveryReport(path=path, was_complete=True)
    source = _mcap_file(path)
    raw = source.read_bytes()
    if len(raw) < len(_MCAP_MAGIC) and _MCAP_MAGIC.startswith(raw):
        raw = _MCAP_MAGIC  # killed before even the header reached the disk: an empty bag
    if not raw.startswith(_MCAP_MAGIC):
        raise BagError(f"{str(source)!r} does not start with the MCAP magic; not an MCAP file")
    data = memoryview(raw)[len(_MCAP_MAGIC):]

    staging_root = path.parent / f".{path.name}.recovering"
    if staging_root.exists():
        shutil.rmtree(staging_root)
    staging = staging_root / path.name
    state = _ScanState()
    connections: Dict[int, Any] = {}
    counts: Dict[str, int] = {}
    chunks = messages = 0
    kept_end = 0
    writer = Writer(staging, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        for op, offset, body in _records(data):
            if op in (_OP_DATA_END, _OP_FOOTER):
                kept_end = offset + 9 + len(body)
                break
            batch: List[Tuple[int, int, bytes]] = []
            if op == _OP_CHUNK:
                try:
                    batch = _chunk_messages(body, state)
                except Exception:  # noqa: BLE001 - any decoder error: a damaged chunk
                    break  # ends the recoverable prefix
                chunks += 1
            else:
                _scan_record(op, body, state, batch)
            kept_end = offset + 9 + len(body)
            for cid, log_time, payload in batch:
                conn = connections.get(cid)
                if conn is None:
                    if cid not in state.channels or state.channels[cid][0] not in state.schemas:
                        raise BagError(f"{str(source)!r}: message on channel {cid} precedes "
                                       "its channel or schema record; cannot recover")
                    sid, topic, encoding, metadata = state.channels[cid]
                    msgtype, _enc, msgdef = state.schemas[sid]
                    conn = writer.add_connection(
                        topic, msgtype, msgdef=msgdef, rihs01=_hash_of_definition(msgtype, msgdef),
                        serialization_format=encoding, offered_qos_profiles=get_qos(metadata))
                    connections[cid] = conn
                writer.write(conn, log_time, payload)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
                messages += 1
        # Topics that were subscribed but never got a message still belong in the bag.
        for cid, (sid, topic, encoding, metadata) in sorted(state.channels.items()):
            if cid not in connections and sid in state.schemas:
                msgtype, _enc, msgdef = state.schemas[sid]
                connections[cid] = writer.add_connection(
                    topic, msgtype, msgdef=msgdef, rihs01=_hash_of_definition(msgtype, msgdef),
                    serialization_format=encoding, offered_qos_profiles=get_qos(metadata))
                counts.setdefault(topic, 0)
        writer.set_custom_data("hls.recovered", json.dumps(
            {"from": source.name, "chunks": chunks, "messages": messages,
             "discarded_bytes": len(data) - kept_end}))
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(staging_root, ignore_errors=True)
        raise

    original = None
    if keep_original:
        original = source.with_name(source.name + ".killed")
        source.replace(original)
    else:
        source.unlink()
    recovered_mcap = staging / f"{path.name}.mcap"
    recovered_mcap.replace(path / recovered_mcap.name)
    (staging / "metadata.yaml").replace(path / "metadata.yaml")
    shutil.rmtree(staging_root, ignore_errors=True)
    return RecoveryReport(path=path, was_complete=False, chunks=chunks, messages=messages,
                          message_counts=counts, discarded_bytes=len(data) - kept_end,
                          original=original)


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BagMetadata:
    """What ``metadata.yaml`` and the bag's connections say.

    Attributes
    ----------
    path : Path
    storage_id : str
        ``'mcap'`` or ``'sqlite3'``.
    version : int
        rosbag2 metadata version (9 for Jazzy).
    ros_distro : str or None
    message_types : dict
        ``{topic: msgtype}``.
    message_counts : dict
        ``{topic: count}``.
    start_time_s, duration_s : float
        First message time and span [s] (bag timestamps, i.e. receipt times).
    custom_data : dict
        ``custom_data`` of the metadata (strings).
    """

    path: Path
    storage_id: str
    version: int
    ros_distro: Optional[str]
    message_types: Dict[str, str]
    message_counts: Dict[str, int]
    start_time_s: float
    duration_s: float
    custom_data: Dict[str, str]


@dataclass(frozen=True)
class JointStateSeries:
    """One joint of a sensor_msgs/JointState topic.

    Attributes
    ----------
    stamp_s : ndarray, shape (N,)
        Header stamps [s] (sim time of the sample).
    receipt_s : ndarray, shape (N,)
        Bag timestamps [s].
    position_m, velocity_m_s, effort_n : ndarray, shape (N,)
        NaN where the message had no value for the joint.
    """

    stamp_s: np.ndarray
    receipt_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    effort_n: np.ndarray

    def __len__(self) -> int:
        return int(self.stamp_s.size)


@dataclass(frozen=True)
class ScalarSeries:
    """A std_msgs/Float64 (or /clock) topic: receipt times [s] and values."""

    receipt_s: np.ndarray
    data: np.ndarray

    def __len__(self) -> int:
        return int(self.receipt_s.size)


@dataclass(frozen=True)
class ControllerStateSeries:
    """/ballscrew/controller_state rows, looked up by field name.

    Attributes
    ----------
    receipt_s : ndarray, shape (N,)
    fields : dict of str -> ndarray, shape (N,)
        One array per name in ``layout.dim[0].label`` (e.g. ``stamp_s``, ``reference_m``,
        ``command_a``).
    """

    receipt_s: np.ndarray
    fields: Dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.receipt_s.size)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise BagError(f"controller_state has no field {name!r}; "
                           f"fields: {sorted(self.fields)}") from None


@dataclass(frozen=True)
class BagData:
    """The topics of one run that the analysis uses; ``None`` for a topic not in the bag."""

    metadata: BagMetadata
    joint_states: Optional[JointStateSeries]
    true_state: Optional[JointStateSeries]
    current_command: Optional[ScalarSeries]
    reference: Optional[ScalarSeries]
    reference_velocity: Optional[ScalarSeries]
    controller_state: Optional[ControllerStateSeries]
    clock: Optional[ScalarSeries]
    design: Optional[Dict[str, Any]]
    design_json: Optional[str]
    design_count: int

    @property
    def path(self) -> Path:
        return self.metadata.path

    @property
    def message_counts(self) -> Dict[str, int]:
        return self.metadata.message_counts


def _load_metadata_yaml(path: Path) -> Dict[str, Any]:
    meta_path = path / "metadata.yaml"
    if not meta_path.is_file():
        hint = (" (a recorder killed with SIGKILL leaves no metadata.yaml; "
                "hls_controller.bag_io.recover_bag() rebuilds it)") if any(path.glob("*.mcap")) else ""
        raise BagError(f"bag {str(path)!r} has no metadata.yaml{hint}")
    try:
        document = yaml.safe_load(meta_path.read_text())
        return dict(document["rosbag2_bagfile_information"])
    except (yaml.YAMLError, KeyError, TypeError) as err:
        raise BagError(f"bag {str(path)!r}: metadata.yaml is not rosbag2 metadata ({err})") from None


def read_bag_metadata(path: PathLike) -> BagMetadata:
    """Storage id, version, topics with types and counts, and custom data of a bag.

    Raises
    ------
    BagError
        No such bag directory, or no/invalid ``metadata.yaml``.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"bag {str(path)!r} is not a directory")
    info = _load_metadata_yaml(path)
    try:
        topics = info.get("topics_with_message_count") or []
        types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in topics}
        counts = {t["topic_metadata"]["name"]: int(t["message_count"]) for t in topics}
        return BagMetadata(
            path=path, storage_id=str(info["storage_identifier"]), version=int(info["version"]),
            ros_distro=info.get("ros_distro"), message_types=types, message_counts=counts,
            start_time_s=int(info["starting_time"]["nanoseconds_since_epoch"]) / _NS_PER_S,
            duration_s=int(info["duration"]["nanoseconds"]) / _NS_PER_S,
            custom_data={str(k): str(v) for k, v in (info.get("custom_data") or {}).items()})
    except (KeyError, TypeError, ValueError) as err:
        raise BagError(f"bag {str(path)!r}: metadata.yaml lacks or garbles {err}") from None


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _joint_index(names: Sequence[str], joint: str) -> int:
    if joint in names:
        return list(names).index(joint)
    return 0


def _value(values: Sequence[float], index: int) -> float:
    return float(values[index]) if len(values) > index else math.nan


def _float_array(values: List[float]) -> np.ndarray:
    return np.asarray(values, dtype=np.float64)


class _JointStateCollector:
    def __init__(self, joint: str) -> None:
        self.joint = joint
        self.rows: List[Tuple[float, float, float, float, float]] = []

    def add(self, msg, receipt_s: float) -> None:
        i = _joint_index(msg.name, self.joint)
        self.rows.append((_stamp_s(msg.header.stamp), receipt_s, _value(msg.position, i),
                          _value(msg.velocity, i), _value(msg.effort, i)))

    def result(self) -> JointStateSeries:
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, 5)
        return JointStateSeries(a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy(),
                                a[:, 4].copy())


def read_bag(path: PathLike, *, joint: str = "ballscrew") -> BagData:
    """Read the analysis topics of one bag into NumPy arrays.

    Parameters
    ----------
    path : path
        rosbag2 directory (any storage rosbags reads; the recorder writes MCAP).
    joint : str
        Joint name to pick from JointState messages (the first joint if absent).

    Returns
    -------
    BagData
        ``joint_states`` (encoder position [m], velocity [m/s], motor force [N]),
        ``true_state`` (true position, velocity, friction force), ``current_command`` [A],
        ``reference`` [m], ``reference_velocity`` [m/s], ``controller_state`` (fields by
        name), ``clock`` (receipt time and clock value [s]), the last ``/hls/design`` JSON
        (parsed, and as text), and the metadata with message counts.

    Raises
    ------
    BagError
        Not a readable bag; a controller_state row whose length does not match its label;
        an unreadable message.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    metadata = read_bag_metadata(path)
    joints = {JOINT_STATES_TOPIC: _JointStateCollector(joint),
              TRUE_STATE_TOPIC: _JointStateCollector(joint)}
    scalars: Dict[str, Tuple[List[float], List[float]]] = {
        CURRENT_COMMAND_TOPIC: ([], []), REFERENCE_TOPIC: ([], []),
        REFERENCE_VELOCITY_TOPIC: ([], []), CLOCK_TOPIC: ([], [])}
    state_rows: List[List[float]] = []
    state_receipt: List[float] = []
    state_names: Optional[List[str]] = None
    design_texts: List[str] = []
    wanted = set(joints) | set(scalars) | {CONTROLLER_STATE_TOPIC, DESIGN_TOPIC}
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in wanted]
            for conn, timestamp, raw in reader.messages(connections=conns):
                receipt_s = timestamp / _NS_PER_S
                msg = reader.deserialize(raw, conn.msgtype)
                topic = conn.topic
                if topic in joints:
                    joints[topic].add(msg, receipt_s)
                elif topic == CLOCK_TOPIC:
                    scalars[topic][0].append(receipt_s)
                    scalars[topic][1].append(_stamp_s(msg.clock))
                elif topic in scalars:
                    scalars[topic][0].append(receipt_s)
                    scalars[topic][1].append(float(msg.data))
                elif topic == CONTROLLER_STATE_TOPIC:
                    label = msg.layout.dim[0].label if msg.layout.dim else ""
                    names = [n.strip() for n in label.split("|")] if label else []
                    if state_names is None:
                        if not names or len(set(names)) != len(names) or not all(names):
                            raise BagError(f"{path}: {topic} label {label!r} does not name "
                                           "its fields uniquely")
                        state_names = names
                    elif names and names != state_names:
                        raise BagError(f"{path}: {topic} changes its field label mid-bag "
                                       f"from {state_names} to {names}")
                    row = [float(v) for v in msg.data]
                    if len(row) != len(state_names):
                        raise BagError(f"{path}: {topic} row has {len(row)} values for "
                                       f"{len(state_names)} fields {state_names}")
                    state_rows.append(row)
                    state_receipt.append(receipt_s)
                elif topic == DESIGN_TOPIC:
                    design_texts.append(str(msg.data))
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - a corrupt message surfaces as many error types
        raise BagError(f"bag {str(path)!r}: error while reading messages: {err!r}") from err

    present = set(metadata.message_counts)

    def scalar(topic: str) -> Optional[ScalarSeries]:
        if topic not in present:
            return None
        receipt, data = scalars[topic]
        return ScalarSeries(_float_array(receipt), _float_array(data))

    controller_state = None
    if CONTROLLER_STATE_TOPIC in present:
        rows = np.asarray(state_rows, dtype=np.float64).reshape(len(state_rows), len(state_names or []))
        controller_state = ControllerStateSeries(
            _float_array(state_receipt),
            {name: rows[:, i].copy() for i, name in enumerate(state_names or [])})
    design = None
    if design_texts:
        try:
            parsed = json.loads(design_texts[-1])
            design = parsed if isinstance(parsed, dict) else {"value": parsed}
        except json.JSONDecodeError:
            design = None
    return BagData(
        metadata=metadata,
        joint_states=joints[JOINT_STATES_TOPIC].result() if JOINT_STATES_TOPIC in present else None,
        true_state=joints[TRUE_STATE_TOPIC].result() if TRUE_STATE_TOPIC in present else None,
        current_command=scalar(CURRENT_COMMAND_TOPIC),
        reference=scalar(REFERENCE_TOPIC),
        reference_velocity=scalar(REFERENCE_VELOCITY_TOPIC),
        controller_state=controller_state,
        clock=scalar(CLOCK_TOPIC),
        design=design,
        design_json=design_texts[-1] if design_texts else None,
        design_count=len(design_texts))


def read_string_topic(path: PathLike, topic: str) -> List[Tuple[float, str]]:
    """``(bag time [s], text)`` of every std_msgs/String message on ``topic``, in bag order."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    try:
        with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:  # rosbags reads every connection when given none
                return []
            return [(timestamp / _NS_PER_S, str(reader.deserialize(raw, conn.msgtype).data))
                    for conn, timestamp, raw in reader.messages(connections=conns)]
    except AnyReaderError as err:
        raise BagError(f"bag {str(path)!r} cannot be read: {err}") from None
