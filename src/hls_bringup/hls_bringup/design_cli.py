"""``hls design``: the loop-shaping design (:mod:`hls_design.cli`), and its verdict over a
friction box.

::

    hls design [--preset P] [--params FILE] [--set NAME=VALUE ...] [--json] [--plots DIR]
               [--friction-box BOX.yaml [--workers N] [--out DIR]]

Without ``--friction-box`` this is ``hls_design``'s command as it is. With it, the design is
printed, then judged over the box (:mod:`hls_tools.sweep.friction_box`): every plant of the box
runs the loop the graph would run, the design with the controller of the case of the same name
as ``--preset`` in ``config/scenarios.yaml`` (``robust``: with its hybrid integrator; no such
case: the controller node's defaults), the box file's ``controller`` section over it. The
verdict says whether the loop hunts anywhere in the box, with its coverage; for a linear loop,
the describing-function screen's confusion matrix against the simulation follows. The runs'
rows go to ``--out`` (``results.parquet``), a temporary directory by default.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional

from hls_common.errors import HlsError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from hls_design.cli import build_parser as design_parser

    parser = design_parser()
    box = parser.add_argument_group("friction box verdict")
    box.add_argument(
        "--friction-box",
        type=Path,
        metavar="BOX.yaml",
        help="judge the design over a box of friction values: does it hunt? "
        "(format: python -c 'import hls_tools.sweep.friction_box as b; help(b)')",
    )
    box.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="LocalCluster processes for the box's runs (default: the core count)",
    )
    box.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the box's runs are kept (default: a temporary directory)",
    )
    box.add_argument("--quiet", action="store_true", help="no progress line")
    return parser


def _base(case: str, design: Dict[str, Any]):
    """The step scenario's flat parameters of ``case`` with ``design`` as the design node's."""
    from hls_tools.sweep.case import DESIGN_NODE

    from .graph import load_scenarios
    from .sweep import base_parameters_for

    known = load_scenarios()["cases"]
    _duration, base = base_parameters_for([])(case if case in known else "case2", "step")
    base[DESIGN_NODE] = dict(design)
    return base


def _screen(cases, rows) -> List[Optional[bool]]:
    """The describing-function screen of each switch-model row (None for the others)."""
    from hls_tools.describing_function import hunting_screen
    from hls_tools.sweep.case import SIM_NODE, case_design, plant_parameters

    gains = case_design(cases[0]).gains
    by_id = {c.case_id: c for c in cases}
    out: List[Optional[bool]] = []
    for row in rows:
        if row.get(f"{SIM_NODE}.friction.model") != "switch" or row.get("error"):
            out.append(None)
            continue
        out.append(hunting_screen(gains, plant_parameters(by_id[row["case_id"]])).predicted)
    return out


def _verdict(args: argparse.Namespace) -> int:
    from hls_controller.controller_config import ControllerNodeConfig
    from hls_design.cli import design_parameters
    from hls_tools.sweep.case import CONTROLLER_NODE
    from hls_tools.sweep.engine import SweepProgress, run_cases, validate_case
    from hls_tools.sweep.friction_box import box_cases, box_verdict, format_verdict, load_box
    from hls_tools.sweep.store import ResultsStore, row_schema

    if args.workers < 1:
        raise HlsError(f"--workers must be >= 1, got {args.workers}")
    box = load_box(args.friction_box)
    cases = box_cases(box, _base(args.preset or "", design_parameters(args)))
    validate_case(cases[0])
    linear = not ControllerNodeConfig.from_params(
        cases[0].parameters[CONTROLLER_NODE]
    ).options.hybrid_integrator.enabled
    out = args.out or Path(tempfile.mkdtemp(prefix="hls_friction_box_"))
    out.mkdir(parents=True, exist_ok=True)
    swept = {key: [c.values.get(key) for c in cases] for key in cases[0].values}
    store = ResultsStore(out, row_schema(swept))
    done = store.done_case_ids()
    todo = [c for c in cases if c.case_id not in done]
    print(
        f"hls design: friction box: {len(cases)} runs ({len(box.models)} models x "
        f"{box.samples} plants), {len(cases) - len(todo)} already in {store.path}",
        file=sys.stderr,
    )
    if todo:
        run_cases(
            todo,
            store,
            workers=args.workers,
            progress=SweepProgress(len(todo), len(cases) - len(todo), enabled=not args.quiet),
        )
    by_id = {row["case_id"]: row for row in store.read().to_pylist()}
    rows = [by_id[c.case_id] for c in cases]
    screen = _screen(cases, rows) if linear else None
    verdict = box_verdict(rows, linear, screen)
    if not linear:
        verdict = type(verdict)(
            verdict.label,
            verdict.models,
            None,
            "not applicable: the hybrid integrator is not a linear controller",
        )
    print(format_verdict(verdict, box))
    print(f"(the runs' rows: {store.path})", file=sys.stderr)
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``hls design``; returns the exit status (1: the design or the box refused)."""
    from hls_design.cli import main as design_main

    parser = build_parser()
    args = parser.parse_args(argv)
    status = design_main(argv, parser)
    if status != 0 or args.friction_box is None:
        return status
    try:
        return _verdict(args)
    except HlsError as exc:
        print(f"hls design: friction box refused: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
