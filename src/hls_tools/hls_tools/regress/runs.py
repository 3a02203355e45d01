"""What a command-line path names for ``hls regress``: one run, or a directory of runs.

A run is

* a bag (a rosbag2 directory), or a run directory holding one (``hls run --out DIR``:
  ``DIR/bag``); a bag of several axes (``hls run --axes x,y``) is one run per axis, named
  ``<run>_x``, ``<run>_y`` as ``hls report`` names them;
* a directory holding a ``metrics.json`` and no bag (a run directory of ``hls report
  --out``): its metrics as they were written.

A directory of runs holds such runs as subdirectories (``runs/latest``, a directory of
baselines, an ``hls report --out`` directory); the others are left alone. A run with a bag
is compared by its bag: both sides' metrics are computed here, by the same code and with
the same options, so a regression is one of the closed loop and never of a metric's
definition. A run with only ``metrics.json`` is compared as written, and only against
metrics of the same options.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from ..bag import BagError, bag_namespaces, read_bag_metadata
from ..metrics import MetricError
from ..report import GENERIC_BAG_NAMES, ReportOptions, analyse_bag, find_bags
from .errors import RegressError

__all__ = ["RunSource", "LoadedRun", "find_runs", "load_run"]

METRICS_FILE = "metrics.json"


@dataclass(frozen=True)
class RunSource:
    """One run that a path names.

    Attributes
    ----------
    name : str
        The run's name (``case2_step``, ``run1_x``): what runs are paired by.
    bag : Path or None
        Its bag, if it has one.
    namespace : str or None
        Its axis in a bag of several (None: the bag's only axis).
    metrics_file : Path or None
        Its ``metrics.json`` when it has no bag.
    """

    name: str
    bag: Optional[Path] = None
    namespace: Optional[str] = None
    metrics_file: Optional[Path] = None

    @property
    def path(self) -> Path:
        return self.bag if self.bag is not None else self.metrics_file.parent


@dataclass(frozen=True)
class LoadedRun:
    """A run's metrics (the ``metrics.json`` content) and, from a bag, its signals."""

    source: RunSource
    values: Dict[str, Any]
    signals: Any = None  # hls_tools.report.RunSignals


def _bag_name(bag: Path) -> str:
    bag = bag.resolve()
    return bag.parent.name if bag.name in GENERIC_BAG_NAMES and bag.parent.name else bag.name


def _bag_runs(bag: Path) -> List[RunSource]:
    try:
        axes = bag_namespaces(read_bag_metadata(bag))
    except BagError as exc:
        raise RegressError(str(exc)) from exc
    name = _bag_name(bag)
    if len(axes) <= 1:
        return [RunSource(name, bag=bag, namespace=axes[0] if axes else None)]
    return [RunSource(f"{name}{axis.replace('/', '_')}", bag=bag, namespace=axis) for axis in axes]


def _metrics_run(directory: Path) -> RunSource:
    path = directory / METRICS_FILE
    try:
        name = json.loads(path.read_text()).get("run") or directory.name
    except (OSError, ValueError, AttributeError) as exc:
        raise RegressError(f"{str(path)!r} is not a metrics.json of hls report: {exc}") from exc
    return RunSource(str(name), metrics_file=path)


def _single(path: Path) -> Optional[List[RunSource]]:
    """The runs of ``path`` if it is one run (a bag, a run directory, a metrics.json
    directory), else None."""
    try:
        bags = find_bags(path)
    except BagError:
        bags = []
    if len(bags) == 1 and (bags[0] == path or bags[0].parent == path):
        return _bag_runs(bags[0])
    if (path / METRICS_FILE).is_file():
        return [_metrics_run(path)]
    return None


def find_runs(path: Path) -> Tuple[bool, List[RunSource]]:
    """``(is_directory_of_runs, runs)`` of a command-line path (module docstring).

    Raises
    ------
    RegressError
        The path does not exist, or holds no run at any of these places (naming it).
    """
    path = Path(path)
    if not path.exists():
        raise RegressError(
            f"{str(path)!r} does not exist (expected a bag, a run directory, a "
            "directory with metrics.json, or a directory of runs)"
        )
    single = _single(path)
    if single is not None:
        return False, single
    runs: List[RunSource] = []
    if path.is_dir():
        for child in sorted(p for p in path.iterdir() if p.is_dir() and not p.is_symlink()):
            found = _single(child)
            if found is not None:
                runs += found
    if not runs:
        raise RegressError(
            f"no run in {str(path)!r}: no bag, no run directory <run>/bag, no "
            f"{METRICS_FILE} and no directory of runs below it"
        )
    names = [run.name for run in runs]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise RegressError(f"{str(path)!r} holds several runs named {', '.join(twice)}")
    return True, runs


def load_run(source: RunSource, options: ReportOptions, signals: bool = False) -> LoadedRun:
    """The metrics of a run: computed from its bag (with ``options``), or read from its
    ``metrics.json`` (which must have been computed with ``options``).

    Raises
    ------
    RegressError
        The bag cannot be analysed, the file cannot be read, its options differ, or
        ``signals`` are asked of a run without a bag.
    """
    if source.bag is not None:
        try:
            analysis = analyse_bag(source.bag, source.namespace, options=options)
        except (BagError, MetricError) as exc:
            raise RegressError(str(exc)) from exc
        return LoadedRun(source, analysis.values, analysis.run if signals else None)
    if signals:
        raise RegressError(
            f"{str(source.path)!r} has no bag, only {METRICS_FILE}: its signals "
            "cannot be compared (drop --signals, or keep the bag)"
        )
    try:
        values = json.loads(source.metrics_file.read_text())
    except (OSError, ValueError) as exc:
        raise RegressError(f"cannot read {str(source.metrics_file)!r}: {exc}") from exc
    written = values.get("options")
    wanted = asdict(options)
    if written != wanted:
        differ = sorted(
            k for k in set(wanted) | set(written or {}) if (written or {}).get(k) != wanted.get(k)
        )
        raise RegressError(
            f"{str(source.metrics_file)!r} was computed with other metric options "
            f"({', '.join(differ)}): compare the bags, or write it again with "
            "hls report and the same options"
        )
    return LoadedRun(source, values)
