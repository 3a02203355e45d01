"""Writing rosbag2 bags (MCAP storage, metadata v9) whose completed chunks reach the disk.

:class:`BagWriter` wraps ``rosbags.rosbag2.Writer`` and closes MCAP chunks early (by size and
on :meth:`BagWriter.flush`) so that a recorder killed with SIGKILL leaves every completed
chunk on disk, for :func:`hls_tools.bag.recovery.recover_bag`.

A full disk does not leave a broken bag: the writer keeps a reserve file of
:func:`reserve_bytes` next to the MCAP file, writes the file unbuffered (every write reaches
the OS whole or fails), and when a write fails with ENOSPC it takes the partial record back
(truncates the file to where it was) and raises :class:`~hls_tools.bag.errors.BagDiskFull`.
Its :meth:`~BagWriter.close` then frees the reserve first, so the pending chunk, the MCAP
summary and ``metadata.yaml`` fit: the bag is complete and readable up to the last message
written.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Sequence, Union

import numpy as np

from .definitions import MessageDefinitionInfo, message_definition
from .errors import RECOVER_HINT, BagDiskFull, BagError

__all__ = [
    "BagWriter",
    "DEFAULT_CHUNK_SIZE_BYTES",
    "MIN_CHUNK_SIZE_BYTES",
    "MAX_CHUNK_SIZE_BYTES",
    "RESERVE_NAME",
    "reserve_bytes",
    "free_bytes",
    "DISK_FULL_ERRNOS",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Default MCAP chunk size [bytes]: small enough that a SIGKILL loses little, large enough
#: that the per-chunk index stays a small fraction of the file.
DEFAULT_CHUNK_SIZE_BYTES = 256 * 1024
MIN_CHUNK_SIZE_BYTES = 1024
#: rosbags' MCAP writer closes a chunk by itself once it exceeds 1 MiB.
MAX_CHUNK_SIZE_BYTES = 2**20
#: The file in the bag directory that holds the space the close needs, freed at the close.
RESERVE_NAME = ".hls_close_reserve"
#: A write failed because the disk (or the user's quota) is full.
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)


def reserve_bytes(chunk_size_bytes: int) -> int:
    """The space a bag keeps in reserve for its close [bytes]: the pending chunk (at most
    rosbags' 1 MiB bound), its message index, the MCAP summary (every schema and channel
    again, one index entry per chunk) and ``metadata.yaml``; 1 MiB beyond two chunks."""
    return 2 * int(chunk_size_bytes) + 2**20


def free_bytes(path: PathLike) -> int:
    """Free space for an unprivileged writer on the file system of ``path`` (or of its
    nearest existing parent) [bytes]."""
    path = Path(path)
    while not path.exists() and path != path.parent:
        path = path.parent
    stat = os.statvfs(path)
    return stat.f_bavail * stat.f_frsize


class _FileSink:
    """The MCAP file, unbuffered: a write reaches the OS whole or raises, the offset is
    known, and a failed write can be taken back (:meth:`truncate`)."""

    def __init__(self, path: Path, offset: int) -> None:
        self._fd = os.open(path, os.O_WRONLY)
        os.lseek(self._fd, offset, os.SEEK_SET)
        self._offset = offset

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:  # a regular file may take a write in parts as the disk fills
            written = os.write(self._fd, view)
            view = view[written:]
            self._offset += written
        return total

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        pass  # nothing is buffered here

    def truncate(self, offset: int) -> None:
        os.ftruncate(self._fd, offset)
        os.lseek(self._fd, offset, os.SEEK_SET)
        self._offset = offset

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


def _check_chunk_size(chunk_size_bytes: Any) -> int:
    if isinstance(chunk_size_bytes, bool) or not isinstance(chunk_size_bytes, (int, np.integer)):
        raise BagError(f"chunk_size_bytes must be an integer, got {chunk_size_bytes!r}")
    if not MIN_CHUNK_SIZE_BYTES <= int(chunk_size_bytes) <= MAX_CHUNK_SIZE_BYTES:
        raise BagError(
            f"chunk_size_bytes must be in [{MIN_CHUNK_SIZE_BYTES}, "
            f"{MAX_CHUNK_SIZE_BYTES}] (rosbags closes chunks at 1 MiB itself), "
            f"got {chunk_size_bytes}"
        )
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

    def __init__(
        self, path: PathLike, *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES, typestore=None
    ) -> None:
        self.path = Path(path)
        self.chunk_size_bytes = _check_chunk_size(chunk_size_bytes)
        if self.path.exists():
            raise BagError(
                f"bag_path {str(self.path)!r} exists already; refusing to overwrite "
                "a bag (choose a new path or remove the old one)"
            )
        self._typestore = typestore
        self._writer = None
        self._storage = None
        self._connections: Dict[str, Any] = {}
        self._definitions: Dict[str, MessageDefinitionInfo] = {}
        self.chunks_written = 0
        self._sink: Optional[_FileSink] = None
        #: Set when a write failed for lack of space: nothing more is written.
        self.disk_full: Optional[BagDiskFull] = None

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
        self._storage = storage = writer.storage
        storage.bio.flush()  # the MCAP header, so even an immediate kill leaves MCAP
        offset = storage.bio.tell()
        storage.bio.close()
        self._sink = storage.bio = _FileSink(storage.path, offset)
        reserve = self.path / RESERVE_NAME
        try:
            fd = os.open(reserve, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            try:
                os.posix_fallocate(fd, 0, reserve_bytes(self.chunk_size_bytes))
            finally:
                os.close(fd)
        except OSError as err:
            free = free_bytes(self.path)
            writer.abort()
            self._writer = self._storage = self._sink = None
            shutil.rmtree(self.path, ignore_errors=True)  # ours, and empty: no bag is lost
            raise BagError(
                f"bag_path {str(self.path)!r}: cannot keep the "
                f"{reserve_bytes(self.chunk_size_bytes)} bytes a bag reserves for its "
                f"close ({err.strerror}; {free} bytes free)"
            ) from None
        return self

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def _require_open(self) -> None:
        if self._writer is None:
            raise BagError(f"bag {str(self.path)!r} is not open")

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and ``metadata.yaml``. Idempotent.

        The reserve is freed first, so this fits after a :class:`BagDiskFull` too.

        Raises
        ------
        BagDiskFull
            Not even the close fitted: the file is cut back to its last complete chunk and
            has no summary or ``metadata.yaml`` (``hls recover`` rebuilds it).
        """
        if self._writer is None:
            return
        writer = self._writer
        self._release_reserve()
        mark = self._sink.tell()
        try:
            writer.close()
        except OSError as err:
            if err.errno not in DISK_FULL_ERRNOS:
                raise
            if writer.storage is not None:  # the MCAP close failed: back to the last chunk
                self._sink.truncate(mark)
                writer.abort()
            self._writer = self._storage = None
            raise BagDiskFull(
                f"bag {str(self.path)!r}: the disk is full even for the close "
                f"({free_bytes(self.path)} bytes free): it holds every chunk up to the last "
                f"one written, without its summary; {RECOVER_HINT.format(path=self.path)}",
                str(self.path),
                free_bytes(self.path),
                closed=False,
            ) from None
        self._writer = self._storage = None

    def _release_reserve(self) -> None:
        try:
            (self.path / RESERVE_NAME).unlink()
        except FileNotFoundError:
            pass

    def _disk_full(self, err: OSError, mark: int) -> BagDiskFull:
        """Take back the partial write after ``mark``; remember and return the error."""
        self._sink.truncate(mark)
        free = free_bytes(self.path)
        self.disk_full = BagDiskFull(
            f"bag {str(self.path)!r}: disk full ({err.strerror}; {free} bytes free on its file "
            f"system): nothing more is written",
            str(self.path),
            free,
        )
        return self.disk_full

    def _guarded(self, action: Callable[[], Any]) -> Any:
        """``action()``, a write to the file; a full disk raises :class:`BagDiskFull`."""
        if self.disk_full is not None:
            raise self.disk_full
        mark = self._sink.tell()
        try:
            return action()
        except OSError as err:
            if err.errno not in DISK_FULL_ERRNOS:
                raise
            raise self._disk_full(err, mark) from None

    def __enter__(self) -> "BagWriter":
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- topics --------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        offered_qos: Sequence[Any] = (),
        definition: Optional[MessageDefinitionInfo] = None,
    ):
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
            topic,
            info.msgtype,
            msgdef=info.msgdef,
            rihs01=info.rihs01,
            offered_qos_profiles=list(offered_qos),
        )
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
        if self.disk_full is not None:
            raise self.disk_full
        mark = self._sink.tell()
        try:
            # A message goes into the pending chunk in memory; the file is written only when
            # a chunk is closed (here, or by rosbags itself beyond 1 MiB).
            self._writer.write(connection, timestamp_ns, data)
            if self._storage.chunk.bio.tell() >= self.chunk_size_bytes:
                self._close_chunk()
        except OSError as err:
            if err.errno not in DISK_FULL_ERRNOS:
                raise
            # rosbags resets its pending chunk only once the chunk is written: the message
            # is still there, and the close writes it with the rest.
            raise self._disk_full(err, mark) from None

    def _close_chunk(self) -> None:
        self._storage.close_chunk()
        self.chunks_written += 1

    def flush(self) -> bool:
        """Close the pending chunk (if it holds anything) and hand it to the OS.

        Returns
        -------
        bool
            True when a chunk was written.

        Raises
        ------
        BagDiskFull
            The disk is full (the chunk stays pending, for the close).
        """
        if self._writer is None or not self._storage.chunk.bio.tell():
            return False
        self._guarded(self._close_chunk)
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
            raise BagError(
                f"custom_data {key!r}: keys and values must be strings, "
                f"got {type(key).__name__} and {type(value).__name__}"
            )
        self._writer.set_custom_data(key, value)
