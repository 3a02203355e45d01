"""``hls commission --params my_axis.yaml --out DIR``: the command line of :mod:`hls_commission.commission`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from hls_common.errors import ParameterError

from .commission import STAGES, commission
from .settings import CLOCKS, load_commission_file

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hls commission",
        description="Identify an axis through its drive (friction passes, a multisine FRF under a "
        "stabilising loop, a model with uncertainties), design for it and check the "
        "design on the measured FRF. Stages: " + ", ".join(STAGES) + ". Writes "
        "identified.yaml (the axis file), design.yaml (design_node parameters), "
        "report.md with figures and measurements.npz. Ctrl-C leaves the drive disabled "
        "and keeps what was measured.",
    )
    parser.add_argument(
        "--params",
        required=True,
        type=Path,
        help="the commissioning file: `axis` (hls_common.axis: drive.plugin, the "
        "envelope, datasheet values and guesses) and optional `commission` "
        "settings (config/commission.yaml of hls_commission)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument(
        "--clock",
        choices=CLOCKS,
        help="override commission.clock: wall (real time) or drive (as fast as a simulated drive goes)",
    )
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``hls commission``; the exit status is 0 (done), 3 (design refused), 2 (envelope
    breach or drive fault), 130 (Ctrl-C), 1 (bad input)."""
    args = build_parser().parse_args(argv)
    try:
        axis, settings = load_commission_file(args.params)
        if args.clock:
            settings = settings.replace({"clock": args.clock})
    except ParameterError as exc:
        print(f"hls commission: {exc}", file=sys.stderr)
        return 1
    return commission(axis, settings, args.out).exit_code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
