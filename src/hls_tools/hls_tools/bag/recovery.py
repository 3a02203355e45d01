"""Recovery of a bag whose writer was killed.

rosbag2 writes ``metadata.yaml`` and the MCAP summary/footer only on close. A killed bag
therefore has neither; :func:`recover_bag` rebuilds a complete bag from the chunks that
reached the disk (everything up to the last complete chunk).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Tuple, Union

from .definitions import hash_of_definition
from .errors import BagError

__all__ = ["RecoveryReport", "recover_bag"]

PathLike = Union[str, "os.PathLike[str]"]

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F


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
    return bytes(buf[pos : pos + n]).decode(), pos + n


def _records(buf: memoryview) -> Iterator[Tuple[int, int, memoryview]]:
    """(opcode, offset, body) of every complete record; stops at the first incomplete one."""
    pos = 0
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = _U64.unpack_from(buf, pos + 1)
        end = pos + 9 + length
        if end > len(buf):
            return
        yield op, pos, buf[pos + 9 : end]
        pos = end


@dataclass
class _ScanState:
    schemas: Dict[int, Tuple[str, str, str]] = field(default_factory=dict)
    channels: Dict[int, Tuple[int, str, str, bytes]] = field(default_factory=dict)


def _scan_record(
    op: int, body: memoryview, state: _ScanState, messages: List[Tuple[int, int, bytes]]
) -> None:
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
        state.channels[cid] = (sid, topic, encoding, bytes(body[pos + 4 : pos + 4 + n]))
    elif op == _OP_MESSAGE:
        cid, _seq, log_time, _pub = _MESSAGE_HEAD.unpack_from(body, 0)
        messages.append((cid, log_time, bytes(body[_MESSAGE_HEAD.size :])))


def _chunk_messages(body: memoryview, state: _ScanState) -> List[Tuple[int, int, bytes]]:
    """Schemas/channels into ``state``; messages of one chunk. Raises ValueError if damaged."""
    from rosbags.rosbag2.storage_mcap import decompress

    _start, _end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, pos = _read_string(body, _CHUNK_HEAD.size)
    (compressed_size,) = _U64.unpack_from(body, pos)
    pos += 8
    if pos + compressed_size > len(body):
        raise ValueError("chunk data runs past its record")
    raw = decompress(bytes(body[pos : pos + compressed_size]), compression, size, crc)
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
        raise BagError(
            f"bag {str(path)!r}: expected exactly one .mcap file to recover, found {[f.name for f in files]}"
        )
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
    # A writer stopped before its close leaves its close reserve (hls_tools.bag.writer): the
    # space is what the rebuilt bag needs first.
    (path / ".hls_close_reserve").unlink(missing_ok=True)
    source = _mcap_file(path)
    raw = source.read_bytes()
    if len(raw) < len(_MCAP_MAGIC) and _MCAP_MAGIC.startswith(raw):
        raw = _MCAP_MAGIC  # killed before even the header reached the disk: an empty bag
    if not raw.startswith(_MCAP_MAGIC):
        raise BagError(f"{str(source)!r} does not start with the MCAP magic; not an MCAP file")
    data = memoryview(raw)[len(_MCAP_MAGIC) :]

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
                        raise BagError(
                            f"{str(source)!r}: message on channel {cid} precedes "
                            "its channel or schema record; cannot recover"
                        )
                    sid, topic, encoding, metadata = state.channels[cid]
                    msgtype, _enc, msgdef = state.schemas[sid]
                    conn = writer.add_connection(
                        topic,
                        msgtype,
                        msgdef=msgdef,
                        rihs01=hash_of_definition(msgtype, msgdef),
                        serialization_format=encoding,
                        offered_qos_profiles=get_qos(metadata),
                    )
                    connections[cid] = conn
                writer.write(conn, log_time, payload)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
                messages += 1
        # Topics that were subscribed but never got a message still belong in the bag.
        for cid, (sid, topic, encoding, metadata) in sorted(state.channels.items()):
            if cid not in connections and sid in state.schemas:
                msgtype, _enc, msgdef = state.schemas[sid]
                connections[cid] = writer.add_connection(
                    topic,
                    msgtype,
                    msgdef=msgdef,
                    rihs01=hash_of_definition(msgtype, msgdef),
                    serialization_format=encoding,
                    offered_qos_profiles=get_qos(metadata),
                )
                counts.setdefault(topic, 0)
        writer.set_custom_data(
            "hls.recovered",
            json.dumps(
                {
                    "from": source.name,
                    "chunks": chunks,
                    "messages": messages,
                    "discarded_bytes": len(data) - kept_end,
                }
            ),
        )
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
    return RecoveryReport(
        path=path,
        was_complete=False,
        chunks=chunks,
        messages=messages,
        message_counts=counts,
        discarded_bytes=len(data) - kept_end,
        original=original,
    )
