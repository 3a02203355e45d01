"""``hls sweep``: thousands of offline closed-loop runs of the graph's cases, on Dask.

::

    hls sweep SPEC.yaml --out DIR [--workers N] [--scheduler tcp://HOST:PORT]
    hls sweep --replay DIR CASE_ID [--out REPLAY_DIR]
    hls sweep --friction-box BOX.yaml --out DIR [--model switch|lugre] [--cases C,...]

The spec (:mod:`hls_tools.sweep.spec`) names a case and a scenario of
``config/scenarios.yaml`` and the parameters to vary, under the graph's node and parameter
names. Each case's parameters are layered exactly as ``hls run`` layers them
(:meth:`hls_bringup.graph.NodeSpec.flat_parameters`), then run through the fused loop
(:mod:`hls_tools.sweep.case`). ``DIR`` gets ``spec.yaml`` (the spec as run),
``results.parquet`` (one row per case, written as cases finish; running the same command
again computes only the missing cases), ``sweep.json`` and ``summary.md`` with its figures.

``--replay`` runs one case of a finished sweep through the ROS graph (``hls run`` with that
case's parameters) and compares the bag's metrics with the row's.

``--friction-box`` runs every case (Case 1, Case 2, the 2-DOF Case 2, the PID and ``robust``
by default) over the same plants of a friction box, a 1 mm step and a 0.2 mm/s ramp each
(:mod:`hls_tools.sweep.robustness`), and writes ``DIR/robustness.md`` (the table: plants that
settle and stay within ±1 µm, the median, 95th percentile and worst time, hunting, overshoot,
ramp error) and ``DIR/robustness.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from hls_common.errors import HlsError
from hls_common.lifeline import dying_with_parent
from hls_common.params_file import dump_params_file

from hls_tools.sweep.estimate import DEFAULT_MAX_CASES

from .graph import GraphError, graph_description

__all__ = ["base_parameters_for", "spec_command_parser", "main", "replay_case"]


def base_parameters_for(params_files: Sequence[Path]):
    """The :data:`hls_tools.sweep.spec.BaseParameters` of ``hls run`` with ``--params``
    ``params_files``: ``(case, scenario) -> (duration_s, {node: flat parameters})``."""
    from hls_tools.sweep.case import LOOP_NODES

    def base(case: str, scenario: str) -> Tuple[float, Dict[str, Dict[str, Any]]]:
        graph = graph_description(case, scenario, extra_params_files=params_files)
        return graph.duration_s, {name: graph.node(name).flat_parameters() for name in LOOP_NODES}

    return base


def spec_command_parser(prog: str, doc: str, kind: str, docs_page: str) -> argparse.ArgumentParser:
    """The parser of a command that runs a spec on Dask (``hls sweep``, ``hls tune``): its
    help, and the cluster's options ``--workers`` and ``--scheduler``."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description=doc.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"Spec format: see `python -c 'import hls_tools.{kind}.spec as s; help(s)'` or the "
        f"docs/{docs_page}.",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="LocalCluster processes (default: the core count)",
    )
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="connect to this Dask scheduler (tcp://host:port) instead"
    )
    parser.add_argument(
        "--max-cases",
        type=int,
        default=DEFAULT_MAX_CASES,
        metavar="N",
        help=f"refuse a spec of more cases (default {DEFAULT_MAX_CASES:,}); the "
        "cases, time and memory are estimated and printed first",
    )
    return parser


def _parser() -> argparse.ArgumentParser:
    parser = spec_command_parser("hls sweep", __doc__, "sweep", "sweeps.md")
    parser.add_argument("spec", nargs="?", type=Path, help="the sweep spec (YAML)")
    parser.add_argument("--out", type=Path, help="output directory (results.parquet, summary.md)")
    parser.add_argument(
        "--replay",
        nargs=2,
        metavar=("DIR", "CASE_ID"),
        help="run one case of DIR through the ROS graph and compare its metrics",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument(
        "--friction-box",
        type=Path,
        metavar="BOX.yaml",
        help="every case over the same plants of a friction box: the robustness table and figure",
    )
    parser.add_argument(
        "--model",
        default="switch",
        choices=("switch", "lugre"),
        help="with --friction-box: the simulator's friction model",
    )
    parser.add_argument(
        "--cases",
        default=None,
        metavar="C,...",
        help="with --friction-box: the cases (default: case1, case2, case2_2dof, pid, robust)",
    )
    return parser


def _friction_box(args: argparse.Namespace) -> int:
    from hls_tools.sweep.engine import SweepProgress, run_cases, validate_case
    from hls_tools.sweep.friction_box import load_box
    from hls_tools.sweep.robustness import (
        ROBUSTNESS_CASES,
        robustness_cases,
        robustness_figure,
        robustness_markdown,
        robustness_table,
    )
    from hls_tools.sweep.store import ResultsStore, row_schema

    if args.workers < 1:
        raise HlsError(f"--workers must be >= 1, got {args.workers}")
    box = load_box(args.friction_box)
    cases = [c for c in args.cases.split(",") if c] if args.cases else list(ROBUSTNESS_CASES)
    inputs = robustness_cases(box, cases, base_parameters_for([]), args.model)
    for case in cases:
        validate_case(next(i for i in inputs if i.values["case"] == case))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    keys = sorted({k for i in inputs for k in i.values})
    store = ResultsStore(out, row_schema({k: [i.values.get(k) for i in inputs] for k in keys}))
    done = store.done_case_ids()
    todo = [i for i in inputs if i.case_id not in done]
    print(
        f"hls sweep: friction box {box.source}: {len(cases)} cases x {box.samples} plants, "
        f"step and ramp ({args.model} friction): {len(inputs)} runs, "
        f"{len(inputs) - len(todo)} already in {store.path}",
        file=sys.stderr,
    )
    if todo:
        run_cases(
            todo,
            store,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=SweepProgress(len(todo), len(inputs) - len(todo), enabled=not args.quiet),
        )
    rows = store.read().to_pylist()
    errors = [r["error"] for r in rows if r.get("error")]
    table = robustness_table(rows, cases)
    title = f"{box.samples} plants of the friction box (seed {box.seed}), {args.model} friction"
    figure = robustness_figure(rows, out / "robustness.png", cases, title)
    text = robustness_markdown(
        box,
        args.model,
        table,
        f"`hls sweep --friction-box {args.friction_box} --model {args.model}`",
        figure.name,
    )
    (out / "robustness.md").write_text(text)
    print(text)
    if errors:
        print(f"hls sweep: {len(errors)} runs could not run; first: {errors[0]}", file=sys.stderr)
        return 1
    return 0


def _checked(cases, total: int, show: bool):
    """``cases`` as they pass their nodes' checks, with a line every 10 % for a long check."""
    shown = -1
    for n, inputs in enumerate(cases, start=1):
        if show and total >= 10_000 and 10 * n // total > shown:
            shown = 10 * n // total
            print(f"hls sweep: checked {n:,}/{total:,} cases", file=sys.stderr)
        yield inputs


def _sweep(args: argparse.Namespace) -> int:
    from hls_tools.sweep.engine import SweepProgress, run_cases, stream_chunks, validate_case
    from hls_tools.sweep.estimate import check_limit, sweep_estimate
    from hls_tools.sweep.spec import iter_cases, load_spec, swept_values
    from hls_tools.sweep.store import ResultsStore, row_schema
    from hls_tools.sweep.summary import write_summary

    if args.workers < 1:
        raise HlsError(f"--workers must be >= 1, got {args.workers}")
    spec = load_spec(args.spec)
    base = base_parameters_for(spec.params_files)
    estimate = sweep_estimate(spec, base, args.workers)
    print(f"hls sweep: {estimate.describe()}", file=sys.stderr)
    check_limit(estimate, args.max_cases, "hls sweep")
    # Every case is checked before any runs, as a stream (none is kept), then streamed again
    # to the workers: a spec of any size holds only the chunks in flight.
    for _ in _checked(iter_cases(spec, base, validate_case), estimate.cases, not args.quiet):
        pass
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.yaml").write_text(yaml.safe_dump(spec.to_dict(), sort_keys=False))
    store = ResultsStore(out, row_schema(swept_values(spec, base)))
    done = store.done_case_ids()
    seen: set = set()
    counts = {"kept": 0, "designs": set()}

    def todo():
        for inputs in iter_cases(spec, base):
            case_id = inputs.case_id
            if case_id in seen:
                continue  # the same parameters twice in the spec: one case
            seen.add(case_id)
            counts["designs"].add(inputs.design_key)
            if case_id in done:
                counts["kept"] += 1
                continue
            yield inputs

    remaining = max(estimate.cases - len(done), 0)
    print(
        f"hls sweep: {estimate.cases} cases ({estimate.designs} designs), {len(done)} already "
        f"in {store.path}, {remaining} to run on "
        f"{args.scheduler or f'a LocalCluster of {args.workers} workers'}",
        file=sys.stderr,
    )
    start = time.perf_counter()
    stats: Dict[str, Any] = {"chunks": 0, "designs": 0, "workers": 0, "wall_time_s": 0.0}
    progress = SweepProgress(remaining, len(done), enabled=not args.quiet)
    if remaining:
        stats = run_cases(
            stream_chunks(todo(), args.workers, estimate.work_s),
            store,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress,
        )
    else:
        for _ in todo():
            pass
    ran = progress.done
    wall = time.perf_counter() - start
    table = store.read()
    errors = [e for e in table.column("error").to_pylist() if e]
    record = {
        "spec": str(args.spec),
        "cases": len(seen),
        "ran": ran,
        "kept_from_before": counts["kept"],
        "rows": table.num_rows,
        "errors": len(errors),
        "scheduler": args.scheduler,
        "workers": stats["workers"],
        "chunks": stats["chunks"],
        "designs": stats["designs"],
        "wall_time_s": wall,
        "cases_per_s": ran / wall if ran and wall > 0 else None,
        "estimate": {
            "cases": estimate.cases,
            "wall_time_s": estimate.wall_s,
            "memory_bytes": estimate.memory_bytes,
        },
    }
    (out / "sweep.json").write_text(json.dumps(record, indent=2))
    summary = write_summary(table, spec, out)
    rate = f", {record['cases_per_s']:.1f} cases/s" if record["cases_per_s"] else ""
    print(
        f"hls sweep: {table.num_rows} rows in {store.path} ({ran} run in {wall:.1f} s"
        f"{rate}); summary: {summary}",
        file=sys.stderr,
    )
    if errors:
        print(f"hls sweep: {len(errors)} cases could not run; first: {errors[0]}", file=sys.stderr)
        return 1
    return 0


def replay_case(directory: Path, case_id: str, out: Optional[Path] = None) -> Dict[str, Any]:
    """Run one case of a sweep through the ROS graph and compare the metrics.

    Returns
    -------
    dict
        ``{"case_id", "bag", "metrics": {name: (row, bag)}, "equal": bool}``; equal when
        every metric of the row equals the bag's (both NaN/None counts as equal).
    """
    from hls_tools.report import SIGNAL_METRICS
    from hls_tools.sweep.errors import SweepError
    from hls_tools.sweep.spec import SELECTORS, load_spec
    from hls_tools.sweep.store import read_row

    directory = Path(directory)
    spec = load_spec(directory / "spec.yaml")
    row = read_row(directory, case_id)
    case = row.get("case", spec.case)
    scenario = row.get("scenario", spec.scenario)
    sections: Dict[str, Dict[str, Any]] = {}
    for key in spec.swept_keys:
        if key in SELECTORS:
            continue
        node, _, parameter = key.partition(".")
        value = row[key]
        if isinstance(value, str):
            try:
                value = json.loads(value) if value[:1] in "[{" else value
            except ValueError:
                pass
        # Every axis of the graph: a bare node name is the root namespace for ROS.
        sections.setdefault(f"/**/{node}", {})[parameter] = value
    out = Path(out) if out is not None else directory / "replay" / case_id
    out.mkdir(parents=True, exist_ok=True)
    files = [*spec.params_files]
    if sections:
        files.append(dump_params_file(sections, out / "swept.yaml"))
    duration = spec.duration_s
    command = [
        sys.executable,
        "-m",
        "hls_bringup.cli",
        "run",
        "--case",
        case,
        "--scenario",
        scenario,
        "--out",
        str(out / "run"),
        "--quiet",
    ]
    for path in files:
        command += ["--params", str(path)]
    if duration is not None:
        command += ["--duration", repr(duration)]
    # hls run, and through it every node, dies with this process (hls_common.lifeline).
    done = subprocess.run(command, preexec_fn=dying_with_parent(signal.SIGTERM))
    if done.returncode != 0:
        raise SweepError(f"hls run of case {case_id} failed (exit {done.returncode}); see {out / 'run'}")
    report = subprocess.run(
        [
            sys.executable,
            "-m",
            "hls_bringup.cli",
            "report",
            str(out / "run" / "bag"),
            "--out",
            str(out / "report"),
        ]
    )
    if report.returncode != 0:
        raise SweepError(f"hls report of case {case_id} failed (exit {report.returncode})")
    found = sorted((out / "report").glob("*/metrics.json"))
    if not found:
        raise SweepError(f"{out / 'report'}: no metrics.json")
    bag_metrics = json.loads(found[0].read_text())
    compared: Dict[str, Tuple[Any, Any]] = {}
    equal = True
    for name in SIGNAL_METRICS:
        a, b = row.get(name), bag_metrics.get(name)
        same = (_missing(a) and _missing(b)) or (not _missing(a) and not _missing(b) and a == b)
        compared[name] = (a, b)
        equal &= same
    return {"case_id": case_id, "bag": str(out / "run" / "bag"), "metrics": compared, "equal": equal}


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _replay(args: argparse.Namespace) -> int:
    directory, case_id = args.replay
    result = replay_case(Path(directory), case_id, args.out)
    width = max(map(len, result["metrics"]))
    print(f"{'metric':<{width}}  {'sweep row':>22}  {'ROS graph bag':>22}")
    for name, (a, b) in result["metrics"].items():
        mark = "" if (_missing(a) and _missing(b)) or a == b else "   <- differs"
        print(f"{name:<{width}}  {a!r:>22}  {b!r:>22}{mark}")
    print(
        f"hls sweep --replay: case {case_id}: "
        f"{'every metric equal' if result['equal'] else 'METRICS DIFFER'} ({result['bag']})"
    )
    return 0 if result["equal"] else 1


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.replay:
            return _replay(args)
        if args.friction_box is not None:
            if args.out is None:
                _parser().error("--friction-box needs --out DIR")
            return _friction_box(args)
        if args.spec is None or args.out is None:
            _parser().error(
                "give SPEC.yaml and --out DIR (or --replay DIR CASE_ID, or --friction-box BOX.yaml)"
            )
        return _sweep(args)
    except (HlsError, GraphError) as exc:
        print(f"hls sweep: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
