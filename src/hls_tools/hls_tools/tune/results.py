"""What a tune leaves in its directory: ``trials.parquet``, ``best.yaml``, ``pareto.png``
and ``summary.md``.

``trials.parquet`` is derived from the study's journal (the source of truth) after every
trial, written to a temporary file and renamed, so that a stopped tune leaves a readable
table of what it finished. ``best.yaml`` is a ``design_node`` params file of the best
feasible design (every design parameter that differs from the package's defaults), which
``hls design --params`` and ``hls run --params`` take as it is.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from hls_common.params_file import dump_params_file

from ..report import TABLE_ROWS
from .spec import TuneSpec

__all__ = [
    "PARETO_AXES",
    "trial_rows",
    "write_trials",
    "best_trial",
    "write_best",
    "pareto_front",
    "write_pareto",
    "write_summary",
]

_REPORT_ROWS = {key: (heading, scale) for key, heading, scale, _ in TABLE_ROWS}


def _column(where: str, metric: str) -> Tuple[str, str, float]:
    """``(worst-case key, heading, scale)`` of ``metric`` at ``where`` (a scenario, ``*``
    for every scenario, ``nominal.SCENARIO``), with the report's heading and unit."""
    heading, scale = _REPORT_ROWS[metric]
    return f"{where}.{metric}", f"{'nominal' if where.startswith('nominal') else 'worst'} {heading}", scale


#: The Pareto figure's three worst cases: overshoot against ramp tracking against peak current.
PARETO_AXES: Tuple[Tuple[str, str, float], ...] = (
    _column("step", "overshoot_pct"),
    _column("ramp", "tracking_error_p2p_m"),
    _column("*", "peak_current_a"),
)
#: Columns of the table in summary.md.
SUMMARY_COLUMNS: Tuple[Tuple[str, str, float], ...] = (
    *PARETO_AXES[:1],
    _column("step", "time_within_tolerance_s"),
    *PARETO_AXES[1:],
    _column("nominal.step", "time_within_tolerance_s"),
    _column("nominal.ramp", "tracking_error_p2p_m"),
)
MARGIN_COLUMNS: Tuple[Tuple[str, str, str], ...] = (
    ("phase_margin_deg", "PM [°]", "{:.1f}"),
    ("gain_margin_db", "GM [dB]", "{:.1f}"),
    ("ncf_margin", "b", "{:.3f}"),
    ("crossover_rad_s", "crossover [rad/s]", "{:.0f}"),
)


def trial_rows(study, spec: TuneSpec) -> List[Dict[str, Any]]:
    """One flat row per finished trial (``value.*``, ``worst.*``, ``analysis.*``,
    ``violation.*`` columns)."""
    import optuna

    from .study import feasible

    rows = []
    for trial in study.get_trials(deepcopy=False):
        if trial.state == optuna.trial.TrialState.RUNNING:
            continue
        attrs = trial.user_attrs
        row: Dict[str, Any] = {
            "trial": trial.number,
            "state": trial.state.name,
            "objective": trial.value if trial.values else None,
            "feasible": feasible(trial),
            "error": attrs.get("error"),
            "wall_time_s": attrs.get("wall_time_s"),
        }
        row.update({f"value.{t.name}": attrs.get("values", trial.params).get(t.name) for t in spec.tunables})
        row.update({f"violation.{k}": v for k, v in trial.constraints.items()})
        row.update({f"analysis.{k}": _number(v) for k, v in (attrs.get("analysis") or {}).items()})
        row.update(
            {f"worst.{k}": _number(v) for k, v in (attrs.get("worst") or {}).items() if k != "first_error"}
        )
        rows.append(row)
    return rows


def _number(value: Any) -> Any:
    if isinstance(value, bool):
        return float(value)
    return value


def write_trials(study, spec: TuneSpec, directory: Path) -> Path:
    """``DIR/trials.parquet`` (atomically replaced)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = trial_rows(study, spec)
    names: List[str] = []
    for row in rows:
        names += [k for k in row if k not in names]
    table = pa.Table.from_pylist([{k: row.get(k) for k in names} for row in rows])
    path = Path(directory) / "trials.parquet"
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def best_trial(study):
    """The feasible trial of the lowest objective, or None."""
    from .study import feasible

    done = [t for t in study.get_trials(deepcopy=False) if feasible(t)]
    return min(done, key=lambda t: (t.value, t.number)) if done else None


def write_best(trial, base_design: Mapping[str, Any], directory: Path) -> Path:
    """``DIR/best.yaml``: the design node parameters of ``trial`` that differ from the
    package defaults."""
    from hls_design.params import default_params

    defaults = default_params()
    design = {**base_design, **trial.user_attrs["overrides"]}
    changed = {k: v for k, v in design.items() if defaults.get(k) != v}
    # "/**/": the design node of any axis (a bare name would be the root namespace for ROS).
    return dump_params_file({"/**/design_node": changed}, Path(directory) / "best.yaml")


def _point(worst: Mapping[str, Any]) -> Optional[Tuple[float, ...]]:
    values = []
    for key, _, scale in PARETO_AXES:
        value = worst.get(key)
        if value is None or not math.isfinite(value):
            return None
        values.append(value * scale)
    return tuple(values)


def pareto_front(points: Sequence[Tuple[float, ...]]) -> List[int]:
    """Indices of the points no other point dominates (all axes minimised)."""
    front = []
    for i, p in enumerate(points):
        dominated = any(
            all(a <= b for a, b in zip(q, p)) and any(a < b for a, b in zip(q, p))
            for j, q in enumerate(points)
            if j != i
        )
        if not dominated:
            front.append(i)
    return front


def write_pareto(
    study, baselines: Mapping[str, Mapping[str, Any]], directory: Path, best_number: Optional[int]
) -> Optional[Path]:
    """``DIR/pareto.png``: worst overshoot against worst ramp p2p, coloured by worst peak
    current; the Pareto front of the feasible trials joined, the baselines and the best
    design marked. None when the spec has no step or no ramp scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .study import feasible

    trials = [t for t in study.get_trials(deepcopy=False) if t.user_attrs.get("worst")]
    points = [(t, _point(t.user_attrs["worst"])) for t in trials]
    points = [(t, p) for t, p in points if p is not None]
    marks = {name: _point(b.get("worst") or {}) for name, b in baselines.items()}
    if not points and not any(marks.values()):
        return None
    good = [(t, p) for t, p in points if feasible(t)]
    bad = [p for t, p in points if not feasible(t)]
    fig, ax = plt.subplots(figsize=(8.0, 5.6))
    currents = [p[2] for _, p in points] + [m[2] for m in marks.values() if m]
    vmin, vmax = min(currents), max(currents)
    if bad:
        ax.scatter(
            [p[0] for p in bad], [p[1] for p in bad], marker="x", c="0.7", s=18, label="violates a constraint"
        )
    if good:
        sc = ax.scatter(
            [p[0] for _, p in good],
            [p[1] for _, p in good],
            c=[p[2] for _, p in good],
            cmap="viridis",
            vmin=vmin,
            vmax=vmax,
            s=22,
            label="feasible trial",
        )
        fig.colorbar(sc, ax=ax, label=PARETO_AXES[2][1])
        # The front is non-dominated in all three worst cases, so it is circled, not joined:
        # in this projection it need not be monotonic.
        front = [good[i][1] for i in pareto_front([p for _, p in good])]
        ax.scatter(
            [p[0] for p in front],
            [p[1] for p in front],
            facecolors="none",
            edgecolors="tab:red",
            s=70,
            label="Pareto front (3 worst cases)",
        )
    symbols = ["s", "D", "^", "v", "P", "X"]
    for k, (name, mark) in enumerate(marks.items()):
        if mark is None:
            continue
        ax.scatter(
            [mark[0]],
            [mark[1]],
            marker=symbols[k % len(symbols)],
            s=90,
            c="black",
            label=f"{baselines[name].get('label', name)} ({mark[2]:.2f} A)",
        )
    chosen = next((p for t, p in good if t.number == best_number), None)
    if chosen is not None:
        ax.scatter(
            [chosen[0]],
            [chosen[1]],
            marker="*",
            s=320,
            c="gold",
            edgecolors="black",
            zorder=5,
            label=f"best: trial {best_number} ({chosen[2]:.2f} A)",
        )
    ax.set_xlabel(PARETO_AXES[0][1])
    ax.set_ylabel(PARETO_AXES[1][1])
    ax.set_yscale("log")
    ax.set_xscale("symlog", linthresh=0.1)
    xs = [p[0] for _, p in points] + [m[0] for m in marks.values() if m]
    ax.set_xlim(0.0, 1.6 * max(xs) if max(xs) > 0 else 1.0)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("hls tune: worst cases over the uncertainty set")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(directory) / "pareto.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _cell(value: Any, scale: float, fmt: str) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and not math.isfinite(value):
        return "never" if value > 0 else "–"
    return fmt.format(value * scale)


def _table_row(
    name: str, worst: Mapping[str, Any], analysis: Mapping[str, Any], objective: Optional[float]
) -> str:
    cells = [name, "–" if objective is None else f"{objective:.4g}"]
    cells += [_cell(worst.get(k), scale, "{:.4g}") for k, _, scale in SUMMARY_COLUMNS]
    cells += [_cell(analysis.get(k), 1.0, fmt) for k, _, fmt in MARGIN_COLUMNS]
    return "| " + " | ".join(cells) + " |"


def write_summary(
    study,
    spec: TuneSpec,
    baselines: Mapping[str, Mapping[str, Any]],
    directory: Path,
    run: Mapping[str, Any],
    dropped: Mapping[str, Sequence[str]],
    pareto: Optional[Path],
) -> Path:
    """``DIR/summary.md``: the best design against the baselines, the goal's checks, the
    Pareto figure."""
    import optuna

    from .study import feasible

    directory = Path(directory)
    trials = [t for t in study.get_trials(deepcopy=False) if t.state != optuna.trial.TrialState.RUNNING]
    n_feasible = sum(feasible(t) for t in trials)
    best = best_trial(study)
    lines = [
        "# Tune summary",
        "",
        f"Base: case `{spec.case}`; scenarios {', '.join(f'`{s}`' for s in spec.scenarios)}; "
        f"{len(spec.tunables)} parameters: "
        + ", ".join(f"`{t.name}` ({t.kind} {t.low:g}–{t.high:g})" for t in spec.tunables)
        + ".",
        "Objective: minimise "
        + " + ".join(
            f"{t.weight:g} × worst `{t.key}`" + (f" / {t.scale:g}" if t.scale != 1.0 else "")
            for t in spec.objective
        )
        + ".",
        "Constraints: " + ("; ".join(c.text() for c in spec.constraints) or "none") + ".",
        "",
    ]
    lines += [
        f"{len(trials)} trials ({n_feasible} feasible, "
        f"{sum(t.state == optuna.trial.TrialState.FAIL for t in trials)} failed); this run: "
        f"{run.get('ran', 0)} trials in {run.get('wall_time_s', 0.0):.0f} s on "
        f"{run.get('workers', 0)} workers."
    ]
    if dropped:
        lines.append(
            f"Plants the simulator refuses, left out: "
            f"{len(next(iter(dropped.values())))} per scenario (e.g. "
            f"{next(iter(dropped.values()))[0]})."
        )
    lines += [
        "",
        "## Worst cases over the uncertainty set (and at the nominal plant)",
        "",
        "| design | objective | "
        + " | ".join(h for _, h, _ in SUMMARY_COLUMNS)
        + " | "
        + " | ".join(h for _, h, _ in MARGIN_COLUMNS)
        + " |",
        "|" + "---|" * (2 + len(SUMMARY_COLUMNS) + len(MARGIN_COLUMNS)),
    ]
    for name, record in baselines.items():
        lines.append(
            _table_row(
                record.get("label", name),
                record.get("worst") or {},
                record.get("analysis") or {},
                record.get("objective"),
            )
        )
    if best is not None:
        lines.append(
            _table_row(
                f"**best (trial {best.number})**",
                best.user_attrs["worst"],
                best.user_attrs.get("analysis") or {},
                best.value,
            )
        )
    lines += [
        "",
        "Margins are the design node's analysis at the nominal plant (PID: not analysed by the design node).",
    ]
    if best is None:
        lines += ["", "**No feasible design was found.**"]
    else:
        lines += ["", f"## Best design: trial {best.number}", ""]
        lines += [f"- `{name}` = {value:.6g}" for name, value in best.user_attrs["values"].items()]
        lines += [
            "",
            "`best.yaml` holds it as a design_node params file: "
            "`hls design --params best.yaml`, `hls run --params best.yaml --case "
            f"{spec.case} --scenario step`.",
        ]
        worst = best.user_attrs["worst"]
        lines += [
            "",
            "Cases of the best design: "
            f"{worst['cases']} ({worst['diverged']} diverged, {worst['uncertified']} without a "
            "ν-gap certificate).",
        ]
        lines += ["", "## Against the baselines", ""]
        lines += _comparisons(worst, baselines)
    lines += [
        "",
        "![Pareto](pareto.png)"
        if pareto is not None
        else "No Pareto figure: it plots the worst step overshoot against the worst ramp "
        "tracking error, and needs the step and ramp scenarios.",
        "",
    ]
    path = directory / "summary.md"
    path.write_text("\n".join(lines))
    return path


def _comparisons(worst: Mapping[str, Any], baselines: Mapping[str, Mapping[str, Any]]) -> List[str]:
    """Lines comparing the best design's worst cases with each baseline's (computed)."""
    out = []
    for key, header, scale in SUMMARY_COLUMNS[:4]:
        mine = worst.get(key)
        if mine is None:
            continue
        parts = []
        for name, record in baselines.items():
            theirs = (record.get("worst") or {}).get(key)
            if theirs is None or not math.isfinite(theirs) or theirs == 0.0:
                continue
            parts.append(
                f"{record.get('label', name)} {_cell(theirs, scale, '{:.4g}')} (ratio {mine / theirs:.2f})"
            )
        out.append(f"- {header}: {_cell(mine, scale, '{:.4g}')}" + ("; " + ", ".join(parts) if parts else ""))
    return out
