"""What a sweep or a tune will cost, said before anything runs; too much is refused.

A spec of a million grid points, expanded whole, would take gigabytes and hours without a
word. :func:`sweep_estimate` and :func:`tune_estimate` count the cases from the spec alone
(:func:`~hls_tools.sweep.spec.case_count`) and estimate, from the costs below (measured on
the 2-core machine these figures come from):

* the time: checking every case as its nodes would (in this process, before the runs),
  the designs (one synthesis each, on the workers) and the control steps (the fused loop,
  on the workers, spread over them);
* the memory of this process: the results table it reads for the summary and the case ids
  it keeps (a sweep streams its cases to the workers, so it never holds them all), and for
  a tune the plants of a trial, which every trial evaluates.

:func:`check_limit` refuses a run of more than ``max_cases`` cases (``--max-cases``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from .case import CONTROLLER_NODE, DESIGN_NODE, SIM_NODE
from .engine import STEP_COST_S
from .errors import SweepError
from .spec import BaseParameters, SweepSpec, case_count

__all__ = [
    "CHECK_COST_S",
    "DESIGN_COST_S",
    "ROW_BYTES",
    "CASE_BYTES",
    "DEFAULT_MAX_CASES",
    "RunEstimate",
    "sweep_estimate",
    "tune_estimate",
    "check_limit",
]

#: Checking one case as its nodes would (``validate_case``), in this process [s].
CHECK_COST_S = 3.5e-3
#: One design (synthesis, reduction, analysis) on a worker [s].
DESIGN_COST_S = 1.0
#: What this process keeps per case of a sweep: its row of the results table and its id in
#: the sets of cases seen and done [bytes].
ROW_BYTES = 1500
#: One case's complete parameters, held for as long as the case is (a tune's plants) [bytes].
CASE_BYTES = 4000
#: Cases a run may have unless ``--max-cases`` says more: at 1e4 steps a case, about 10
#: minutes of work on two cores.
DEFAULT_MAX_CASES = 100_000


@dataclass(frozen=True)
class RunEstimate:
    """The cost of a sweep or a tune, before it runs.

    Attributes
    ----------
    cases : int
        Case runs (a tune: every trial's and baseline's cases).
    designs : int
        Designs to compute, at most.
    steps : int
        Control steps of all the cases.
    workers : int
    check_s, work_s : float
        Time to check the cases here, and CPU time of the designs and steps on the
        workers [s].
    memory_bytes : int
        Memory this process needs beyond its start [bytes].
    """

    cases: int
    designs: int
    steps: int
    workers: int
    check_s: float
    work_s: float
    memory_bytes: int

    @property
    def wall_s(self) -> float:
        """Estimated wall time [s]: the check, then the work spread over the workers."""
        return self.check_s + self.work_s / max(self.workers, 1)

    def describe(self) -> str:
        return (
            f"{self.cases:,} cases ({self.designs:,} designs at most, {self.steps:.3g} control "
            f"steps): about {_duration(self.wall_s)} on {self.workers} workers "
            f"({_duration(self.check_s)} of it checking the cases here) and "
            f"{_size(self.memory_bytes)} of memory here"
        )


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _size(n_bytes: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes / 1e3:.0f} kB"


def _steps_per_case(spec: SweepSpec, base_parameters: BaseParameters) -> float:
    """Mean control steps of a case, over the spec's (case, scenario) bases."""
    steps = []
    for case in spec.grid.get("case", [spec.case]):
        for scenario in spec.grid.get("scenario", [spec.scenario]):
            duration, params = base_parameters(case, scenario)
            if spec.duration_s is not None:
                duration = spec.duration_s
            steps.append(duration / float(params[SIM_NODE]["control_period_s"]))
    return sum(steps) / len(steps)


def _design_count(spec: SweepSpec) -> int:
    """Designs at most: the grid points of what a design depends on (the case, the design
    node's parameters, the controller's gains source), times the draws if those are drawn."""

    def designs_depend_on(key: str) -> bool:
        node, _, parameter = key.partition(".")
        return (
            key == "case"
            or node == DESIGN_NODE
            or (
                node == CONTROLLER_NODE
                and (parameter in ("gains_source", "control_period_s") or parameter.startswith("pid."))
            )
        )

    count = 1
    for key, values in spec.grid.items():
        if designs_depend_on(key):
            count *= len(values)
    if any(designs_depend_on(key) for key in spec.random):
        count *= max(spec.samples, 1)
    return count


def sweep_estimate(spec: SweepSpec, base_parameters: BaseParameters, workers: int) -> RunEstimate:
    """The cost of ``hls sweep`` of ``spec`` on ``workers`` workers."""
    cases = case_count(spec)
    designs = min(_design_count(spec), cases)
    steps = int(round(cases * _steps_per_case(spec, base_parameters)))
    return RunEstimate(
        cases,
        designs,
        steps,
        workers,
        check_s=cases * CHECK_COST_S,
        work_s=designs * DESIGN_COST_S + steps * STEP_COST_S,
        memory_bytes=cases * ROW_BYTES,
    )


def tune_estimate(
    plants: Mapping[str, SweepSpec],
    base_parameters: BaseParameters,
    case: str,
    trials: int,
    baselines: Sequence[str],
    workers: int,
) -> RunEstimate:
    """The cost of ``hls tune``: ``trials`` designs and the ``baselines``, each evaluated on
    every plant (the nominal one and the uncertainty set) of every scenario in ``plants``."""
    per_design = 0
    steps_per_design = 0.0
    for scenario, sweep in plants.items():
        n = 1 + (case_count(sweep) if sweep.grid or sweep.samples else 0)
        duration, params = base_parameters(case, scenario)
        per_design += n
        steps_per_design += n * duration / float(params[SIM_NODE]["control_period_s"])
    designs = trials + len(baselines)
    cases = designs * per_design
    steps = int(round(designs * steps_per_design))
    # Every case of a trial is built here; the plants are kept for every design evaluated.
    memory = per_design * CASE_BYTES * (2 + len(baselines)) + trials * ROW_BYTES
    return RunEstimate(
        cases,
        designs,
        steps,
        workers,
        check_s=per_design * CHECK_COST_S,
        work_s=designs * DESIGN_COST_S + steps * STEP_COST_S,
        memory_bytes=memory,
    )


def check_limit(estimate: RunEstimate, max_cases: int, command: str) -> None:
    """Refuse a run of more than ``max_cases`` cases.

    Raises
    ------
    SweepError
        Naming the estimate and the flag that raises the limit.
    """
    if estimate.cases > max_cases:
        raise SweepError(
            f"{estimate.describe()}: more than --max-cases {max_cases:,}; refused before "
            f"anything ran (shrink the spec, or run it with --max-cases {estimate.cases})"
        )
