"""``hls report BAG [BAG...] --out DIR``: the command line, and where bags are found."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from .. import metrics as m
from ..bag import BagError
from .document import write_report
from .pool import default_jobs
from .signals import GENERIC_BAG_NAMES, ReportOptions


def _is_bag(path: Path) -> bool:
    """A rosbag2 directory: ``metadata.yaml``, or storage files of a writer killed before it."""
    return path.is_dir() and (
        (path / "metadata.yaml").is_file() or any(path.glob("*.mcap")) or any(path.glob("*.db3"))
    )


def find_bags(path: Path) -> List[Path]:
    """The bags a command-line path names: a bag, a run directory or a directory of runs.

    Parameters
    ----------
    path : Path
        A rosbag2 directory itself; a run directory holding one (``<run>/bag``, as
        ``hls run --out`` and ``hls demo`` write them); or a directory of runs
        (``runs/latest``: every ``<child>/bag`` or ``<child>`` that is a bag).

    Returns
    -------
    list of Path
        One or more bag directories, run directories in name order.

    Raises
    ------
    BagError
        ``path`` does not exist, or holds no bag at any of these places (the message names
        the path and the places looked at).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(
            f"{str(path)!r} does not exist (expected a bag, a run directory with bag/ or a directory of runs)"
        )
    if _is_bag(path):
        return [path]
    for name in sorted(GENERIC_BAG_NAMES):
        if _is_bag(path / name):
            return [path / name]
    found: List[Path] = []
    if path.is_dir():
        for child in sorted(p for p in path.iterdir() if p.is_dir() and not p.is_symlink()):
            bags = (
                [child]
                if _is_bag(child)
                else [child / n for n in sorted(GENERIC_BAG_NAMES) if _is_bag(child / n)]
            )
            found += bags[:1]
    if not found:
        raise BagError(
            f"no bag in {str(path)!r}: it has no metadata.yaml, no "
            f"{'/, '.join(sorted(GENERIC_BAG_NAMES))}/ subdirectory and no run "
            "directory <run>/bag below it"
        )
    return found


#: The float options of :class:`ReportOptions` on the command line: flag (the field's name
#: with dashes), help. Defaults come from ReportOptions.
_TUNING_OPTIONS = (
    ("--transient-s", "ramp: time after the start left out of the tracking metrics [s]"),
    ("--settling-band", "step: relative settling band (0.02 = ±2%%)"),
    ("--tolerance-m", "step: absolute band for the time to tolerance [m]"),
    ("--steady-state-window-s", "step: averaging window at the end [s] (default: last 10%% of the step)"),
    ("--stop-velocity-m-s", "stick-slip: |v| at or below this is a stop [m/s]"),
    ("--min-dwell-s", "stick-slip: shortest stop that counts [s]"),
    ("--min-frequency-rad-s", "dominant frequency: lowest frequency considered [rad/s]"),
    ("--breakaway-window-s", "current: window after the start searched for the breakaway pulse [s]"),
    ("--encoder-resolution-m", "encoder resolution for the residual error in counts [m]"),
    (
        "--hold-window-s",
        "hold current: window at the end of the final hold [s] (default: the second half of the hold)",
    ),
)


def add_metric_options(parser: argparse.ArgumentParser) -> None:
    """The options of the metrics (:class:`ReportOptions`) as command-line flags
    (``--transient-s``, ...), for ``hls report`` and ``hls regress`` alike."""
    defaults = ReportOptions()
    for flag, help_ in _TUNING_OPTIONS:
        parser.add_argument(
            flag, type=float, default=getattr(defaults, flag[2:].replace("-", "_")), help=help_
        )


def metric_options(args: argparse.Namespace) -> ReportOptions:
    """The :class:`ReportOptions` of flags added by :func:`add_metric_options`."""
    fields = [flag[2:].replace("-", "_") for flag, _ in _TUNING_OPTIONS]
    return ReportOptions(**{field: getattr(args, field) for field in fields})


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hls report",
        description="Metrics (metrics.json per bag), figures and report.md "
        "from rosbag2 bags of the ball-screw graph.",
    )
    parser.add_argument(
        "bags",
        nargs="+",
        type=Path,
        metavar="BAG",
        help="rosbag2 directories, run directories holding bag/ (hls run --out), "
        "or directories of runs (hls demo's runs/latest)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument(
        "--labels",
        nargs="+",
        default=None,
        help="legend labels, one per bag (default: design preset or run name)",
    )
    add_metric_options(parser)
    parser.add_argument(
        "--jobs",
        type=int,
        default=default_jobs(),
        metavar="N",
        help="processes reading bags and drawing figures (default: the CPUs, at most 4; 1: none)",
    )
    parser.add_argument(
        "--design-plots",
        type=Path,
        default=None,
        metavar="DIR",
        help="copy the design figures of a design from DIR (<name>.json of "
        "hls design --json and its --plots directory <name>/, as in "
        "hls demo's design/) when its inputs are those of the bag's",
    )
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """``hls report``; returns 0, or 2 with the reason on stderr."""
    args = _parser().parse_args(argv)
    options = metric_options(args)
    try:
        bags = [bag for path in args.bags for bag in find_bags(path)]
        if args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
        result = write_report(
            bags, args.out, options, args.labels, jobs=args.jobs, design_plots=args.design_plots
        )
    except (BagError, m.MetricError, ValueError) as err:
        print(f"hls report: {err}", file=sys.stderr)
        return 2
    for run_dir, values in result["runs"].items():
        print(f"{run_dir}: {values['label']} ({values['reference_kind']})")
    print(f"report: {result['report']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
