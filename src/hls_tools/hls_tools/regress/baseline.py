"""Writing a baseline: a run directory that ``hls regress`` compares later runs with.

A baseline holds what ``hls run --out`` wrote that describes the run: ``bag/`` (the
comparison is made from it), ``run.json`` (steps, counts, the nodes' parameters; wall-clock
times and paths of the machine dropped) and ``params/`` (the params files of the run), and
``metrics.json`` (the run's metrics as computed when it was written, for people; a
comparison recomputes them from the bag). The logs are left out. An old baseline is
replaced only once the new one is complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any, Dict, Union

from ..report import ReportOptions
from .errors import RegressError
from .runs import find_runs, load_run

__all__ = ["write_baseline", "RUN_JSON_KEYS"]

#: What a baseline's ``run.json`` keeps of the runner's summary.
RUN_JSON_KEYS = (
    "case",
    "scenario",
    "duration_s",
    "axes",
    "steps",
    "sim_time_s",
    "recorded_counts",
    "parameters",
    "warnings",
)

PathLike = Union[str, Path]


def write_baseline(run: PathLike, baseline: PathLike, options: ReportOptions = ReportOptions()) -> Path:
    """Make ``baseline`` a copy of the run ``run`` (a run directory or a bag).

    Parameters
    ----------
    run : path
        ``hls run --out`` directory (holding ``bag/``), or a bag.
    baseline : path
        The baseline directory to write (replaced if it exists).
    options : ReportOptions
        Options of the ``metrics.json`` written with it.

    Returns
    -------
    Path
        ``baseline``.

    Raises
    ------
    RegressError
        ``run`` is not one run with a bag.
    """
    run, baseline = Path(run), Path(baseline)
    many, sources = find_runs(run)
    bags = {source.bag for source in sources}
    if many or None in bags or len(bags) != 1:
        raise RegressError(
            f"{str(run)!r} is not one run with a bag (a baseline is made of a "
            "run directory of hls run, or a bag)"
        )
    bag = bags.pop()
    run_dir = bag.parent if bag.parent == run else None
    baseline.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{baseline.name}.", dir=baseline.parent))
    try:
        shutil.copytree(bag, staging / "bag")
        if run_dir is not None and (run_dir / "params").is_dir():
            shutil.copytree(run_dir / "params", staging / "params")
        if run_dir is not None and (run_dir / "run.json").is_file():
            summary = json.loads((run_dir / "run.json").read_text())
            kept: Dict[str, Any] = {k: summary[k] for k in RUN_JSON_KEYS if k in summary}
            (staging / "run.json").write_text(json.dumps(kept, indent=2))
        if len(sources) == 1:
            values = load_run(sources[0], options).values
            values["bag"] = "bag"
            (staging / "metrics.json").write_text(json.dumps(values, indent=2, allow_nan=False))
        if baseline.exists():
            old = baseline.with_name(f".{baseline.name}.old")
            if old.exists():
                shutil.rmtree(old)
            baseline.rename(old)
            staging.rename(baseline)
            shutil.rmtree(old)
        else:
            staging.rename(baseline)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return baseline
