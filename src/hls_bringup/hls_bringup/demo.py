"""``hls demo``: the paper's experiments through the ROS graph, in one command.

Writes ``runs/<timestamp>/`` (and points ``runs/latest`` at it) with:

- ``design/``: the design summary and JSON of each case, and the Fig. 6/7 Bode plots;
- ``<case>_<scenario>/``: one bag per run (Case 1, Case 2, the PID baseline, the 2-DOF
  Case 2 and ``robust``; step and ramp), with the parameters used and the nodes' logs;
- ``robustness/``: every case over the same plants of the friction box
  (``config/friction_box.yaml``, :data:`ROBUSTNESS_PLANTS` of them), offline: the table and
  figure of :mod:`hls_tools.sweep.robustness`;
- ``report/``: ``metrics.json`` per bag, figures like Fig. 8-15 and ``report.md`` (with the
  robustness table and figure);
- ``logs/``: the output of the design report, the bag analyses and the report.

The work runs in child processes, ``--jobs`` at a time (:mod:`.demo_pool`): the runs, each
with its graph composed in one process (:func:`hls_bringup.composed.run_composed`; with
``--processes`` every node a process of its own, one run at a time, as ``hls run`` does),
each concurrent run in a DDS domain of its own (``ROS_DOMAIN_ID`` and the ones above it);
the design report beside them; each bag's analysis as soon as its run is done; then the
report.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hls_common.executables import INTERRUPTED_EXIT_CODE

from .demo_pool import Task, TaskFailed, run_tasks

__all__ = ["DEFAULT_RUNS", "build_tasks", "domain_ids", "main"]

DEFAULT_RUNS = [
    ("case1", "step"),
    ("case2", "step"),
    ("pid", "step"),
    ("case2_2dof", "step"),
    ("robust", "step"),
    ("case1", "ramp"),
    ("case2", "ramp"),
    ("pid", "ramp"),
    ("case2_2dof", "ramp"),
    ("robust", "ramp"),
]

#: The largest DDS domain id Fast DDS can map to ports on Linux.
MAX_DOMAIN_ID = 232
#: Plants of the friction box the demo's robustness figure is drawn over (the box file's
#: own count is for the table's full run: ``hls sweep --friction-box``).
ROBUSTNESS_PLANTS = 30


def _design_report(out: Path) -> None:
    """The whole design report in this process (:func:`.demo_tasks.design_preset` of each
    preset)."""
    from .demo_tasks import DESIGN_PRESETS, design_preset

    for preset in DESIGN_PRESETS:
        design_preset(out, preset)


def default_jobs() -> int:
    """Processes at a time by default: the CPUs this process may use, at most 4."""
    try:
        return max(1, min(4, len(os.sched_getaffinity(0))))
    except AttributeError:  # not Linux
        return max(1, min(4, os.cpu_count() or 1))


def domain_ids(count: int, environ: Optional[Dict[str, str]] = None) -> List[int]:
    """``count`` DDS domain ids for concurrent runs: ``ROS_DOMAIN_ID`` (default 0) and the
    ones above it.

    Raises
    ------
    ValueError
        ``ROS_DOMAIN_ID`` is not an integer, or the ids would leave 0..232.
    """
    environ = os.environ if environ is None else environ
    text = environ.get("ROS_DOMAIN_ID", "").strip() or "0"
    try:
        base = int(text)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID must be an integer, got {text!r}") from None
    if base < 0 or base + count - 1 > MAX_DOMAIN_ID:
        raise ValueError(
            f"ROS_DOMAIN_ID={base}: {count} concurrent run(s) use domains "
            f"{base}..{base + count - 1}, which must lie within 0..{MAX_DOMAIN_ID}"
        )
    return [base + k for k in range(count)]


def _run_name(case: str, scenario: str) -> str:
    return f"{case}/{scenario}"


def build_tasks(
    root: Path,
    runs: Sequence[Tuple[str, str]],
    processes: bool = False,
    view: bool = False,
    report_jobs: int = 1,
) -> List[Task]:
    """The demo's tasks, in the order they are started when ready.

    The longest first (the ramps, then the steps, then the design report's four presets),
    so that the last minutes are not one long run on one core; each bag's analysis comes
    before every run in the list, so it starts as soon as its run is done and a core is
    free; the report comes after all of them.
    """
    from . import demo_tasks

    logs = root / "logs"
    ordered = sorted(runs, key=lambda r: r[1] != "ramp")  # stable: ramps, then the others
    run_tasks_ = [
        Task(
            _run_name(case, scenario),
            demo_tasks.run,
            (case, scenario, root / f"{case}_{scenario}", processes, view),
            root / f"{case}_{scenario}" / "logs" / "graph.log",
            ros=True,
        )
        for case, scenario in ordered
    ]
    bags = [root / f"{case}_{scenario}" / "bag" for case, scenario in runs]
    analyses = [
        Task(
            f"analysis {_run_name(case, scenario)}",
            demo_tasks.analyse,
            (bag,),
            logs / f"analysis_{case}_{scenario}.log",
            after=(_run_name(case, scenario),),
        )
        for (case, scenario), bag in zip(runs, bags)
    ]
    designs = [
        Task(
            f"design {preset}",
            demo_tasks.design_preset,
            (root / "design", preset),
            logs / f"design_{preset}.log",
        )
        for preset in demo_tasks.DESIGN_PRESETS
    ]
    robustness = Task(
        "robustness", demo_tasks.robustness, (root / "robustness", ROBUSTNESS_PLANTS), logs / "robustness.log"
    )

    def report_args(results: Dict[str, Any]) -> Tuple[Any, ...]:
        found: Dict[Any, Any] = {}
        for task in analyses:
            found.update(results[task.name])
        return bags, root / "report", found, root / "design", report_jobs, results["robustness"]

    report = Task(
        "report",
        demo_tasks.report,
        (),
        logs / "report.log",
        after=tuple(t.name for t in analyses + designs) + ("robustness",),
        args_from=report_args,
    )
    return analyses + run_tasks_ + [robustness] + designs + [report]


def _tail(path: Path, lines: int = 12) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in text[-lines:])


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="hls demo", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs/latest"),
        help="link to the results (a new runs/<timestamp>/ directory is created)",
    )
    parser.add_argument(
        "--runs",
        nargs="*",
        default=None,
        metavar="CASE/SCENARIO",
        help="subset of runs, e.g. case2/step (default: Case 1, Case 2, PID, "
        "Case 2 2-DOF, robust x step, ramp)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=default_jobs(),
        metavar="N",
        help="processes at a time: runs, design report, analyses (default: "
        "the CPUs, at most 4); concurrent runs use ROS_DOMAIN_ID (default "
        "0) and the domains above it",
    )
    parser.add_argument(
        "--processes",
        action="store_true",
        help="run each node as a process of its own (hls run), one run at a "
        "time, instead of the graph composed in one process (hls run "
        "--compose, the default)",
    )
    parser.add_argument(
        "--view",
        action="store_true",
        help="start the live view with each run (Foxglove WebSocket, "
        "ws://127.0.0.1:8765; docs/live-view.md); implies --processes",
    )
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    runs = [tuple(r.split("/", 1)) for r in args.runs] if args.runs else DEFAULT_RUNS
    bad = [r for r in runs if len(r) != 2 or not all(r)]
    if bad:
        parser.error(f"--runs: expected CASE/SCENARIO, got {['/'.join(r) for r in bad]}")
    processes = args.processes or args.view
    # A process graph is five processes: two of them at once on a small machine starve
    # each other's lockstep loops; the live view has one port.
    concurrent_runs = 1 if processes else args.jobs
    try:
        domains = domain_ids(concurrent_runs)
    except ValueError as exc:
        print(f"hls demo: {exc}", file=sys.stderr)
        return 2
    link = args.out
    root = link.parent / time.strftime("%Y%m%d-%H%M%S")
    root.mkdir(parents=True, exist_ok=False)
    t0 = time.monotonic()
    graph = "processes" if processes else "composed"
    print(
        f"hls demo: writing {root} ({len(runs)} runs, {graph} graph, {args.jobs} jobs, "
        f"ROS domains {', '.join(map(str, domains))})",
        file=sys.stderr,
    )
    numbers = {_run_name(*r): i for i, r in enumerate(runs, start=2)}
    design_left = {"n": 0}

    def on_start(task: Task) -> None:
        if task.name in numbers:
            print(f"[{numbers[task.name]}] {task.name.replace('/', ' ')}", file=sys.stderr)
        elif task.name.startswith("design ") and design_left["n"] == 0:
            print("[1] design report (case1, case2, eq9, case2_2dof)", file=sys.stderr)
            design_left["n"] = 1
        elif task.name == "robustness":
            print(
                f"[{len(runs) + 2}] robustness over the friction box ({ROBUSTNESS_PLANTS} plants, offline)",
                file=sys.stderr,
            )
        elif task.name == "report":
            print(f"[{len(runs) + 3}] report", file=sys.stderr)

    def on_done(task: Task, result: Any, wall_s: float) -> None:
        if task.name in numbers:
            print(
                f"[{numbers[task.name]}] {task.name.replace('/', ' ')}: {result['steps']} steps, "
                f"{result['steps_per_s']} steps/s ({wall_s:.1f} s, {result['startup_s']} s "
                "of start-up)",
                file=sys.stderr,
            )

    tasks = build_tasks(root, runs, processes=processes, view=args.view, report_jobs=args.jobs)
    try:
        results = run_tasks(tasks, args.jobs, domains, on_start=on_start, on_done=on_done)
    except TaskFailed as exc:
        print(f"hls demo: {exc}\n{_tail(exc.log_path)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\nhls demo: interrupted; every run and task was stopped", file=sys.stderr)
        return INTERRUPTED_EXIT_CODE
    report = results["report"]
    for run_dir, (label, kind) in report["runs"].items():
        print(f"{run_dir}: {label} ({kind})")
    print(f"report: {report['report']}")
    if link.is_symlink() or not link.exists():
        if link.is_symlink():
            link.unlink()
        link.symlink_to(root.name)
    wall_s = round(time.monotonic() - t0, 1)
    cpu_s = sum(task.cpu_s for task in tasks)
    (root / "demo.json").write_text(
        json.dumps(
            {
                "runs": runs,
                "wall_time_s": wall_s,
                "graph": graph,
                "jobs": args.jobs,
                "cpu_time_s": round(cpu_s, 1),
                "tasks": {
                    task.name: {"wall_s": round(task.wall_s, 2), "cpu_s": round(task.cpu_s, 2)}
                    for task in tasks
                },
            },
            indent=1,
        )
    )
    print(f"\nhls demo: done in {wall_s:.0f} s ({cpu_s:.0f} s of CPU in {len(tasks)} tasks)")
    print(f"  report:  {link / 'report' / 'report.md'}")
    print(f"  figures: {link / 'report'}")
    print(f"  bags:    {link}/<case>_<scenario>/bag")
    print(f"  design:  {link / 'design'}")
    print(f"  robustness over the friction box: {link / 'robustness' / 'robustness.md'}")
    return 0
