"""The report's figures (matplotlib, Agg): position and error, current and velocity, one
panel per run, like the paper's Fig. 8-9 and 12-13."""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .signals import ERROR_ZOOM_UM, DesignRevision, ReportOptions, RunSignals


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def time_origin(run: RunSignals) -> float:
    return float(run.time_s[0])


def save_figure(figure, path: Path, title: str) -> Path:
    """Title (wrapped to the figure's width), lay out, write the PNG (creating its directory)
    and free the figure."""
    import textwrap

    figure.suptitle("\n".join(textwrap.fill(line, 90) for line in title.split("\n")))
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    _plt().close(figure)
    return path


def revision_changes(run: RunSignals) -> List[DesignRevision]:
    """Revisions that took effect after the run's first sample (the first one in force is
    the run's label and the report's design table)."""
    t0 = time_origin(run)
    used = sorted((r for r in run.revisions if r.effective_s is not None), key=lambda r: r.effective_s)
    return [r for r in used[1:] if t0 <= r.effective_s <= float(run.time_s[-1])]


def _mark_revisions(axes, run: RunSignals, color: str, text: bool) -> bool:
    """Dotted verticals where a design revision took effect, labelled ``rN label`` on
    ``text``; returns whether any was drawn."""
    changes = revision_changes(run)
    for revision in changes:
        x = revision.effective_s - time_origin(run)
        axes.axvline(x, color=color, ls=":", lw=1.2)
        if text:
            axes.annotate(
                f"r{revision.revision} {revision.label}",
                (x, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                va="top",
                ha="left",
                fontsize=7,
                color=color,
                rotation=90,
            )
    return bool(changes)


def _revision_legend(axes, drawn: bool) -> None:
    if drawn:
        axes.plot([], [], color="0.3", ls=":", lw=1.2, label="design revision takes effect")


def _panel_grid(n_panels: int, height_in: float, top_in: float = 0.0):
    """A column of ``n_panels`` axes sharing x (and an optional top axes ``top_in`` high)."""
    plt = _plt()
    ratios = ([top_in] if top_in else []) + [height_in] * n_panels
    figure, axes = plt.subplots(
        len(ratios),
        1,
        figsize=(8.0, 0.9 + sum(ratios)),
        sharex=True,
        gridspec_kw={"height_ratios": ratios},
        squeeze=False,
    )
    return figure, [a for a in axes[:, 0]]


def _round_up_125(value: float) -> float:
    """The smallest 1, 2 or 5 times a power of ten that is >= ``value`` (> 0)."""
    decade = 10.0 ** math.floor(math.log10(value))
    return next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if m * decade >= value * (1 - 1e-12))


def _zoom_error(axes, limit_um: float, band_um: float, color: str) -> None:
    """Error axes [µm] out to +-``limit_um``: linear within +-:data:`ERROR_ZOOM_UM`, where the
    table settles within +-1 um, logarithmic beyond it (a step's first millisecond, or a
    design that lags by tens of micrometres, would swamp the settling on a linear scale),
    and the +-``band_um`` band shaded."""
    from matplotlib import ticker

    axes.set_yscale("symlog", linthresh=ERROR_ZOOM_UM, linscale=4.0)
    axes.set_ylim(-limit_um, limit_um)
    ticks = [v for v in (1.0, ERROR_ZOOM_UM, limit_um) if v <= limit_um]
    axes.set_yticks(sorted({0.0, *ticks, *(-v for v in ticks)}))
    axes.yaxis.set_major_formatter(ticker.FuncFormatter(lambda value, _: f"{value:g}"))
    axes.yaxis.set_minor_locator(ticker.NullLocator())
    axes.axhspan(-band_um, band_um, color=color, alpha=0.12, lw=0, label=f"±{band_um:g} µm")
    axes.set_ylabel(f"error [µm]\n(linear in ±{ERROR_ZOOM_UM:g})")


def plot_position(
    runs: Sequence[RunSignals], path: Path, title: str, tolerance_m: float = ReportOptions.tolerance_m
) -> Path:
    """Position and reference [mm] of every run (top), then the error r - y [µm] of each run
    in a panel of its own (runs that track within micrometres would hide one another); a
    error panel is linear within +-:data:`ERROR_ZOOM_UM` and shades the +-``tolerance_m``
    band. A step's panel reaches out to a tenth of the step; the other panels share one
    scale, out to the largest error of any of them, so that they read against each other."""
    errors_um = [1e6 * (run.reference_m - run.position_m) for run in runs]
    largest_um = max(
        [ERROR_ZOOM_UM]
        + [
            float(np.nanmax(np.abs(e)))
            for run, e in zip(runs, errors_um)
            if run.kind != "step" and e.size and np.isfinite(e).any()
        ]
    )
    shared_um = _round_up_125(1.05 * largest_um)
    figure, axes = _panel_grid(len(runs), 2.0, top_in=2.4)  # the linear zoom needs the room
    upper, panels = axes[0], axes[1:]
    drawn_refs: List[np.ndarray] = []
    marked = False
    for k, run in enumerate(runs):
        t = run.time_s - time_origin(run)
        color = f"C{k % 10}"
        if not any(
            ref.shape == run.reference_m.shape and np.allclose(ref, run.reference_m) for ref in drawn_refs
        ):
            upper.plot(
                t,
                1e3 * run.reference_m,
                color="k",
                ls="--",
                lw=0.9,
                label="reference r" if not drawn_refs else None,
            )
            drawn_refs.append(run.reference_m)
        upper.plot(t, 1e3 * run.position_m, color=color, lw=1.1, label=f"{run.label}: y")
        marked |= _mark_revisions(upper, run, color, text=True)
        panels[k].plot(t, errors_um[k], color=color, lw=0.9, label=f"{run.label}: r − y")
        _mark_revisions(panels[k], run, color, text=False)
        panels[k].axhline(0.0, color="k", lw=0.6)
        size_um = 1e6 * abs(float(run.reference_m[-1] - run.reference_m[0]))
        limit_um = 0.1 * size_um if run.kind == "step" and size_um > 0 else shared_um
        _zoom_error(panels[k], limit_um, 1e6 * tolerance_m, color)
        panels[k].grid(True, alpha=0.3)
        panels[k].legend(loc="upper right", fontsize=8)
    _revision_legend(upper, marked)
    upper.set_ylabel("table position [mm]")
    upper.grid(True, alpha=0.3)
    upper.legend(loc="best", fontsize=8)
    panels[-1].set_xlabel("time [s]")
    return save_figure(figure, path, title)


def plot_current(
    runs: Sequence[RunSignals],
    path: Path,
    title: str,
    hold_windows: Optional[Sequence[Optional[Tuple[float, float]]]] = None,
) -> Path:
    """Motor current [A] against time, one panel per run (shared scale); the hold window
    of ``hold_current_p2p_a`` shaded where there is one."""
    figure, panels = _panel_grid(len(runs), 1.6)
    for k, run in enumerate(runs):
        axes, color = panels[k], f"C{k % 10}"
        t0 = time_origin(run)
        if run.current_a.size:
            axes.plot(
                run.current_time_s - t0, run.current_a, color=color, lw=0.8, label=f"{run.label}: current"
            )
        else:
            axes.text(
                0.5,
                0.5,
                f"{run.label}: no current recorded",
                transform=axes.transAxes,
                ha="center",
                va="center",
            )
        window = hold_windows[k] if hold_windows else None
        if window is not None and run.current_a.size:
            inside = (run.current_time_s >= window[0]) & (run.current_time_s <= window[1])
            p2p = float(np.ptp(run.current_a[inside])) if np.count_nonzero(inside) else math.nan
            axes.axvspan(
                window[0] - t0, window[1] - t0, color=color, alpha=0.08, label=f"hold window: p-p {p2p:.3g} A"
            )
        _revision_legend(axes, _mark_revisions(axes, run, color, text=True))
        axes.set_ylabel("current [A]")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="best", fontsize=8, framealpha=0.9)
    panels[-1].set_xlabel("time [s]")
    return save_figure(figure, path, title)


#: Window of the position-difference velocity of the velocity figure [s]: three periods of
#: the 60 Hz stick-slip of Case 2 on the 0.1 mm/s ramp, a sixth of Case 1's 3 Hz one.
VELOCITY_WINDOW_S = 0.05


def windowed_velocity(
    time_s: np.ndarray, position_m: np.ndarray, window_s: float = VELOCITY_WINDOW_S
) -> np.ndarray:
    """Velocity as a position difference over ``window_s``, centred: ``(y(t + w/2) -
    y(t - w/2)) / w`` (interpolated); NaN within ``w/2`` of either end of the record.

    The mean of the true velocity over the window: the ms-long slips of stick-slip (spikes
    of mm/s in the true velocity) average out and the motion the reference asks for stays.

    Parameters
    ----------
    time_s, position_m : ndarray, shape (N,)
        Increasing times [s] and position [m].
    window_s : float
        Window length [s] (> 0).

    Returns
    -------
    ndarray, shape (N,)
        [m/s].
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(position_m, dtype=float)
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s!r}")
    lo, hi = t - 0.5 * window_s, t + 0.5 * window_s
    v = (np.interp(hi, t, y) - np.interp(lo, t, y)) / window_s
    return np.where((lo >= t[0]) & (hi <= t[-1]), v, np.nan)


def plot_velocity(
    runs: Sequence[RunSignals], path: Path, title: str, window_s: float = VELOCITY_WINDOW_S
) -> Path:
    """Table velocity [mm/s] of each run in a panel: the position difference over
    ``window_s`` (:func:`windowed_velocity`) against the reference's speed, the y range
    set to a few times that speed (stops show as dips to zero)."""
    figure, panels = _panel_grid(len(runs), 1.5)
    speeds = []
    for run in runs:
        t = run.time_s
        moving = np.abs(np.diff(run.reference_m)) > 0
        if moving.any():
            first, last = np.flatnonzero(moving)[[0, -1]]
            speeds.append(
                abs(float((run.reference_m[last + 1] - run.reference_m[first]) / (t[last + 1] - t[first])))
                if t[last + 1] > t[first]
                else 0.0
            )
    speed_mm_s = 1e3 * max(speeds) if speeds and max(speeds) > 0 else None
    for k, run in enumerate(runs):
        axes, color = panels[k], f"C{k % 10}"
        t = run.time_s - time_origin(run)
        reference_v = windowed_velocity(run.time_s, run.reference_m, window_s)
        axes.plot(t, 1e3 * reference_v, color="k", ls="--", lw=0.9, label="reference velocity")
        velocity = windowed_velocity(run.time_s, run.position_m, window_s)
        axes.plot(
            t, 1e3 * velocity, color=color, lw=0.9, label=f"{run.label}: Δy/Δt over {1e3 * window_s:g} ms"
        )
        if speed_mm_s is not None:
            axes.set_ylim(-1.0 * speed_mm_s, 4.0 * speed_mm_s)
            above = np.count_nonzero(1e3 * velocity[np.isfinite(velocity)] > 4.0 * speed_mm_s)
            if above:
                axes.annotate(
                    f"{100.0 * above / velocity.size:.2g} % of samples above the range",
                    (0.01, 0.97),
                    xycoords="axes fraction",
                    va="top",
                    fontsize=7,
                )
        _revision_legend(axes, _mark_revisions(axes, run, color, text=True))
        axes.set_ylabel("velocity [mm/s]")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="upper right", fontsize=8)
    panels[-1].set_xlabel("time [s]")
    return save_figure(figure, path, title)
