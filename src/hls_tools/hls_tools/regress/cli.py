"""``hls regress BASELINE CANDIDATE``: fail when a run moved a metric past its tolerance.

Exit status: 0 when every metric (and signal, with ``--signals``) is within its tolerance, 1
on any regression (the table and the last lines name each one), 2 when the inputs cannot be
compared (a path with no run, a tolerances file with a bad entry: the message names it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from hls_common.errors import HlsError

from ..report import add_metric_options, metric_options
from .comparison import compare
from .tolerances import default_tolerances_path

__all__ = ["main"]


#: The on/off flags: flag, help.
_SWITCHES = (
    (
        "--signals",
        "also compare the traces the tolerances' signals: section names (position, "
        "current, ...), aligned by stamp",
    ),
    ("--failures-only", "print only the rows that are not ok"),
    ("--default-tolerances", "print the shipped tolerances file (to copy and edit) and exit"),
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hls regress",
        description="Compare runs with their baselines, metric by metric (every metric of "
        "metrics.json), within the tolerances of a YAML file; exit 1 on a "
        "regression. BASELINE and CANDIDATE are each a bag, a run directory "
        "(hls run --out), a directory with a metrics.json (hls report --out), or a "
        "directory of such runs (paired by run name).",
    )
    parser.add_argument("baseline", nargs="?", type=Path, metavar="BASELINE")
    parser.add_argument("candidate", nargs="?", type=Path, metavar="CANDIDATE")
    parser.add_argument(
        "--tolerances",
        type=Path,
        default=None,
        metavar="FILE.yaml",
        help="per-metric bounds and directions (default: the shipped ones; --default-tolerances prints them)",
    )
    parser.add_argument(
        "--junit",
        type=Path,
        default=None,
        metavar="FILE.xml",
        help="also write the verdicts as JUnit XML, for CI systems",
    )
    parser.add_argument(
        "--plots",
        type=Path,
        default=None,
        metavar="DIR",
        help="draw each run's traces over its baseline's into DIR/<run>.png (both need bags)",
    )
    for flag, help_ in _SWITCHES:
        parser.add_argument(flag, action="store_true", help=help_)
    add_metric_options(parser)  # the metrics' options, as for hls report
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """``hls regress``; returns 0 (passed), 1 (regressed) or 2 (not comparable)."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.default_tolerances:
        sys.stdout.write(default_tolerances_path().read_text())
        return 0
    if args.baseline is None or args.candidate is None:
        parser.print_usage(sys.stderr)
        print("hls regress: error: BASELINE and CANDIDATE are required", file=sys.stderr)
        return 2
    options = metric_options(args)
    try:
        regression = compare(
            args.baseline,
            args.candidate,
            args.tolerances,
            signals=args.signals,
            options=options,
            plots=args.plots,
        )
    except HlsError as exc:
        print(f"hls regress: {exc}", file=sys.stderr)
        return 2
    print(regression.table(verbose=not args.failures_only))
    if args.junit is not None:
        print(f"JUnit XML: {regression.write_junit(args.junit)}")
    for run in regression.runs:
        if run.figure is not None:
            print(f"figure: {run.figure}")
    return 0 if regression.passed else 1


if __name__ == "__main__":
    sys.exit(main())
