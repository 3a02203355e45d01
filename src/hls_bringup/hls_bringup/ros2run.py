"""Resolve a package's executable the way ``ros2 run`` does, without ros2cli.

``ros2 run PKG EXE`` finds the package's install prefix through the ament resource index
(:mod:`hls_common.ament`) and then runs ``<prefix>/lib/PKG/EXE``. The project's virtual
environment is laid out as an ament prefix too (see the Makefile), so the same lookup
serves a colcon install on a Jazzy machine and the venv on a machine without ROS.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Sequence

from hls_common.errors import HlsError
from hls_common import ament

__all__ = ["ExecutableNotFound", "package_prefix", "package_executables", "resolve_executable"]


class ExecutableNotFound(HlsError, LookupError):
    """The package or its executable is not installed in any ament prefix."""


def package_prefix(package: str, prefixes: Optional[Sequence[Path]] = None) -> Path:
    """Install prefix of ``package`` (:func:`hls_common.ament.package_prefix`)."""
    try:
        return ament.package_prefix(package, prefixes)
    except ament.PackageNotFound as exc:
        raise ExecutableNotFound(str(exc)) from None


def package_executables(package: str, prefixes: Optional[Sequence[Path]] = None) -> List[str]:
    """Names of the executables in ``<prefix>/lib/<package>/``, as ``ros2 pkg executables`` lists them."""
    lib = package_prefix(package, prefixes) / "lib" / package
    if not lib.is_dir():
        return []
    return sorted(p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK))


def resolve_executable(package: str, executable: str, prefixes: Optional[Sequence[Path]] = None) -> Path:
    """Path of ``<prefix>/lib/<package>/<executable>``; raises :class:`ExecutableNotFound`."""
    path = package_prefix(package, prefixes) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        known = ", ".join(package_executables(package, prefixes)) or "none"
        raise ExecutableNotFound(
            f"no executable {executable!r} in package {package!r} "
            f"(looked for {path}; the package has: {known})"
        )
    return path
