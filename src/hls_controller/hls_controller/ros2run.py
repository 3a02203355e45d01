"""Resolve a package's executable the way ``ros2 run`` does, without ros2cli.

``ros2 run PKG EXE`` finds the package's install prefix through the ament resource index
(``<prefix>/share/ament_index/resource_index/packages/PKG`` on ``AMENT_PREFIX_PATH``) and
then runs ``<prefix>/lib/PKG/EXE``. The project's virtual environment is laid out as an
ament prefix too (see the Makefile), so the same lookup serves a colcon install on a Jazzy
machine and the venv on a machine without ROS.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List, Optional, Sequence

__all__ = ["ExecutableNotFound", "ament_prefixes", "package_prefix", "package_executables",
           "resolve_executable"]

_MARKER = Path("share", "ament_index", "resource_index", "packages")


class ExecutableNotFound(LookupError):
    """The package or its executable is not installed in any ament prefix."""


def ament_prefixes(extra: Sequence[str] = ()) -> List[Path]:
    """Prefixes searched, in order: ``AMENT_PREFIX_PATH``, then ``extra``, then ``sys.prefix``."""
    env = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    seen: List[Path] = []
    for prefix in [*env, *extra, sys.prefix]:
        path = Path(prefix)
        if path not in seen:
            seen.append(path)
    return seen


def package_prefix(package: str, prefixes: Optional[Sequence[Path]] = None) -> Path:
    """Install prefix of ``package`` (the first prefix whose ament index lists it)."""
    for prefix in prefixes if prefixes is not None else ament_prefixes():
        if (prefix / _MARKER / package).is_file():
            return prefix
    raise ExecutableNotFound(
        f"package {package!r} not found in the ament index of any prefix "
        f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}, sys.prefix={sys.prefix!r})")


def package_executables(package: str, prefixes: Optional[Sequence[Path]] = None) -> List[str]:
    """Names of the executables in ``<prefix>/lib/<package>/``, as ``ros2 pkg executables`` lists them."""
    lib = package_prefix(package, prefixes) / "lib" / package
    if not lib.is_dir():
        return []
    return sorted(p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK))


def resolve_executable(package: str, executable: str,
                       prefixes: Optional[Sequence[Path]] = None) -> Path:
    """Path of ``<prefix>/lib/<package>/<executable>``; raises :class:`ExecutableNotFound`."""
    path = package_prefix(package, prefixes) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        known = ", ".join(package_executables(package, prefixes)) or "none"
        raise ExecutableNotFound(f"no executable {executable!r} in package {package!r} "
                                 f"(looked for {path}; the package has: {known})")
    return path
