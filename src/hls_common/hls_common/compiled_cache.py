"""Where numba keeps the suite's compiled kernels: one directory per version of their sources.

numba's cache (``cache=True``) judges a cached function by its own source file only. A kernel
that inlines functions of other modules (the closed loop inlines the plant's period and the
controller's update; the compiled drive loop inlines the hybrid integrator) would keep its old
machine code when only one of those modules changed, and run it without a word. So the
suite's kernels are cached under a directory named after a hash of every module of its
packages that uses numba: any change to any of them starts a fresh cache, and a cache never
outlives the code it was compiled from.

:func:`use_versioned_cache` runs when :mod:`hls_common` is first imported, before any kernel
module is (each of them imports ``hls_common``), unless ``NUMBA_CACHE_DIR`` is set already,
which then wins. The directories live under ``$HLS_NUMBA_CACHE_ROOT``, else the environment's
``var/cache/hls-numba`` (the venv's: ``make clean`` removes them), else
``~/.cache/hls-numba``; version directories unused for a week are removed.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Iterable, List, Optional

__all__ = ["KERNEL_PACKAGES", "kernel_sources", "sources_digest", "use_versioned_cache"]

#: The packages that hold compiled kernels (modules that import numba).
KERNEL_PACKAGES = ("hls_common", "ballscrew_sim", "hls_controller", "hls_tools", "hls_canopen")
#: Version directories unused for this long are removed [s].
STALE_AFTER_S = 7 * 24 * 3600.0

_configured: Optional[Path] = None


def kernel_sources(packages: Iterable[str] = KERNEL_PACKAGES) -> List[Path]:
    """The ``.py`` files of ``packages`` that mention numba, sorted (packages not installed are
    skipped; nothing is imported)."""
    found: List[Path] = []
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        for location in spec.submodule_search_locations:
            for path in sorted(Path(location).rglob("*.py")):
                if b"numba" in path.read_bytes():
                    found.append(path)
    return sorted(found)


def sources_digest(paths: Iterable[Path]) -> str:
    """16 hex digits of the SHA-256 of the files' names and contents."""
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _root() -> Path:
    explicit = os.environ.get("HLS_NUMBA_CACHE_ROOT")
    if explicit:
        return Path(explicit)
    prefix = Path(sys.prefix) / "var" / "cache" / "hls-numba"
    try:
        prefix.mkdir(parents=True, exist_ok=True)
        if os.access(prefix, os.W_OK):
            return prefix
    except OSError:
        pass
    return Path.home() / ".cache" / "hls-numba"


def _prune(root: Path, keep: Path) -> None:
    now = time.time()
    for entry in root.iterdir():
        try:
            if entry != keep and entry.is_dir() and now - entry.stat().st_mtime > STALE_AFTER_S:
                shutil.rmtree(entry, ignore_errors=True)
        except OSError:
            pass


def use_versioned_cache() -> Optional[Path]:
    """Point numba's cache at the directory of the kernels' current sources; returns it (None
    when ``NUMBA_CACHE_DIR`` was set by the environment). Runs once per process."""
    global _configured
    if _configured is not None:
        return _configured
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    root = _root()
    directory = root / sources_digest(kernel_sources())
    try:
        directory.mkdir(parents=True, exist_ok=True)
        os.utime(directory)  # in use: not pruned
        _prune(root, directory)
    except OSError:
        return None  # numba falls back to its own default (__pycache__)
    # numba reads NUMBA_CACHE_DIR when it is imported, and config.CACHE_DIR when a function
    # with cache=True is decorated: both, so that the order of imports does not matter.
    os.environ["NUMBA_CACHE_DIR"] = str(directory)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = str(directory)
    _configured = directory
    return directory
