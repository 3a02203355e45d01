"""The tune spec (``hls tune SPEC.yaml``): what to choose, against which plants, for what.

Format (YAML, values read as a ROS params file reads them)::

    base: {case: case2_2dof}          # the case of config/scenarios.yaml whose design is tuned
    params: [my_machine.yaml]         # optional: params files, as hls run --params
    scenarios: [step, ramp]           # scenarios every trial runs (config/scenarios.yaml)
    parameters:                       # the design choices (hls_tools.tune.space) and ranges
      two_dof.rho: {uniform: [0.5, 4.0]}
      weight.gain: {loguniform: [2.0, 20.0]}
    uncertainty:                      # the plants: a sweep spec's grid and random blocks
      grid: {ballscrew_sim.friction.static_n: [80.0, 160.0]}
      random: {samples: 8, seed: 0, ballscrew_sim.plant.mass_kg: {uniform: [0.39, 0.59]}}
      drop_refused_plants: true       # skip plants the simulator refuses (Fs < Fc)
    objective:                        # minimise  sum of weight * worst case / scale
      - {scenario: ramp, metric: tracking_error_p2p_m, scale: 1.0e-6, weight: 1.0}
      - {scenario: step, metric: overshoot_pct, weight: 10.0}
    constraints:                      # at the nominal plant (design) or over every plant
      phase_margin_deg: {min: 45.0}
      gain_margin_db: {min: 6.0}
      ncf_margin: {min: 0.3}
      crossover_fraction_of_nyquist: {max: 0.2}
      discrete_closed_loop_stable: true
      peak_current_a: {max: 2.0}      # a metric: its worst case over every scenario
    budget: {trials: 200, seed: 0, startup_trials: 20, batch: 8}
    baselines: [case1, case2, pid]    # cases evaluated on the same plants, for comparison

The worst case of a metric is its largest magnitude over the plants (every metric of
:data:`hls_tools.report.SIGNAL_METRICS` is "smaller is better" in magnitude); a metric that
does not exist for a plant (a step that never reaches ±1 µm has no ``time_within_tolerance_s``)
is infinitely bad there, but a time to get somewhere (``time_within_tolerance_s``,
``settling_time_s``) counts as the run's whole duration: the worst a run can show, and a
number the sampler can learn from. A yes/no metric (``hunting``) is the number of plants
where it holds: ``{scenario: step, metric: hunting}`` counts the plants that hunt. Every
plant also meets the nominal plant of the base case, which is part of the worst case and
reported on its own.

Trials run in batches of ``budget.batch``: the sampler proposes a batch, and is told its
results in trial order once the whole batch is in. The proposals then depend on the seed
alone, not on how many workers there are or in which order they finish, so a tune with a
given seed has the same winner on one worker or many.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence

from hls_common.params_file import check_known
from hls_common.validation import integer, positive_real

from ..report import SIGNAL_METRICS
from ..sweep.errors import SweepSpecError
from ..sweep.spec import BaseParameters, SweepSpec, iter_cases, parse_spec, read_spec_document
from .errors import TuneSpecError
from .space import Tunable, parse_tunables

__all__ = [
    "DESIGN_CONSTRAINTS",
    "ObjectiveTerm",
    "Constraint",
    "TuneSpec",
    "parse_tune_spec",
    "load_tune_spec",
    "objective_value",
    "constraint_values",
]

TOP_LEVEL_KEYS = (
    "base",
    "params",
    "scenarios",
    "parameters",
    "uncertainty",
    "objective",
    "constraints",
    "budget",
    "baselines",
)
#: Constraints on the design at the nominal plant (the design node's analysis).
DESIGN_CONSTRAINTS = (
    "phase_margin_deg",
    "gain_margin_db",
    "ncf_margin",
    "crossover_fraction_of_nyquist",
    "discrete_closed_loop_stable",
)


@dataclass(frozen=True)
class ObjectiveTerm:
    """``weight * worst(scenario.metric) / scale``."""

    scenario: str
    metric: str
    weight: float = 1.0
    scale: float = 1.0

    @property
    def key(self) -> str:
        return f"{self.scenario}.{self.metric}"


@dataclass(frozen=True)
class Constraint:
    """``low <= value <= high`` of a design quantity (:data:`DESIGN_CONSTRAINTS`) or of a
    metric's worst case (over every scenario, or ``scenario.metric`` over one)."""

    name: str
    low: float = -math.inf
    high: float = math.inf

    def violation(self, value: Optional[float]) -> float:
        """How far outside the bounds ``value`` is (<= 0: satisfied; optuna's convention).
        A missing value (a design that has no such analysis) violates by 1."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return 1.0
        return max(self.low - value, value - self.high)

    def text(self) -> str:
        if self.low == 1.0 and self.high == 1.0:
            return f"{self.name} is true"
        if math.isfinite(self.low) and math.isfinite(self.high):
            return f"{self.low:g} <= {self.name} <= {self.high:g}"
        return f"{self.name} >= {self.low:g}" if math.isfinite(self.low) else f"{self.name} <= {self.high:g}"


@dataclass(frozen=True)
class TuneSpec:
    """A parsed tune spec (see the module docstring).

    Attributes
    ----------
    case : str
        The base case (its design node parameters are the starting point).
    params_files : list of Path
    scenarios : list of str
    tunables : list of Tunable
    uncertainty : dict of {str: SweepSpec}
        One sweep spec per scenario: the plants of a trial.
    drop_refused_plants : bool
    objective : list of ObjectiveTerm
    constraints : list of Constraint
    trials, seed, startup_trials : int
    batch : int
        Trials proposed and told together (the module docstring).
    baselines : list of str
        Cases evaluated on the same plants.
    document : dict
        The spec as written (``DIR/spec.yaml``).
    source : str
    """

    case: str
    params_files: List[Path]
    scenarios: List[str]
    tunables: List[Tunable]
    uncertainty: Dict[str, SweepSpec]
    drop_refused_plants: bool
    objective: List[ObjectiveTerm]
    constraints: List[Constraint]
    trials: int
    seed: int
    startup_trials: int
    baselines: List[str]
    document: Dict[str, Any] = field(default_factory=dict)
    source: str = "<spec>"
    batch: int = 8


def _int(value: Any, key: str, minimum: int) -> int:
    return integer(key, value, minimum=minimum, error=TuneSpecError)


def _positive(value: Any, key: str) -> float:
    return positive_real(key, value, error=TuneSpecError)


def _names(value: Any, key: str) -> List[str]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise TuneSpecError(key, f"must be a list of names, got {value!r}")
    return list(value)


def _objective(block: Any, scenarios: Sequence[str], source: str) -> List[ObjectiveTerm]:
    where = f"{source}:objective"
    if not isinstance(block, list) or not block:
        raise TuneSpecError(
            where,
            "must be a list of terms, e.g. [{scenario: ramp, metric: tracking_error_p2p_m, scale: 1.0e-6}]",
        )
    terms = []
    for i, term in enumerate(block):
        key = f"{where}[{i}]"
        if not isinstance(term, Mapping):
            raise TuneSpecError(key, f"must be a mapping, got {term!r}")
        check_known(
            term,
            ("scenario", "metric", "weight", "scale"),
            what="objective key",
            source=key,
            error=TuneSpecError,
        )
        scenario, metric = term.get("scenario"), term.get("metric")
        if scenario not in scenarios:
            raise TuneSpecError(
                f"{key}.scenario", f"must be one of the spec's scenarios {list(scenarios)}, got {scenario!r}"
            )
        check_known([metric], SIGNAL_METRICS, what="metric", source=f"{key}.metric", error=TuneSpecError)
        terms.append(
            ObjectiveTerm(
                scenario,
                metric,
                _positive(term.get("weight", 1.0), f"{key}.weight"),
                _positive(term.get("scale", 1.0), f"{key}.scale"),
            )
        )
    return terms


def _constraints(block: Any, scenarios: Sequence[str], source: str) -> List[Constraint]:
    where = f"{source}:constraints"
    if block is None:
        return []
    if not isinstance(block, Mapping):
        raise TuneSpecError(where, f"must be a mapping, got {block!r}")
    metric_names = list(SIGNAL_METRICS) + [f"{s}.{m}" for s in scenarios for m in SIGNAL_METRICS]
    out = []
    for name, bounds in block.items():
        key = f"{where}.{name}"
        check_known(
            [name], [*DESIGN_CONSTRAINTS, *metric_names], what="constraint", source=where, error=TuneSpecError
        )
        if name == "discrete_closed_loop_stable":
            if bounds is not True:
                raise TuneSpecError(key, f"can only be true, got {bounds!r}")
            out.append(Constraint(name, 1.0, 1.0))
            continue
        if not isinstance(bounds, Mapping) or not bounds:
            raise TuneSpecError(key, f"must be {{min: x}}, {{max: x}} or both, got {bounds!r}")
        check_known(bounds, ("min", "max"), what="bound", source=key, error=TuneSpecError)
        for b in bounds.values():
            if isinstance(b, bool) or not isinstance(b, (int, float)) or not math.isfinite(b):
                raise TuneSpecError(key, f"bounds must be finite numbers, got {bounds!r}")
        low, high = float(bounds.get("min", -math.inf)), float(bounds.get("max", math.inf))
        if not low <= high:
            raise TuneSpecError(key, f"needs min <= max, got {bounds!r}")
        out.append(Constraint(str(name), low, high))
    return out


def parse_tune_spec(
    document: Any, base_parameters: BaseParameters, source: str = "<spec>", base_dir: Optional[Path] = None
) -> TuneSpec:
    """Check the spec against the graph's parameters before any trial runs.

    Parameters
    ----------
    document : mapping
        The parsed YAML.
    base_parameters : callable
        :data:`hls_tools.sweep.spec.BaseParameters` (``hls run``'s layering), given the spec's
        params files by the caller.

    Raises
    ------
    TuneSpecError
        Naming the spec key at fault.
    """
    if not isinstance(document, Mapping):
        raise TuneSpecError(source, f"must be a mapping, got {type(document).__name__}")
    check_known(document, TOP_LEVEL_KEYS, what="top-level key", source=source, error=TuneSpecError)
    base = document.get("base")
    if not isinstance(base, Mapping) or not isinstance(base.get("case"), str):
        raise TuneSpecError(f"{source}:base", f"must be {{case: NAME}}, got {base!r}")
    check_known(base, ("case",), what="base key", source=f"{source}:base", error=TuneSpecError)
    case = base["case"]
    scenarios = _names(document.get("scenarios", ["step", "ramp"]), f"{source}:scenarios")
    params = document.get("params") or []
    if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
        raise TuneSpecError(f"{source}:params", f"must be a list of params files, got {params!r}")
    params_files = [(base_dir / p if base_dir is not None else Path(p)).resolve() for p in params]
    try:
        _, first = base_parameters(case, scenarios[0])
    except (KeyError, ValueError) as exc:
        raise TuneSpecError(f"{source}:base", str(exc)) from exc
    tunables = parse_tunables(document.get("parameters"), first["design_node"], source)
    _check_ranges(tunables, first["design_node"], source)

    block = document.get("uncertainty") or {}
    if not isinstance(block, Mapping):
        raise TuneSpecError(f"{source}:uncertainty", f"must be a mapping, got {block!r}")
    check_known(
        block,
        ("grid", "random", "drop_refused_plants"),
        what="uncertainty key",
        source=f"{source}:uncertainty",
        error=TuneSpecError,
    )
    drop = block.get("drop_refused_plants", False)
    if not isinstance(drop, bool):
        raise TuneSpecError(
            f"{source}:uncertainty.drop_refused_plants", f"must be true or false, got {drop!r}"
        )
    for key in [*(block.get("grid") or {}), *(block.get("random") or {})]:
        if str(key).split(".")[0] in ("case", "scenario", "design_node"):
            raise TuneSpecError(
                f"{source}:uncertainty.{key}",
                "the plants vary the loop's other nodes; cases, scenarios and "
                "the design are the tuner's to choose",
            )
    uncertainty = {}
    for scenario in scenarios:
        sweep_document = {
            "base": {"case": case, "scenario": scenario},
            "params": params,
            "grid": block.get("grid") or {},
        }
        if block.get("random"):
            sweep_document["random"] = block["random"]
        try:
            uncertainty[scenario] = sweep = parse_spec(sweep_document, f"{source}:uncertainty", base_dir)
            # The keys exist and are the loop's: the first plant is built (none is run, and
            # a grid of a million is not expanded here; hls tune estimates it first).
            next(iter_cases(sweep, base_parameters), None)
        except SweepSpecError as exc:
            raise TuneSpecError(exc.parameter, exc.message) from exc

    objective = _objective(document.get("objective"), scenarios, source)
    constraints = _constraints(document.get("constraints"), scenarios, source)
    budget = document.get("budget") or {}
    if not isinstance(budget, Mapping):
        raise TuneSpecError(f"{source}:budget", f"must be a mapping, got {budget!r}")
    check_known(
        budget,
        ("trials", "seed", "startup_trials", "batch"),
        what="budget key",
        source=f"{source}:budget",
        error=TuneSpecError,
    )
    trials = _int(budget.get("trials", 100), f"{source}:budget.trials", 1)
    seed = _int(budget.get("seed", 0), f"{source}:budget.seed", 0)
    startup = _int(budget.get("startup_trials", min(20, trials)), f"{source}:budget.startup_trials", 1)
    batch = _int(budget.get("batch", 8), f"{source}:budget.batch", 1)
    baselines = document.get("baselines", ["case1", "case2", "pid"])
    baselines = [] if baselines == [] else _names(baselines, f"{source}:baselines")
    for name in baselines:
        try:
            base_parameters(name, scenarios[0])
        except (KeyError, ValueError) as exc:
            raise TuneSpecError(f"{source}:baselines", str(exc)) from exc
    return TuneSpec(
        case,
        params_files,
        scenarios,
        tunables,
        uncertainty,
        drop,
        objective,
        constraints,
        trials,
        seed,
        startup,
        list(baselines),
        dict(document),
        source,
        batch,
    )


def _check_ranges(tunables: Sequence[Tunable], design_params: Mapping[str, Any], source: str) -> None:
    """Both ends of every range must be a design the design node accepts on its own."""
    from hls_design.design import DesignSpec
    from hls_design.errors import DesignError

    from .space import design_overrides

    for tunable in tunables:
        for end in (tunable.low, tunable.high):
            overrides = design_overrides({tunable.name: end}, design_params)
            try:
                DesignSpec.from_params({**design_params, **overrides})
            except (DesignError, ValueError) as exc:
                raise TuneSpecError(
                    f"{source}:parameters.{tunable.name}", f"{end:g} is refused by the design node: {exc}"
                ) from exc


def load_tune_spec(path: Path, base_parameters_for) -> TuneSpec:
    """Read and check a spec file.

    Parameters
    ----------
    base_parameters_for : callable
        ``params_files -> BaseParameters`` (:func:`hls_bringup.sweep.base_parameters_for`).
    """
    path = Path(path)
    document = read_spec_document(path, "tune spec", TuneSpecError)
    params = document.get("params") if isinstance(document, Mapping) else None
    files = [(path.parent / p).resolve() for p in params] if isinstance(params, list) else []
    return parse_tune_spec(document, base_parameters_for(files), str(path), path.parent)


def objective_value(terms: Sequence[ObjectiveTerm], worst: Mapping[str, float]) -> float:
    """``sum(weight * worst[scenario.metric] / scale)``."""
    return float(sum(t.weight * worst[t.key] / t.scale for t in terms))


def constraint_values(
    constraints: Sequence[Constraint],
    analysis: Mapping[str, Any],
    worst: Mapping[str, float],
    sample_time_s: float,
) -> Dict[str, float]:
    """``{constraint name: violation}`` (<= 0 satisfied) of one evaluated design."""
    out = {}
    for c in constraints:
        if c.name == "crossover_fraction_of_nyquist":
            crossover = analysis.get("crossover_rad_s")
            value = None if crossover is None else crossover / (math.pi / sample_time_s)
        elif c.name == "discrete_closed_loop_stable":
            stable = analysis.get("discrete_closed_loop_stable")
            value = None if stable is None else float(bool(stable))
        elif c.name in DESIGN_CONSTRAINTS:
            value = analysis.get(c.name)
        else:
            value = worst.get(c.name if "." in c.name else f"*.{c.name}")
        out[c.name] = c.violation(value)
    return out
