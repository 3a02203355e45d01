"""PNG figures of a design (matplotlib Agg): Fig. 6, Fig. 7, the loop Bode plot, S and T,
the ncf margin against frequency and the Nyquist plot of the sampled loop.

Kept out of the default design path: frequency grids for plots cost more than the design.
Every figure names the case in its title, labels its axes with units and names every line
in its legend, the frequency markers (stick-slip 10 rad/s, crossover, Nyquist) included.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Sequence, Tuple, Union

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .analysis import (
    controller_gain,
    disturbance_to_position_gain,
    loop_gain_function,
    ncf_margin_curve,
    sensitivity_functions,
)
from .design import DesignResult, final_controller

__all__ = ["plot_frequency_grid", "write_design_plots", "case_name", "ncf_loop", "DESIGN_PLOT_FILES"]

#: Stick-slip frequency the paper's W(s) targets (Section 2.4) [rad/s].
STICK_SLIP_RAD_S = 10.0
#: Display names of the weight presets.
PRESET_NAMES = {"case1": "Case 1", "case2": "Case 2", "eq9": "Eq. 9", "custom": "custom W"}
#: The files :func:`write_design_plots` writes, in order.
DESIGN_PLOT_FILES = (
    "fig6_disturbance_to_position.png",
    "fig7_controller_gain.png",
    "loop_bode.png",
    "sensitivity.png",
    "ncf_margin.png",
    "nyquist.png",
)
#: Names of the feedback channels (the controller's first two inputs) in the legends.
CHANNEL_NAMES = {
    "position_error_m": ("position error → current", "A/m"),
    "velocity_error_m_s": ("velocity error → current", "A/(m/s)"),
}


def case_name(result: DesignResult) -> str:
    """``Case 2``, ``Case 2 2-DOF``, ``Eq. 9``, ... of a design (its weight preset)."""
    name = PRESET_NAMES.get(result.spec.weight.preset, result.spec.weight.preset)
    return f"{name} 2-DOF" if result.two_dof else name


def ncf_loop(result: DesignResult) -> Tuple[ct.StateSpace, ct.StateSpace, ct.StateSpace]:
    """``(Ps, C∞, C∞,r)``: the shaped plant and the full-order and reduced feedback
    controllers (positive feedback) whose ncf margins are ``result.ncf_margin`` and
    ``result.ncf_margin_reduced`` (the 2-DOF design's feedback part for a 2-DOF design)."""
    shaped = result.synthesis.shaped_plant
    if result.two_dof:
        return shaped, result.two_dof.synthesis.feedback, result.reduction.system[:, 1:]
    return shaped, result.synthesis.controller, result.reduction.system


def plot_frequency_grid(result: DesignResult, points: int = 600) -> np.ndarray:
    """1e-2 rad/s to ten times the Nyquist frequency, log-spaced."""
    return np.logspace(-2, math.log10(10.0 * result.spec.nyquist_rad_s), points)


def _db(values: ArrayLike) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(np.abs(values), 1e-300))


def _mark(ax, result: DesignResult, labels: bool = True) -> None:
    """Log frequency axis, grid and the labelled frequency markers."""
    ax.axvline(
        STICK_SLIP_RAD_S,
        color="0.6",
        ls=":",
        lw=1,
        label=f"stick-slip {STICK_SLIP_RAD_S:g} rad/s" if labels else None,
    )
    crossover = result.continuous_margins.crossover_rad_s
    if math.isfinite(crossover):
        ax.axvline(
            crossover,
            color="tab:green",
            ls=":",
            lw=1,
            label=f"crossover ωc {crossover:.4g} rad/s" if labels else None,
        )
    ax.axvline(
        result.spec.nyquist_rad_s,
        color="tab:red",
        ls=":",
        lw=1,
        label=f"Nyquist π/T {result.spec.nyquist_rad_s:.4g} rad/s" if labels else None,
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xscale("log")


def _save(figure, path: Path) -> Path:
    import matplotlib.pyplot as plt

    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def _sampled_loop(result: DesignResult):
    """``L(ω)`` of the sampled loop (Pd, Cd and the computation delay, as analysed)."""
    delay = result.delay_samples_in_analysis if result.spec.computation_delay == "loop" else 0
    return loop_gain_function(result.feedback_discrete, result.sampled_plant, delay), delay


def _fig6(result: DesignResult, omega, omega_d, subtitle: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    spec = result.spec
    k_f = spec.plant.force_per_ampere_n_per_a
    _, delay = _sampled_loop(result)
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(
        omega,
        _db(disturbance_to_position_gain(result.plant, None, omega, k_f)),
        color="0.5",
        ls="--",
        label="open loop (no control)",
    )
    ax.plot(
        omega,
        _db(disturbance_to_position_gain(result.plant, result.feedback_continuous, omega, k_f)),
        label=f"closed loop, C (order {result.feedback_continuous.nstates})",
    )
    ax.plot(
        omega_d,
        _db(
            disturbance_to_position_gain(result.sampled_plant, result.feedback_discrete, omega_d, k_f, delay)
        ),
        ls="-.",
        label=f"sampled loop ({spec.discretisation})",
    )
    return _finish_frequency_plot(
        fig,
        ax,
        result,
        "|position / friction force| [dB re 1 m/N]",
        "Fig. 6: friction force to table position",
        subtitle,
        path,
        8,
    )


def _finish_frequency_plot(
    fig, ax, result: DesignResult, ylabel: str, title: str, subtitle: str, path: Path, legend_size: int
) -> Path:
    """The markers, labels, case-named title and legend of a frequency plot; saves it."""
    _mark(ax, result)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{case_name(result)} — {title}\n" + subtitle, fontsize=9)
    ax.legend(fontsize=legend_size)
    return _save(fig, path)


def _fig7(result: DesignResult, omega, omega_d, subtitle: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    spec = result.spec
    full = final_controller(result.synthesis.controller, result.weight, spec.q_sqrt)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    gains = controller_gain(result.feedback_continuous, omega)
    gains_full = controller_gain(full, omega)
    gains_d = controller_gain(result.feedback_discrete, omega_d)
    for index, name in enumerate(result.input_names[:2]):  # the feedback's inputs
        channel, unit = CHANNEL_NAMES.get(name, (f"{name} → current", "A/unit"))
        (line,) = ax.plot(omega, _db(gains[:, index]), label=f"{channel} [dB re 1 {unit}], reduced C")
        ax.plot(
            omega,
            _db(gains_full[:, index]),
            color=line.get_color(),
            ls=":",
            lw=1,
            label=(
                f"{channel}, full-order C∞ of the 1-DOF design"
                if result.two_dof
                else f"{channel}, full-order C∞ (order {full.nstates})"
            ),
        )
        ax.plot(
            omega_d,
            _db(gains_d[:, index]),
            color=line.get_color(),
            ls="-.",
            lw=1,
            label=f"{channel}, discrete ({spec.discretisation})",
        )
    return _finish_frequency_plot(
        fig,
        ax,
        result,
        "controller gain [dB re 1 A/m, resp. 1 A/(m/s)]",
        "Fig. 7: gain of C = W·(−C∞,r)·Q^1/2",
        subtitle,
        path,
        7,
    )


def _phase_at_margin(loop: np.ndarray, omega: np.ndarray, margins) -> np.ndarray:
    """Unwrapped phase of ``loop`` [deg], shifted by whole turns so that at the crossover
    it reads ``-180° + PM``, where the phase margin is measured."""
    phase = np.degrees(np.unwrap(np.angle(loop)))
    wc = margins.crossover_rad_s
    if math.isfinite(wc) and math.isfinite(margins.phase_margin_deg):
        at = float(np.interp(math.log(wc), np.log(omega), phase))
        phase = phase - 360.0 * round((at - (-180.0 + margins.phase_margin_deg)) / 360.0)
    return phase


def _loop_bode(result: DesignResult, omega, omega_d, path: Path) -> Path:
    import matplotlib.pyplot as plt

    loop = loop_gain_function(result.feedback_continuous, result.plant)(omega)
    sampled, _ = _sampled_loop(result)
    loop_d = sampled(omega_d)
    fig, (ax_mag, ax_phase) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    ax_mag.plot(omega, _db(loop), label="continuous L = C P")
    ax_mag.plot(omega_d, _db(loop_d), ls="-.", label="sampled loop Ld (with its delay)")
    ax_mag.axhline(0.0, color="k", lw=0.8)
    ax_mag.set_ylabel("|L| [dB]")
    phase = _phase_at_margin(loop, omega, result.continuous_margins)
    phase_d = _phase_at_margin(loop_d, omega_d, result.discrete_margins)
    ax_phase.plot(omega, phase, label="continuous L")
    ax_phase.plot(omega_d, phase_d, ls="-.", label="sampled Ld")
    ax_phase.axhline(-180.0, color="k", lw=0.8)
    ax_phase.set_ylabel("∠L [deg]")
    ax_phase.set_xlabel("frequency [rad/s]")
    _mark(ax_mag, result, labels=True)
    _mark(ax_phase, result, labels=False)
    for margins, values, grid, color, what in (
        (result.continuous_margins, loop, omega, "C0", "continuous"),
        (result.discrete_margins, loop_d, omega_d, "C1", "sampled"),
    ):  # noqa: B007
        wc = margins.crossover_rad_s
        if math.isfinite(wc):
            angle = -180.0 + margins.phase_margin_deg
            ax_phase.annotate("", (wc, angle), (wc, -180.0), arrowprops={"arrowstyle": "<->", "color": color})
            ax_phase.plot(
                [wc],
                [angle],
                "o",
                color=color,
                ms=5,
                label=f"{what} PM {margins.phase_margin_deg:.3g}° at {wc:.4g} rad/s",
            )
        wp = margins.phase_crossover_rad_s
        if math.isfinite(margins.gain_margin_db) and math.isfinite(wp):
            ax_mag.annotate(
                "", (wp, 0.0), (wp, -margins.gain_margin_db), arrowprops={"arrowstyle": "<->", "color": color}
            )
            ax_mag.plot(
                [wp],
                [-margins.gain_margin_db],
                "s",
                color=color,
                ms=5,
                label=f"{what} GM {margins.gain_margin_db:.3g} dB at {wp:.4g} rad/s",
            )
    ax_mag.legend(fontsize=7, loc="lower left")
    ax_phase.legend(fontsize=7, loc="lower left")
    ax_mag.set_ylim(max(ax_mag.get_ylim()[0], -120.0), ax_mag.get_ylim()[1])
    ax_mag.set_title(
        f"{case_name(result)}: loop gain L = C P, broken at the plant input (markers: margins)", fontsize=9
    )
    return _save(fig, path)


def _peak(ax, omega, values, color, name):
    k = int(np.argmax(np.abs(values)))
    peak = float(np.abs(values[k]))
    ax.plot(
        [omega[k]],
        [_db(peak)],
        "v",
        color=color,
        ms=7,
        label=f"peak {name} = {peak:.3g} ({_db(peak):.2f} dB) at {omega[k]:.4g} rad/s",
    )


def _sensitivity(result: DesignResult, omega, omega_d, path: Path) -> Path:
    import matplotlib.pyplot as plt

    s_c, t_c = sensitivity_functions(result.feedback_continuous, result.plant, omega)
    _, delay = _sampled_loop(result)
    s_d, t_d = sensitivity_functions(result.feedback_discrete, result.sampled_plant, omega_d, delay)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    ax.plot(omega, _db(s_c), color="C0", label="|S| continuous, S = 1/(1 + L)")
    ax.plot(omega, _db(t_c), color="C3", label="|T| continuous, T = L/(1 + L)")
    ax.plot(omega_d, _db(s_d), color="C0", ls="-.", label="|S| sampled loop")
    ax.plot(omega_d, _db(t_d), color="C3", ls="-.", label="|T| sampled loop")
    _peak(ax, omega_d, s_d, "C0", "|S| sampled")
    _peak(ax, omega_d, t_d, "C3", "|T| sampled")
    _peak(ax, omega, s_c, "C9", "|S| continuous")
    ax.axhline(0.0, color="k", lw=0.8)
    _mark(ax, result)
    ax.set_ylim(max(ax.get_ylim()[0], -80.0), max(ax.get_ylim()[1], 10.0))
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("magnitude [dB]")
    ax.set_title(
        f"{case_name(result)}: sensitivity S and complementary sensitivity T "
        "(loop broken at the plant input)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def _ncf_margin(result: DesignResult, path: Path) -> Path:
    import matplotlib.pyplot as plt

    shaped, full, reduced = ncf_loop(result)
    omega = np.logspace(-3, math.log10(100.0 * result.spec.nyquist_rad_s), 1500)
    b_full = ncf_margin_curve(shaped, full, omega)
    b_reduced = ncf_margin_curve(shaped, reduced, omega)
    fig, ax = plt.subplots(figsize=(8, 6.2))
    ax.plot(omega, b_full, color="C0", label="b(ω), full-order C∞ on Ps")
    ax.plot(
        omega, b_reduced, color="C1", ls="-.", label=f"b(ω), reduced C∞,r (order {reduced.nstates}) on Ps"
    )
    # 1/γ bounds b from below (the 2-DOF synthesis' γ for a 2-DOF design); 1/γmin of the
    # 1-DOF problem on Ps is the largest ncf margin any feedback can have.
    ax.axhline(
        1.0 / result.gamma,
        color="0.4",
        ls="--",
        lw=1,
        label=f"1/γ = {1.0 / result.gamma:.4g} (guaranteed"
        + (" by the 2-DOF synthesis)" if result.two_dof else ")"),
    )
    best = 1.0 / result.synthesis.gamma_min
    ax.axhline(best, color="0.4", ls=":", lw=1, label=f"1/γmin = {best:.4g} (largest achievable on Ps)")
    for values, color, name, margin in (
        (b_full, "C0", "C∞", result.ncf_margin),
        (b_reduced, "C1", "C∞,r", result.ncf_margin_reduced),
    ):
        k = int(np.argmin(values))
        ax.plot(
            [omega[k]],
            [values[k]],
            "o",
            color=color,
            ms=6,
            label=f"min b(ω) {name} = {margin:.4g} at {omega[k]:.3g} rad/s",
        )
    _mark(ax, result)
    ax.set_ylim(0.0, 1.05)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("b(ω) = 1 / σ̄([I; K](I − Ps K)⁻¹ [I Ps]) [–]")
    ax.set_title(
        f"{case_name(result)}: ncf stability margin against frequency (Eq. 7); "
        "its minimum is the design's ncf margin",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    return _save(fig, path)


def _nyquist(result: DesignResult, path: Path) -> Path:
    import matplotlib.pyplot as plt

    sampled, _ = _sampled_loop(result)
    nyquist = result.spec.nyquist_rad_s
    omega = np.logspace(-2, math.log10(nyquist), 6000)
    omega[-1] = nyquist
    values = sampled(omega)
    margins = result.discrete_margins
    fig, ax = plt.subplots(figsize=(7, 7))
    circle = np.linspace(0.0, 2.0 * math.pi, 400)
    ax.plot(np.cos(circle), np.sin(circle), color="0.6", lw=0.9, label="unit circle |L| = 1")
    ax.plot(values.real, values.imag, color="C0", lw=1.3, label="Ld(e^jωT), 0 < ω ≤ π/T")
    ax.plot(values.real, -values.imag, color="C0", lw=0.9, ls="--", label="Ld, −π/T ≤ ω < 0 (mirror)")
    ax.plot([-1.0], [0.0], "x", color="k", ms=9, mew=2, label="critical point −1")
    wc = margins.crossover_rad_s
    if math.isfinite(wc):
        point = sampled(np.array([wc]))[0]
        ax.plot([0.0, point.real], [0.0, point.imag], color="C2", lw=0.9)
        ax.plot(
            [point.real],
            [point.imag],
            "o",
            color="C2",
            ms=7,
            label=f"gain crossover {wc:.4g} rad/s: PM {margins.phase_margin_deg:.3g}°",
        )
    wp = margins.phase_crossover_rad_s
    if math.isfinite(margins.gain_margin_db) and math.isfinite(wp):
        point = sampled(np.array([wp]))[0]
        ax.plot(
            [point.real],
            [point.imag],
            "s",
            color="C3",
            ms=7,
            label=f"phase crossover {wp:.4g} rad/s: GM {margins.gain_margin_db:.3g} dB "
            f"(|Ld| = {abs(point):.3g})",
        )
    # The margins printed beside a design are often the continuous loop's: say both here.
    continuous = result.continuous_margins
    ax.plot(
        [],
        [],
        " ",
        label=f"(continuous loop L: PM {continuous.phase_margin_deg:.3g}°, "
        f"GM {continuous.gain_margin_db:.3g} dB)",
    )
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlim(-2.5, 1.5)
    ax.set_ylim(-2.0, 2.0)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("Re Ld [–]")
    ax.set_ylabel("Im Ld [–]")
    ax.set_title(
        f"{case_name(result)}: Nyquist plot of the sampled loop Ld = Cd Pd "
        f"(T = {result.spec.sample_time:g} s, {result.spec.discretisation}; "
        "zoomed on −1)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def write_design_plots(
    result: DesignResult, out_dir: Union[str, Path], names: Sequence[str] = DESIGN_PLOT_FILES
) -> List[Path]:
    """Write the :data:`DESIGN_PLOT_FILES` (or those of them in ``names``) into ``out_dir``
    (created if needed).

    ``fig6_disturbance_to_position.png`` and ``fig7_controller_gain.png`` (the paper's
    figures), ``loop_bode.png`` (L = C P with its margins), ``sensitivity.png`` (|S|, |T|
    with their peaks), ``ncf_margin.png`` (b(ω) of :func:`ncf_margin_curve`) and
    ``nyquist.png`` (the sampled loop around −1 with its margin points).

    Returns
    -------
    list of Path
        The files written, in the order of :data:`DESIGN_PLOT_FILES`.

    Raises
    ------
    ValueError
        ``names`` holds a file name that is not one of :data:`DESIGN_PLOT_FILES`.
    """
    unknown = sorted(set(names) - set(DESIGN_PLOT_FILES))
    if unknown:
        raise ValueError(f"names: unknown design figure(s) {unknown}; known: {list(DESIGN_PLOT_FILES)}")
    import matplotlib

    matplotlib.use("Agg")

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    omega = plot_frequency_grid(result)
    omega_d = omega[omega <= result.spec.nyquist_rad_s]
    spec = result.spec
    subtitle = (
        f"W: {spec.weight.preset}, Q^1/2 diag {np.diag(spec.q_sqrt).tolist()}, "
        f"γ = {result.gamma:.3g} ({spec.gamma_factor:g}·γmin), T = {spec.sample_time:g} s"
    )
    writers = (
        lambda path: _fig6(result, omega, omega_d, subtitle, path),
        lambda path: _fig7(result, omega, omega_d, subtitle, path),
        lambda path: _loop_bode(result, omega, omega_d, path),
        lambda path: _sensitivity(result, omega, omega_d, path),
        lambda path: _ncf_margin(result, path),
        lambda path: _nyquist(result, path),
    )
    return [write(out / name) for name, write in zip(DESIGN_PLOT_FILES, writers) if name in names]
