"""``report.md`` of a commissioning run: what was measured, fitted and designed, with figures."""

from __future__ import annotations

import math
from pathlib import Path
from typing import List

from .twin import SETTLE_BAND_M

__all__ = ["write_report"]


def _interval(low: float, high: float) -> str:
    return f"[{low:.5g}, {high:.5g}]"


def _table(header: str, rows: List[str]) -> List[str]:
    """A markdown table: its header row, the rule, the rows and a blank line."""
    columns = header.count("|") - 1
    return [header, "|" + "---|" * columns, *rows, ""]


def _friction_section(f, data) -> List[str]:
    """The friction stage: what was measured and the fitted law with its intervals."""
    names = {
        "friction.static_n": "Fs [N]",
        "friction.coulomb_n": "Fc [N]",
        "friction.stribeck_velocity_m_s": "ws [m/s]",
        "plant.viscous_friction_n_s_per_m": "Fv [N s/m]",
        "offset_n": "F0 [N]",
    }
    text = (
        f"{data.velocity_m_s.size} steady constant-velocity passes and "
        f"{data.breakaway_n.size} breakaways; {len(data.rejected)} passes stick-slipped or "
        "missed their speed and are left out. The fitted law is the suite's (Tustin with "
        "the Stribeck effect) plus a constant force F0."
    )
    rows = [
        f"| {label} | {f.values[name]:.6g} | {_interval(*f.interval[name])} |"
        for name, label in names.items()
    ]
    return (
        ["## Friction", "", text, ""]
        + _table("| parameter | identified | 95 % interval |", rows)
        + [f"Residual rms {f.residual_rms_n:.3g} N.", "", "![friction](friction.png)", ""]
    )


def write_report(result) -> Path:
    """Write ``report.md`` into the run's directory (every stage that ran)."""
    lines: List[str] = [f"# Commissioning of the axis in {result.out}", ""]
    lines += [f"Status: **{result.status}**" + (f": {result.message}" if result.message else ""), ""]
    axis = result.axis
    lines += [
        f"Drive `{axis['drive.plugin']}` at {axis['drive.control_period_s'] * 1e3:g} ms, "
        f"force per ampere Kt/R = {axis.force_per_ampere_n_per_a:.5g} N/A (the axis file's "
        f"Kt and R); envelope: window [{axis['envelope.travel_min_m']:g}, "
        f"{axis['envelope.travel_max_m']:g}] m, {axis['envelope.current_a']:g} A, "
        f"{axis['envelope.velocity_m_s']:g} m/s; clock `{result.settings['clock']}`; "
        f"periods skipped by the clock: {result.skipped_periods}, without a measurement "
        f"from the drive: {result.missing_measurements}.",
        "",
    ]
    if result.stage_seconds:
        lines += _table(
            "| stage | wall time [s] |",
            [f"| {name} | {seconds:.2f} |" for name, seconds in result.stage_seconds.items()],
        )
    if result.friction is not None:
        lines += _friction_section(result.friction, result.friction_data)
    if result.frf is not None and result.excitation is not None:
        frf, ex = result.frf, result.excitation
        lines += [
            "## Frequency response",
            "",
            f"Multisine of {frf.frequency_hz.size} lines ({frf.frequency_hz[0]:.3g} to "
            f"{frf.frequency_hz[-1]:.4g} Hz), {ex.multisine.rms_a:.3g} A rms (crest factor "
            f"{ex.multisine.crest_factor:.2f}), at the current command during passes at "
            f"{ex.speed_m_s * 1e3:.3g} mm/s both ways; {frf.segments} periods averaged "
            f"({frf.dropped_segments} dropped; {frf.filled_samples} positions without a "
            "measurement filled from the other periods). Lowest coherence: position "
            f"{frf.coherence_position.min():.3f}, current {frf.coherence_current.min():.3f}.",
            "",
        ]
    if result.model is not None:
        m = result.model
        lines += [
            f"Model: **{m.kind.replace('_', '-')}**, delay {int(m.values['delay_periods'])} "
            f"periods, weighted residual {m.residual:.3g} (1 = the lines' own scatter).",
            "",
        ]
        lines += _table(
            "| parameter | fitted | 95 % interval |",
            [
                f"| {name} | {value:.6g} | {_interval(*m.interval[name])} |"
                for name, value in m.values.items()
                if name != "delay_periods"
            ],
        )
        lines += [f"- {note}" for note in m.notes] + ["", "![frf](frf.png)", ""]
    if result.design is not None:
        d = result.design
        mm = d.measured_margins
        lines += [
            "## Design",
            "",
            f"Preset `{result.settings['design.preset']}` with q_sqrt scaled to cross over "
            f"at {d.result.continuous_margins.crossover_rad_s:.4g} rad/s (target "
            f"{d.crossover_target_rad_s:.4g} rad/s), controller order "
            f"{d.result.reduction.order}.",
            "",
            "| | on the model | on the measured FRF |",
            "|---|---|---|",
            f"| crossover [rad/s] | {d.result.discrete_margins.crossover_rad_s:.4g} | "
            f"{mm.crossover_rad_s:.4g} |",
            f"| phase margin [deg] | {d.result.discrete_margins.phase_margin_deg:.1f} | "
            f"{mm.phase_margin_deg:.1f} |",
            f"| gain margin [dB] | {d.result.discrete_margins.gain_margin_db:.1f} | "
            f"{mm.gain_margin_db:.1f} |",
            f"| ncf margin b | {d.ncf_margin_model:.3f} | {d.ncf_margin_measured:.3f} "
            "(smallest b(w) on the lines) |",
            "",
            f"nu-gap estimate between the design's model and the measured FRF: "
            f"{d.nu_gap_design:.3f} (largest at {d.peak_hz:.4g} Hz); between the fitted "
            f"model and the measurement: {d.nu_gap_fit:.3f}. "
            + ("**Accepted**: b(P,K) exceeds it." if d.accepted else f"**Refused**: {d.reason}."),
            "",
            "![loop](loop.png)",
            "",
        ]
        if len(d.attempts) > 1:
            lines += [
                "Crossovers tried: "
                + ", ".join(
                    f"{a['crossover_rad_s']:.0f} rad/s"
                    + (
                        f" (b {a['ncf_margin']:.3f}, nu-gap {a['nu_gap']:.3f})"
                        if "ncf_margin" in a
                        else " (no design)"
                    )
                    for a in d.attempts
                )
                + ".",
                "",
            ]
    if result.twin is not None:
        t = result.twin.metrics()
        settle = t["settling_time_1um_s"]
        lines += [
            "## The twin",
            "",
            f"The design on the identified axis (`identified.yaml` through the `simulated` "
            f"drive): a {result.settings['twin_step.amplitude_m'] * 1e3:g} mm step, overshoot "
            f"{t['overshoot_pct']:.2f} %, into ±1 µm for good after "
            + (f"{settle * 1e3:.0f} ms" if math.isfinite(settle) else "never (in the run)")
            + f", peak current {t['peak_current_a']:.3g} A.",
            "",
            "![twin step](twin_step.png)",
            "",
        ]
        if result.breakaway_slide_m is not None and result.breakaway_slide_m > SETTLE_BAND_M:
            lines += [
                f"**At {result.identified['drive.control_period_s'] * 1e3:g} ms no correction from "
                f"standstill is smaller than ±{SETTLE_BAND_M * 1e6:g} µm.** A breakaway slides about "
                f"{result.breakaway_slide_m * 1e6:.3g} µm before the next period can stop it "
                "((Fs - Fc)/Fv · (Ts - τ(1 - exp(-Ts/τ))), τ = M/Fv, with the identified friction "
                "and mass): the table holds inside the band only where the step's approach sticks "
                "there, which a small change of the axis can undo. A control period of "
                f"{result.breakaway_period_limit_s * 1e3:.3g} ms or less keeps a breakaway within "
                "the band.",
                "",
            ]
    if result.twin_tries:
        kept = result.controller_parameters.get("hybrid_integrator.breakaway_ramp_a_per_s")
        lines += [
            "The controller runs its hybrid integrator (no hunting against static friction), with "
            "the breakaway ramp chosen on the twin: the slowest tried whose step settles into "
            "±1 µm for good (a slow ramp breaks away without loading the screw's compliance; "
            "a faster one is tried only when it does not). `design.yaml` carries it for the "
            "controller (`hls_controller` section).",
            "",
            "| breakaway ramp [A/s] | overshoot [%] | into ±1 µm [ms] | holds within [µm] | kept |",
            "|---|---|---|---|---|",
        ]
        for ramp, m in result.twin_tries:
            settle = m["settling_time_1um_s"]
            lines.append(
                f"| {ramp:g} | {m['overshoot_pct']:.2f} | "
                + (f"{settle * 1e3:.0f}" if math.isfinite(settle) else "never")
                + f" | {m['held_error_m'] * 1e6:.2f} | {'yes' if ramp == kept else ''} |"
            )
        lines.append("")
    files = sorted(p.name for p in result.out.iterdir() if p.is_file() and p.name != "report.md")
    lines += ["## Files", ""] + [f"- `{name}`" for name in files] + [""]
    path = result.out / "report.md"
    path.write_text("\n".join(lines))
    return path
