"""The report's figures: the Stribeck fit with its data, the FRF with the fit and its
coherence, the loop on the measured FRF, and a step of the identified axis (the twin)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional

import numpy as np

from .design_check import DesignCheck
from .friction import FrictionData, FrictionFit
from .frf import FrfEstimate
from .model import ModelFit

__all__ = ["friction_figure", "frf_figure", "loop_figure", "step_figure"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, axes, path: Path) -> Path:
    """Grids on ``axes``, then the figure written to ``path`` and closed."""
    for axis in axes:
        axis.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def friction_figure(
    data: FrictionData, fit: FrictionFit, path: Path, truth: Optional[Dict[str, float]] = None
) -> Path:
    """Friction force against speed, both directions, with the fitted curve."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    speeds = np.abs(data.velocity_m_s)
    every = [*speeds, *(r["speed_m_s"] for r in data.rejected)]
    lo = max(1e-6, 0.5 * float(min(every))) if every else 1e-4
    hi = 1.5 * float(speeds.max()) if speeds.size else 1e-1
    grid = np.geomspace(lo, hi, 300)
    for sign, colour, name in ((1.0, "C0", "forward"), (-1.0, "C1", "backward")):
        mask = np.sign(data.velocity_m_s) == sign
        ax.errorbar(
            speeds[mask] * 1e3,
            sign * data.force_n[mask],
            yerr=data.force_std_n[mask],
            fmt="o",
            color=colour,
            ms=4,
            label=f"steady passes, {name}",
        )
        ax.plot(grid * 1e3, sign * fit.curve_n(sign * grid), color=colour, lw=1.2)
        b = data.breakaway_direction == sign
        if np.any(b):
            ax.plot(
                np.full(np.count_nonzero(b), lo * 1e3),
                sign * data.breakaway_n[b],
                "v" if sign < 0 else "^",
                color=colour,
                ms=7,
                label=f"breakaway, {name}",
            )
    for rejected in data.rejected:
        ax.axvline(rejected["speed_m_s"] * 1e3, color="0.85", lw=0.8, zorder=0)
    v = fit.values
    ax.set_xscale("log")
    ax.set_xlabel(
        "speed |v| [mm/s]  (breakaways at the left edge; grey: passes that stick-slipped, left out)"
    )
    ax.set_ylabel("friction force, sign of v [N]")
    title = (
        f"Stribeck fit: Fs {v['friction.static_n']:.2f} N, Fc {v['friction.coulomb_n']:.2f} N, "
        f"ws {v['friction.stribeck_velocity_m_s'] * 1e3:.3g} mm/s, "
        f"Fv {v['plant.viscous_friction_n_s_per_m']:.4g} N s/m"
    )
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="center left")
    return _finish(fig, [ax], path)


def frf_figure(frf: FrfEstimate, fit: ModelFit, path: Path) -> Path:
    """Magnitude, phase and coherence of the measured FRF, with the fitted model(s)."""
    plt = _pyplot()
    fig, (mag, phase, coherence) = plt.subplots(
        3, 1, figsize=(7.5, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.2]}
    )
    f = frf.frequency_hz
    mag.loglog(f, np.abs(frf.position), ".", color="k", ms=4, label="measured")
    magnitude = np.abs(frf.position)
    # The band drawn on a log scale: no lower edge below a tenth of the line's magnitude.
    mag.fill_between(
        f,
        magnitude * np.maximum(1.0 - 2.0 * frf.position_std / magnitude, 0.1),
        magnitude + 2 * frf.position_std,
        color="0.8",
        label="±2 σ",
    )
    label = "two-mass fit" if fit.kind == "two_mass" else "rigid fit"
    mag.loglog(f, np.abs(fit.response), color="C3", lw=1.3, label=label)
    phase.semilogx(f, np.degrees(np.unwrap(np.angle(frf.position))), ".", color="k", ms=4)
    phase.semilogx(f, np.degrees(np.unwrap(np.angle(fit.response))), color="C3", lw=1.3)
    if fit.rigid is not None:
        mag.loglog(f, np.abs(fit.rigid.response), "--", color="C0", lw=1.0, label="rigid fit")
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(fit.rigid.response))), "--", color="C0", lw=1.0)
    if fit.kind == "two_mass":
        for axis in (mag, phase, coherence):
            axis.axvline(fit.values["resonance_hz"], color="C3", lw=0.6, ls=":")
    coherence.semilogx(f, frf.coherence_position, ".-", ms=3, lw=0.6, label="position")
    coherence.semilogx(f, frf.coherence_current, ".-", ms=3, lw=0.6, label="current")
    mag.set_ylabel("|P| [m/A]")
    phase.set_ylabel("phase [deg]")
    coherence.set_ylabel("coherence")
    coherence.set_ylim(0, 1.05)
    coherence.set_xlabel("frequency [Hz]")
    v = fit.values
    extra = f", resonance {v['resonance_hz']:.4g} Hz" if fit.kind == "two_mass" else ""
    mag.set_title(
        f"Plant FRF under the holding loop ({frf.segments} periods): M "
        f"{v['plant.mass_kg']:.4g} kg, Fv {v['plant.viscous_friction_n_s_per_m']:.4g} "
        f"N s/m{extra}",
        fontsize=9,
    )
    mag.legend(fontsize=7)
    coherence.legend(fontsize=7, loc="lower left")
    return _finish(fig, (mag, phase, coherence), path)


def loop_figure(frf: FrfEstimate, check: DesignCheck, path: Path) -> Path:
    """The loop on the measured FRF against the model's, and b(w) and the chordal distance."""
    plt = _pyplot()
    fig, (mag, phase, robust) = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    f = frf.frequency_hz
    mag.loglog(f, np.abs(check.loop_measured), ".", color="k", ms=4, label="on the measured FRF")
    mag.loglog(f, np.abs(check.loop_model), color="C0", lw=1.2, label="on the design's model")
    mag.axhline(1.0, color="0.5", lw=0.6)
    phase.semilogx(f, np.degrees(np.unwrap(np.angle(check.loop_measured))), ".", color="k", ms=4)
    phase.semilogx(f, np.degrees(np.unwrap(np.angle(check.loop_model))), color="C0", lw=1.2)
    phase.axhline(-180.0, color="0.5", lw=0.6)
    robust.semilogx(f, check.ncf_measured, color="C2", label="b(w) on the measured FRF")
    robust.axhline(
        check.ncf_margin_model,
        color="C2",
        ls="--",
        lw=0.8,
        label=f"b(P,K) = {check.ncf_margin_model:.3f} on the model",
    )
    robust.semilogx(f, check.kappa_design, color="C3", label="chordal distance model-measured")
    robust.axhline(
        check.nu_gap_design, color="C3", ls="--", lw=0.8, label=f"nu-gap estimate {check.nu_gap_design:.3f}"
    )
    m = check.measured_margins
    mag.set_title(
        f"Loop C P on the measured FRF: crossover {m.crossover_rad_s:.4g} rad/s, PM "
        f"{m.phase_margin_deg:.1f} deg, GM {m.gain_margin_db:.1f} dB; "
        f"{'accepted' if check.accepted else 'REFUSED'}",
        fontsize=9,
    )
    mag.set_ylabel("|L|")
    phase.set_ylabel("phase of L [deg]")
    robust.set_ylabel("ncf margin, distance")
    robust.set_xlabel("frequency [Hz]")
    robust.set_ylim(0, 1.05)
    mag.legend(fontsize=7)
    robust.legend(fontsize=7, loc="upper left")
    return _finish(fig, (mag, phase, robust), path)


def step_figure(
    time_s: np.ndarray,
    position_m: np.ndarray,
    reference_m: np.ndarray,
    command_a: np.ndarray,
    path: Path,
    title: str,
) -> Path:
    """The twin's step: position error and current."""
    plt = _pyplot()
    fig, (pos, cur) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    start = reference_m[0]
    pos.plot(time_s, (position_m - start) * 1e3, label="position")
    pos.plot(time_s, (reference_m - start) * 1e3, "--", color="0.4", label="reference")
    inset = pos.inset_axes([0.55, 0.12, 0.42, 0.45])
    inset.plot(time_s, (position_m - reference_m) * 1e6)
    inset.axhline(1.0, color="C3", lw=0.6)
    inset.axhline(-1.0, color="C3", lw=0.6)
    # ±5 µm, or wide enough for the error over the run's second half (a table left short).
    late = np.abs(position_m - reference_m)[time_s.size // 2 :] * 1e6
    span = max(5.0, 1.2 * float(np.nanmax(late))) if late.size else 5.0
    inset.set_ylim(-span, span)
    inset.set_title("error [µm]", fontsize=7)
    inset.tick_params(labelsize=6)
    cur.plot(time_s, command_a, color="C1")
    pos.set_ylabel("position - start [mm]")
    cur.set_ylabel("current [A]")
    cur.set_xlabel("time [s]")
    pos.set_title(title, fontsize=9)
    pos.legend(fontsize=7, loc="upper left")
    return _finish(fig, (pos, cur), path)
