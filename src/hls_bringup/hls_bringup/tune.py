"""``hls tune``: design parameters chosen for the worst case over an uncertainty set.

::

    hls tune SPEC.yaml --out DIR [--workers N] [--scheduler tcp://HOST:PORT] [--trials N]

The spec (:mod:`hls_tools.tune.spec`) names the case whose design is tuned, the design
choices and their ranges, the plants (a sweep spec's grid and random blocks), the objective
(worst cases of the report's metrics) and the constraints. Every trial runs its design
against every plant in every scenario, as ``hls sweep`` runs cases, on Dask. ``DIR`` gets
``spec.yaml``, ``study.journal`` (optuna's journal: the same command again continues the
tune), ``baselines.json``, ``trials.parquet``, ``best.yaml`` (a design_node params file for
``hls design --params`` and ``hls run --params``), ``pareto.png``, ``summary.md`` and
``tune.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import yaml

from hls_common.errors import HlsError
from hls_common.params_file import parse_ros_value

from .graph import GraphError
from .sweep import base_parameters_for, spec_command_parser

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = spec_command_parser("hls tune", __doc__, "tune", "tuning.md")
    parser.add_argument("spec", type=Path, help="the tune spec (YAML)")
    parser.add_argument(
        "--out", type=Path, required=True, help="output directory (study.journal, trials.parquet, best.yaml)"
    )
    parser.add_argument(
        "--trials",
        type=int,
        help="finished trials to reach, counting a resumed tune's (default: the spec's budget.trials)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    return parser


def _baselines(spec, factory, client, out: Path) -> Dict[str, Any]:
    """The baselines' records, computed once per spec (kept in ``baselines.json``)."""
    from hls_tools.tune.study import evaluate_baselines

    path = out / "baselines.json"
    key = {"document": spec.document, "baselines": spec.baselines}
    if path.exists():
        kept = json.loads(path.read_text())
        if kept.get("key") == json.loads(json.dumps(key, default=str)):
            return kept["records"]
    records = evaluate_baselines(spec, factory, client)
    path.write_text(json.dumps({"key": key, "records": records}, indent=1, default=str))
    return records


def _tune(args: argparse.Namespace) -> int:
    from hls_tools.tune.evaluate import CaseFactory
    from hls_tools.tune.results import best_trial, write_best, write_pareto, write_summary, write_trials
    from hls_tools.tune.spec import load_tune_spec
    from hls_tools.sweep.engine import dask_client
    from hls_tools.sweep.estimate import check_limit, tune_estimate
    from hls_tools.tune.study import open_study, run_study

    if args.workers < 1:
        raise HlsError(f"--workers must be >= 1, got {args.workers}")
    if args.trials is not None and args.trials < 1:
        raise HlsError(f"--trials must be >= 1, got {args.trials}")
    spec = load_tune_spec(args.spec, base_parameters_for)
    if args.trials is not None:
        spec = dataclasses.replace(spec, trials=args.trials)
    estimate = tune_estimate(
        spec.uncertainty,
        base_parameters_for(spec.params_files),
        spec.case,
        spec.trials,
        spec.baselines,
        args.workers,
    )
    print(f"hls tune: {estimate.describe()}", file=sys.stderr)
    check_limit(estimate, args.max_cases, "hls tune")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written = out / "spec.yaml"
    document = json.loads(json.dumps(spec.document, default=str))
    if written.exists() and parse_ros_value(written.read_text()) != document:
        raise HlsError(f"{out} holds a tune of another spec ({written}); use a new --out")
    written.write_text(yaml.safe_dump(document, sort_keys=False))
    factory = CaseFactory(spec, base_parameters_for(spec.params_files))
    plants = {s: len(factory.plants(spec.case, s)) for s in spec.scenarios}
    for scenario, reasons in factory.dropped.items():
        print(
            f"hls tune: {scenario}: left out {len(reasons)} plants the simulator refuses "
            f"(first: {reasons[0]})",
            file=sys.stderr,
        )
    print(
        f"hls tune: {len(spec.tunables)} parameters, {sum(plants.values())} cases per trial "
        f"({', '.join(f'{n} {s}' for s, n in plants.items())}, nominal plant included), "
        f"{spec.trials} trials on {args.scheduler or f'a LocalCluster of {args.workers} workers'}",
        file=sys.stderr,
    )
    start = time.perf_counter()
    base_design = factory.design_params()

    def checkpoint(study) -> None:
        write_trials(study, spec, out)

    with dask_client(args.workers, args.scheduler) as client:
        baselines = _baselines(spec, factory, client, out)
        for name, record in baselines.items():
            if record.get("error"):
                print(f"hls tune: baseline {name}: {record['error']}", file=sys.stderr)
        run = run_study(spec, factory, out, client, progress_enabled=not args.quiet, on_trial=checkpoint)
    study = open_study(out, spec)
    trials_path = write_trials(study, spec, out)
    best = best_trial(study)
    if best is not None:
        write_best(best, base_design, out)
    pareto = write_pareto(study, baselines, out, None if best is None else best.number)
    summary = write_summary(study, spec, baselines, out, run, factory.dropped, pareto)
    record = {
        "spec": str(args.spec),
        "trials": len(study.trials),
        **run,
        "total_wall_time_s": time.perf_counter() - start,
        "best_trial": None if best is None else best.number,
        "best_objective": None if best is None else best.value,
        "pareto": None if pareto is None else str(pareto),
    }
    (out / "tune.json").write_text(json.dumps(record, indent=2))
    print(
        f"hls tune: {len(study.trials)} trials in {trials_path}; "
        + (
            f"best: trial {best.number}, objective {best.value:.4g} -> {out / 'best.yaml'}"
            if best is not None
            else "no feasible design"
        )
        + f"; summary: {summary}",
        file=sys.stderr,
    )
    return 0 if best is not None else 1


def main(argv: Optional[List[str]] = None) -> int:
    try:
        return _tune(_parser().parse_args(argv))
    except (HlsError, GraphError) as exc:
        print(f"hls tune: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
