"""PNG figures of a design (matplotlib Agg): Fig. 6, Fig. 7 and the loop Bode plot.

Kept out of the default design path: frequency grids for plots cost more than the design.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import List, Union

import numpy as np

from .analysis import controller_gain, disturbance_to_position_gain, loop_gain_function
from .design import DesignResult, final_controller

__all__ = ["plot_frequency_grid", "write_design_plots"]

#: Stick-slip frequency the paper's W(s) targets (Section 2.4) [rad/s].
STICK_SLIP_RAD_S = 10.0


def plot_frequency_grid(result: DesignResult, points: int = 600) -> np.ndarray:
    """1e-2 rad/s to ten times the Nyquist frequency, log-spaced."""
    return np.logspace(-2, math.log10(10.0 * result.spec.nyquist_rad_s), points)


def _db(values: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(np.abs(values), 1e-300))


def _mark(ax, result: DesignResult) -> None:
    ax.axvline(STICK_SLIP_RAD_S, color="0.6", ls=":", lw=1)
    crossover = result.continuous_margins.crossover_rad_s
    if math.isfinite(crossover):
        ax.axvline(crossover, color="tab:green", ls=":", lw=1)
    ax.axvline(result.spec.nyquist_rad_s, color="tab:red", ls=":", lw=1)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xscale("log")


def _save(figure, path: Path) -> Path:
    import matplotlib.pyplot as plt

    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def write_design_plots(result: DesignResult, out_dir: Union[str, Path]) -> List[Path]:
    """Write ``fig6_disturbance_to_position.png``, ``fig7_controller_gain.png`` and
    ``loop_bode.png`` into ``out_dir`` (created if needed).

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    omega = plot_frequency_grid(result)
    omega_d = omega[omega <= result.spec.nyquist_rad_s]
    spec = result.spec
    k_f = spec.plant.force_per_ampere_n_per_a
    delay = result.delay_samples_in_analysis if spec.computation_delay == "loop" else 0
    title = (f"W: {spec.weight.preset}, Q^1/2 diag {np.diag(spec.q_sqrt).tolist()}, "
             f"γ = {result.gamma:.3g} ({spec.gamma_factor:g}·γmin), T = {spec.sample_time:g} s")
    written: List[Path] = []

    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(omega, _db(disturbance_to_position_gain(result.plant, None, omega, k_f)),
            color="0.5", ls="--", label="open loop (no control)")
    ax.plot(omega, _db(disturbance_to_position_gain(result.plant, result.feedback_continuous,
                                                    omega, k_f)),
            label=f"closed loop, C (order {result.feedback_continuous.nstates})")
    ax.plot(omega_d, _db(disturbance_to_position_gain(result.sampled_plant,
                                                      result.feedback_discrete, omega_d, k_f,
                                                      delay)),
            ls="-.", label=f"sampled loop ({spec.discretisation})")
    _mark(ax, result)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("|position / friction force| [dB re 1 m/N]")
    ax.set_title("Fig. 6: friction force to table position\n" + title, fontsize=9)
    ax.legend(fontsize=8)
    written.append(_save(fig, out / "fig6_disturbance_to_position.png"))

    full = final_controller(result.synthesis.controller, result.weight, spec.q_sqrt)
    units = ["A/m", "A/(m/s)"]
    fig, ax = plt.subplots(figsize=(8, 5))
    gains = controller_gain(result.feedback_continuous, omega)
    gains_full = controller_gain(full, omega)
    gains_d = controller_gain(result.feedback_discrete, omega_d)
    for index, name in enumerate(result.input_names[:2]):   # the feedback's inputs
        line, = ax.plot(omega, _db(gains[:, index]),
                        label=f"C{index + 1}: {name} -> current [dB re 1 {units[index]}]")
        ax.plot(omega, _db(gains_full[:, index]), color=line.get_color(), ls=":", lw=1,
                label=(f"C{index + 1} of the 1-DOF design, full-order C∞" if result.two_dof
                       else f"C{index + 1} with full-order C∞ (order {full.nstates})"))
        ax.plot(omega_d, _db(gains_d[:, index]), color=line.get_color(), ls="-.", lw=1,
                label=f"C{index + 1} discrete ({spec.discretisation})")
    _mark(ax, result)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("controller gain [dB]")
    ax.set_title("Fig. 7: gain of C = W·(−C∞,r)·Q^1/2\n" + title, fontsize=9)
    ax.legend(fontsize=7)
    written.append(_save(fig, out / "fig7_controller_gain.png"))

    loop = loop_gain_function(result.feedback_continuous, result.plant)(omega)
    analysed = result.feedback_discrete
    loop_d = loop_gain_function(analysed, result.sampled_plant, delay)(omega_d)
    fig, (ax_mag, ax_phase) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax_mag.plot(omega, _db(loop), label="continuous L = C P")
    ax_mag.plot(omega_d, _db(loop_d), ls="-.", label="sampled loop")
    ax_mag.axhline(0.0, color="k", lw=0.8)
    ax_mag.set_ylabel("|L| [dB]")
    ax_mag.legend(fontsize=8)
    ax_phase.plot(omega, np.degrees(np.unwrap(np.angle(loop))))
    ax_phase.plot(omega_d, np.degrees(np.unwrap(np.angle(loop_d))), ls="-.")
    ax_phase.axhline(-180.0, color="k", lw=0.8)
    ax_phase.set_ylabel("∠L [deg]")
    ax_phase.set_xlabel("frequency [rad/s]")
    for ax in (ax_mag, ax_phase):
        _mark(ax, result)
    cm, dm = result.continuous_margins, result.discrete_margins
    ax_mag.set_title(
        f"Loop broken at the plant input. Continuous: ωc {cm.crossover_rad_s:.4g} rad/s, "
        f"PM {cm.phase_margin_deg:.3g}°, GM {cm.gain_margin_db:.3g} dB; sampled: "
        f"PM {dm.phase_margin_deg:.3g}°, GM {dm.gain_margin_db:.3g} dB", fontsize=8)
    written.append(_save(fig, out / "loop_bode.png"))
    return written
