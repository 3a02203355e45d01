"""A loop's verdict over a box of friction values: does it hunt anywhere in the box?

The ν-gap certificate (:mod:`hls_tools.sweep.certificate`) covers linear changes of the plant
and rightly leaves friction out. For the friction, the certificate is by simulation: plants
drawn uniformly from the box (``Fc <= Fs`` kept, as the Tustin model needs), each started
from a post-step state (a step of random size and direction from rest, which leaves the table
sticking wherever the approach ends) and run long enough for a stick-slip limit cycle to
show, under each friction model asked for (the switch model and LuGre disagree on hunting:
Hensen et al., Automatica 2003). Every run goes through the sweep's closed loop and the one
metrics module (:func:`hls_tools.metrics.positioning_metrics` decides hunting, and gives the
cycle's amplitude and period).

The verdict states its coverage: how many plants of the box, their seed, and for a box where
no run hunted the 95 % upper bound on the share of the box that hunts, ``1 - 0.05^(1/n)``
(about ``3/n``, the rule of three). For a linear loop the necessary condition of
Armstrong-Hélouvry & Amin (Automatica 1996; Olsson & Åström, IEEE TCST 2001), ``Fs > Fc``,
prunes the plants of the box that cannot hunt; the hybrid integrator is nonlinear and is run
on every plant. The describing-function screen (:mod:`hls_tools.describing_function`) is
checked against the simulation on the same plants as a confusion matrix.

Box file (YAML; values in the simulator's units)::

    friction:                         # uniform ranges, [low, high]
      static_n: [100.0, 180.0]
      coulomb_n: [60.0, 110.0]
      stribeck_velocity_m_s: [0.5e-3, 2.0e-3]
    plant:
      viscous_friction_n_s_per_m: [3500.0, 6500.0]
      mass_kg: [0.392, 0.588]
    models: [switch, lugre]           # ballscrew_sim's friction.model values
    samples: 100                      # plants per model
    seed: 0
    step_m: [0.1e-3, 2.0e-3]          # post-step states: a step of this size, either way
    duration_s: 2.0
    controller: {}                    # the controller node's parameters of the loop judged
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from hls_common.validation import finite_real, integer
from .case import CONTROLLER_NODE, REFERENCE_NODE, SIM_NODE, CaseInputs
from .errors import SweepSpecError

__all__ = [
    "FrictionBox",
    "load_box",
    "parse_box",
    "draw_plants",
    "box_cases",
    "ModelVerdict",
    "BoxVerdict",
    "box_verdict",
    "format_verdict",
    "CONFIDENCE",
]

#: The box's sections and the simulator parameters they range over.
BOX_PARAMETERS = {
    "friction": ("static_n", "coulomb_n", "stribeck_velocity_m_s"),
    "plant": ("viscous_friction_n_s_per_m", "mass_kg"),
}
TOP_LEVEL_KEYS = (*BOX_PARAMETERS, "models", "samples", "seed", "step_m", "duration_s", "controller")
#: Confidence of the bound on the hunting share of a box where no run hunted.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class FrictionBox:
    """A parsed box file (module docstring).

    Attributes
    ----------
    ranges : dict of {str: (float, float)}
        Simulator parameter (``friction.static_n``, ...) -> its uniform range.
    models : tuple of str
    samples, seed : int
    step_m : (float, float)
        The post-step states' step sizes [m].
    duration_s : float
    controller : dict
        Controller-node parameters of the loop judged (over the case's).
    source : str
    """

    ranges: Dict[str, Tuple[float, float]]
    models: Tuple[str, ...] = ("switch",)
    samples: int = 100
    seed: int = 0
    step_m: Tuple[float, float] = (0.1e-3, 2.0e-3)
    duration_s: float = 2.0
    controller: Dict[str, Any] = field(default_factory=dict)
    source: str = "<box>"

    def describe(self, post_step: bool = True) -> str:
        """One line of what the box is (``post_step``: with the verdict's post-step states)."""
        parts = [f"{name.split('.')[-1]} {low:.4g}-{high:.4g}" for name, (low, high) in self.ranges.items()]
        text = f"{', '.join(parts)}; {self.samples} plants (seed {self.seed})"
        if post_step:
            text += (
                f" per model, each after a step of {self.step_m[0] * 1e3:g}-"
                f"{self.step_m[1] * 1e3:g} mm, {self.duration_s:g} s"
            )
        return text


def _fail(source: str, key: str, message: str) -> SweepSpecError:
    return SweepSpecError(f"{source}:{key}", message)


def _number(source: str, key: str, value: Any) -> float:
    return finite_real(f"{source}:{key}", value, error=SweepSpecError)


def _range(source: str, key: str, value: Any) -> Tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise _fail(source, key, f"must be [low, high], got {value!r}")
    low, high = (_number(source, key, v) for v in value)
    if not 0.0 < low <= high:
        raise _fail(source, key, f"must have 0 < low <= high, got {value!r}")
    return low, high


def parse_box(document: Any, source: str = "<box>") -> FrictionBox:
    """Validate a box document (module docstring).

    Raises
    ------
    SweepSpecError
        Naming the key at fault (``FILE:friction.static_n``).
    """
    from hls_common.params_file import check_known

    from ballscrew_sim.plant import FRICTION_MODELS

    if not isinstance(document, Mapping):
        raise _fail(source, "", f"must be a mapping of {', '.join(TOP_LEVEL_KEYS)}")
    check_known(list(document), TOP_LEVEL_KEYS, what="friction box key", source=source, error=SweepSpecError)
    ranges: Dict[str, Tuple[float, float]] = {}
    for section, names in BOX_PARAMETERS.items():
        block = document.get(section, {}) or {}
        if not isinstance(block, Mapping):
            raise _fail(source, section, "must be a mapping of parameter: [low, high]")
        check_known(
            list(block), names, what=f"{section} range", source=f"{source}:{section}", error=SweepSpecError
        )
        for name, value in block.items():
            ranges[f"{section}.{name}"] = _range(source, f"{section}.{name}", value)
    if not ranges:
        raise _fail(source, "friction", "the box ranges over nothing")
    models = document.get("models", ["switch"])
    if not isinstance(models, list) or not models or any(m not in FRICTION_MODELS for m in models):
        raise _fail(source, "models", f"must be a list of {'|'.join(FRICTION_MODELS)}, got {models!r}")
    samples = document.get("samples", 100)
    seed = document.get("seed", 0)
    for key, value, low in (("samples", samples, 1), ("seed", seed, 0)):
        integer(f"{source}:{key}", value, minimum=low, error=SweepSpecError)
    controller = document.get("controller", {}) or {}
    if not isinstance(controller, Mapping):
        raise _fail(source, "controller", "must be a mapping of controller-node parameters")
    return FrictionBox(
        ranges=ranges,
        models=tuple(models),
        samples=samples,
        seed=seed,
        step_m=_range(source, "step_m", document.get("step_m", [0.1e-3, 2.0e-3])),
        duration_s=_number(source, "duration_s", document.get("duration_s", 2.0)),
        controller=dict(controller),
        source=source,
    )


def load_box(path: Path) -> FrictionBox:
    """:func:`parse_box` of a YAML file (the suite's one params-file reader's YAML rules)."""
    from .spec import read_spec_document

    return parse_box(read_spec_document(Path(path), "friction box"), str(path))


def draw_plants(box: FrictionBox) -> List[Dict[str, float]]:
    """``box.samples`` plants, uniform over the box with ``Fc <= Fs`` (a draw that breaks it
    is drawn again), each with the signed step of its post-step state
    (``reference_node.amplitude_m``)."""
    rng = np.random.default_rng(box.seed)
    plants: List[Dict[str, float]] = []
    while len(plants) < box.samples:
        plant = {
            f"{SIM_NODE}.{name}": float(rng.uniform(low, high)) for name, (low, high) in box.ranges.items()
        }
        size = float(rng.uniform(*box.step_m)) * (1.0 if rng.random() < 0.5 else -1.0)
        fs = plant.get(f"{SIM_NODE}.friction.static_n")
        fc = plant.get(f"{SIM_NODE}.friction.coulomb_n")
        if fs is not None and fc is not None and fc > fs:
            continue
        plant[f"{REFERENCE_NODE}.amplitude_m"] = size
        plants.append(plant)
    return plants


def box_cases(box: FrictionBox, base: Mapping[str, Mapping[str, Any]]) -> List[CaseInputs]:
    """The cases of the verdict: every plant under every model, on the loop of ``base``
    (``{node: complete flat parameters}`` of a step scenario) with ``box.controller`` over it.

    Raises
    ------
    SweepSpecError
        ``box.controller`` names a parameter the controller node does not have.
    """
    from hls_common.params_file import check_known

    check_known(
        list(box.controller),
        list(base[CONTROLLER_NODE]),
        what="controller parameter",
        source=f"{box.source}:controller",
        error=SweepSpecError,
    )
    cases = []
    for model in box.models:
        for plant in draw_plants(box):
            parameters = {node: dict(values) for node, values in base.items()}
            parameters[CONTROLLER_NODE].update(box.controller)
            values = {f"{SIM_NODE}.friction.model": model, **plant}
            for key, value in values.items():
                node, _, name = key.partition(".")
                parameters[node][name] = value
            cases.append(CaseInputs(box.duration_s, parameters, values))
    return cases


@dataclass(frozen=True)
class ModelVerdict:
    """The verdict under one friction model.

    Attributes
    ----------
    model : str
    plants : int
        Runs that ran (the pruned and the failed ones are not among them).
    pruned : int
        Plants the necessary condition rules out (``Fs <= Fc``: a linear loop cannot hunt).
    failed : int
        Runs that could not run (their error is in the rows).
    hunting, settled, stuck : int
    worst : dict or None
        The hunting run of the largest amplitude: its ``amplitude_m``, ``period_s`` and the
        swept ``values``.
    hunting_share_bound : float
        With no run hunting, the share of the box that hunts is below this at
        :data:`CONFIDENCE`; NaN otherwise.
    """

    model: str
    plants: int
    pruned: int
    failed: int
    hunting: int
    settled: int
    stuck: int
    worst: Optional[Dict[str, Any]]
    hunting_share_bound: float


@dataclass(frozen=True)
class BoxVerdict:
    """The box's verdict: per model, and the describing-function screen's confusion matrix
    (``{"true_positive", "false_positive", "false_negative", "true_negative"}`` against the
    switch model's simulation, or None when the screen does not apply)."""

    label: str
    models: List[ModelVerdict]
    screen: Optional[Dict[str, int]] = None
    screen_note: str = ""

    @property
    def hunts(self) -> bool:
        return any(m.hunting for m in self.models)


def _pruned(row: Mapping[str, Any]) -> bool:
    fs = row.get(f"{SIM_NODE}.friction.static_n")
    fc = row.get(f"{SIM_NODE}.friction.coulomb_n")
    return fs is not None and fc is not None and fs <= fc


def box_verdict(
    rows: Sequence[Mapping[str, Any]], linear: bool, screen: Optional[Sequence[Optional[bool]]] = None
) -> BoxVerdict:
    """The verdict of the rows of :func:`box_cases`' runs (sweep rows, in the same order).

    Parameters
    ----------
    rows : sequence of dict
    linear : bool
        The loop is linear (no hybrid integrator): the necessary condition ``Fs > Fc`` prunes.
    screen : sequence of bool or None, optional
        The describing-function screen's prediction for each row (None where not computed).
    """
    label = next((r["design"] for r in rows if r.get("design")), "?")
    by_model: Dict[str, List[int]] = {}
    for i, row in enumerate(rows):
        by_model.setdefault(str(row.get(f"{SIM_NODE}.friction.model")), []).append(i)
    verdicts = []
    for model, indices in by_model.items():
        ran, pruned, failed = [], 0, 0
        for i in indices:
            row = rows[i]
            if linear and _pruned(row):
                pruned += 1
            elif row.get("error"):
                failed += 1
            else:
                ran.append(row)
        hunting = [r for r in ran if r.get("hunting")]
        worst = max(hunting, key=lambda r: r.get("hunting_amplitude_m") or 0.0, default=None)
        verdicts.append(
            ModelVerdict(
                model=model,
                plants=len(ran),
                pruned=pruned,
                failed=failed,
                hunting=len(hunting),
                settled=sum(1 for r in ran if r.get("positioning_state") == "settled"),
                stuck=sum(1 for r in ran if r.get("positioning_state") == "stuck"),
                worst=None
                if worst is None
                else {
                    "amplitude_m": worst.get("hunting_amplitude_m"),
                    "period_s": worst.get("hunting_period_s"),
                    "values": {k: v for k, v in worst.items() if k.startswith(f"{SIM_NODE}.")},
                },
                hunting_share_bound=(
                    1.0 - (1.0 - CONFIDENCE) ** (1.0 / len(ran)) if ran and not hunting else math.nan
                ),
            )
        )
    matrix = None
    if screen is not None:
        matrix = {"true_positive": 0, "false_positive": 0, "false_negative": 0, "true_negative": 0}
        for row, predicted in zip(rows, screen):
            if predicted is None or row.get("error"):
                continue
            simulated = bool(row.get("hunting"))
            key = (
                ("true_positive" if simulated else "false_positive")
                if predicted
                else ("false_negative" if simulated else "true_negative")
            )
            matrix[key] += 1
    return BoxVerdict(label=label, models=verdicts, screen=matrix)


def format_verdict(verdict: BoxVerdict, box: FrictionBox) -> str:
    """The verdict for people: one line per model, the screen's matrix, the conclusion."""
    lines = [f"friction box ({box.source}): {box.describe()}", f"loop: {verdict.label}"]
    for m in verdict.models:
        extra = []
        if m.pruned:
            extra.append(f"{m.pruned} pruned (Fs <= Fc: a linear loop cannot hunt)")
        if m.failed:
            extra.append(f"{m.failed} could not run")
        head = f"  {m.model}: {m.plants} plants: {m.settled} settled, {m.stuck} stuck, {m.hunting} hunting"
        if m.hunting:
            w = m.worst or {}
            where = ", ".join(
                f"{k.split('.')[-1]} {v:.4g}"
                for k, v in (w.get("values") or {}).items()
                if isinstance(v, float)
            )
            head += (
                f"; worst limit cycle {1e6 * (w.get('amplitude_m') or math.nan):.2f} um "
                f"amplitude, period {w.get('period_s') or math.nan:.3g} s ({where})"
            )
        else:
            head += (
                f"; no hunting found (the hunting share of the box is below "
                f"{100 * m.hunting_share_bound:.1f} % at {100 * CONFIDENCE:.0f} % confidence)"
            )
        lines.append(head + ("; " + "; ".join(extra) if extra else ""))
    if verdict.screen is not None:
        s = verdict.screen
        lines.append("  describing-function screen (a screen, not a certificate) against the simulation:")
        lines.append(
            f"    predicted hunting: {s['true_positive']} hunted, "
            f"{s['false_positive']} did not; predicted none: {s['false_negative']} "
            f"hunted, {s['true_negative']} did not"
        )
    elif verdict.screen_note:
        lines.append(f"  describing-function screen: {verdict.screen_note}")
    lines.append(
        f"verdict: {'HUNTS in the box' if verdict.hunts else 'free of hunting over the box'}"
        f" ({', '.join(m.model for m in verdict.models)} friction)"
    )
    return "\n".join(lines)
