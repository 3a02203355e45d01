"""``hls``: the project's command line, one entry point for design, simulation and reports.

Each subcommand lives with the package that owns it; this module only dispatches, and
imports lazily so that ``hls design`` never loads rclpy.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Callable, Dict, List, Optional, Tuple

# subcommand -> (module, function, one-line help)
SUBCOMMANDS: Dict[str, Tuple[str, str, str]] = {
    "design": (
        "hls_bringup.design_cli",
        "main",
        "loop-shaping design: summary, --json, --plots, --friction-box verdict",
    ),
    "run": ("hls_bringup.runner", "main", "run a case/scenario through the ROS graph into a bag"),
    "report": ("hls_tools.report", "main", "metrics.json, figures and report.md from bags"),
    "recover": ("hls_tools.recover", "main", "make a bag left by a killed run or a full disk readable"),
    "regress": (
        "hls_tools.regress.cli",
        "main",
        "runs against baselines, metric by metric, within tolerances: exit 1 on a regression (--junit)",
    ),
    "demo": (
        "hls_bringup.demo",
        "main",
        "the paper's runs (Case 1, Case 2, PID, 2-DOF Case 2 x step, ramp) through the graph + reports",
    ),
    "sweep": ("hls_bringup.sweep", "main", "robustness sweep of cases on Dask: results.parquet, summary.md"),
    "tune": (
        "hls_bringup.tune",
        "main",
        "designs tuned for the worst case of a sweep: best.yaml, Pareto plot",
    ),
    "openloop": ("hls_tools.experiments", "openloop_main", "open-loop current experiments (§2.4)"),
    "spectrum": ("hls_tools.experiments", "spectrum_main", "position spectrum of a recorded run"),
    "identify": ("hls_tools.experiments", "identify_main", "fit Tustin friction to a sinusoidal run"),
    "commission": (
        "hls_commission.cli",
        "main",
        "identify an axis through its drive, design for it, check on the measured FRF",
    ),
    "topic": (
        "hls_bringup.topic_cli",
        "main",
        "list, echo and publish the graph's topics (ros2 topic without ros2cli)",
    ),
    "param": (
        "hls_bringup.param_cli",
        "main",
        "list, get, set and describe a node's parameters (ros2 param without ros2cli)",
    ),
    "lifecycle": (
        "hls_bringup.lifecycle_cli",
        "main",
        "get a managed node's state, trigger a transition (ros2 lifecycle without ros2cli)",
    ),
}


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = ["usage: hls <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in SUBCOMMANDS.items()]
    lines += ["", "`hls <command> --help` describes each command."]
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    command, rest = argv[0], argv[1:]
    if command not in SUBCOMMANDS:
        print(f"hls: unknown command {command!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    # What this command starts discovers this host only unless the environment says
    # otherwise: no process on another machine can publish into the graph (docs/safety.md).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    module_name, func_name, _ = SUBCOMMANDS[command]
    func: Callable[[List[str]], int] = getattr(importlib.import_module(module_name), func_name)
    return int(func(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
