"""``hls demo``: the paper's experiments through the ROS graph, in one command.

Writes ``runs/<timestamp>/`` (and points ``runs/latest`` at it) with:

- ``design/``: the design summary and JSON of each case, and the Fig. 6/7 Bode plots;
- ``<case>_<scenario>/``: one bag per run (Case 1, Case 2 and the PID baseline; step and
  ramp), with the parameters used and each node's log;
- ``report/``: ``metrics.json`` per bag, figures like Fig. 8-15 and ``report.md``.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path
from typing import List, Optional

DEFAULT_RUNS = [("case1", "step"), ("case2", "step"), ("pid", "step"), ("case2_2dof", "step"),
                ("case1", "ramp"), ("case2", "ramp"), ("pid", "ramp"), ("case2_2dof", "ramp")]


def _design_report(out: Path) -> None:
    from hls_design import cli as design_cli

    out.mkdir(parents=True, exist_ok=True)
    for preset in ("case1", "case2", "eq9", "case2_2dof"):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = design_cli.main(["--preset", preset, "--json"])
        if code != 0:
            raise SystemExit(f"hls demo: design of {preset} failed")
        (out / f"{preset}.json").write_text(buf.getvalue())
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            design_cli.main(["--preset", preset, "--plots", str(out / preset)])
        (out / f"{preset}.txt").write_text(buf.getvalue())


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="hls demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/latest"),
                        help="link to the results (a new runs/<timestamp>/ directory is created)")
    parser.add_argument("--runs", nargs="*", default=None, metavar="CASE/SCENARIO",
                        help="subset of runs, e.g. case2/step (default: Case 1, Case 2, PID, Case 2 2-DOF x step, ramp)")
    parser.add_argument("--view", action="store_true",
                        help="start the live view with each run (Foxglove WebSocket, "
                             "ws://127.0.0.1:8765; README, \"Live view\")")
    args = parser.parse_args(argv)
    from hls_tools.report import main as report_main
    from .runner import RunError, run_scenario

    runs = [tuple(r.split("/", 1)) for r in args.runs] if args.runs else DEFAULT_RUNS
    link = args.out
    root = link.parent / time.strftime("%Y%m%d-%H%M%S")
    root.mkdir(parents=True, exist_ok=False)
    t0 = time.monotonic()
    print(f"hls demo: writing {root}", file=sys.stderr)
    print("[1] design report (case1, case2, eq9, case2_2dof)", file=sys.stderr)
    _design_report(root / "design")
    bags = []
    for i, (case, scenario) in enumerate(runs, start=2):
        print(f"[{i}] {case} {scenario}", file=sys.stderr)
        try:
            summary = run_scenario(case, scenario, root / f"{case}_{scenario}", view=args.view)
        except RunError as exc:
            print(f"hls demo: {case}/{scenario} failed: {exc}", file=sys.stderr)
            return 1
        bags.append(str(root / f"{case}_{scenario}" / "bag"))
        print(f"    {summary['steps']} steps, {summary['steps_per_s']} steps/s", file=sys.stderr)
    print(f"[{len(runs) + 2}] report", file=sys.stderr)
    code = report_main([*bags, "--out", str(root / "report")])
    if code != 0:
        return code
    if link.is_symlink() or not link.exists():
        if link.is_symlink():
            link.unlink()
        link.symlink_to(root.name)
    (root / "demo.json").write_text(json.dumps({"runs": runs, "wall_time_s": round(time.monotonic() - t0, 1)}))
    print(f"\nhls demo: done in {time.monotonic() - t0:.0f} s")
    print(f"  report:  {link / 'report' / 'report.md'}")
    print(f"  figures: {link / 'report'}")
    print(f"  bags:    {link}/<case>_<scenario>/bag")
    print(f"  design:  {link / 'design'}")
    return 0
