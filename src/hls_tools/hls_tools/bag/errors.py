"""The error of the bag modules."""
from __future__ import annotations

from hls_common.errors import HlsError

__all__ = ["BagError"]


class BagError(HlsError):
    """A bag that cannot be written, recovered or read as asked; the message names the bag
    path, topic or parameter concerned."""
