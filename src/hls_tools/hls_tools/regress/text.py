"""The table ``hls regress`` prints: per run, per metric, baseline, candidate, difference,
tolerance and verdict, then the signals and a summary line naming every failure."""

from __future__ import annotations

from typing import List

from .compare import IGNORED, OK, MetricComparison

__all__ = ["format_value", "format_regression"]

_HEADER = ("metric", "baseline", "candidate", "difference", "tolerance", "verdict")


def format_value(value) -> str:
    """A metric value as the table shows it (``–`` for none, ``true``/``false``)."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, str)):
        return str(value)
    return f"{value:.6g}"


def _difference(row: MetricComparison) -> str:
    if row.difference is None:
        return ""
    if row.difference == 0:
        return "0"
    return f"{row.difference:+.4g}"


def _tolerance(row: MetricComparison) -> str:
    if row.tolerance is None:
        return "none"
    text = row.tolerance.describe()
    if row.bound is not None and (row.tolerance.rel or row.tolerance.abs):
        text += f" (±{row.bound:.3g})" if row.tolerance.worse == "either" else f" ({row.bound:.3g})"
    return text


def _verdict(row: MetricComparison) -> str:
    text = row.verdict.upper() if row.failed else row.verdict
    return f"{text}: {row.reason}" if row.reason and row.verdict != IGNORED else text


def _columns(rows: List[List[str]]) -> List[str]:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]) - 1)]
    out = []
    for row in rows:
        cells = [row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:-2], widths[1:-1])]
        cells.append(row[-2].ljust(widths[-1]))
        out.append("  " + "  ".join(cells) + "  " + row[-1])
    return out


def format_regression(regression, verbose: bool = True) -> str:
    """The text of a :class:`~hls_tools.regress.comparison.Regression`.

    ``verbose`` false: only the rows that are not ``ok`` (and never the ignored ones).
    """
    lines: List[str] = []
    for run in regression.runs:
        kind = f" ({run.kind})" if run.kind else ""
        lines.append(f"{run.name}{kind}: baseline {run.baseline or '–'}, candidate {run.candidate or '–'}")
        lines += [f"  NOT COMPARED: {problem}" for problem in run.problems]
        shown = [m for m in run.metrics if m.verdict != IGNORED and (verbose or m.verdict != OK)]
        if shown:
            rows = [list(_HEADER)] + [
                [
                    m.name,
                    format_value(m.baseline),
                    format_value(m.candidate),
                    _difference(m),
                    _tolerance(m),
                    _verdict(m),
                ]
                for m in shown
            ]
            lines += _columns(rows)
        ignored = [m.name for m in run.metrics if m.verdict == IGNORED]
        if ignored and verbose:
            lines.append(f"  ignored by the tolerances: {', '.join(ignored)}")
        for s in run.signals:
            verdict = "REGRESSED: " + s.reason if s.failed else "ok"
            lines.append(
                f"  signal {s.name}: max |difference| {s.max_abs_difference:.4g} "
                f"(rms {s.rms_difference:.3g}) over {s.samples} samples aligned by "
                f"{s.alignment}, band {s.band.abs:g}: {verdict}"
            )
        lines.append("")
    failures = regression.failures
    runs = len(regression.runs)
    metrics = sum(len(run.metrics) for run in regression.runs)
    unchecked = sorted({m.name for run in regression.runs for m in run.metrics if m.verdict == "unchecked"})
    if unchecked:
        lines.append("no tolerance (shown, not judged; unlisted: report): " + ", ".join(unchecked))
    if failures:
        lines.append(f"hls regress: FAILED, {len(failures)} regression(s) in {runs} run(s):")
        lines += [f"  {line}" for line in failures]
    else:
        lines.append(f"hls regress: passed, {metrics} metrics in {runs} run(s)")
    lines.append(f"tolerances: {regression.tolerances.source}")
    return "\n".join(lines)
