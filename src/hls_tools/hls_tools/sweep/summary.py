"""``DIR/summary.md`` of a sweep: the worst case of each design, heatmaps and the ν-gap scatter.

* **Worst case.** For each design, the worst value of each metric over all its cases (and
  the case where it occurs); the design whose worst ``rank_by`` metric is the smallest wins.
  ``rank_by`` defaults to ``overshoot_pct`` for steps and ``tracking_error_p2p_m`` for
  ramps. A settling time that never came (NaN) counts as the worst.
* **Heatmaps** of overshoot, residual error and ramp stick-slip peak-to-peak over the first
  two numeric swept parameters (more than 12 values are binned into 8), one panel per
  design; each cell shows the worst case over everything else swept.
* **ν-gap scatter**: δν of each case against its outcome, certified cases filled, with each
  design's margin b drawn; and the counts of what the certificate does not cover.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..report import TIME_TO_METRICS
from .spec import SELECTORS, SweepSpec

__all__ = ["write_summary", "worst_cases", "rank_metric", "certificate_counts"]

#: Metrics of the worst-case table: (column, label, unit scale, unit, worse is larger |x|).
TABLE_METRICS = (
    ("overshoot_pct", "overshoot", 1.0, "%"),
    ("settling_time_s", "settling (2 %)", 1.0, "s"),
    ("time_within_tolerance_s", "time to ±1 µm", 1e3, "ms"),
    ("hold_error_max_abs_m", "hold error", 1e6, "µm"),
    ("residual_error_counts", "residual error", 1.0, "counts"),
    ("tracking_error_p2p_m", "tracking p2p", 1e6, "µm"),
    ("stick_slip_events", "stick-slip events", 1.0, ""),
    ("peak_current_a", "peak current", 1.0, "A"),
)
HEATMAP_METRICS = (
    ("overshoot_pct", "overshoot [%]", 1.0),
    ("residual_error_counts", "|residual error| [counts]", 1.0),
    ("tracking_error_p2p_m", "ramp tracking error p2p [µm]", 1e6),
)
#: An overshoot beyond the ±1 µm positioning tolerance counts as an overshoot.
TOLERANCE_M = 1e-6


def _columns(table) -> Dict[str, np.ndarray]:
    out: Dict[str, np.ndarray] = {}
    for name in table.column_names:
        values = table.column(name).to_pylist()
        if all(v is None or isinstance(v, (int, float)) for v in values) and any(
            isinstance(v, (int, float)) for v in values
        ):
            out[name] = np.array([np.nan if v is None else float(v) for v in values])
        else:
            out[name] = np.array(values, dtype=object)
    return out


def _badness(column: str, values: np.ndarray) -> np.ndarray:
    """Larger is worse: |x| for signed errors, NaN settling as +inf."""
    values = np.asarray(values, dtype=float)
    if column in TIME_TO_METRICS:
        return np.where(np.isnan(values), np.inf, values)
    return np.abs(values)


def rank_metric(spec: SweepSpec, columns: Dict[str, np.ndarray]) -> str:
    """The metric the worst case is ranked by (``summary.rank_by`` or by reference kind)."""
    if spec.summary.get("rank_by"):
        return str(spec.summary["rank_by"])
    kinds = [k for k in columns.get("reference_kind", []) if isinstance(k, str)]
    return "overshoot_pct" if kinds and kinds.count("step") >= len(kinds) / 2 else "tracking_error_p2p_m"


def worst_cases(
    columns: Dict[str, np.ndarray], swept: Sequence[str]
) -> Dict[str, Dict[str, Tuple[float, str, str]]]:
    """``{design: {metric: (worst value, case_id, the case's swept values)}}``."""
    out: Dict[str, Dict[str, Tuple[float, str, str]]] = {}
    designs = columns["design"]
    ok = np.array([e is None for e in columns["error"]])
    steps = np.array([k == "step" for k in columns["reference_kind"]])
    for design in sorted({d for d in designs if isinstance(d, str)}):
        out[design] = {}
        for column, *_ in TABLE_METRICS:
            # A settling time applies to steps only; there NaN means "never settled".
            mask = (designs == design) & ok & (steps if column in TIME_TO_METRICS else True)
            if column not in columns or not np.any(mask):
                continue
            values = np.asarray(columns[column], dtype=float)[mask]
            if np.all(np.isnan(values)) and column not in TIME_TO_METRICS:
                continue
            bad = _badness(column, values)
            bad = np.where(np.isnan(bad), -np.inf, bad)
            i = int(np.argmax(bad))
            index = np.flatnonzero(mask)[i]
            where = ", ".join(f"{k} = {_fmt(columns[k][index])}" for k in swept)
            out[design][column] = (float(values[i]), str(columns["case_id"][index]), where)
    return out


def positioning_table(columns: Dict[str, np.ndarray]) -> Dict[str, Dict[str, Any]]:
    """Per design, over its steps that ran: how many settle and stay within the band, their
    :func:`hls_tools.metrics.settling_statistics` (a plant that never gets there counts as the
    worst), and how many hunt or rest outside the band.

    Returns
    -------
    dict
        ``{design: {"statistics": SettlingStatistics, "hunting": int, "stuck": int}}``.
    """
    from ..metrics import settling_statistics

    out: Dict[str, Dict[str, Any]] = {}
    if "time_within_tolerance_s" not in columns:
        return out
    ok = np.array([e is None for e in columns["error"]])
    steps = np.array([k == "step" for k in columns["reference_kind"]])
    states = columns.get("positioning_state", np.array([None] * len(ok), dtype=object))
    for design in sorted({d for d in columns["design"] if isinstance(d, str)}):
        mask = (columns["design"] == design) & ok & steps
        if not np.any(mask):
            continue
        out[design] = {
            "statistics": settling_statistics(
                np.asarray(columns["time_within_tolerance_s"], dtype=float)[mask]
            ),
            "hunting": int(sum(1 for x in states[mask] if x == "hunting")),
            "stuck": int(sum(1 for x in states[mask] if x == "stuck")),
        }
    return out


def _ms(value: float) -> str:
    return "never" if math.isinf(value) else ("–" if math.isnan(value) else f"{value * 1e3:.1f}")


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _shown(metric: str, value: float) -> str:
    """A metric's value in the unit of the worst-case table."""
    for column, _, scale, unit in TABLE_METRICS:
        if column == metric:
            return f"{value * scale:.4g} {unit}".strip()
    return _fmt(value)


def certificate_counts(columns: Dict[str, np.ndarray]) -> Dict[str, int]:
    """Counts of what the ν-gap certificate says and what the simulation showed."""
    certified = np.array([c is True or c == 1.0 for c in columns["certified_stable"]])
    known = np.array(
        [not (c is None or (isinstance(c, float) and math.isnan(c))) for c in columns["certified_stable"]]
    )
    diverged = np.array([d is True or d == 1.0 for d in columns["diverged"]])
    stuck = (
        np.nan_to_num(np.asarray(columns.get("stick_slip_events", np.zeros(len(certified))), dtype=float)) > 0
    )
    overshoot = np.nan_to_num(np.asarray(columns.get("overshoot_pct", np.zeros(len(certified))), dtype=float))
    step = np.nan_to_num(np.asarray(columns.get("step_size_m", np.zeros(len(certified))), dtype=float))
    overshot = overshoot / 100.0 * np.abs(step) > TOLERANCE_M
    return {
        "cases": int(known.sum()),
        "certified": int((certified & known).sum()),
        "certified_stick_slip_or_overshoot": int((certified & (stuck | overshot)).sum()),
        "certified_diverged": int((certified & diverged).sum()),
        "uncertified": int((~certified & known).sum()),
        "uncertified_diverged": int((~certified & known & diverged).sum()),
    }


def _numeric_keys(spec: SweepSpec, columns: Dict[str, np.ndarray]) -> List[str]:
    """The heatmaps' two axes: ``summary.heatmap``, else the first two numeric swept keys."""
    chosen = spec.summary.get("heatmap")
    if chosen:
        return [k for k in chosen if k in columns and columns[k].dtype != object]
    keys = [
        k
        for k in spec.swept_keys
        if k not in SELECTORS
        and k in columns
        and columns[k].dtype != object
        and len(np.unique(columns[k][~np.isnan(columns[k])])) > 1
    ]
    return keys[:2]


def _bins(values: np.ndarray) -> Tuple[np.ndarray, List[str]]:
    distinct = np.unique(values)
    if distinct.size <= 12:
        return np.searchsorted(distinct, values), [f"{v:.4g}" for v in distinct]
    edges = np.linspace(distinct[0], distinct[-1], 9)
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, 7)
    return index, [f"{(edges[i] + edges[i + 1]) / 2:.4g}" for i in range(8)]


def _heatmaps(columns, keys: List[str], designs: List[str], directory: Path) -> List[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    xi, xlabels = _bins(columns[keys[0]])
    yi, ylabels = _bins(columns[keys[1]])
    ok = np.array([e is None for e in columns["error"]])
    for column, label, scale in HEATMAP_METRICS:
        if column not in columns or np.all(np.isnan(np.asarray(columns[column], dtype=float))):
            continue
        values = np.abs(np.asarray(columns[column], dtype=float)) * scale
        grids = []
        for design in designs:
            grid = np.full((len(ylabels), len(xlabels)), np.nan)
            mask = (columns["design"] == design) & ok
            for i in np.flatnonzero(mask):
                if not np.isnan(values[i]):
                    cell = grid[yi[i], xi[i]]
                    grid[yi[i], xi[i]] = values[i] if np.isnan(cell) else max(cell, values[i])
            grids.append(grid)
        finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else np.array([])
        vmax = float(finite.max()) if finite.size else 1.0
        fig, axes = plt.subplots(
            1, len(designs), figsize=(4.2 * len(designs) + 1.0, 3.8), squeeze=False, constrained_layout=True
        )
        for ax, design, grid in zip(axes[0], designs, grids):
            image = ax.imshow(
                grid, origin="lower", aspect="auto", cmap="viridis", vmin=0.0, vmax=vmax if vmax > 0 else 1.0
            )
            ax.set_xticks(range(len(xlabels)), xlabels, rotation=45, fontsize=8)
            ax.set_yticks(range(len(ylabels)), ylabels, fontsize=8)
            ax.set_xlabel(keys[0], fontsize=8)
            ax.set_ylabel(keys[1], fontsize=8)
            ax.set_title(design)
            for (r, c), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(
                        c,
                        r,
                        f"{v:.3g}",
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="white" if v < 0.6 * vmax else "black",
                    )
        fig.colorbar(image, ax=axes[0].tolist(), label=f"worst {label}")
        fig.suptitle(f"Worst {label} per cell (over every other swept value)")
        path = directory / f"heatmap_{column}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _scatter(
    columns, metric: str, designs: List[str], margins: Dict[str, float], directory: Path
) -> Optional[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gap = np.asarray(columns["nu_gap"], dtype=float)
    if np.all(np.isnan(gap)) or metric not in columns:
        return None
    outcome = np.abs(np.asarray(columns[metric], dtype=float))
    scale, unit = (1e6, "µm") if metric.endswith("_m") else (1.0, "")
    certified = np.array([c is True or c == 1.0 for c in columns["certified_stable"]])
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, design in enumerate(designs):
        colour = colours[n % len(colours)]
        mask = columns["design"] == design
        for flag, face in ((True, colour), (False, "none")):
            sel = mask & (certified == flag)
            if np.any(sel):
                ax.scatter(
                    gap[sel],
                    outcome[sel] * scale,
                    s=14,
                    facecolors=face,
                    edgecolors=colour,
                    label=f"{design}, {'certified' if flag else 'not certified'}",
                )
        if design in margins and np.isfinite(margins[design]):
            ax.axvline(margins[design], color=colour, ls="--", lw=1)
    ax.set_xlabel("ν-gap δν(P0, P) to the design's nominal plant  (dashed: the design's margin b)")
    ax.set_ylabel(f"|{metric}|" + (f" [{unit}]" if unit else ""))
    ax.set_title("Linear certificate against the simulated outcome (with friction)")
    ax.legend(fontsize=7, loc="best")
    path = directory / "nu_gap_scatter.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_summary(table, spec: SweepSpec, directory: Path) -> Path:
    """Write ``directory/summary.md`` and its figures (``directory/figures``); returns the path."""
    directory = Path(directory)
    figures = directory / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = ["# Sweep summary", ""]
    if table.num_rows == 0:
        lines.append("No case has finished yet.")
        path = directory / "summary.md"
        path.write_text("\n".join(lines) + "\n")
        return path
    columns = _columns(table)
    swept = spec.swept_keys
    errors = [e for e in columns["error"] if e]
    designs = sorted({d for d in columns["design"] if isinstance(d, str)})
    metric = rank_metric(spec, columns)
    lines += [
        f"Base: case `{spec.case}`, scenario `{spec.scenario}`"
        + (f", {spec.duration_s:g} s" if spec.duration_s else "")
        + ".",
        f"Swept: {', '.join(f'`{k}`' for k in swept) or 'nothing'}"
        + (f"; {spec.samples} Monte Carlo draws (seed {spec.seed}) per grid point" if spec.samples else "")
        + ".",
        f"{table.num_rows} cases, {len(designs)} designs, {len(errors)} could not run"
        + (f" (first: {errors[0]})" if errors else "")
        + ".",
        "",
    ]
    positioning = positioning_table(columns)
    if positioning:
        lines += [
            f"## Positioning to ±{TOLERANCE_M * 1e6:g} µm",
            "",
            "Over each design's steps: the plants that settle within the band and stay "
            "there, the time they take (a plant that never gets there counts as the "
            "worst), and the plants that end hunting (a stick-slip limit cycle) or stuck "
            "outside the band (`hls_tools.metrics.positioning_metrics`).",
            "",
            "| design | steps | settle and stay | median [ms] | 95th percentile [ms] | "
            "worst [ms] | hunting | stuck |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for design, entry in positioning.items():
            stats = entry["statistics"]
            settled = int(round(stats.settled_fraction * stats.runs))
            lines.append(
                f"| {design} | {stats.runs} | {settled} ({100 * stats.settled_fraction:.0f} %) "
                f"| {_ms(stats.median_s)} | {_ms(stats.p95_s)} | {_ms(stats.worst_s)} "
                f"| {entry['hunting']} | {entry['stuck']} |"
            )
        lines.append("")
    worst = worst_cases(columns, swept)
    lines += ["## Worst case of each design", ""]
    header = (
        "| design | cases | diverged | "
        + " | ".join(f"worst {label}" + (f" [{unit}]" if unit else "") for _, label, _, unit in TABLE_METRICS)
        + " |"
    )
    lines += [header, "|" + "---|" * (3 + len(TABLE_METRICS))]
    diverged = np.array([d is True or d == 1.0 for d in columns["diverged"]])
    for design in designs:
        mask = columns["design"] == design
        cells = []
        for column, _, scale, _ in TABLE_METRICS:
            entry = worst[design].get(column)
            if entry is None:
                cells.append("–")
            elif column in TIME_TO_METRICS and math.isnan(entry[0]):
                n = int(np.sum(np.isnan(np.asarray(columns[column], dtype=float)[mask])))
                cells.append(f"never ({n} cases)")
            else:
                cells.append(f"{entry[0] * scale:.4g}")
        lines.append(
            f"| {design} | {int(mask.sum())} | {int((mask & diverged).sum())} | " + " | ".join(cells) + " |"
        )
    ranked = [(design, worst[design][metric][0]) for design in designs if metric in worst[design]]
    if ranked:
        ranked.sort(key=lambda item: _badness(metric, np.array([item[1]]))[0])
        best, value = ranked[0]
        where = worst[best][metric][2]
        if len(ranked) > 1:
            lines += [
                "",
                f"**In the worst case, {best} wins on `{metric}`**: its worst is "
                f"{_shown(metric, value)} (at {where}); "
                + "; ".join(f"{d}: {_shown(metric, v)}" for d, v in ranked[1:])
                + ".",
                "",
            ]
        else:
            lines += [
                "",
                f"The worst `{metric}` of {best} (the only design swept) is "
                f"{_shown(metric, value)}, at {where}.",
                "",
            ]
        lines += ["Where each design's worst case occurs:", ""]
        for design in designs:
            entry = worst[design].get(metric)
            if entry:
                lines.append(
                    f"- {design}: `{metric}` = {_shown(metric, entry[0])} at {entry[2]} "
                    f"(case `{entry[1]}`; `hls sweep --replay {directory} {entry[1]}` "
                    "runs it through the ROS graph)"
                )
        lines.append("")
    keys = _numeric_keys(spec, columns)
    if len(keys) == 2:
        lines += ["## Heatmaps", ""]
        for path in _heatmaps(columns, keys, designs, figures):
            lines += [f"![{path.stem}](figures/{path.name})", ""]
    else:
        lines += [f"(Heatmaps need two numeric swept parameters; this sweep has {len(keys)}.)", ""]
    margins: Dict[str, float] = {}
    for design in designs:
        values = np.asarray(columns["ncf_margin"], dtype=float)[columns["design"] == design]
        if values.size and np.any(np.isfinite(values)):
            margins[design] = float(np.nanmin(values))
    counts = certificate_counts(columns)
    lines += [
        "## ν-gap certificate",
        "",
        "Robust stability of the linear loop is certified when δν(P0, P) < b(P0, K) "
        "(Vinnicombe); friction, the current limit, quantisation and sampling lie outside "
        "it (see `hls_tools.sweep.certificate`).",
        "",
        f"- {counts['certified']} of {counts['cases']} cases are certified; "
        f"{counts['certified_stick_slip_or_overshoot']} of those still stick-slipped or "
        f"overshot beyond ±{TOLERANCE_M * 1e6:g} µm, "
        f"{counts['certified_diverged']} diverged in simulation.",
        f"- {counts['uncertified']} cases are not certified; "
        f"{counts['uncertified_diverged']} of those diverged in simulation.",
        "- margins b: " + ", ".join(f"{d} {b:.3f}" for d, b in margins.items()),
        "",
    ]
    scatter = _scatter(columns, metric, designs, margins, figures)
    if scatter is not None:
        lines += [f"![ν-gap scatter](figures/{scatter.name})", ""]
    path = directory / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path
