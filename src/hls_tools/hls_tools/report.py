"""``hls report BAG [BAG...] --out DIR``: metrics, figures and a Markdown report from bags.

Reads bags with rosbags alone (no ROS needed). For each bag it writes
``DIR/<run>/metrics.json`` (definitions in :mod:`hls_tools.metrics` and the README);
bags are grouped by the kind of reference (step, ramp, other) and each group gets figures
like the paper's Fig. 8-9 (step) and Fig. 12-13 (ramp): position and reference against
time with the error below, and the motor current, with every run of the group overlaid
(Case 1 and Case 2 together when both are given). ``DIR/report.md`` ties them together.

Signals used, by preference: true position and velocity from ``/ballscrew/true_state``
(header stamps; else the encoder ``/ballscrew/joint_states``); the reference and the
current the controller actually used from ``/ballscrew/controller_state`` (``stamp_s``,
``reference_m``, ``command_a``; else ``/ballscrew/reference`` and
``/ballscrew/current_command`` at receipt time), held (zero-order) onto the position stamps.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from hls_common import topics

from . import metrics as m
from .bag import BagData, BagError, ScalarSeries, read_bag, read_string_topic

__all__ = ["ReportOptions", "RunSignals", "SIGNAL_METRICS", "run_signals", "signal_metrics",
           "run_metrics", "case_label", "find_bags",
           "write_report", "main"]

#: Display names of the design presets (hls_design weight presets).
PRESET_LABELS = {"case1": "Case 1", "case2": "Case 2", "eq9": "Eq. 9"}
#: Bag directory names that say nothing; the parent directory names the run instead.
GENERIC_BAG_NAMES = {"bag", "rosbag", "rosbag2"}
KIND_TITLES = {"step": "Step response", "ramp": "Ramp response", "other": "Moving reference",
               "constant": "Constant reference"}
PAPER_FIGURES = {"step": ("Fig. 8", "Fig. 9"), "ramp": ("Fig. 12", "Fig. 13")}


@dataclass(frozen=True)
class ReportOptions:
    """Parameters of the metrics (see :mod:`hls_tools.metrics`)."""

    # Case 2's slowest closed-loop mode sits at W's zero, -2 rad/s (time constant 0.5 s);
    # "after the transient" is two of those time constants after the reference starts.
    transient_s: float = 1.0
    settling_band: float = 0.02
    tolerance_m: float = 1e-6
    steady_state_window_s: Optional[float] = None
    stop_velocity_m_s: float = 1e-7
    min_dwell_s: float = 2e-3
    # A stop counts as stick-slip when the reference runs away by at least the +-1 um
    # (10 counts) a precision-positioning user cares about.
    min_lag_m: float = 1e-6
    min_frequency_rad_s: float = 1.0
    breakaway_window_s: float = 0.02
    encoder_resolution_m: float = 1e-7
    # Default (None): the second half of the final hold, after the transient of the step.
    hold_window_s: Optional[float] = None


@dataclass(frozen=True)
class RunSignals:
    """One run's signals on the position time base.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Position sample stamps [s].
    position_m, velocity_m_s : ndarray, shape (N,)
        True (or encoder) position [m] and velocity [m/s].
    reference_m : ndarray, shape (N,)
        Reference held onto ``time_s`` [m].
    current_time_s, current_a : ndarray, shape (M,)
        Motor current [A] at its own times [s] (empty if the bag has none).
    encoder_position_m : ndarray, shape (K,)
        Encoder position [m] (empty without ``/ballscrew/joint_states``).
    """

    label: str
    name: str
    bag: Path
    kind: str
    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    reference_m: np.ndarray
    current_time_s: np.ndarray
    current_a: np.ndarray
    encoder_position_m: np.ndarray
    sources: Dict[str, str] = field(default_factory=dict)


def _run_name(bag: Path) -> str:
    bag = bag.resolve()
    return bag.parent.name if bag.name in GENERIC_BAG_NAMES and bag.parent.name else bag.name


def _controller_source(bag: Path) -> Optional[str]:
    """``gains.source`` of the last ``/hls/controller`` record (``pid``, ``design_node``, ...)."""
    try:
        records = read_string_topic(bag, topics.CONTROLLER_RECORD)
        return json.loads(records[-1][1])["gains"]["source"] if records else None
    except (BagError, KeyError, TypeError, ValueError):
        return None


def case_label(data: BagData) -> str:
    """Case label of a run: the design preset in force (``/hls/design``), else the run name.

    The preset is used only when the controller ran on design-node gains (its
    ``controller_state.design_revision`` is > 0, or there is no controller state); a PID
    or file-gains run is named after its directory instead.
    """
    preset = None
    if data.design:
        weight = data.design.get("weight")
        if isinstance(weight, dict):
            preset = weight.get("preset")
        inputs = data.design.get("inputs")
        if preset is None and isinstance(inputs, dict):
            preset = inputs.get("weight.preset")
    used_design = True
    state = data.controller_state
    if state is not None and len(state) and "design_revision" in state.fields:
        used_design = bool(state.fields["design_revision"][-1] > 0)
    source = _controller_source(data.path)
    if source == "pid":
        return "PID"
    if source is not None and source != "design_node":
        used_design = False
    if isinstance(preset, str) and preset and used_design:
        label = PRESET_LABELS.get(preset, preset)
        return f"{label} 2-DOF" if data.design.get("two_dof") else label
    return _run_name(data.path)


def _stamped_signal(data: BagData, field: str, fallback: Optional[ScalarSeries], topic: str
                    ) -> Tuple[np.ndarray, np.ndarray, str]:
    """``(time [s], values, source)`` of a controller signal: the controller state's ``field``
    at the measurement stamps, else the topic ``fallback`` at its receipt times, else empty
    arrays and ``'none'``."""
    state = data.controller_state
    if state is not None and len(state) and {"stamp_s", field} <= set(state.fields):
        return state["stamp_s"], state[field], f"{topics.CONTROLLER_STATE} {field}"
    if fallback is not None and len(fallback):
        return fallback.receipt_s, fallback.data, f"{topic} (receipt time)"
    return np.empty(0), np.empty(0), "none"


def run_signals(data: BagData, label: Optional[str] = None) -> RunSignals:
    """Pick and align the signals of one bag (see the module docstring).

    Raises
    ------
    BagError
        No position topic, or no reference at all.
    """
    sources: Dict[str, str] = {}
    state, sources["position"] = data.true_state, topics.TRUE_STATE
    if state is None or len(state) < 2:
        state, sources["position"] = data.joint_states, topics.JOINT_STATES
    if state is None or len(state) < 2:
        raise BagError(f"bag {str(data.path)!r} has fewer than 2 samples on {topics.TRUE_STATE} "
                       f"and {topics.JOINT_STATES}; nothing to analyse")
    order = np.argsort(state.stamp_s, kind="stable")
    t = state.stamp_s[order]
    ref_t, ref, sources["reference"] = _stamped_signal(data, "reference_m", data.reference,
                                                       topics.REFERENCE)
    if sources["reference"] == "none":
        raise BagError(f"bag {str(data.path)!r} has no reference ({topics.CONTROLLER_STATE} "
                       f"or {topics.REFERENCE})")
    ref_order = np.argsort(ref_t, kind="stable")
    reference = m.zero_order_hold(ref_t[ref_order], t, ref[ref_order])
    cur_t, cur, sources["current"] = _stamped_signal(data, "command_a", data.current_command,
                                                     topics.CURRENT_COMMAND)
    cur_order = np.argsort(cur_t, kind="stable")
    encoder = (data.joint_states.position_m[np.argsort(data.joint_states.stamp_s, kind="stable")]
               if data.joint_states is not None and len(data.joint_states) else np.empty(0))
    kind = m.classify_reference(t, reference)
    return RunSignals(
        label=label or case_label(data), name=_run_name(data.path), bag=data.path, kind=kind,
        time_s=t, position_m=state.position_m[order], velocity_m_s=state.velocity_m_s[order],
        reference_m=reference, current_time_s=cur_t[cur_order], current_a=cur[cur_order],
        encoder_position_m=encoder, sources=sources)


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, np.generic):
        return _finite_or_none(value.item())
    return value


#: The scalar metrics of a run's signals (:func:`signal_metrics`), ``None`` where they do
#: not apply to the run's reference kind; ``metrics.json`` and a sweep's rows hold them under
#: these keys.
SIGNAL_METRICS = ("overshoot_pct", "settling_time_s", "steady_state_error_m", "iae",
                  "peak_current_a", "stick_slip_events", "tracking_error_p2p_m",
                  "dominant_frequency_rad_s", "rise_time_s", "time_within_tolerance_s",
                  "residual_error_counts", "breakaway_peak_current_a", "hold_current_p2p_a",
                  "step_size_m",
                  "motion_start_s", "n_samples", "duration_s")


def signal_metrics(run: RunSignals, options: ReportOptions = ReportOptions()) -> Dict[str, Any]:
    """The metrics of one run's signals, whatever recorded or simulated them.

    Returns the :data:`SIGNAL_METRICS` keys (``None`` where they do not apply: step metrics
    for a ramp and vice versa), ``reference_kind``, the nested ``step``, ``tracking``,
    ``stick_slip`` and ``current`` records where computed, and ``notes``, why a metric could
    not be computed. NaN stays NaN here (:func:`run_metrics` turns it into ``null``).
    """
    notes: List[str] = []
    out: Dict[str, Any] = {"reference_kind": run.kind}
    out.update(dict.fromkeys(SIGNAL_METRICS))
    t, y, r = run.time_s, run.position_m, run.reference_m
    start = None
    if run.kind == "step":
        step = m.step_metrics(t, y, r, settling_band=options.settling_band,
                              tolerance_m=options.tolerance_m,
                              steady_state_window_s=options.steady_state_window_s)
        out.update(step.as_dict())
        out["step"] = step.as_dict()
        start = step.step_start_s
        if run.encoder_position_m.size:
            out["residual_error_counts"] = m.residual_error_counts(
                step.final_reference_m, float(run.encoder_position_m[-1]),
                options.encoder_resolution_m)
    elif run.kind in ("ramp", "other"):
        try:
            tracking = m.tracking_metrics(t, y, r, transient_s=options.transient_s)
        except m.MetricError as err:
            notes.append(f"tracking metrics: {err}")
        else:
            out.update({k: v for k, v in tracking.as_dict().items()})
            out["tracking"] = tracking.as_dict()
            start = tracking.motion_start_s
            events = m.stick_slip_events(t, run.velocity_m_s, r,
                                         stop_velocity_m_s=options.stop_velocity_m_s,
                                         min_dwell_s=options.min_dwell_s, position_m=y,
                                         min_lag_m=options.min_lag_m)
            out["stick_slip_events"] = len(events)
            out["stick_slip"] = [{"stop_s": e.stop_s, "breakaway_s": e.breakaway_s,
                                  "dwell_s": e.dwell_s, "position_m": e.position_m}
                                 for e in events]
            try:
                out["dominant_frequency_rad_s"] = m.tracking_error_frequency(
                    t, y, r, transient_s=options.transient_s,
                    min_frequency_rad_s=options.min_frequency_rad_s)
            except m.MetricError as err:
                notes.append(str(err))
            if run.encoder_position_m.size:
                out["residual_error_counts"] = m.residual_error_counts(
                    float(r[-1]), float(run.encoder_position_m[-1]), options.encoder_resolution_m)
    else:
        notes.append("the reference never moves: no step or tracking metrics")
    if start is not None and run.current_a.size:
        try:
            current = m.current_metrics(run.current_time_s, run.current_a, start,
                                        breakaway_window_s=options.breakaway_window_s)
        except m.MetricError as err:
            notes.append(f"current metrics: {err}")
        else:
            out.update(current.as_dict())
            out["current"] = current.as_dict()
    elif start is not None:
        notes.append("no current in the run: no current metrics")
    if run.kind != "constant" and run.current_a.size:
        try:
            hold = m.final_hold_window(t, r, hold_window_s=options.hold_window_s)
            out["hold_current_p2p_a"] = m.hold_current_p2p(run.current_time_s, run.current_a,
                                                           *hold)
            out["hold"] = {"start_s": hold[0], "end_s": hold[1],
                           "current_p2p_a": out["hold_current_p2p_a"]}
        except m.MetricError as err:
            notes.append(f"hold current: {err}")
    out["n_samples"] = int(t.size)
    out["duration_s"] = float(t[-1] - t[0])
    out["notes"] = notes
    return out


def run_metrics(run: RunSignals, data: BagData, options: ReportOptions = ReportOptions()
                ) -> Dict[str, Any]:
    """The ``metrics.json`` content of one run (NaN becomes ``null``).

    The :func:`signal_metrics` of the run, with what the bag tells about it: message
    counts, bag metadata and the design in force.
    """
    out: Dict[str, Any] = {"label": run.label, "run": run.name, "bag": str(run.bag),
                           "sources": run.sources}
    out.update(signal_metrics(run, options))
    notes = out.pop("notes")
    counts = data.message_counts
    out["n_sim_steps"] = counts.get(topics.JOINT_STATES, counts.get(topics.TRUE_STATE, 0))
    out["n_controller_updates"] = counts.get(topics.CONTROLLER_STATE, counts.get(topics.CURRENT_COMMAND, 0))
    out["message_counts"] = dict(counts)
    meta = data.metadata
    out["bag_metadata"] = {"storage_id": meta.storage_id, "version": meta.version,
                           "ros_distro": meta.ros_distro, "message_types": meta.message_types,
                           "custom_data_keys": sorted(meta.custom_data)}
    if data.design:
        out["design"] = {k: data.design.get(k) for k in
                         ("design_revision", "gamma", "gamma_min", "ncf_margin", "crossover_rad_s",
                          "phase_margin_deg", "gain_margin_db") if k in data.design}
        weight = data.design.get("weight")
        if isinstance(weight, dict):
            out["design"]["weight_preset"] = weight.get("preset")
    out["options"] = asdict(options)
    out["notes"] = notes
    return _finite_or_none(out)


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _time_origin(run: RunSignals) -> float:
    return float(run.time_s[0])


def _save(figure, path: Path, title: str) -> Path:
    """Title, lay out, write the PNG (creating its directory) and free the figure."""
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    _plt().close(figure)
    return path


def plot_position(runs: Sequence[RunSignals], path: Path, title: str) -> Path:
    """Position and reference [mm] against time (top), error r - y [µm] (bottom)."""
    plt = _plt()
    figure, (upper, lower) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True,
                                          gridspec_kw={"height_ratios": [3, 2]})
    drawn_refs: List[np.ndarray] = []
    for k, run in enumerate(runs):
        t = run.time_s - _time_origin(run)
        color = f"C{k % 10}"
        if not any(ref.shape == run.reference_m.shape and np.allclose(ref, run.reference_m)
                   for ref in drawn_refs):
            upper.plot(t, 1e3 * run.reference_m, color="k", ls="--", lw=0.9,
                       label="reference" if not drawn_refs else None)
            drawn_refs.append(run.reference_m)
        upper.plot(t, 1e3 * run.position_m, color=color, lw=1.1, label=run.label)
        lower.plot(t, 1e6 * (run.reference_m - run.position_m), color=color, lw=0.9, label=run.label)
    upper.set_ylabel("table position [mm]")
    upper.grid(True, alpha=0.3)
    upper.legend(loc="best")
    lower.set_ylabel("error r − y [µm]")
    lower.set_xlabel("time [s]")
    lower.grid(True, alpha=0.3)
    kinds = {run.kind for run in runs}
    if kinds == {"step"}:
        # The interesting part of a step error is near zero; a 1 mm step would swamp it.
        sizes = [abs(float(run.reference_m[-1] - run.reference_m[0])) for run in runs]
        limit = 1e6 * 0.1 * max(sizes) if max(sizes) > 0 else None
        if limit:
            lower.set_ylim(-limit, limit)
    return _save(figure, path, title)


def plot_current(runs: Sequence[RunSignals], path: Path, title: str) -> Path:
    """Motor current [A] against time, every run overlaid."""
    plt = _plt()
    figure, axes = plt.subplots(1, 1, figsize=(8.0, 4.0))
    for k, run in enumerate(runs):
        if run.current_a.size:
            axes.plot(run.current_time_s - _time_origin(run), run.current_a, color=f"C{k % 10}",
                      lw=0.9, label=run.label)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("current input [A]")
    axes.grid(True, alpha=0.3)
    if any(run.current_a.size for run in runs):
        axes.legend(loc="best")
    return _save(figure, path, title)


def plot_velocity(runs: Sequence[RunSignals], path: Path, title: str) -> Path:
    """Table velocity [mm/s]: the stops of stick-slip show as flat zero stretches."""
    plt = _plt()
    figure, axes = plt.subplots(1, 1, figsize=(8.0, 4.0))
    for k, run in enumerate(runs):
        axes.plot(run.time_s - _time_origin(run), 1e3 * run.velocity_m_s, color=f"C{k % 10}",
                  lw=0.8, label=run.label)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("table velocity [mm/s]")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best")
    return _save(figure, path, title)


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------

def _slug(text: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_").lower()
    return slug or "run"


def _fmt(value: Any, scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value * scale:.{digits}g}"
    return str(value)


#: (metrics key, table heading, scale, kinds it applies to)
TABLE_ROWS: Tuple[Tuple[str, str, float, Tuple[str, ...]], ...] = (
    ("step_size_m", "step size [mm]", 1e3, ("step",)),
    ("overshoot_pct", "overshoot [%]", 1.0, ("step",)),
    ("rise_time_s", "rise time 10–90 % [ms]", 1e3, ("step",)),
    ("settling_time_s", "settling time (±2 %) [ms]", 1e3, ("step",)),
    ("time_within_tolerance_s", "time to ±1 µm [ms]", 1e3, ("step",)),
    ("steady_state_error_m", "steady-state error [µm]", 1e6, ("step",)),
    ("reference_speed_m_s", "reference speed [mm/s]", 1e3, ("ramp", "other")),
    ("tracking_error_p2p_m", "tracking error p-p [µm]", 1e6, ("ramp", "other")),
    ("tracking_error_rms_m", "tracking error rms [µm]", 1e6, ("ramp", "other")),
    ("tracking_error_mean_m", "tracking error mean [µm]", 1e6, ("ramp", "other")),
    ("stick_slip_events", "stick-slip events", 1.0, ("ramp", "other")),
    ("dominant_frequency_rad_s", "dominant error frequency [rad/s]", 1.0, ("ramp", "other")),
    ("residual_error_counts", "final error [encoder counts]", 1.0, ("step", "ramp", "other")),
    ("iae", "IAE [µm·s]", 1e6, ("step", "ramp", "other")),
    ("peak_current_a", "peak current [A]", 1.0, ("step", "ramp", "other")),
    ("breakaway_peak_current_a", "breakaway pulse peak [A]", 1.0, ("step", "ramp", "other")),
    ("hold_current_p2p_a", "hold current p-p [A]", 1.0, ("step", "ramp", "other")),
    ("n_sim_steps", "simulation steps", 1.0, ("step", "ramp", "other")),
)


def _metrics_table(entries: Sequence[Tuple[RunSignals, Dict[str, Any]]], kind: str) -> List[str]:
    heads = [run.label for run, _ in entries]
    lines = ["| metric | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for key, heading, scale, kinds in TABLE_ROWS:
        if kind not in kinds:
            continue
        cells = []
        for _run, values in entries:
            value = values.get(key)
            cells.append(_fmt(value, scale) if not isinstance(value, int) or scale == 1.0
                         else _fmt(float(value), scale))
        lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    return lines


def write_report(bags: Sequence[Path], out_dir: Path, options: ReportOptions = ReportOptions(),
                 labels: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """Read ``bags``, write per-run ``metrics.json``, figures and ``report.md`` into ``out_dir``.

    Returns
    -------
    dict
        ``{"runs": {run_dir: metrics}, "figures": [paths], "report": path}``.

    Raises
    ------
    BagError
        A bag cannot be read or has nothing to analyse.
    ValueError
        ``labels`` does not have one entry per bag.
    """
    if labels is not None and len(labels) != len(bags):
        raise ValueError(f"--labels: {len(labels)} labels for {len(bags)} bags")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries: List[Tuple[RunSignals, Dict[str, Any], str]] = []
    used_dirs: set = set()
    datas = []
    for index, bag in enumerate(bags):
        data = read_bag(bag)
        run = run_signals(data, labels[index] if labels else None)
        datas.append(data)
        values = run_metrics(run, data, options)
        run_dir = _slug(run.name)
        while run_dir in used_dirs:
            run_dir = f"{run_dir}_{index}"
        used_dirs.add(run_dir)
        (out_dir / run_dir).mkdir(parents=True, exist_ok=True)
        (out_dir / run_dir / "metrics.json").write_text(json.dumps(values, indent=2, allow_nan=False))
        entries.append((run, values, run_dir))

    figures: List[Path] = []
    lines = ["# Positioning report", "",
             f"{len(entries)} run(s): " + ", ".join(f"`{r.bag}`" for r, _, _ in entries), ""]
    for kind in ("step", "ramp", "other", "constant"):
        group = [(run, values, run_dir) for run, values, run_dir in entries if run.kind == kind]
        if not group:
            continue
        # Two runs of one group with the same label (e.g. two Case 2 bags): add run names.
        seen: Dict[str, int] = {}
        for run, _, _ in group:
            seen[run.label] = seen.get(run.label, 0) + 1
        group = [(run if seen[run.label] == 1 else _relabel(run, f"{run.label} ({run.name})"), values,
                  run_dir) for run, values, run_dir in group]
        runs = [run for run, _, _ in group]
        title = KIND_TITLES[kind]
        paper = PAPER_FIGURES.get(kind)
        pos = plot_position(runs, out_dir / f"{kind}_position.png", f"{title}: table position")
        cur = plot_current(runs, out_dir / f"{kind}_current.png", f"{title}: current input")
        figures += [pos, cur]
        lines += [f"## {title}", ""]
        lines += _metrics_table([(run, values) for run, values, _ in group], kind)
        lines += ["", f"![{title}: position]({pos.name})", ""]
        if paper:
            lines += [f"Table position and reference (top) and error (bottom), like the paper's "
                      f"{paper[0]}.", ""]
        lines += [f"![{title}: current]({cur.name})", ""]
        if paper:
            lines += [f"Current input, like the paper's {paper[1]}.", ""]
        if kind in ("ramp", "other"):
            vel = plot_velocity(runs, out_dir / f"{kind}_velocity.png", f"{title}: table velocity")
            figures.append(vel)
            lines += [f"![{title}: velocity]({vel.name})", "",
                      "Table velocity: stick-slip shows as stretches at exactly zero followed by "
                      "breakaways.", ""]
        lines += ["Per-run metrics: " + ", ".join(f"[{run.label}]({run_dir}/metrics.json)"
                                                   for run, _, run_dir in group), ""]
        for run, values, _ in group:
            if values.get("notes"):
                lines += [f"- {run.label}: " + "; ".join(values["notes"])]
        lines += [""]
    lines += ["## Runs", "", "| run | label | reference | storage | version | messages | sources |",
              "|---|---|---|---|---|---|---|"]
    for (run, values, run_dir), data in zip(entries, datas):
        meta = data.metadata
        lines.append(f"| [{run.name}]({run_dir}/metrics.json) | {run.label} | {run.kind} | "
                     f"{meta.storage_id} | {meta.version} | {sum(meta.message_counts.values())} | "
                     + "; ".join(f"{k}: {v}" for k, v in run.sources.items()) + " |")
    lines += ["", "Metric definitions: src/hls_controller/README.md, \"Recording and reports\"; "
              f"options: `{json.dumps(asdict(options))}`.", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    return {"runs": {run_dir: values for _, values, run_dir in entries},
            "figures": [str(p) for p in figures], "report": str(report)}


def _is_bag(path: Path) -> bool:
    """A rosbag2 directory: ``metadata.yaml``, or storage files of a writer killed before it."""
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap"))
                              or any(path.glob("*.db3")))


def find_bags(path: Path) -> List[Path]:
    """The bags a command-line path names: a bag, a run directory or a directory of runs.

    Parameters
    ----------
    path : Path
        A rosbag2 directory itself; a run directory holding one (``<run>/bag``, as
        ``hls run --out`` and ``hls demo`` write them); or a directory of runs
        (``runs/latest``: every ``<child>/bag`` or ``<child>`` that is a bag).

    Returns
    -------
    list of Path
        One or more bag directories, run directories in name order.

    Raises
    ------
    BagError
        ``path`` does not exist, or holds no bag at any of these places (the message names
        the path and the places looked at).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{str(path)!r} does not exist (expected a bag, a run directory with "
                       "bag/ or a directory of runs)")
    if _is_bag(path):
        return [path]
    for name in sorted(GENERIC_BAG_NAMES):
        if _is_bag(path / name):
            return [path / name]
    found: List[Path] = []
    if path.is_dir():
        for child in sorted(p for p in path.iterdir() if p.is_dir() and not p.is_symlink()):
            bags = [child] if _is_bag(child) else [child / n for n in sorted(GENERIC_BAG_NAMES)
                                                   if _is_bag(child / n)]
            found += bags[:1]
    if not found:
        raise BagError(f"no bag in {str(path)!r}: it has no metadata.yaml, no "
                       f"{'/, '.join(sorted(GENERIC_BAG_NAMES))}/ subdirectory and no run "
                       "directory <run>/bag below it")
    return found


def _relabel(run: RunSignals, label: str) -> RunSignals:
    return replace(run, label=label)


#: The float options of :class:`ReportOptions` on the command line: flag (the field's name
#: with dashes), help. Defaults come from ReportOptions.
_TUNING_OPTIONS = (
    ("--transient-s", "ramp: time after the start left out of the tracking metrics [s]"),
    ("--settling-band", "step: relative settling band (0.02 = ±2%%)"),
    ("--tolerance-m", "step: absolute band for the time to tolerance [m]"),
    ("--steady-state-window-s", "step: averaging window at the end [s] (default: last 10%% of "
                                "the step)"),
    ("--stop-velocity-m-s", "stick-slip: |v| at or below this is a stop [m/s]"),
    ("--min-dwell-s", "stick-slip: shortest stop that counts [s]"),
    ("--min-frequency-rad-s", "dominant frequency: lowest frequency considered [rad/s]"),
    ("--breakaway-window-s", "current: window after the start searched for the breakaway "
                             "pulse [s]"),
    ("--encoder-resolution-m", "encoder resolution for the residual error in counts [m]"),
    ("--hold-window-s", "hold current: window at the end of the final hold [s] (default: "
                        "the second half of the hold)"),
)


def _parser() -> argparse.ArgumentParser:
    defaults = ReportOptions()
    parser = argparse.ArgumentParser(
        prog="hls report", description="Metrics (metrics.json per bag), figures and report.md "
                                       "from rosbag2 bags of the ball-screw graph.")
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                        help="rosbag2 directories, run directories holding bag/ (hls run --out), "
                             "or directories of runs (hls demo's runs/latest)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--labels", nargs="+", default=None,
                        help="legend labels, one per bag (default: design preset or run name)")
    for flag, help_ in _TUNING_OPTIONS:
        parser.add_argument(flag, type=float, default=getattr(defaults, flag[2:].replace("-", "_")),
                            help=help_)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """``hls report``; returns 0, or 2 with the reason on stderr."""
    args = _parser().parse_args(argv)
    fields = [flag[2:].replace("-", "_") for flag, _ in _TUNING_OPTIONS]
    options = ReportOptions(**{field: getattr(args, field) for field in fields})
    try:
        bags = [bag for path in args.bags for bag in find_bags(path)]
        result = write_report(bags, args.out, options, args.labels)
    except (BagError, m.MetricError, ValueError) as err:
        print(f"hls report: {err}", file=sys.stderr)
        return 2
    for run_dir, values in result["runs"].items():
        print(f"{run_dir}: {values['label']} ({values['reference_kind']})")
    print(f"report: {result['report']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
