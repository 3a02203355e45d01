"""Every design over the same plants of a friction box: the robust case's goal, as a table
and a figure.

For each case (Case 1, Case 2, the 2-DOF Case 2, the PID and ``robust``), every plant of the box
(:func:`hls_tools.sweep.friction_box.draw_plants`; the same plants for every case) runs a 1 mm
step and a ramp (``RAMP_SPEED_M_S``), and the nominal plant runs the step once more. Per
case: the plants that settle within ±1 µm and stay there, the median, 95th percentile and
worst time they take (a plant that never gets there counts as the worst:
:func:`hls_tools.metrics.settling_statistics`), the plants that hunt, the worst overshoot and
the median and worst ramp tracking error (peak to peak, after the report's transient).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .case import REFERENCE_NODE, SIM_NODE, CaseInputs
from .friction_box import FrictionBox, draw_plants

__all__ = [
    "ROBUSTNESS_CASES",
    "RAMP_SPEED_M_S",
    "STEP_M",
    "robustness_cases",
    "CaseRobustness",
    "robustness_table",
    "format_table",
    "robustness_markdown",
    "robustness_figure",
]

ROBUSTNESS_CASES = ("case1", "case2", "case2_2dof", "pid", "robust")
#: The ramp of the goal: slow enough that friction dominates [m/s].
RAMP_SPEED_M_S = 2.0e-4
#: The step of the goal [m].
STEP_M = 1.0e-3
NOMINAL = "nominal"


def robustness_cases(
    box: FrictionBox,
    cases: Sequence[str],
    base: Callable[[str, str], Tuple[float, Dict[str, Dict[str, Any]]]],
    model: str = "switch",
) -> List[CaseInputs]:
    """Every case on every plant of ``box`` (steps and ramps), and each case's nominal step.

    ``base`` is ``(case, scenario) -> (duration_s, {node: flat parameters})``
    (:func:`hls_bringup.sweep.base_parameters_for`). Each case's values carry ``case``,
    ``scenario`` and ``plant`` (the plant's index, or ``nominal``).
    """
    plants = draw_plants(box)
    out: List[CaseInputs] = []
    for case in cases:
        for scenario in ("step", "ramp"):
            duration, params = base(case, scenario)
            runs = [(NOMINAL, {})] if scenario == "step" else []
            runs += [
                (str(i), {k: v for k, v in p.items() if k.startswith(f"{SIM_NODE}.")})
                for i, p in enumerate(plants)
            ]
            for label, plant in runs:
                parameters = {node: dict(values) for node, values in params.items()}
                values: Dict[str, Any] = {
                    "case": case,
                    "scenario": scenario,
                    "plant": label,
                    f"{SIM_NODE}.friction.model": model,
                    **plant,
                }
                for key, value in values.items():
                    node, _, name = key.partition(".")
                    if name:
                        parameters[node][name] = value
                reference = parameters[REFERENCE_NODE]
                if scenario == "step":
                    reference["amplitude_m"] = STEP_M
                    duration = box.duration_s
                else:
                    reference["speed_m_s"] = RAMP_SPEED_M_S
                out.append(CaseInputs(float(duration), parameters, values))
    return out


@dataclass(frozen=True)
class CaseRobustness:
    """One row of the table (module docstring). Times in s, errors in m."""

    case: str
    design: str
    plants: int
    settled: int
    median_s: float
    p95_s: float
    worst_s: float
    hunting: int
    worst_overshoot_pct: float
    ramp_median_p2p_m: float
    ramp_worst_p2p_m: float
    nominal_s: float


def _finite(value: Any) -> float:
    return math.nan if value is None else float(value)


def robustness_table(
    rows: Sequence[Mapping[str, Any]], cases: Sequence[str] = ROBUSTNESS_CASES
) -> List[CaseRobustness]:
    """The table of the rows of :func:`robustness_cases`' runs (sweep rows)."""
    from ..metrics import settling_statistics

    table = []
    for case in cases:
        mine = [r for r in rows if r.get("case") == case]
        steps = [r for r in mine if r.get("scenario") == "step" and r.get("plant") != NOMINAL]
        ramps = [r for r in mine if r.get("scenario") == "ramp"]
        nominal = next((r for r in mine if r.get("plant") == NOMINAL), {})
        if not steps:
            continue
        stats = settling_statistics([r.get("time_within_tolerance_s") for r in steps])
        p2p = np.array([_finite(r.get("tracking_error_p2p_m")) for r in ramps])
        p2p = np.where(np.isnan(p2p), np.inf, p2p)  # a ramp without the metric: the worst
        table.append(
            CaseRobustness(
                case=case,
                design=str(steps[0].get("design")),
                plants=stats.runs,
                settled=int(round(stats.settled_fraction * stats.runs)),
                median_s=stats.median_s,
                p95_s=stats.p95_s,
                worst_s=stats.worst_s,
                hunting=sum(1 for r in steps if r.get("hunting")),
                worst_overshoot_pct=max((_finite(r.get("overshoot_pct")) for r in steps), default=math.nan),
                ramp_median_p2p_m=float(np.median(p2p)) if p2p.size else math.nan,
                ramp_worst_p2p_m=float(np.max(p2p)) if p2p.size else math.nan,
                nominal_s=_finite(nominal.get("time_within_tolerance_s")),
            )
        )
    return table


def _ms(value: float) -> str:
    return "never" if math.isinf(value) else ("–" if math.isnan(value) else f"{value * 1e3:.1f}")


def _um(value: float) -> str:
    return "∞" if math.isinf(value) else ("–" if math.isnan(value) else f"{value * 1e6:.2f}")


def format_table(table: Sequence[CaseRobustness]) -> str:
    """The table as markdown."""
    lines = [
        "| case | design | settle and stay | median [ms] | 95th percentile [ms] | worst [ms] "
        "| hunting | worst overshoot [%] | ramp p2p median / worst [µm] | nominal [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in table:
        lines.append(
            f"| `{row.case}` | {row.design} | {row.settled} of {row.plants} "
            f"({100 * row.settled / row.plants:.0f} %) | {_ms(row.median_s)} | {_ms(row.p95_s)} "
            f"| {_ms(row.worst_s)} | {row.hunting} | {row.worst_overshoot_pct:.3g} "
            f"| {_um(row.ramp_median_p2p_m)} / {_um(row.ramp_worst_p2p_m)} | {_ms(row.nominal_s)} |"
        )
    return "\n".join(lines)


def robustness_markdown(
    box: FrictionBox,
    model: str,
    table: Sequence[CaseRobustness],
    source: str,
    figure: Optional[str] = None,
    heading: str = "#",
) -> str:
    """The table with what it is over, for a report; ``source`` (markdown) says what made it."""
    lines = [
        f"{heading} Robustness over the friction box",
        "",
        f"{box.describe(post_step=False)}; {model} friction; per plant a 1 mm step "
        f"({box.duration_s:g} s) and a {RAMP_SPEED_M_S * 1e3:g} mm/s ramp; {source}. "
        "Settle and stay: within ±1 µm of the step from some instant to the end of the run; "
        "a plant that never gets there counts as the worst.",
        "",
        format_table(table),
        "",
    ]
    if figure:
        lines += [f"![robustness over the friction box]({figure})", ""]
    return "\n".join(lines)


def robustness_figure(
    rows: Sequence[Mapping[str, Any]], path: Path, cases: Sequence[str] = ROBUSTNESS_CASES, title: str = ""
) -> Path:
    """Two panels over the box's plants, one curve per case: the share of plants settled
    within ±1 µm against time (a plant that never settles never joins), and the share whose
    ramp tracking error stays below a p2p value; the goal's limits drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (settle_ax, ramp_ax) = plt.subplots(1, 2, figsize=(12.0, 4.6), constrained_layout=True)
    for case in cases:
        mine = [r for r in rows if r.get("case") == case]
        steps = [r for r in mine if r.get("scenario") == "step" and r.get("plant") != NOMINAL]
        ramps = [r for r in mine if r.get("scenario") == "ramp"]
        if not steps:
            continue
        label = str(steps[0].get("design"))
        times = np.sort(np.array([_finite(r.get("time_within_tolerance_s")) for r in steps]) * 1e3)
        share = np.arange(1, times.size + 1) / times.size
        finite = np.isfinite(times)
        settle_ax.step(
            np.concatenate(([0.0], times[finite])),
            np.concatenate(([0.0], share[finite])),
            where="post",
            label=f"{label} ({int(finite.sum())}/{times.size})",
        )
        p2p = np.sort(np.array([_finite(r.get("tracking_error_p2p_m")) for r in ramps]) * 1e6)
        if p2p.size:
            ramp_ax.step(
                np.concatenate(([0.0], p2p)), np.arange(p2p.size + 1) / p2p.size, where="post", label=label
            )
    settle_ax.axvline(150.0, color="k", ls="--", lw=1)
    settle_ax.set_xscale("symlog", linthresh=10.0)
    settle_ax.set_xlim(0.0, 2000.0)
    settle_ax.set_xlabel("time to settle and stay within ±1 µm after a 1 mm step [ms] (dashed: 150 ms)")
    settle_ax.set_ylabel("share of the box's plants")
    settle_ax.set_ylim(0.0, 1.02)
    settle_ax.legend(fontsize=8, loc="center right", title="settled / plants", title_fontsize=8)
    settle_ax.grid(alpha=0.3)
    ramp_ax.axvline(3.0, color="k", ls="--", lw=1)
    ramp_ax.set_xscale("log")
    ramp_ax.set_xlabel(f"ramp tracking error p2p at {RAMP_SPEED_M_S * 1e3:g} mm/s [µm] (dashed: 3 µm)")
    ramp_ax.set_ylabel("share of the box's plants at or below")
    ramp_ax.set_ylim(0.0, 1.02)
    ramp_ax.grid(alpha=0.3, which="both")
    fig.suptitle(title or "Over a random sample of the friction box")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
