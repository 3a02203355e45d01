"""``hls commission``: identify a user's axis, design for it, check the design on what was measured.

Stages, each under the holding loop (:mod:`hls_commission.holding`) and inside the safety
envelope (:mod:`hls_commission.envelope`), all through the drive plugin ``axis.drive.plugin``:

1. envelope: the drive enabled, the table held where it is (inside the window), then a
   0.5 mm move and back, which must follow the reference (else the encoder's direction or
   the current's sign is wrong, or the force constant far off);
2. friction: breakaway ramps and constant-velocity passes, the Stribeck fit;
3. frequency response: the multisine during constant-velocity passes, the FRF;
4. model: rigid or two-mass fit with uncertainties, its ν-gap to the measurement;
5. design: the preset's weights placed for the fitted plant, checked on the measured FRF,
   refused when ``b(P,K)`` does not exceed the ν-gap (or the measured margins are short);
6. outputs: ``identified.yaml`` (the axis file, the twin), ``design.yaml`` (the design node's
   parameters), ``report.md`` with figures, ``measurements.npz`` (every period measured),
   ``identification.json``; a step of the twin when the ``simulated`` plugin is installed.

Whatever stops a run (Ctrl-C, an envelope breach, a drive fault, a refused design), the drive
is left at 0 A and disabled, and what was measured is written to the output directory.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, TextIO, Tuple

import numpy as np

from hls_common.axis import Axis
from hls_common.errors import HlsError
from hls_common.params_file import dump_params_file
from hls_common.realtime import freeze_start_up_heap, realtime_loop_on_this_thread
from hls_controller.drive import Drive, DriveError, drive_plugins, load_drive
from hls_controller.hybrid_integrator import HybridIntegrator

from . import figures
from .breakaway import breakaway_slide_m, longest_period_within_s
from .design_check import DesignCheck, design_for_plant
from .envelope import EnvelopeBreach, SafetyEnvelope
from .friction import FrictionData, FrictionFit, analyse_friction, fit_friction, friction_plan
from .frf import FrfEstimate, FrfPlan, estimate_frf, frf_plan, plan_excitation
from .holding import HoldingLoop
from .model import ModelFit, fit_model
from .plans import PlanBuilder
from .runner import RECORD_FIELDS, StageRunner
from .settings import Settings
from .twin import SETTLE_BAND_M, StepResponse, step_response

__all__ = ["CommissionResult", "STAGES", "commission"]

STAGES = ("envelope", "friction", "frequency response", "model", "design", "outputs")
_MOVE_CHECK_M = 5e-4


@dataclass
class CommissionResult:
    """What a run produced (the files are in ``out``)."""

    out: Path
    axis: Axis
    settings: Settings
    status: str = "running"  # done | refused | breach | fault | interrupted | error
    message: str = ""
    friction_data: Optional[FrictionData] = None
    friction: Optional[FrictionFit] = None
    excitation: Optional[FrfPlan] = None
    frf: Optional[FrfEstimate] = None
    model: Optional[ModelFit] = None
    design: Optional[DesignCheck] = None
    identified: Optional[Axis] = None
    twin: Optional[StepResponse] = None
    #: The controller's parameters the design goes with (its hybrid integrator), if any.
    controller_parameters: Dict[str, Any] = field(default_factory=dict)
    #: How far a breakaway slides in one control period of the identified axis [m], and the
    #: longest period whose slide stays within the twin's band [s] (:mod:`.breakaway`).
    breakaway_slide_m: Optional[float] = None
    breakaway_period_limit_s: Optional[float] = None
    #: ``(breakaway ramp [A/s], twin step metrics)`` of each hybrid integrator tried.
    twin_tries: List[Tuple[float, Dict[str, float]]] = field(default_factory=list)
    stage_seconds: Dict[str, float] = field(default_factory=dict)
    skipped_periods: int = 0
    missing_measurements: int = 0
    files: List[Path] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return {"done": 0, "refused": 3, "breach": 2, "fault": 2, "interrupted": 130}.get(self.status, 1)


class _Progress:
    """One line per stage, updated in place on a terminal."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.stage = ""

    def begin(self, index: int, name: str) -> None:
        self.stage = f"[{index}/{len(STAGES)}] {name}"
        self.line(self.stage, end=True)

    def fraction(self, _plan: str, done: float) -> None:
        if self.tty:
            self.stream.write(f"\rhls commission: {self.stage}: {100 * done:3.0f} %")
            self.stream.flush()

    def line(self, text: str, end: bool = True) -> None:
        prefix = "\r" if self.tty else ""
        self.stream.write(f"{prefix}hls commission: {text}" + ("\n" if end else ""))
        self.stream.flush()


def _identified_axis(axis: Axis, friction: FrictionFit, model: ModelFit) -> Axis:
    changes: Dict[str, Any] = {
        name: friction.values[name]
        for name in (
            "friction.static_n",
            "friction.coulomb_n",
            "friction.stribeck_velocity_m_s",
            "plant.viscous_friction_n_s_per_m",
        )
    }
    changes["plant.mass_kg"] = model.values["plant.mass_kg"]
    changes["compliance.enabled"] = model.kind == "two_mass"
    if model.kind == "two_mass":
        for name in (
            "compliance.motor_mass_kg",
            "compliance.stiffness_n_per_m",
            "compliance.damping_n_s_per_m",
        ):
            changes[name] = model.values[name]
    # Fs >= Fc by the friction law; a fit within its scatter of Fs = Fc may cross it.
    changes["friction.static_n"] = max(changes["friction.static_n"], changes["friction.coulomb_n"])
    return axis.replace(changes, source="identified")


def _interval_comments(friction: FrictionFit, model: ModelFit) -> Dict[str, str]:
    comments = {}
    for name, (low, high) in friction.interval.items():
        if name in ("offset_n",):
            continue
        comments[name] = f"identified, 95 % interval [{low:.6g}, {high:.6g}] (friction passes)"
    for name, (low, high) in model.interval.items():
        if name.startswith(("plant.mass", "compliance.")):
            comments[name] = f"identified, 95 % interval [{low:.6g}, {high:.6g}] (FRF fit)"
    return comments


def commission(
    axis: Axis, settings: Settings, out: Path, *, stream: TextIO = sys.stderr, drive: Optional[Drive] = None
) -> CommissionResult:
    """Run every stage (module docstring); returns what was produced, never raising for
    what the axis did (the status and message say it)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = CommissionResult(out, axis, settings)
    progress = _Progress(stream)
    period_s = axis["drive.control_period_s"]
    runner: Optional[StageRunner] = None
    owned = drive is None  # a drive this run loaded is closed by it (its bus, its threads)
    realtime = contextlib.ExitStack()
    try:
        from hls_design.blas import limit_blas_threads

        limit_blas_threads(1)
        progress.begin(1, STAGES[0])
        started = time.perf_counter()
        if drive is None:
            drive = load_drive(
                axis["drive.plugin"], control_period_s=period_s, params_file=axis["drive.params_file"]
            )
        if settings["clock"] == "wall":
            # A full collection walks every object since start-up (numpy, SciPy,
            # python-control): a pause of tens of periods, as the nodes have seen.
            freeze_start_up_heap()
            realtime.enter_context(
                realtime_loop_on_this_thread(
                    settings["realtime.priority"],
                    settings["realtime.gil_switch_interval_s"],
                    warn=lambda text: progress.line(f"  warning: {text}"),
                )
            )
        envelope = SafetyEnvelope.from_axis(axis)
        holding = HoldingLoop.for_axis(
            axis, settings["holding.crossover_rad_s"], settings["holding.lowpass_ratio"], period_s
        )
        runner = StageRunner(drive, envelope, holding, settings["clock"], progress.fraction)
        margin = 2.0 * holding.lag_m(envelope.current_a) + 1e-3
        # The holding loop is proportional: static friction stops the table short of a
        # set point by up to this lag, which the envelope's move allows for.
        friction_lag = holding.lag_m(axis["friction.static_n"] / axis.force_per_ampere_n_per_a)
        _envelope_stage(runner, envelope, period_s, margin, friction_lag)
        result.stage_seconds["envelope"] = time.perf_counter() - started

        progress.begin(2, STAGES[1])
        started = time.perf_counter()
        start = runner.measure_position()
        record = runner.run(friction_plan(start, axis, envelope, holding, settings, period_s), margin)

        def friction_fit(record=record):
            data = analyse_friction(
                record, axis.force_per_ampere_n_per_a, period_s, axis["encoder.resolution_m"]
            )
            return data, fit_friction(data, axis)

        result.friction_data, result.friction = runner.hold_during(friction_fit, margin)
        v = result.friction.values
        progress.line(
            f"  Fs {v['friction.static_n']:.4g} N, Fc {v['friction.coulomb_n']:.4g} N, "
            f"ws {v['friction.stribeck_velocity_m_s'] * 1e3:.3g} mm/s, Fv "
            f"{v['plant.viscous_friction_n_s_per_m']:.4g} N s/m "
            f"({result.friction_data.velocity_m_s.size} steady passes, "
            f"{len(result.friction_data.rejected)} stick-slipped)"
        )
        result.stage_seconds["friction"] = time.perf_counter() - started

        progress.begin(3, STAGES[2])
        started = time.perf_counter()
        result.excitation = runner.hold_during(
            lambda: plan_excitation(result.friction.values, axis, envelope, settings, period_s, margin),
            margin,
        )
        start = runner.measure_position()
        record = runner.run(frf_plan(start, result.excitation, envelope, settings, period_s, margin), margin)
        result.frf = estimate_frf(record, result.excitation.multisine)
        progress.line(
            f"  {result.frf.frequency_hz.size} lines "
            f"{result.frf.frequency_hz[0]:.3g}-{result.frf.frequency_hz[-1]:.4g} Hz, "
            f"{result.frf.segments} periods at {result.excitation.speed_m_s * 1e3:.3g} "
            f"mm/s, {result.excitation.multisine.rms_a:.3g} A rms"
            + (f", {result.frf.filled_samples} positions filled" if result.frf.filled_samples else "")
        )
        runner.stop()
        realtime.close()  # the drive's cycle is over: the rest computes at normal priority
        result.stage_seconds["frequency response"] = time.perf_counter() - started

        progress.begin(4, STAGES[3])
        started = time.perf_counter()
        result.model = fit_model(
            result.frf,
            axis.force_per_ampere_n_per_a,
            axis["plant.mass_kg"],
            result.friction.values["plant.viscous_friction_n_s_per_m"],
            resonance=settings["model.resonance"],
            max_delay_periods=settings["model.max_delay_periods"],
            current_loop_bandwidth_hz=axis["drive.current_loop_bandwidth_hz"],
        )
        mv = result.model.values
        progress.line(
            f"  {result.model.kind}: M {mv['plant.mass_kg']:.4g} kg"
            + (f", resonance {mv['resonance_hz']:.4g} Hz" if result.model.kind == "two_mass" else "")
            + f", delay {int(mv['delay_periods'])} periods"
        )
        result.identified = _identified_axis(axis, result.friction, result.model)
        result.stage_seconds["model"] = time.perf_counter() - started

        progress.begin(5, STAGES[4])
        started = time.perf_counter()
        result.design = design_for_plant(
            result.model,
            result.frf,
            {
                "plant.torque_constant_n_m_per_a": axis["plant.torque_constant_n_m_per_a"],
                "plant.screw_constant_m_per_rad": axis["plant.screw_constant_m_per_rad"],
            },
            settings,
            period_s,
            progress=lambda text: progress.line("  " + text),
        )
        result.stage_seconds["design"] = time.perf_counter() - started
        if result.design.accepted:
            result.status = "done"
        else:
            result.status, result.message = "refused", f"design refused: {result.design.reason}"
    except KeyboardInterrupt:
        result.status, result.message = "interrupted", "interrupted (Ctrl-C): the drive is disabled"
    except EnvelopeBreach as exc:
        result.status, result.message = "breach", f"envelope breach: {exc}"
    except DriveError as exc:
        result.status, result.message = "fault", f"drive: {exc}"
    except (HlsError, ValueError) as exc:
        result.status, result.message = "error", str(exc)
    finally:
        if runner is not None:
            try:
                runner.stop()
            except Exception:  # noqa: BLE001 - the drive may be gone; the data are kept below
                pass
            result.skipped_periods = sum(r.skipped_periods for r in runner.records)
            result.missing_measurements = sum(r.missing_measurements for r in runner.records)
        if owned and drive is not None and hasattr(drive, "close"):
            try:
                drive.close()
            except Exception:  # noqa: BLE001 - disabled already; the data are kept below
                pass
        realtime.close()
    progress.begin(6, STAGES[5])
    try:
        _write_outputs(result, runner, progress)
    except KeyboardInterrupt:
        result.status, result.message = "interrupted", "interrupted while writing the outputs"
    if result.message:
        progress.line(result.message)
    progress.line(f"{result.status}: {out}")
    return result


def _envelope_stage(
    runner: StageRunner, envelope: SafetyEnvelope, period_s: float, margin_m: float, friction_lag_m: float
) -> None:
    start = runner.measure_position()
    if not envelope.travel_min_m + margin_m <= start <= envelope.travel_max_m - margin_m:
        raise EnvelopeBreach(
            "envelope.travel_min_m",
            start,
            envelope.travel_min_m,
            -1,
            f"the table is at {start:.6g} m, not inside the envelope's window "
            f"[{envelope.travel_min_m:g}, {envelope.travel_max_m:g}] m less "
            f"{margin_m:.3g} m: move it there first",
        )
    builder = PlanBuilder("envelope", start, period_s)
    builder.dwell(0.1, "hold")
    direction = (
        1.0 if start + _MOVE_CHECK_M <= envelope.centre_m + 0.5 * envelope.width_m - margin_m else -1.0
    )
    builder.move_to(start + direction * _MOVE_CHECK_M, 5e-3)
    check = builder.dwell(0.15, "moved")
    builder.move_to(start, 5e-3)
    builder.dwell(0.1)
    record = runner.run(builder.build(), margin_m)
    # The position where the move ended: the last 20 ms of the dwell, whatever the period.
    last = max(1, min(check.stop - check.start, round(0.02 / period_s)))
    moved = float(np.nanmean(record.columns["position_m"][check.stop - last : check.stop]) - start)
    wanted = direction * _MOVE_CHECK_M
    # Half the move at least, less what static friction may leave of it (the file's guess of
    # Fs against the holding loop's gain), and never less than a tenth: a move the wrong way,
    # or far short or far past, is a wrong sign or a force constant off by a large factor.
    least = max(0.1, 0.5 * (1.0 - friction_lag_m / _MOVE_CHECK_M))
    if not least < moved / wanted < 1.5:
        runner.stop()
        raise EnvelopeBreach(
            "envelope",
            moved,
            wanted,
            -1,
            f"a move of {wanted * 1e3:+.3g} mm under the holding loop went "
            f"{moved * 1e3:+.4g} mm: the encoder's direction, the current's "
            "sign or the axis file's force constant (Kt/R) is wrong; stopped",
        )


def _write_outputs(result: CommissionResult, runner: Optional[StageRunner], progress: _Progress) -> None:
    out = result.out
    if runner is not None and runner.records:
        arrays = {}
        for index, record in enumerate(runner.records):
            for name in RECORD_FIELDS:
                arrays[f"{index}_{record.plan.name}_{name}"] = record.columns[name]
        np.savez_compressed(out / "measurements.npz", **arrays)
        result.files.append(out / "measurements.npz")
    summary: Dict[str, Any] = {
        "status": result.status,
        "message": result.message,
        "stage_seconds": result.stage_seconds,
        "skipped_periods": result.skipped_periods,
        "missing_measurements": result.missing_measurements,
    }
    if result.friction is not None:
        summary["friction"] = {
            "values": result.friction.values,
            "interval_95": result.friction.interval,
            "residual_rms_n": result.friction.residual_rms_n,
            "rejected_passes": result.friction_data.rejected,
        }
        figures.friction_figure(result.friction_data, result.friction, out / "friction.png")
    if result.frf is not None:
        summary["frf"] = result.frf.to_dict()
    if result.model is not None:
        summary["model"] = {
            "kind": result.model.kind,
            "values": result.model.values,
            "interval_95": result.model.interval,
            "residual": result.model.residual,
        }
        figures.frf_figure(result.frf, result.model, out / "frf.png")
    if result.identified is not None:
        header = (
            "The axis identified by hls commission (the axis file format, hls_common.axis):\n"
            "the design node, the simulator and the feed-forward read it with\n"
            f"axis_file: {out / 'identified.yaml'}; the simulated drive takes it as\n"
            "drive.params_file (the axis's twin)."
        )
        result.identified.write(
            out / "identified.yaml", header=header, comments=_interval_comments(result.friction, result.model)
        )
        result.files.append(out / "identified.yaml")
    if result.design is not None:
        check = result.design
        summary["design"] = {
            "accepted": check.accepted,
            "reason": check.reason,
            "parameters": check.parameters,
            "ncf_margin_model": check.ncf_margin_model,
            "ncf_margin_measured": check.ncf_margin_measured,
            "nu_gap_design": check.nu_gap_design,
            "nu_gap_fit": check.nu_gap_fit,
            "crossover_rad_s": check.result.continuous_margins.crossover_rad_s,
            "measured_crossover_rad_s": check.measured_margins.crossover_rad_s,
            "measured_phase_margin_deg": check.measured_margins.phase_margin_deg,
            "measured_gain_margin_db": check.measured_margins.gain_margin_db,
            "attempts": check.attempts,
        }
        figures.loop_figure(result.frf, check, out / "loop.png")
        if check.accepted:
            try:
                _twin_step(result, progress)
            except (HlsError, ValueError) as exc:
                # The design stands; only its check on the twin (and the hybrid integrator's
                # choice) is missing: said, and everything measured is still written.
                result.status, result.message = "error", f"twin step: {exc}"
            sections: Dict[str, Any] = {"/**/design_node": check.parameters}
            if result.controller_parameters:
                sections["/**/hls_controller"] = result.controller_parameters
            dump_params_file(sections, out / "design.yaml")
            result.files.append(out / "design.yaml")
            if result.twin is not None:
                summary["twin_step"] = result.twin.metrics()
            if result.breakaway_slide_m is not None:
                summary["breakaway"] = {
                    "slide_m": result.breakaway_slide_m,
                    "band_m": SETTLE_BAND_M,
                    "longest_period_within_band_s": result.breakaway_period_limit_s,
                }
    (out / "identification.json").write_text(json.dumps(summary, indent=2, default=_json))
    result.files.append(out / "identification.json")
    from .report import write_report

    result.files.append(write_report(result))


def _json(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _twin_step(result: CommissionResult, progress: _Progress) -> None:
    """The design's step on the identified axis through the ``simulated`` plugin, if any:
    with each breakaway ramp of the hybrid integrator to try (:func:`_hybrid_tries`), the
    one kept (:func:`_kept_try`) going into ``design.yaml``'s controller section."""
    if "simulated" not in drive_plugins():
        progress.line("  no 'simulated' drive plugin installed: no step of the twin")
        return
    axis = result.identified
    settings = result.settings
    _breakaway_slide(result, progress)
    tries = []
    for hybrid in _hybrid_tries(settings):
        twin = load_drive(
            "simulated",
            control_period_s=axis["drive.control_period_s"],
            params_file=str(result.out / "identified.yaml"),
        )
        step = step_response(
            twin,
            result.design.result,
            settings["twin_step.amplitude_m"],
            settings["twin_step.duration_s"],
            axis["drive.current_limit_a"],
            (axis["travel.min_m"], axis["travel.max_m"]),
            hybrid,
        )
        tries.append((hybrid, step))
        if hybrid.enabled:
            m = step.metrics()
            progress.line(
                f"  twin step, hybrid integrator ramp {hybrid.breakaway_ramp_a_per_s:g} A/s: settled "
                + (f"after {m['settling_time_1um_s'] * 1e3:.0f} ms" if _settles(step) else "never")
                + f", holds within {m['held_error_m'] * 1e6:.2f} µm"
            )
        if _settles(step):
            break  # the slowest ramp that settles is the one kept (_kept_try)
    hybrid, result.twin = _kept_try(tries)
    result.twin_tries = [(h.breakaway_ramp_a_per_s, step.metrics()) for h, step in tries if h.enabled]
    if hybrid.enabled:
        result.controller_parameters = {
            "hybrid_integrator.enabled": True,
            "hybrid_integrator.breakaway_ramp_a_per_s": hybrid.breakaway_ramp_a_per_s,
            "hybrid_integrator.breakaway_brake_a": hybrid.breakaway_brake_a,
        }
    m = result.twin.metrics()
    verdict = (
        f"into ±1 µm after {m['settling_time_1um_s'] * 1e3:.0f} ms"
        if _settles(result.twin)
        else f"not into ±1 µm in {settings['twin_step.duration_s']:g} s (error "
        f"{m['final_error_m'] * 1e6:+.2f} µm at the end)"
    )
    figures.step_figure(
        result.twin.time_s,
        result.twin.position_m,
        result.twin.reference_m,
        result.twin.command_a,
        result.out / "twin_step.png",
        f"The design on the identified axis (twin): overshoot {m['overshoot_pct']:.2f} %, {verdict}",
    )
    progress.line(f"  twin step: overshoot {m['overshoot_pct']:.2f} %, {verdict}")


def _breakaway_slide(result: CommissionResult, progress: _Progress) -> None:
    """The identified axis's breakaway slide at its period, and a warning where it exceeds
    the twin's band: no correction from standstill is then smaller than the band."""
    axis = result.identified
    friction = (
        axis["friction.static_n"],
        axis["friction.coulomb_n"],
        axis["plant.viscous_friction_n_s_per_m"],
    )
    period_s = axis["drive.control_period_s"]
    result.breakaway_slide_m = breakaway_slide_m(axis["plant.mass_kg"], *friction, period_s)
    result.breakaway_period_limit_s = longest_period_within_s(SETTLE_BAND_M, axis["plant.mass_kg"], *friction)
    if result.breakaway_slide_m > SETTLE_BAND_M:
        progress.line(
            f"  warning: at {period_s * 1e3:g} ms a breakaway slides about "
            f"{result.breakaway_slide_m * 1e6:.3g} µm ((Fs - Fc)/Fv per period), more than "
            f"±{SETTLE_BAND_M * 1e6:g} µm: the step holds there only where its approach sticks "
            f"inside; a period of {result.breakaway_period_limit_s * 1e3:.2g} ms or less keeps a slide inside"
        )


def _hybrid_tries(settings) -> List[HybridIntegrator]:
    """The hybrid integrators to try: ``ramps`` breakaway ramps from the slowest, each twice
    the last; the integrator off when ``hybrid_integrator.enabled`` is false."""
    if not settings["hybrid_integrator.enabled"]:
        return [HybridIntegrator()]
    return [
        HybridIntegrator(
            enabled=True,
            breakaway_ramp_a_per_s=settings["hybrid_integrator.slowest_ramp_a_per_s"] * 2.0**k,
            breakaway_brake_a=settings["hybrid_integrator.breakaway_brake_a"],
        )
        for k in range(settings["hybrid_integrator.ramps"])
    ]


def _settles(step: StepResponse) -> bool:
    """Whether the twin's step settles into ±1 µm for good within its duration."""
    return math.isfinite(step.metrics()["settling_time_1um_s"])


def _kept_try(tries: List[Tuple[HybridIntegrator, StepResponse]]) -> Tuple[HybridIntegrator, StepResponse]:
    """The first try (the slowest ramp) whose twin step settles (:func:`_settles`): a slow
    ramp breaks away without loading the screw's compliance, which a fast one overshoots
    with. Else the try that holds best."""
    for hybrid, step in tries:
        if _settles(step):
            return hybrid, step
    return min(tries, key=lambda t: t[1].metrics()["held_error_m"])
