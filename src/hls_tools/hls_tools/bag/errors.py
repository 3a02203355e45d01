"""The error of the bag modules."""

from __future__ import annotations

from hls_common.errors import HlsError

__all__ = ["BagError", "BagDiskFull", "RECOVER_HINT"]

#: What to run on a bag that was not closed (a killed writer, a disk that filled at close).
RECOVER_HINT = "rebuild it with `hls recover {path}`"


class BagError(HlsError):
    """A bag that cannot be written, recovered or read as asked; the message names the bag
    path, topic or parameter concerned."""


class BagDiskFull(BagError):
    """The disk under a bag is full: nothing more is written to it.

    Attributes
    ----------
    path : str
        The bag directory.
    free_bytes : int
        Free space on its file system when the write failed [bytes].
    closed : bool
        The bag was closed (summary and ``metadata.yaml`` written for what it holds); false
        when even the close did not fit, and the bag needs ``hls recover``.
    """

    def __init__(self, message: str, path: str, free_bytes: int, closed: bool = False) -> None:
        super().__init__(message)
        self.path, self.free_bytes, self.closed = path, free_bytes, closed
