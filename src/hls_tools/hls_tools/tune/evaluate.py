"""One design over the uncertainty set: its cases, the Dask task that runs them, and the
worst case of every metric.

A trial is one design (the base case's design node parameters with the trial's
:func:`~hls_tools.tune.space.design_overrides`) run against every plant of the spec's
uncertainty set in every scenario, plus the nominal plant. The cases are those of a sweep
(:mod:`hls_tools.sweep.case`): the same fused loop, bit-identical to a lockstep run of the
graph, so that the winner's worst case can be replayed through ROS with ``hls sweep --replay``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from ..report import FLAG_METRICS, SIGNAL_METRICS, STATE_METRICS, TIME_TO_METRICS, ReportOptions
from ..sweep.case import DESIGN_NODE, SIM_NODE, CaseInputs
from ..sweep.engine import DesignFailure, design_task, pack_chunk, run_chunk, unpack_chunk, validate_case
from ..sweep.errors import SweepError
from ..sweep.spec import BaseParameters, expand
from .errors import TuneError
from .spec import TuneSpec

__all__ = ["NOMINAL", "TrialCases", "CaseFactory", "evaluate_design", "worst_case"]

#: The ``plant`` value of the nominal plant's rows.
NOMINAL = "nominal"


@dataclasses.dataclass(frozen=True)
class TrialCases:
    """A design's cases, packed for a worker (:func:`hls_tools.sweep.engine.pack_chunk`).

    Attributes
    ----------
    design_params : dict
        The design node's complete flat parameters.
    packed : dict of {str: tuple}
        ``{scenario: packed cases}``; the first case of each is the nominal plant.
    """

    design_params: Dict[str, Any]
    packed: Dict[str, Tuple[Any, Any]]


class CaseFactory:
    """The cases of a design (base case or baseline) over the spec's plants.

    The graph's parameters are layered once per (case, scenario) and the plants expanded
    once; a trial only swaps the design node's parameters in.
    """

    def __init__(self, spec: TuneSpec, base_parameters: BaseParameters) -> None:
        self.spec = spec
        self._base_parameters = base_parameters
        self._bases: Dict[Tuple[str, str], Tuple[float, Dict[str, Dict[str, Any]]]] = {}
        self._plants: Dict[Tuple[str, str], List[CaseInputs]] = {}
        #: ``{scenario: [why]}``: the base case's plants the simulator refuses, left out.
        self.dropped: Dict[str, List[str]] = {}

    def base(self, case: str, scenario: str) -> Tuple[float, Dict[str, Dict[str, Any]]]:
        key = (case, scenario)
        if key not in self._bases:
            self._bases[key] = self._base_parameters(case, scenario)
        return self._bases[key]

    def design_params(self, case: Optional[str] = None) -> Dict[str, Any]:
        """The design node's flat parameters of ``case`` (default: the spec's base case)."""
        return dict(self.base(case or self.spec.case, self.spec.scenarios[0])[1][DESIGN_NODE])

    def plants(self, case: str, scenario: str) -> List[CaseInputs]:
        """The nominal plant, then the uncertainty set, of ``case`` in ``scenario``."""
        key = (case, scenario)
        if key in self._plants:
            return self._plants[key]
        sweep = self.spec.uncertainty[scenario]
        sweep = dataclasses.replace(sweep, case=case, scenario=scenario)
        duration, nominal = self.base(case, scenario)
        cases = [CaseInputs(float(duration), {n: dict(p) for n, p in nominal.items()}, {"plant": NOMINAL})]
        if sweep.grid or sweep.samples:
            cases += [
                CaseInputs(c.duration_s, c.parameters, {"plant": _plant_label(c.values), **c.values})
                for c in expand(sweep, self.base)
            ]
        kept = []
        for inputs in cases:
            try:
                validate_case(inputs)
            except SweepError as exc:
                refused_plant = str(exc).startswith(f"{SIM_NODE}:")
                if not (refused_plant and self.spec.drop_refused_plants):
                    raise TuneError(
                        f"uncertainty ({scenario}, plant {inputs.values}): {exc}"
                        + (
                            "; set uncertainty.drop_refused_plants: true to skip such plants"
                            if refused_plant
                            else ""
                        )
                    ) from exc
                if case == self.spec.case:
                    self.dropped.setdefault(scenario, []).append(f"{inputs.values['plant']}: {exc}")
                continue
            kept.append(inputs)
        self._plants[key] = kept
        return kept

    def cases(self, overrides: Mapping[str, Any], case: Optional[str] = None) -> TrialCases:
        """The cases of ``case``'s design with ``overrides`` on its design node parameters.

        Raises
        ------
        SweepError
            The design node refuses the parameters (naming the one at fault).
        """
        case = case or self.spec.case
        design = {**self.design_params(case), **overrides}
        packed = {}
        for scenario in self.spec.scenarios:
            cases = [
                CaseInputs(c.duration_s, {**c.parameters, DESIGN_NODE: design}, c.values)
                for c in self.plants(case, scenario)
            ]
            validate_case(cases[0])
            packed[scenario] = pack_chunk(cases)
        return TrialCases(design, packed)


def _plant_label(values: Mapping[str, Any]) -> str:
    return ", ".join(
        f"{k.split('.')[-1]}={v:.4g}" if isinstance(v, float) else f"{k.split('.')[-1]}={v}"
        for k, v in values.items()
    )


def evaluate_design(trial: TrialCases, options: ReportOptions = ReportOptions()) -> Dict[str, Any]:
    """A Dask task: the design once, then every case of every scenario.

    Returns
    -------
    dict
        ``{"label", "analysis", "gamma", "design_time_s", "rows": {scenario: [row]}}``, or
        ``{"error": why}`` when the design fails.
    """
    base, deltas = next(iter(trial.packed.values()))
    design = design_task(unpack_chunk(base, deltas[:1])[0])
    if isinstance(design, DesignFailure):
        return {"error": design.error}
    rows = {scenario: run_chunk(design, packed, options) for scenario, packed in trial.packed.items()}
    return {
        "label": design.label,
        "analysis": dict(design.analysis),
        "gamma": design.gamma,
        "ncf_margin": design.ncf_margin,
        "design_time_s": design.design_time_s,
        "rows": rows,
    }


#: The metrics a worst case is taken of (a named state has none).
NUMERIC_METRICS = tuple(m for m in SIGNAL_METRICS if m not in STATE_METRICS)


def _value(metric: str, row: Mapping[str, Any]) -> float:
    """One case's value of ``metric`` as the worst case counts it."""
    value = row.get(metric)
    if metric in FLAG_METRICS:
        return 1.0 if value is True else 0.0
    if metric in TIME_TO_METRICS and row.get("reference_kind") == "step" and _missing(value):
        duration = row.get("duration_s")
        return math.inf if _missing(duration) else float(duration)
    return _magnitude(value)


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _magnitude(value: Any) -> float:
    if value is None or isinstance(value, bool):
        return math.inf
    value = abs(float(value))
    return math.inf if math.isnan(value) else value


def worst_case(rows: Mapping[str, Sequence[Mapping[str, Any]]]) -> Dict[str, Any]:
    """The worst case of each metric, per scenario and over all (``*.metric``), and at the
    nominal plant (``nominal.scenario.metric``).

    A metric that applies to none of a scenario's cases (step metrics of a ramp) is left out;
    one that is missing for some cases is ``inf`` (never reached), but a time to get somewhere
    (``time_within_tolerance_s``) the run never got to counts as the run's duration. A yes/no
    metric (``hunting``, ``settled``) is the number of cases where it holds; a named state
    (``positioning_state``) is left out.

    Returns
    -------
    dict
        ``{"scenario.metric": worst, "*.metric": worst, "nominal.scenario.metric": value,
        "cases": n, "errors": n, "diverged": n, "uncertified": n, "first_error": str or None}``.
    """
    out: Dict[str, Any] = {}
    overall: Dict[str, float] = {}
    counts = {"cases": 0, "errors": 0, "diverged": 0, "uncertified": 0}
    first_error = None
    for scenario, scenario_rows in rows.items():
        for row in scenario_rows:
            counts["cases"] += 1
            if row.get("error"):
                counts["errors"] += 1
                first_error = first_error or f"{scenario}, {row.get('plant')}: {row['error']}"
            counts["diverged"] += bool(row.get("diverged"))
            counts["uncertified"] += row.get("certified_stable") is False
            if row.get("plant") == NOMINAL:
                for metric in NUMERIC_METRICS:
                    out[f"nominal.{scenario}.{metric}"] = (
                        None if row.get(metric) is None else _value(metric, row)
                    )
        for metric in NUMERIC_METRICS:
            if all(row.get(metric) is None for row in scenario_rows):
                continue
            values = [_value(metric, row) for row in scenario_rows]
            if metric in FLAG_METRICS:
                worst = float(sum(values))
                overall[metric] = overall.get(metric, 0.0) + worst
            else:
                worst = max(values)
                overall[metric] = max(overall.get(metric, -math.inf), worst)
            out[f"{scenario}.{metric}"] = worst
    out.update({f"*.{metric}": value for metric, value in overall.items()})
    out.update(counts)
    out["first_error"] = first_error
    return out
