"""The work items of ``hls demo``, each run in a process of its own (:mod:`.demo_pool`).

Module-level functions with picklable arguments and results, so that the pool can hand
them to its forked children: one design preset of the design report, one run through the
ROS graph, the analysis of one bag, and the run report over all of them.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

__all__ = ["DESIGN_PRESETS", "design_preset", "run", "analyse", "robustness", "report"]

#: The presets of the design report, in its order.
DESIGN_PRESETS = ("case1", "case2", "eq9", "case2_2dof")


def design_preset(out: Path, preset: str) -> str:
    """``out/<preset>.json`` (``hls design --json``), ``out/<preset>.txt`` (the summary
    and the files written) and the figures in ``out/<preset>/`` (``hls design --plots``).

    Raises
    ------
    RuntimeError
        The design of ``preset`` was refused (the design's own message is in the log).
    """
    from hls_design import cli as design_cli

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = design_cli.main(["--preset", preset, "--json"])
    if code != 0:
        raise RuntimeError(f"hls demo: design of {preset} failed (hls design exit {code})")
    (out / f"{preset}.json").write_text(buf.getvalue())
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        design_cli.main(["--preset", preset, "--plots", str(out / preset)])
    (out / f"{preset}.txt").write_text(buf.getvalue())
    return preset


def run(
    case: str, scenario: str, out_dir: Path, processes: bool = False, view: bool = False
) -> Dict[str, Any]:
    """One case and scenario through the ROS graph into ``out_dir/bag``; the run summary.

    ``processes``: every node a process of its own (:func:`hls_bringup.runner.run_scenario`);
    else the nodes composed in this process (:func:`hls_bringup.composed.run_composed`:
    same topics, QoS, parameters and bag, about twice the lockstep rate). The composed
    graph's console log goes to the task's log; ``out_dir/logs/`` is created for it.

    Raises
    ------
    RuntimeError
        The run failed; the message is the runner's (node, parameter or stall named).
    """
    out_dir = Path(out_dir)
    if processes:
        from .runner import RunError, run_scenario

        try:
            return run_scenario(case, scenario, out_dir, view=view, show_progress=False)
        except RunError as exc:
            raise RuntimeError(str(exc)) from None
    from .composed import ComposedError, run_composed

    try:
        return run_composed(case, scenario, out_dir, show_progress=False)
    except ComposedError as exc:
        raise RuntimeError(str(exc)) from None


def analyse(bag: Path) -> Dict[Tuple[str, Optional[str]], Any]:
    """:func:`hls_tools.report.analyse_bag` of every axis of ``bag`` with the default
    options, by the key :func:`hls_tools.report.write_report` looks them up with."""
    from hls_tools.bag import bag_namespaces, read_bag_metadata
    from hls_tools.report import analyse_bag, analysis_key

    bag = Path(bag)
    return {
        analysis_key(bag, namespace): analyse_bag(bag, namespace)
        for namespace in (bag_namespaces(read_bag_metadata(bag)) or [None])
    }


def robustness(out: Path, plants: int) -> Dict[str, str]:
    """Every case of :mod:`hls_tools.sweep.robustness` over ``plants`` plants of the package's
    friction box (``config/friction_box.yaml``), offline in this process (the sweep's serial
    engine): ``out/robustness.md``, ``out/robustness.png``, and ``out/results.parquet``.

    Returns
    -------
    dict
        ``{"markdown": the section for the report, "figure": path}``.
    """
    import dataclasses

    from hls_common.ament import package_config
    from hls_tools.sweep.engine import run_serial
    from hls_tools.sweep.friction_box import load_box
    from hls_tools.sweep.robustness import (
        ROBUSTNESS_CASES,
        robustness_cases,
        robustness_figure,
        robustness_markdown,
        robustness_table,
    )
    from hls_tools.sweep.store import ResultsStore, row_schema

    from .sweep import base_parameters_for

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    box = dataclasses.replace(load_box(package_config("hls_bringup", "friction_box.yaml")), samples=plants)
    inputs = robustness_cases(box, ROBUSTNESS_CASES, base_parameters_for([]))
    rows = list(run_serial(inputs))
    keys = sorted({k for i in inputs for k in i.values})
    ResultsStore(out, row_schema({k: [i.values.get(k) for i in inputs] for k in keys})).write(rows)
    figure = robustness_figure(
        rows,
        out / "robustness.png",
        ROBUSTNESS_CASES,
        f"{plants} plants of the friction box (seed {box.seed}), switch friction",
    )
    command = (
        "drawn by `hls demo` (the box file's own count: `hls sweep --friction-box "
        "src/hls_bringup/config/friction_box.yaml`)"
    )
    table = robustness_table(rows, ROBUSTNESS_CASES)
    (out / "robustness.md").write_text(robustness_markdown(box, "switch", table, command, figure.name))
    return {
        "markdown": robustness_markdown(
            box, "switch", table, command, f"../robustness/{figure.name}", heading="##"
        ),
        "figure": str(figure),
    }


def report(
    bags: Sequence[Path],
    out_dir: Path,
    analyses: Dict[Tuple[str, Optional[str]], Any],
    design_dir: Optional[Path],
    jobs: int,
    robustness_section: Optional[Dict[str, str]] = None,
) -> Dict[str, Any]:
    """:func:`hls_tools.report.write_report` over ``bags`` (already analysed), with the
    design figures copied from ``design_dir`` where the designs are the same, and the
    robustness section (:func:`robustness`) at the end of ``report.md``.

    Returns
    -------
    dict
        ``{"runs": {run_dir: (label, reference kind)}, "report": path}``.
    """
    from hls_tools.report import write_report

    result = write_report(
        [Path(b) for b in bags], Path(out_dir), analyses=analyses, design_plots=design_dir, jobs=jobs
    )
    if robustness_section is not None:
        path = Path(result["report"])
        path.write_text(path.read_text() + "\n" + robustness_section["markdown"])
    runs: Dict[str, List[str]] = {
        name: [values["label"], values["reference_kind"]] for name, values in result["runs"].items()
    }
    return {"runs": runs, "report": result["report"]}
