"""The sweep spec (``hls sweep SPEC.yaml``): which cases to run, refused before any runs.

Format (YAML, values read as a ROS params file reads them, so ``1e-4`` is a float)::

    base: {case: case2, scenario: step}   # a case and a scenario of config/scenarios.yaml
    params: [my_machine.yaml]             # optional: params files, as hls run --params
    duration_s: 1.0                       # optional: instead of the scenario's
    grid:                                 # full factorial, in the order written
      case: [case1, case2, pid]           # special keys: case, scenario
      ballscrew_sim.friction.static_n: [100.0, 125.0, 150.0]
    random:                               # Monte Carlo draws on top of each grid point
      samples: 100
      seed: 0
      ballscrew_sim.plant.mass_kg: {uniform: [0.4, 0.6]}
      ballscrew_sim.friction.coulomb_n: {normal: [80.0, 8.0]}
    summary: {rank_by: overshoot_pct, heatmap: [ballscrew_sim.friction.static_n, ballscrew_sim.plant.mass_kg]}

Keys are ``NODE.PARAMETER`` with the node names of ``config/scenarios.yaml`` and the dotted
parameter names of the node's params file. Distributions: ``uniform: [low, high]``,
``loguniform: [low, high]`` (both > 0), ``normal: [mean, std]``, ``randint: [low, high]``
(inclusive) and ``choice: [a, b, ...]``. The draws are made once (``numpy`` ``default_rng``
of ``seed``) and shared by every grid point, so that every design meets the same plants
(common random numbers: a difference between designs is not a difference of draws).

Every case is validated as its nodes validate their parameters before anything runs; an
unknown key gets the "did you mean" of a params file.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from hls_common.params_file import check_known, parse_ros_value
from hls_common.validation import finite_real, integer

from .case import LOOP_NODES, ROS_ONLY_PARAMETERS, CaseInputs
from .errors import SweepSpecError

__all__ = [
    "SweepSpec",
    "load_spec",
    "read_spec_document",
    "parse_spec",
    "expand",
    "iter_cases",
    "case_count",
    "swept_values",
    "DISTRIBUTIONS",
    "BaseParameters",
]

#: ``(case, scenario) -> (duration_s, {node: complete flat parameters})``: the graph's
#: parameters before the sweep's values (``hls_bringup`` layers them as ``hls run`` does).
BaseParameters = Callable[[str, str], Tuple[float, Dict[str, Dict[str, Any]]]]

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "randint", "choice")
#: Grid keys that pick the graph's case and scenario instead of one parameter.
SELECTORS = ("case", "scenario")
TOP_LEVEL_KEYS = ("base", "params", "duration_s", "grid", "random", "summary")


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec (see the module docstring).

    Attributes
    ----------
    case, scenario : str
        The base case and scenario.
    params_files : list of Path
        User params files, resolved against the spec's directory.
    duration_s : float or None
    grid : dict of {str: list}
        Grid keys (``case``, ``scenario`` or ``NODE.PARAMETER``) and their values.
    samples : int
        Monte Carlo draws per grid point (0: none).
    seed : int
    random : dict of {str: (str, list)}
        ``NODE.PARAMETER`` -> (distribution, its arguments).
    summary : dict
        Options of ``summary.md``: ``rank_by``, the metric the worst case is ranked by;
        ``heatmap``, the two swept keys of the heatmaps' axes (default: the first two
        numeric ones).
    source : str
        The spec file, for messages.
    """

    case: str
    scenario: str
    params_files: List[Path] = field(default_factory=list)
    duration_s: Optional[float] = None
    grid: Dict[str, List[Any]] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    random: Dict[str, Tuple[str, List[Any]]] = field(default_factory=dict)
    summary: Dict[str, Any] = field(default_factory=dict)
    source: str = "<spec>"

    @property
    def swept_keys(self) -> List[str]:
        """Every column of a row's swept values, grid first."""
        return list(self.grid) + list(self.random)

    def to_dict(self) -> Dict[str, Any]:
        """The spec as written back (``DIR/spec.yaml``), params files absolute."""
        random: Dict[str, Any] = {"samples": self.samples, "seed": self.seed} if self.samples else {}
        random.update({key: {dist: list(args)} for key, (dist, args) in self.random.items()})
        out: Dict[str, Any] = {"base": {"case": self.case, "scenario": self.scenario}}
        if self.params_files:
            out["params"] = [str(p) for p in self.params_files]
        if self.duration_s is not None:
            out["duration_s"] = self.duration_s
        out["grid"] = {k: list(v) for k, v in self.grid.items()}
        if random:
            out["random"] = random
        if self.summary:
            out["summary"] = dict(self.summary)
        return out


def _fail(key: str, message: str) -> SweepSpecError:
    return SweepSpecError(key, message)


def _number(key: str, value: Any) -> float:
    return finite_real(key, value, error=SweepSpecError)


def _parse_random(block: Any, source: str) -> Tuple[int, int, Dict[str, Tuple[str, List[Any]]]]:
    if block is None:
        return 0, 0, {}
    if not isinstance(block, Mapping):
        raise _fail(f"{source}:random", f"must be a mapping, got {block!r}")
    samples = integer(f"{source}:random.samples", block.get("samples"), minimum=1, error=SweepSpecError)
    seed = integer(f"{source}:random.seed", block.get("seed", 0), minimum=0, error=SweepSpecError)
    draws: Dict[str, Tuple[str, List[Any]]] = {}
    for key, value in block.items():
        if key in ("samples", "seed"):
            continue
        where = f"{source}:random.{key}"
        if not isinstance(value, Mapping) or len(value) != 1:
            raise _fail(where, f"must be one distribution, e.g. {{uniform: [0.4, 0.6]}}, got {value!r}")
        ((dist, args),) = value.items()
        if dist not in DISTRIBUTIONS:
            check_known([dist], DISTRIBUTIONS, what="distribution", source=where, error=SweepSpecError)
        if not isinstance(args, list) or not args:
            raise _fail(f"{where}.{dist}", f"must be a list of arguments, got {args!r}")
        if dist != "choice":
            if len(args) != 2:
                raise _fail(f"{where}.{dist}", f"takes two numbers, got {args!r}")
            lo, hi = (_number(f"{where}.{dist}", a) for a in args)
            if dist == "normal" and hi <= 0.0:
                raise _fail(f"{where}.{dist}", f"std must be > 0, got {hi!r}")
            if dist in ("uniform", "loguniform", "randint") and not lo <= hi:
                raise _fail(f"{where}.{dist}", f"needs low <= high, got {args!r}")
            if dist == "loguniform" and lo <= 0.0:
                raise _fail(f"{where}.{dist}", f"needs low > 0, got {args!r}")
            if dist == "randint" and not (float(lo).is_integer() and float(hi).is_integer()):
                raise _fail(f"{where}.{dist}", f"takes integers, got {args!r}")
        draws[str(key)] = (dist, list(args))
    return samples, seed, draws


def parse_spec(document: Any, source: str = "<spec>", base_dir: Optional[Path] = None) -> SweepSpec:
    """Check the spec's shape (keys, distributions); :func:`expand` checks the parameters.

    Raises
    ------
    SweepSpecError
        Naming the key at fault (``<file>:grid.<key>``).
    """
    if not isinstance(document, Mapping):
        raise _fail(source, f"must be a mapping with base, grid and random, got {document!r}")
    check_known(document, TOP_LEVEL_KEYS, what="sweep spec key", source=source, error=SweepSpecError)
    base = document.get("base")
    if (
        not isinstance(base, Mapping)
        or not isinstance(base.get("case"), str)
        or not isinstance(base.get("scenario"), str)
    ):
        raise _fail(f"{source}:base", f"must be {{case: NAME, scenario: NAME}}, got {base!r}")
    check_known(base, SELECTORS, what="base key", source=f"{source}:base", error=SweepSpecError)
    params = document.get("params") or []
    if isinstance(params, str):
        params = [params]
    if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
        raise _fail(f"{source}:params", f"must be a list of params files, got {params!r}")
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    params_files = [p if p.is_absolute() else (base_dir / p) for p in map(Path, params)]
    for path in params_files:
        if not path.is_file():
            raise _fail(f"{source}:params", f"{path} is not a file")
    duration = document.get("duration_s")
    if duration is not None and _number(f"{source}:duration_s", duration) <= 0.0:
        raise _fail(f"{source}:duration_s", f"must be > 0, got {duration!r}")
    grid = document.get("grid") or {}
    if not isinstance(grid, Mapping):
        raise _fail(f"{source}:grid", f"must be a mapping of keys to lists of values, got {grid!r}")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise _fail(f"{source}:grid.{key}", f"must be a non-empty list of values, got {values!r}")
    samples, seed, draws = _parse_random(document.get("random"), source)
    both = set(grid) & set(draws)
    if both:
        raise _fail(f"{source}:random.{sorted(both)[0]}", "is swept in grid too; sweep it once")
    summary = document.get("summary") or {}
    if not isinstance(summary, Mapping):
        raise _fail(f"{source}:summary", f"must be a mapping, got {summary!r}")
    check_known(
        summary,
        ("rank_by", "heatmap"),
        what="summary option",
        source=f"{source}:summary",
        error=SweepSpecError,
    )
    heatmap = summary.get("heatmap")
    if heatmap is not None:
        swept = set(grid) | set(draws)
        if not isinstance(heatmap, list) or len(heatmap) != 2 or not all(isinstance(k, str) for k in heatmap):
            raise _fail(f"{source}:summary.heatmap", f"must be two swept keys, got {heatmap!r}")
        check_known(
            heatmap, sorted(swept), what="swept key", source=f"{source}:summary.heatmap", error=SweepSpecError
        )
    rank_by = summary.get("rank_by")
    if rank_by is not None:
        from ..report import SIGNAL_METRICS

        check_known(
            [rank_by], SIGNAL_METRICS, what="metric", source=f"{source}:summary.rank_by", error=SweepSpecError
        )
    return SweepSpec(
        base["case"],
        base["scenario"],
        params_files,
        None if duration is None else float(duration),
        {str(k): list(v) for k, v in grid.items()},
        samples,
        seed,
        draws,
        dict(summary),
        source,
    )


def read_spec_document(path: Path, what: str = "sweep spec", error: type = SweepSpecError) -> Any:
    """The YAML document of a spec file, values read as a params file reads them.

    Raises
    ------
    SweepSpecError
        (or ``error``) naming the file: unreadable or not YAML.
    """
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise error(str(path), f"cannot read the {what} ({exc.strerror})") from exc
    try:
        return parse_ros_value(text)
    except Exception as exc:  # yaml.YAMLError
        raise error(str(path), f"is not valid YAML: {exc}") from exc


def load_spec(path: Path) -> SweepSpec:
    """Read and check a spec file (see :func:`parse_spec`)."""
    path = Path(path)
    return parse_spec(read_spec_document(path), str(path), path.parent)


def _draw(rng: np.random.Generator, dist: str, args: Sequence[Any], n: int) -> List[Any]:
    if dist == "uniform":
        return rng.uniform(args[0], args[1], n).tolist()
    if dist == "loguniform":
        return np.exp(rng.uniform(math.log(args[0]), math.log(args[1]), n)).tolist()
    if dist == "normal":
        return rng.normal(args[0], args[1], n).tolist()
    if dist == "randint":
        return rng.integers(int(args[0]), int(args[1]), n, endpoint=True).tolist()
    return [args[i] for i in rng.integers(0, len(args), n)]


def _split(key: str, where: str) -> Tuple[str, str]:
    node, _, parameter = key.partition(".")
    if node not in LOOP_NODES or not parameter:
        check_known(
            [node], LOOP_NODES, what="node of the loop (NODE.PARAMETER)", source=where, error=SweepSpecError
        )
        raise _fail(f"{where}", f"{key!r} must be NODE.PARAMETER")
    return node, parameter


def _check_key(key: str, where: str, base: Mapping[str, Mapping[str, Any]]) -> Tuple[str, str]:
    node, parameter = _split(key, where)
    check_known(
        [parameter], base[node], what=f"{node} parameter", source=f"{where}.{node}", error=SweepSpecError
    )
    if parameter in ROS_ONLY_PARAMETERS.get(node, ()):
        raise _fail(
            f"{where}",
            f"{key} only shapes the ROS side (it does not change the closed loop) and cannot be swept",
        )
    return node, parameter


def _coerce(value: Any, default: Any) -> Any:
    """A drawn or written value in the parameter's type: ROS parameters do not turn an int
    into a float (a params file's ``1`` for a float parameter is refused by rclpy, and the
    nodes' validators take numbers either way), so only floats' integers become floats."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def case_count(spec: SweepSpec) -> int:
    """How many cases the spec has (grid points times draws), without building any."""
    count = max(spec.samples, 1)
    for values in spec.grid.values():
        count *= len(values)
    return count


def _targets_and_bases(spec: SweepSpec, base_parameters: BaseParameters):
    cases_values = spec.grid.get("case", [spec.case])
    scenario_values = spec.grid.get("scenario", [spec.scenario])
    bases: Dict[Tuple[str, str], Tuple[float, Dict[str, Dict[str, Any]]]] = {}
    for case in cases_values:
        for scenario in scenario_values:
            if not isinstance(case, str) or not isinstance(scenario, str):
                raise _fail(
                    f"{spec.source}:grid",
                    f"case and scenario values must be names, got {case!r}, {scenario!r}",
                )
            try:
                bases[(case, scenario)] = base_parameters(case, scenario)
            except (KeyError, ValueError) as exc:
                raise _fail(f"{spec.source}:base", str(exc)) from exc
    first = next(iter(bases.values()))[1]
    targets: Dict[str, Tuple[str, str]] = {}
    for key in spec.grid:
        if key not in SELECTORS:
            targets[key] = _check_key(key, f"{spec.source}:grid", first)
    for key in spec.random:
        targets[key] = _check_key(key, f"{spec.source}:random", first)
    return targets, bases, first


def swept_values(spec: SweepSpec, base_parameters: BaseParameters) -> Dict[str, List[Any]]:
    """Every value each swept key takes, in the parameter's type (the grid's lists and the
    draws), for the results' schema; cheap however many cases the spec has."""
    targets, _, first = _targets_and_bases(spec, base_parameters)
    rng = np.random.default_rng(spec.seed)
    draws = {key: _draw(rng, dist, args, spec.samples) for key, (dist, args) in spec.random.items()}
    values: Dict[str, List[Any]] = {}
    for key, listed in [*spec.grid.items(), *draws.items()]:
        if key in SELECTORS:
            values[key] = list(listed)
        else:
            node, parameter = targets[key]
            values[key] = [_coerce(v, first[node][parameter]) for v in listed]
    return values


def expand(
    spec: SweepSpec, base_parameters: BaseParameters, validate: Optional[Callable[[CaseInputs], None]] = None
) -> List[CaseInputs]:
    """Every case of the spec, as a list (:func:`iter_cases`; a sweep streams them)."""
    return list(iter_cases(spec, base_parameters, validate))


def iter_cases(
    spec: SweepSpec, base_parameters: BaseParameters, validate: Optional[Callable[[CaseInputs], None]] = None
) -> Iterator[CaseInputs]:
    """Every case of the spec, grid points in order, draws within each, one at a time: a
    grid of a million points is never held (:func:`case_count` says how many there are).

    Parameters
    ----------
    spec : SweepSpec
    base_parameters : callable
        ``(case, scenario) -> (duration_s, parameters)`` (:data:`BaseParameters`).
    validate : callable, optional
        Called with each case; raises for parameters its nodes would refuse
        (:func:`hls_tools.sweep.engine.validate_case`).

    Raises
    ------
    SweepSpecError
        An unknown node or parameter, a ROS-only parameter, a case or scenario that does not
        exist, or a value a node refuses (naming the case's values).
    """
    grid_keys = list(spec.grid)
    targets, bases, _ = _targets_and_bases(spec, base_parameters)
    rng = np.random.default_rng(spec.seed)
    draws = {key: _draw(rng, dist, args, spec.samples) for key, (dist, args) in spec.random.items()}
    n_samples = max(spec.samples, 1)
    for point in itertools.product(*(spec.grid[k] for k in grid_keys)):
        chosen = dict(zip(grid_keys, point))
        duration, base = bases[(chosen.get("case", spec.case), chosen.get("scenario", spec.scenario))]
        if spec.duration_s is not None:
            duration = spec.duration_s
        for i in range(n_samples):
            values = dict(chosen)
            values.update({key: draws[key][i] for key in spec.random})
            parameters = {node: dict(base[node]) for node in LOOP_NODES}
            for key, value in values.items():
                if key in SELECTORS:
                    continue
                node, parameter = targets[key]
                value = _coerce(value, parameters[node][parameter])
                values[key] = value
                parameters[node][parameter] = value
            inputs = CaseInputs(float(duration), parameters, values)
            if validate is not None:
                try:
                    validate(inputs)
                except SweepSpecError:
                    raise
                except ValueError as exc:
                    shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
                    raise _fail(spec.source, f"the case {shown} is refused: {exc}") from exc
            yield inputs
