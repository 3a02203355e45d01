"""The figure of one comparison (``hls regress --plots DIR``): the candidate's traces over
the baseline's, so that a regression the table names can be seen.

Three panels on one time axis (from each run's first sample): the position with the
reference; the error ``|r - y|`` in micrometres on a log scale (the transient of a step and
the micrometres it settles to on one axis), with 1 µm and, for a step, its 2 % settling band
marked; and the motor current. The baseline is grey, the candidate coloured, and the title
names the metrics that regressed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..report.figures import save_figure

__all__ = ["plot_comparison"]


def plot_comparison(comparison: Any, baseline: Any, candidate: Any, path: Path) -> Path:
    """Write the figure of ``comparison`` (a RunComparison) of the two runs' signals
    (:class:`hls_tools.report.RunSignals`) to ``path`` (PNG); returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (pos, err, cur) = plt.subplots(
        3, 1, figsize=(8.0, 7.2), sharex=True, gridspec_kw={"height_ratios": [2.0, 1.6, 1.4]}
    )
    styles = (
        ("baseline", baseline, dict(color="0.55", lw=1.6)),
        ("candidate", candidate, dict(color="C3", lw=1.0)),
    )
    for label, run, style in styles:
        t0 = float(run.time_s[0])
        t = run.time_s - t0
        pos.plot(t, 1e3 * run.position_m, label=f"{label}: y", **style)
        err.plot(
            t,
            np.maximum(1e6 * np.abs(run.reference_m - run.position_m), 1e-3),
            label=f"{label}: |r − y|",
            **style,
        )
        if run.current_a.size:
            cur.plot(run.current_time_s - t0, run.current_a, label=f"{label}", **style)
    t = candidate.time_s - float(candidate.time_s[0])
    pos.plot(t, 1e3 * candidate.reference_m, color="k", ls="--", lw=0.8, label="reference r")
    err.set_yscale("log")
    err.axhline(1.0, color="C2", lw=0.8, ls=":", label="1 µm")
    if candidate.kind == "step":
        size = abs(float(candidate.reference_m[-1] - candidate.reference_m[0]))
        if size > 0:
            err.axhline(0.02e6 * size, color="C0", lw=0.8, ls=":", label="2 % of the step")
    err.set_ylim(1e-2, None)
    pos.set_ylabel("position [mm]")
    err.set_ylabel("error [µm]")
    cur.set_ylabel("current [A]")
    cur.set_xlabel("time [s]")
    for axes in (pos, err, cur):
        axes.grid(True, alpha=0.3)
        axes.legend(loc="best", fontsize=8)
    failed = [m.name for m in comparison.regressions] + [
        f"signal {s.name}" for s in comparison.signals if s.failed
    ]
    verdict = (
        "regressed: " + ", ".join(failed[:3]) + (f" and {len(failed) - 3} more" if len(failed) > 3 else "")
        if failed
        else "within the tolerances"
    )
    # The report's own way to title, lay out, write and free a figure.
    return save_figure(figure, Path(path), f"{comparison.name}: candidate against baseline\n{verdict}")
