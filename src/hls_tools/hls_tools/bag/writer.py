"""Writing rosbag2 bags (MCAP storage, metadata v9) whose completed chunks reach the disk.

:class:`BagWriter` wraps ``rosbags.rosbag2.Writer`` and closes MCAP chunks early (by size and
on :meth:`BagWriter.flush`) so that a recorder killed with SIGKILL leaves every completed
chunk on disk, for :func:`hls_tools.bag.recovery.recover_bag`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from .definitions import MessageDefinitionInfo, message_definition
from .errors import BagError

__all__ = ["BagWriter", "DEFAULT_CHUNK_SIZE_BYTES", "MIN_CHUNK_SIZE_BYTES", "MAX_CHUNK_SIZE_BYTES"]

PathLike = Union[str, "os.PathLike[str]"]

#: Default MCAP chunk size [bytes]: small enough that a SIGKILL loses little, large enough
#: that the per-chunk index stays a small fraction of the file.
DEFAULT_CHUNK_SIZE_BYTES = 256 * 1024
MIN_CHUNK_SIZE_BYTES = 1024
#: rosbags' MCAP writer closes a chunk by itself once it exceeds 1 MiB.
MAX_CHUNK_SIZE_BYTES = 2 ** 20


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
