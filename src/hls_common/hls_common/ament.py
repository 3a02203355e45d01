"""Where an installed package's files are: the ament resource index, without ros2cli.

``ros2 run PKG EXE`` and ``get_package_share_directory`` find a package's install prefix
through the ament resource index (``<prefix>/share/ament_index/resource_index/packages/PKG``
on ``AMENT_PREFIX_PATH``). The project's virtual environment is laid out as an ament prefix
too (see the Makefile), so the same lookup serves a colcon install on a Jazzy machine and
the venv on a machine without ROS. ``sys.prefix`` is searched after ``AMENT_PREFIX_PATH``
because a venv is used without sourcing any setup script.

This is the one lookup of a package's ``config/`` files: every node takes its defaults
from ``share/<package>/config/<node>.yaml`` found here.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from typing import List, Optional, Sequence

from .errors import HlsError

__all__ = ["PackageNotFound", "ament_prefixes", "package_prefix", "package_share", "package_config"]

_MARKER = Path("share", "ament_index", "resource_index", "packages")


class PackageNotFound(HlsError, LookupError):
    """The package, or the file asked for, is not installed in any ament prefix."""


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
    """Install prefix of ``package``: the first prefix whose ament index lists it.

    Raises
    ------
    PackageNotFound
        No prefix lists the package.
    """
    for prefix in prefixes if prefixes is not None else ament_prefixes():
        if (prefix / _MARKER / package).is_file():
            return prefix
    raise PackageNotFound(
        f"package {package!r} not found in the ament index of any prefix "
        f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}, sys.prefix={sys.prefix!r})"
    )


def package_share(package: str) -> Path:
    """``<prefix>/share/<package>`` of an installed package (:class:`PackageNotFound` if none)."""
    return package_prefix(package) / "share" / package


def _source_config(package: str) -> Optional[Path]:
    """``config/`` next to the package's sources, found without importing the package."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin:
        return None
    return Path(spec.origin).resolve().parents[1] / "config"


def package_config(package: str, filename: str) -> Path:
    """A package's ``config/<filename>``.

    The ament share directory when the package is installed in an ament prefix (a colcon
    install, or the project venv), else the ``config/`` directory next to its sources (a
    checkout on ``PYTHONPATH``). The package is not imported.

    Raises
    ------
    PackageNotFound
        Neither place holds the file.
    """
    candidates = []
    try:
        candidates.append(package_share(package) / "config" / filename)
    except PackageNotFound:
        pass
    source = _source_config(package)
    if source is not None:
        candidates.append(source / filename)
    for path in candidates:
        if path.is_file():
            return path
    raise PackageNotFound(
        f"config/{filename} of package {package!r} not found "
        f"(looked in: {', '.join(map(str, candidates)) or 'no install or source'})"
    )
