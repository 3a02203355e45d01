"""``hls report BAG [BAG...] --out DIR``: metrics, figures and a Markdown report from bags.

Reads bags with rosbags alone (no ROS needed). For each bag it writes
``DIR/<run>/metrics.json`` (definitions in :mod:`hls_tools.metrics` and the README);
bags are grouped by the kind of reference (step, ramp, other) and each group gets figures
like the paper's Fig. 8-9 (step) and Fig. 12-13 (ramp): position and reference against
time with each run's error in a panel below, and the motor current (and for ramps the
velocity) one panel per run, with markers where a design revision took effect. The
designs the controllers ran on get their S/T, ncf-margin and Nyquist figures
(:mod:`hls_design.plots`). ``DIR/report.md`` ties them together and lists every design
revision of each bag with its times. A command-line path may be a bag, a run directory
holding ``bag/`` or a directory of runs (:func:`find_bags`).

Signals used, by preference: true position and velocity from ``/ballscrew/true_state``
(header stamps; else the encoder ``/ballscrew/joint_states``); the reference and the
current the controller actually used from ``/ballscrew/controller_state`` (``stamp_s``,
``reference_m``, ``command_a``; else ``/ballscrew/reference`` and
``/ballscrew/current_command`` at receipt time), held (zero-order) onto the position stamps.

A loop that runs in one process with its drive (a controller node with ``drive.plugin``)
records ``/ballscrew/loop_samples`` instead: every period's measurement, reference and
command, with the drive's true state when it has one (a simulated drive). An axis with
``loop_samples`` and neither ``true_state`` nor ``joint_states`` is read from it
(:func:`drive_run_signals`): every period that ran, on the loop's own time ``k Ts``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from hls_common import topics

from . import metrics as m
from .bag import (BagData, BagError, BagMetadata, LoopSamplesData, ScalarSeries, bag_namespaces,
                  read_bag, read_bag_metadata, read_loop_samples)

__all__ = ["ReportOptions", "RunSignals", "SIGNAL_METRICS", "COUNT_METRICS", "FLAG_METRICS",
           "STATE_METRICS", "POSITIONING_METRICS", "TIME_TO_METRICS", "run_signals", "signal_metrics",
           "run_metrics", "case_label", "find_bags", "DesignRevision", "design_label",
           "design_revisions", "BagRecords", "bag_records", "BagAnalysis", "analyse_bag",
           "default_jobs", "analysis_key", "add_metric_options", "metric_options",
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
    revisions : tuple of DesignRevision
        The designs published on the axis's ``design_record`` during the run
        (:func:`design_revisions`).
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
    revisions: Tuple["DesignRevision", ...] = ()


def _run_name(bag: Path) -> str:
    bag = bag.resolve()
    return bag.parent.name if bag.name in GENERIC_BAG_NAMES and bag.parent.name else bag.name


@dataclass(frozen=True)
class BagRecords:
    """The design and controller records of one axis of a bag (:func:`bag_records`).

    Attributes
    ----------
    designs : list of (float, dict)
        ``(bag time [s], design record)`` of every design record, in bag order.
    controller_source : str or None
        The gains source of the last controller record (``pid``, ``design_node``, ...);
        None without one, or when it cannot be decoded.
    controller_parameters : dict
        The flat parameters of the last controller record (empty without one).
    """

    designs: List[Tuple[float, Dict[str, Any]]]
    controller_source: Optional[str]
    controller_parameters: Dict[str, Any] = field(default_factory=dict)


def bag_records(data: BagData) -> BagRecords:
    """Both kinds of records of ``data``'s axis, read with one opening of the bag.

    Raises
    ------
    BagError
        The bag cannot be read, or a design record cannot be decoded.
    """
    from .bag.reader import read_axis_records

    designs, controllers = read_axis_records(data.path, data.namespace,
                                             skip_undecodable_controllers=True)
    gains = controllers[-1][1][1] if controllers else None
    return BagRecords(designs=designs,
                      controller_source=gains.source if gains is not None else None,
                      controller_parameters=dict(controllers[-1][1][0]) if controllers else {})


#: What the label of a run whose controller ran the hybrid integrator ends with.
HYBRID_LABEL = " + hybrid integrator"
#: An error panel is linear within +- this [µm] (the settling to +-1 um shows), and
#: logarithmic beyond it.
ERROR_ZOOM_UM = 5.0


def controller_label(label: str, controller_parameters: Mapping[str, Any]) -> str:
    """``label`` with what the controller added to the design's loop (its hybrid integrator)."""
    if controller_parameters.get("hybrid_integrator.enabled") is True:
        return label + HYBRID_LABEL
    return label


def design_label(design: Optional[Dict[str, Any]]) -> Optional[str]:
    """Display name of a design record (``design_record``): its weight preset (``Case 2``,
    ``Case 2 2-DOF``, ``Eq. 9``), or ``None`` when it names no preset."""
    if not design:
        return None
    preset = None
    weight = design.get("weight")
    if isinstance(weight, dict):
        preset = weight.get("preset")
    inputs = design.get("inputs")
    if preset is None and isinstance(inputs, dict):
        preset = inputs.get("weight.preset")
    if not isinstance(preset, str) or not preset:
        return None
    label = PRESET_LABELS.get(preset, preset)
    return f"{label} 2-DOF" if design.get("two_dof") else label


@dataclass(frozen=True)
class DesignRevision:
    """One design published on the axis's ``design_record`` during a run.

    Attributes
    ----------
    revision : int
        ``design_revision`` of the document (its position in the bag when it has none).
    label : str
        :func:`design_label`, else ``revision <n>``.
    published_s : float
        Bag time of the message [s] (the recorder's clock; sim time in a lockstep run).
    effective_s : float or None
        When it took effect [s]: the stamp of the first ``/ballscrew/controller_state`` row
        computed with it (``design_revision`` field); without a controller state, the
        publication time; ``None`` when the controller never used it (a PID run).
    gamma, ncf_margin, crossover_rad_s : float or None
        From the document.
    inputs : dict or None
        The flat design parameters of the document (``inputs``), which rebuild the design
        (``hls_design.design_from_params``) for the report's design figures.
    """

    revision: int
    label: str
    published_s: float
    effective_s: Optional[float]
    gamma: Optional[float] = None
    ncf_margin: Optional[float] = None
    crossover_rad_s: Optional[float] = None
    inputs: Optional[Dict[str, Any]] = None


def _number(value: Any) -> Optional[float]:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def design_revisions(data: BagData, records: Optional[BagRecords] = None) -> List[DesignRevision]:
    """The design revisions of a bag, in order of publication (one per revision number).

    Reads every design record of the axis (``records``, else :func:`bag_records`) and
    finds when each took effect from the controller state's ``design_revision`` field.
    A controller whose controller record says its gains came from elsewhere
    (``gains.source`` ``pid``, a file) used none of them, whatever revision it reports.
    """
    records = records if records is not None else bag_records(data)
    state = data.controller_state
    used: Dict[int, float] = {}
    has_state = (state is not None and len(state)
                 and {"design_revision", "stamp_s"} <= set(state.fields))
    source = records.controller_source
    if source is not None and source != "design_node":
        has_state = True  # known: no design in force
    elif has_state:
        revisions = np.rint(state.fields["design_revision"]).astype(np.int64)
        stamps = state.fields["stamp_s"]
        order = np.argsort(stamps, kind="stable")
        for rev, stamp in zip(revisions[order].tolist(), stamps[order].tolist()):
            if rev > 0:  # 0: the controller ran on gains of its own (PID, file)
                used.setdefault(int(rev), float(stamp))
    out: List[DesignRevision] = []
    seen = set()
    for index, (published_s, design) in enumerate(records.designs, start=1):
        number = design.get("design_revision")
        revision = int(number) if _number(number) is not None else index
        if revision in seen:
            continue
        seen.add(revision)
        effective = used.get(revision) if has_state else published_s
        out.append(DesignRevision(
            revision=revision, label=design_label(design) or f"revision {revision}",
            published_s=float(published_s), effective_s=effective,
            gamma=_number(design.get("gamma")), ncf_margin=_number(design.get("ncf_margin")),
            crossover_rad_s=_number(design.get("crossover_rad_s")),
            inputs=design.get("inputs") if isinstance(design.get("inputs"), dict) else None))
    return out


def case_label(data: BagData, revisions: Optional[Sequence[DesignRevision]] = None,
               records: Optional[BagRecords] = None) -> str:
    """Case label of a run: the design preset in force (``design_record``), else the run name.

    The preset is used only when the controller ran on design-node gains (its
    ``controller_state.design_revision`` is > 0, or there is no controller state); a PID
    or file-gains run is named after its directory instead. A run whose controller used
    more than one design revision (``revisions``, :func:`design_revisions`) is
    ``<run name> (<n> designs)``. ``records``: the bag's :func:`bag_records`, if read.
    """
    if revisions is not None:
        in_force = [r for r in revisions if r.effective_s is not None]
        if len(in_force) > 1:
            return f"{_run_name(data.path)} ({len(in_force)} designs)"
    label = design_label(data.design)
    used_design = True
    state = data.controller_state
    if state is not None and len(state) and "design_revision" in state.fields:
        used_design = bool(state.fields["design_revision"][-1] > 0)
    records = records if records is not None else bag_records(data)
    source = records.controller_source
    if source == "pid":
        return controller_label("PID", records.controller_parameters)
    if source is not None and source != "design_node":
        used_design = False
    if label is not None and used_design:
        return controller_label(label, records.controller_parameters)
    return _run_name(data.path)


def _stamped_signal(data: BagData, field: str, fallback: Optional[ScalarSeries], topic: str
                    ) -> Tuple[np.ndarray, np.ndarray, str]:
    """``(time [s], values, source)`` of a controller signal: the controller state's ``field``
    at the measurement stamps, else the topic ``fallback`` at its receipt times, else empty
    arrays and ``'none'``."""
    state = data.controller_state
    if state is not None and len(state) and {"stamp_s", field} <= set(state.fields):
        return (state["stamp_s"], state[field],
                f"{topics.qualify(topics.CONTROLLER_STATE, data.namespace)} {field}")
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
    name = {key: topics.qualify(key, data.namespace) for key in (
        topics.PLANT_STATE, topics.JOINT_STATES, topics.REFERENCE, topics.CONTROLLER_STATE,
        topics.CURRENT_COMMAND)}
    state, sources["position"] = data.true_state, name[topics.PLANT_STATE]
    if state is None or len(state) < 2:
        state, sources["position"] = data.joint_states, name[topics.JOINT_STATES]
    if state is None or len(state) < 2:
        raise BagError(f"bag {str(data.path)!r} has fewer than 2 samples on "
                       f"{name[topics.PLANT_STATE]} and {name[topics.JOINT_STATES]}; nothing to analyse")
    order = np.argsort(state.stamp_s, kind="stable")
    t = state.stamp_s[order]
    ref_t, ref, sources["reference"] = _stamped_signal(data, "reference_m", data.reference,
                                                       name[topics.REFERENCE])
    if sources["reference"] == "none":
        raise BagError(f"bag {str(data.path)!r} has no reference ({name[topics.CONTROLLER_STATE]} "
                       f"or {name[topics.REFERENCE]})")
    ref_order = np.argsort(ref_t, kind="stable")
    reference = m.zero_order_hold(ref_t[ref_order], t, ref[ref_order])
    cur_t, cur, sources["current"] = _stamped_signal(data, "command_a", data.current_command,
                                                     name[topics.CURRENT_COMMAND])
    cur_order = np.argsort(cur_t, kind="stable")
    encoder = (data.joint_states.position_m[np.argsort(data.joint_states.stamp_s, kind="stable")]
               if data.joint_states is not None and len(data.joint_states) else np.empty(0))
    return _run(data, label, sources, time_s=t, position_m=state.position_m[order],
                velocity_m_s=state.velocity_m_s[order], reference_m=reference,
                current_time_s=cur_t[cur_order], current_a=cur[cur_order],
                encoder_position_m=encoder)


def _run(data: BagData, label: Optional[str], sources: Dict[str, str],
         **signals: np.ndarray) -> RunSignals:
    """:class:`RunSignals` of ``signals`` with what the bag says about the run: its name
    (the axis appended in a bag of several), the kind of reference, the design revisions
    and, unless given, the label of the case."""
    name = _run_name(data.path)
    if len(bag_namespaces(data.metadata)) > 1:
        name = f"{name}{data.namespace.replace('/', '_')}"
    records = bag_records(data)
    revisions = tuple(design_revisions(data, records))
    return RunSignals(
        label=label or case_label(data, revisions, records), name=name, bag=data.path,
        kind=m.classify_reference(signals["time_s"], signals["reference_m"]),
        revisions=revisions, sources=sources, **signals)


def drive_run_signals(data: BagData, loop: LoopSamplesData,
                      label: Optional[str] = None) -> RunSignals:
    """One run of a loop in one process with its drive, from its ``loop_samples``.

    Every period that ran is a sample, at ``t_k = k Ts`` [s] from period 0 (exact; period 0
    was due at ``loop.start_stamp_s`` on the node's clock). Position and velocity are the
    drive's true state when it reports one for every period (a simulated drive), else the
    encoder's (hardware: its true state is NaN); the reference and the current are those
    of the same period, so nothing is held onto another time base.

    Raises
    ------
    BagError
        Fewer than 2 periods.
    """
    topic = topics.qualify(topics.LOOP_SAMPLES, data.namespace)
    if loop.period.size < 2:
        raise BagError(f"bag {str(data.path)!r} has fewer than 2 periods on {topic}; "
                       "nothing to analyse")
    columns = loop.columns
    position, velocity = (("true_position_m", "true_velocity_m_s") if _simulated(loop)
                          else ("position_m", "velocity_m_s"))
    t = loop.period.astype(np.float64) * loop.period_s
    sources = {"position": f"{topic} {position}", "reference": f"{topic} reference_m",
               "current": f"{topic} command_a"}
    return _run(data, label, sources, time_s=t, position_m=columns[position],
                velocity_m_s=columns[velocity], reference_m=columns["reference_m"],
                current_time_s=t, current_a=columns["command_a"],
                encoder_position_m=columns["position_m"])


def _simulated(loop: LoopSamplesData) -> bool:
    """The drive reported a true state for every period (a simulated drive; NaN: hardware)."""
    return bool(np.all(np.isfinite(loop.columns["true_position_m"]))
                and np.all(np.isfinite(loop.columns["true_velocity_m_s"])))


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
                  "positioning_state", "settled", "hunting", "hunting_reversals",
                  "hunting_amplitude_m", "hunting_period_s", "final_error_m",
                  "hold_error_max_abs_m", "step_size_m",
                  "motion_start_s", "n_samples", "duration_s")
#: Times to get somewhere, NaN when the run never got there (the worst a run can be).
TIME_TO_METRICS = ("settling_time_s", "time_within_tolerance_s")
#: Kinds of :data:`SIGNAL_METRICS` other than a float: counts, yes/no, and named states.
COUNT_METRICS = ("stick_slip_events", "n_samples", "hunting_reversals")
FLAG_METRICS = ("settled", "hunting")
STATE_METRICS = ("positioning_state",)
#: The :class:`~hls_tools.metrics.PositioningMetrics` fields among them (a run that ends at
#: rest); its ``time_within_tolerance_s`` is the step's for a step.
POSITIONING_METRICS = ("positioning_state", "settled", "hunting", "hunting_reversals",
                       "hunting_amplitude_m", "hunting_period_s", "final_error_m",
                       "hold_error_max_abs_m")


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
    if run.kind != "constant":
        try:
            positioning = m.positioning_metrics(
                t, y, run.velocity_m_s, r, tolerance_m=options.tolerance_m,
                stop_velocity_m_s=options.stop_velocity_m_s, min_dwell_s=options.min_dwell_s,
                hold_window_s=options.hold_window_s)
        except m.MetricError as err:
            notes.append(f"positioning at rest: {err}")
        else:
            found = positioning.as_dict()
            out.update({k: found[k] for k in POSITIONING_METRICS})
            out["positioning"] = found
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


def bag_integrity(custom_data: Mapping[str, str]) -> Dict[str, str]:
    """Whether a bag holds its whole run, from its metadata's ``custom_data``:
    ``{'state': 'complete' | 'truncated' | 'recovered', 'detail': why}``.

    ``truncated``: the recorder stopped when the disk filled (``hls.disk_full``), the bag is
    closed and readable up to there; ``recovered``: the bag was not closed (a killed
    recorder) and ``hls recover`` rebuilt it from its complete chunks (``hls.recovered``).
    """
    def load(key: str) -> Dict[str, Any]:
        try:
            value = json.loads(custom_data[key])
        except (KeyError, ValueError):
            return {}
        return value if isinstance(value, dict) else {}

    recovered, full = load("hls.recovered"), load("hls.disk_full")
    if recovered:
        return {"state": "recovered",
                "detail": f"rebuilt by hls recover from {recovered.get('chunks', '?')} complete "
                          f"chunks ({recovered.get('messages', '?')} messages); "
                          f"{recovered.get('discarded_bytes', '?')} bytes of an unfinished chunk lost"}
    if full:
        return {"state": "truncated",
                "detail": f"the disk filled during the run and recording stopped after "
                          f"{full.get('messages', '?')} messages ({full.get('free_bytes', '?')} "
                          "bytes were free); what follows is missing"}
    return {"state": "complete", "detail": ""}


def run_metrics(run: RunSignals, data: BagData, options: ReportOptions = ReportOptions(),
                loop: Optional[LoopSamplesData] = None) -> Dict[str, Any]:
    """The ``metrics.json`` content of one run (NaN becomes ``null``).

    The :func:`signal_metrics` of the run, with what the bag tells about it: message
    counts, bag metadata and the design in force. For a run read from ``loop_samples``
    (``loop``), the controller updates are the periods that ran, and ``loop_periods_due``
    and ``loop_missed_periods`` (the loop's own count, skipped or late) are added.
    """
    out: Dict[str, Any] = {"label": run.label, "run": run.name, "bag": str(run.bag),
                           "sources": run.sources}
    out.update(signal_metrics(run, options))
    notes = out.pop("notes")
    counts = data.message_counts
    name = {key: topics.qualify(key, data.namespace) for key in (
        topics.JOINT_STATES, topics.PLANT_STATE, topics.CONTROLLER_STATE, topics.CURRENT_COMMAND)}
    out["axis"] = data.namespace
    out["n_sim_steps"] = counts.get(name[topics.JOINT_STATES], counts.get(name[topics.PLANT_STATE], 0))
    out["n_controller_updates"] = counts.get(name[topics.CONTROLLER_STATE],
                                             counts.get(name[topics.CURRENT_COMMAND], 0))
    if loop is not None:
        out["n_controller_updates"] = int(loop.period.size)
        out["loop_periods_due"] = int(loop.period[-1] - loop.period[0] + 1)
        out["loop_missed_periods"] = int(loop.missed_periods)
        # A simulated drive steps its plant through every period due, the skipped ones too.
        out["n_sim_steps"] = out["loop_periods_due"] if _simulated(loop) else 0
    out["message_counts"] = dict(counts)
    meta = data.metadata
    integrity = bag_integrity(meta.custom_data)
    out["bag_integrity"] = integrity
    if integrity["state"] != "complete":
        notes.append(f"the bag is {integrity['state']}: {integrity['detail']}")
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
    out["design_revisions"] = [asdict(r) for r in run.revisions]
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
    """Title (wrapped to the figure's width), lay out, write the PNG (creating its directory)
    and free the figure."""
    import textwrap

    figure.suptitle("\n".join(textwrap.wrap(title, 90)))
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    _plt().close(figure)
    return path


def _revision_changes(run: RunSignals) -> List[DesignRevision]:
    """Revisions that took effect after the run's first sample (the first one in force is
    the run's label and the report's design table)."""
    t0 = _time_origin(run)
    used = sorted((r for r in run.revisions if r.effective_s is not None),
                  key=lambda r: r.effective_s)
    return [r for r in used[1:] if t0 <= r.effective_s <= float(run.time_s[-1])]


def _mark_revisions(axes, run: RunSignals, color: str, text: bool) -> bool:
    """Dotted verticals where a design revision took effect, labelled ``rN label`` on
    ``text``; returns whether any was drawn."""
    changes = _revision_changes(run)
    for revision in changes:
        x = revision.effective_s - _time_origin(run)
        axes.axvline(x, color=color, ls=":", lw=1.2)
        if text:
            axes.annotate(f"r{revision.revision} {revision.label}", (x, 1.0),
                          xycoords=("data", "axes fraction"), xytext=(2, -2),
                          textcoords="offset points", va="top", ha="left", fontsize=7,
                          color=color, rotation=90)
    return bool(changes)


def _revision_legend(axes, drawn: bool) -> None:
    if drawn:
        axes.plot([], [], color="0.3", ls=":", lw=1.2, label="design revision takes effect")


def _panel_grid(n_panels: int, height_in: float, top_in: float = 0.0):
    """A column of ``n_panels`` axes sharing x (and an optional top axes ``top_in`` high)."""
    plt = _plt()
    ratios = ([top_in] if top_in else []) + [height_in] * n_panels
    figure, axes = plt.subplots(len(ratios), 1, figsize=(8.0, 0.9 + sum(ratios)), sharex=True,
                                gridspec_kw={"height_ratios": ratios}, squeeze=False)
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


def plot_position(runs: Sequence[RunSignals], path: Path, title: str,
                  tolerance_m: float = ReportOptions.tolerance_m) -> Path:
    """Position and reference [mm] of every run (top), then the error r - y [µm] of each run
    in a panel of its own (runs that track within micrometres would hide one another); a
    error panel is linear within +-:data:`ERROR_ZOOM_UM` and shades the +-``tolerance_m``
    band. A step's panel reaches out to a tenth of the step; the other panels share one
    scale, out to the largest error of any of them, so that they read against each other."""
    errors_um = [1e6 * (run.reference_m - run.position_m) for run in runs]
    largest_um = max([ERROR_ZOOM_UM] + [float(np.nanmax(np.abs(e))) for run, e in
                                        zip(runs, errors_um) if run.kind != "step" and e.size
                                        and np.isfinite(e).any()])
    shared_um = _round_up_125(1.05 * largest_um)
    figure, axes = _panel_grid(len(runs), 2.0, top_in=2.4)  # the linear zoom needs the room
    upper, panels = axes[0], axes[1:]
    drawn_refs: List[np.ndarray] = []
    marked = False
    for k, run in enumerate(runs):
        t = run.time_s - _time_origin(run)
        color = f"C{k % 10}"
        if not any(ref.shape == run.reference_m.shape and np.allclose(ref, run.reference_m)
                   for ref in drawn_refs):
            upper.plot(t, 1e3 * run.reference_m, color="k", ls="--", lw=0.9,
                       label="reference r" if not drawn_refs else None)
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
    return _save(figure, path, title)


def plot_current(runs: Sequence[RunSignals], path: Path, title: str,
                 hold_windows: Optional[Sequence[Optional[Tuple[float, float]]]] = None) -> Path:
    """Motor current [A] against time, one panel per run (shared scale); the hold window
    of ``hold_current_p2p_a`` shaded where there is one."""
    figure, panels = _panel_grid(len(runs), 1.6)
    for k, run in enumerate(runs):
        axes, color = panels[k], f"C{k % 10}"
        t0 = _time_origin(run)
        if run.current_a.size:
            axes.plot(run.current_time_s - t0, run.current_a, color=color, lw=0.8,
                      label=f"{run.label}: current")
        else:
            axes.text(0.5, 0.5, f"{run.label}: no current recorded", transform=axes.transAxes,
                      ha="center", va="center")
        window = hold_windows[k] if hold_windows else None
        if window is not None and run.current_a.size:
            inside = (run.current_time_s >= window[0]) & (run.current_time_s <= window[1])
            p2p = float(np.ptp(run.current_a[inside])) if np.count_nonzero(inside) else math.nan
            axes.axvspan(window[0] - t0, window[1] - t0, color=color, alpha=0.08,
                         label=f"hold window: p-p {p2p:.3g} A")
        _revision_legend(axes, _mark_revisions(axes, run, color, text=True))
        axes.set_ylabel("current [A]")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="best", fontsize=8, framealpha=0.9)
    panels[-1].set_xlabel("time [s]")
    return _save(figure, path, title)


#: Window of the position-difference velocity of the velocity figure [s]: three periods of
#: the 60 Hz stick-slip of Case 2 on the 0.1 mm/s ramp, a sixth of Case 1's 3 Hz one.
VELOCITY_WINDOW_S = 0.05


def windowed_velocity(time_s: np.ndarray, position_m: np.ndarray,
                      window_s: float = VELOCITY_WINDOW_S) -> np.ndarray:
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


def plot_velocity(runs: Sequence[RunSignals], path: Path, title: str,
                  window_s: float = VELOCITY_WINDOW_S) -> Path:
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
            speeds.append(abs(float((run.reference_m[last + 1] - run.reference_m[first])
                                    / (t[last + 1] - t[first]))) if t[last + 1] > t[first] else 0.0)
    speed_mm_s = 1e3 * max(speeds) if speeds and max(speeds) > 0 else None
    for k, run in enumerate(runs):
        axes, color = panels[k], f"C{k % 10}"
        t = run.time_s - _time_origin(run)
        reference_v = windowed_velocity(run.time_s, run.reference_m, window_s)
        axes.plot(t, 1e3 * reference_v, color="k", ls="--", lw=0.9, label="reference velocity")
        velocity = windowed_velocity(run.time_s, run.position_m, window_s)
        axes.plot(t, 1e3 * velocity, color=color, lw=0.9,
                  label=f"{run.label}: Δy/Δt over {1e3 * window_s:g} ms")
        if speed_mm_s is not None:
            axes.set_ylim(-1.0 * speed_mm_s, 4.0 * speed_mm_s)
            above = np.count_nonzero(1e3 * velocity[np.isfinite(velocity)] > 4.0 * speed_mm_s)
            if above:
                axes.annotate(f"{100.0 * above / velocity.size:.2g} % of samples above the range",
                              (0.01, 0.97), xycoords="axes fraction", va="top", fontsize=7)
        _revision_legend(axes, _mark_revisions(axes, run, color, text=True))
        axes.set_ylabel("velocity [mm/s]")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="upper right", fontsize=8)
    panels[-1].set_xlabel("time [s]")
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
    ("loop_periods_due", "loop periods due", 1.0, ("step", "ramp", "other")),
    ("loop_missed_periods", "loop periods missed", 1.0, ("step", "ramp", "other")),
)

#: Rows of runs read from ``loop_samples`` only: left out of a table none of whose runs has them.
_LOOP_ROWS = frozenset({"loop_periods_due", "loop_missed_periods"})


def _metrics_table(entries: Sequence[Tuple[RunSignals, Dict[str, Any]]], kind: str) -> List[str]:
    heads = [run.label for run, _ in entries]
    lines = ["| metric | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for key, heading, scale, kinds in TABLE_ROWS:
        if kind not in kinds or (key in _LOOP_ROWS
                                 and not any(key in values for _run, values in entries)):
            continue
        cells = []
        for _run, values in entries:
            value = values.get(key)
            cells.append(_fmt(value, scale) if not isinstance(value, int) or scale == 1.0
                         else _fmt(float(value), scale))
        lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    return lines


@dataclass(frozen=True)
class BagAnalysis:
    """One axis of one bag, analysed (:func:`analyse_bag`): its signals, its
    ``metrics.json`` content and the bag's metadata. Picklable, so that bags can be
    analysed in other processes."""

    run: RunSignals
    values: Dict[str, Any]
    metadata: BagMetadata


#: The series of a bag the report reads (:func:`hls_tools.bag.reader.read_bag`): ``/clock``
#: is never used; the current and reference topics only stand in for a controller state that
#: lacks them (:func:`_report_series`).
_REPORT_SERIES = ("joint_states", "true_state", "controller_state")
_TYPED_CONTROLLER_STATE = "hls_interfaces/msg/ControllerState"


def _report_series(metadata: BagMetadata) -> Tuple[str, ...]:
    """The series :func:`run_signals` can use: a typed controller state holds the
    reference and the current, so their own topics are read only when some axis has
    no typed controller state, or an empty one."""
    states = [t for t in metadata.message_types if t.rpartition("/")[2] == topics.CONTROLLER_STATE]
    if states and all(metadata.message_types[t] == _TYPED_CONTROLLER_STATE
                      and metadata.message_counts.get(t) for t in states):
        return _REPORT_SERIES
    return (*_REPORT_SERIES, "current_command", "reference")


def analyse_bag(bag: Path, namespace: Optional[str] = None, label: Optional[str] = None,
                options: ReportOptions = ReportOptions()) -> BagAnalysis:
    """Read one axis of a bag and compute its signals and metrics.

    Raises
    ------
    BagError
        The bag cannot be read or has nothing to analyse.
    """
    metadata = read_bag_metadata(bag)
    data = read_bag(bag, namespace=namespace, series=_report_series(metadata))
    if _is_drive_axis(data):
        loop = read_loop_samples(bag, data.namespace)
        run = drive_run_signals(data, loop, label)
        return BagAnalysis(run=run, values=run_metrics(run, data, options, loop),
                           metadata=data.metadata)
    run = run_signals(data, label)
    return BagAnalysis(run=run, values=run_metrics(run, data, options), metadata=data.metadata)


def _is_drive_axis(data: BagData) -> bool:
    """The axis has ``loop_samples`` messages and no plant state or encoder topic to read."""
    counts = data.message_counts
    return (counts.get(topics.qualify(topics.LOOP_SAMPLES, data.namespace), 0) > 0
            and not any(counts.get(topics.qualify(name, data.namespace), 0)
                        for name in (topics.PLANT_STATE, topics.JOINT_STATES)))


def analysis_key(bag: Path, namespace: Optional[str]) -> Tuple[str, Optional[str]]:
    """The key of a bag's axis in :func:`write_report`'s ``analyses``."""
    return str(Path(bag)), namespace


def _call(job: Tuple[Any, ...]) -> Any:
    """``function(*args)`` of a ``(function, *args)`` tuple (a pool's work item)."""
    return job[0](*job[1:])


def _map(jobs: Sequence[Tuple[Any, ...]], workers: int) -> List[Any]:
    """:func:`_call` of every job, in order; in ``workers`` forked processes when > 1.

    Forked workers share what this process imported (matplotlib, the design code), and
    a process pool keeps the figures' content: each figure is drawn whole in one process.
    This process's objects are collected and then frozen (:func:`gc.freeze`) while the
    workers run, so that a worker's collector never finalises one of them: an rclpy node
    left for the collector here (a caller that used ROS before the report) would otherwise
    be destroyed in a worker, against DDS threads that a fork does not copy (a segfault).
    A caller's own frozen heap (``hls_common.realtime.freeze_start_up_heap``) stays frozen.
    """
    if workers <= 1 or len(jobs) <= 1:
        return [_call(job) for job in jobs]
    import gc
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    caller_froze = gc.get_freeze_count() > 0
    gc.collect()
    gc.freeze()
    try:
        with ProcessPoolExecutor(min(workers, len(jobs)),
                                 mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_call, jobs))
    finally:
        if not caller_froze:  # unfreeze() cannot tell the caller's objects from these
            gc.unfreeze()


def default_jobs() -> int:
    """Worker processes of a report by default: the CPUs this process may use, at most 4."""
    try:
        return max(1, min(4, len(os.sched_getaffinity(0))))
    except AttributeError:  # not Linux
        return max(1, min(4, os.cpu_count() or 1))


def write_report(bags: Sequence[Path], out_dir: Path, options: ReportOptions = ReportOptions(),
                 labels: Optional[Sequence[str]] = None, jobs: int = 1,
                 analyses: Optional[Dict[Tuple[str, Optional[str]], BagAnalysis]] = None,
                 design_plots: Optional[Path] = None) -> Dict[str, Any]:
    """Read ``bags``, write per-run ``metrics.json``, figures and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    jobs : int
        Processes for reading bags and drawing figures (1: all in this one).
    analyses : dict, optional
        Bags already analysed (:func:`analyse_bag` with the same ``options`` and labels),
        by ``(str(bag), namespace)``; the others are read here.
    design_plots : Path, optional
        A directory of ``hls design --json`` documents ``<name>.json`` with their
        ``--plots`` directories ``<name>/`` (``hls demo``'s ``design/``): a design figure
        of a design whose ``inputs`` equal one of theirs is copied from there instead of
        drawn again (the same design and the same code draw the same figure).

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
    analysed: List[BagAnalysis] = []
    # One run per axis: a bag of several axes (hls run --axes) gives one entry per namespace.
    axis_runs = [(index, bag, namespace) for index, bag in enumerate(bags)
                 for namespace in (bag_namespaces(read_bag_metadata(bag)) or [None])]
    done = dict(analyses or {})
    todo = [(index, bag, namespace) for index, bag, namespace in axis_runs
            if analysis_key(bag, namespace) not in done]
    for (_index, bag, namespace), analysis in zip(todo, _map(
            [(analyse_bag, bag, namespace, labels[index] if labels else None, options)
             for index, bag, namespace in todo], jobs)):
        done[analysis_key(bag, namespace)] = analysis
    for index, bag, namespace in axis_runs:
        analysis = done[analysis_key(bag, namespace)]
        run, values = analysis.run, analysis.values
        analysed.append(analysis)
        run_dir = _slug(run.name)
        while run_dir in used_dirs:
            run_dir = f"{run_dir}_{index}"
        used_dirs.add(run_dir)
        (out_dir / run_dir).mkdir(parents=True, exist_ok=True)
        (out_dir / run_dir / "metrics.json").write_text(json.dumps(values, indent=2, allow_nan=False))
        entries.append((run, values, run_dir))

    figures: List[Path] = []
    # (function, *args) of every figure, drawn at the end (in parallel with jobs > 1).
    drawings: List[Tuple[Any, ...]] = []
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
        cases = ", ".join(run.label for run in runs)
        holds = [(values["hold"]["start_s"], values["hold"]["end_s"]) if values.get("hold")
                 else None for _, values, _ in group]
        pos, cur = out_dir / f"{kind}_position.png", out_dir / f"{kind}_current.png"
        drawings += [(plot_position, runs, pos, f"{title}: table position ({cases})",
                      options.tolerance_m),
                     (plot_current, runs, cur, f"{title}: current input ({cases})", holds)]
        figures += [pos, cur]
        lines += [f"## {title}", ""]
        lines += _metrics_table([(run, values) for run, values, _ in group], kind)
        lines += ["", f"![{title}: position]({pos.name})", ""]
        marks = (" Dotted verticals: a design revision taking effect (see Design revisions)."
                 if any(_revision_changes(run) for run in runs) else "")
        zoom = (f" The error is drawn linear within ±{ERROR_ZOOM_UM:g} µm and logarithmic "
                f"beyond; shaded: ±{1e6 * options.tolerance_m:g} µm."
                + (" The panels share one scale." if kind != "step" else ""))
        lines += ["Table position and reference (top); the error r − y of each run below, one "
                  "panel per run" + (f", like the paper's {paper[0]}." if paper else ".") + zoom
                  + marks, ""]
        lines += [f"![{title}: current]({cur.name})", ""]
        lines += ["Current input, one panel per run" + (f", like the paper's {paper[1]}"
                                                       if paper else "")
                  + "; shaded: the hold window of `hold_current_p2p_a` (a loop that hunts "
                    "against static friction shows a sawtooth there)." + marks, ""]
        held = [(run.label, values["hold_current_p2p_a"]) for run, values, _ in group
                if values.get("hold_current_p2p_a") is not None]
        if held:
            lines += ["Current while holding (peak to peak over the hold window): "
                      + ", ".join(f"{label} {value:.3g} A" for label, value in held)
                      + ". A settled loop holds a constant current; a sawtooth of this size "
                        "is the loop hunting around the target against static friction.", ""]
        if kind in ("ramp", "other"):
            vel = out_dir / f"{kind}_velocity.png"
            drawings.append((plot_velocity, runs, vel, f"{title}: table velocity ({cases})"))
            figures.append(vel)
            lines += [f"![{title}: velocity]({vel.name})", "",
                      f"Table velocity, the true position differenced over "
                      f"{1e3 * VELOCITY_WINDOW_S:g} ms (the true velocity's ms-long slips of "
                      "up to mm/s average out): a stick-slip stop is a dip towards zero, the "
                      "slip after it a bump above the reference velocity.", ""]
        lines += ["Per-run metrics: " + ", ".join(f"[{run.label}]({run_dir}/metrics.json)"
                                                   for run, _, run_dir in group), ""]
        for run, values, _ in group:
            if values.get("notes"):
                lines += [f"- {run.label}: " + "; ".join(values["notes"])]
        lines += [""]
    lines += ["## Runs", "", "| run | label | reference | storage | version | messages | bag | sources |",
              "|---|---|---|---|---|---|---|---|"]
    for (run, values, run_dir), analysis in zip(entries, analysed):
        meta = analysis.metadata
        integrity = bag_integrity(meta.custom_data)
        lines.append(f"| [{run.name}]({run_dir}/metrics.json) | {run.label} | {run.kind} | "
                     f"{meta.storage_id} | {meta.version} | {sum(meta.message_counts.values())} | "
                     f"{integrity['state']} | "
                     + "; ".join(f"{k}: {v}" for k, v in run.sources.items()) + " |")
    damaged = [(run, bag_integrity(a.metadata.custom_data)) for (run, _, _), a in zip(entries, analysed)]
    damaged = [(run, i) for run, i in damaged if i["state"] != "complete"]
    if damaged:
        lines += [""] + [f"- **{run.name}: the bag is {i['state']}**: {i['detail']}."
                         for run, i in damaged]
    lines += _revisions_section(entries)
    design_lines, design_figures, design_drawings = _design_figures_section(
        entries, out_dir, design_plots)
    lines += design_lines
    figures += design_figures
    # The longest first: the design figures take about twice a run figure's time.
    _map(design_drawings + drawings, jobs)
    lines += ["", "Metric definitions: src/hls_tools/README.md, \"Reports\", and "
              "`hls_tools.metrics`; "
              f"options: `{json.dumps(asdict(options))}`.", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    return {"runs": {run_dir: values for _, values, run_dir in entries},
            "figures": [str(p) for p in figures], "report": str(report)}


def _revisions_section(entries: Sequence[Tuple[RunSignals, Dict[str, Any], str]]) -> List[str]:
    """``## Design revisions``: every design each bag's ``design_record`` carried, with the
    time it was published and the time it took effect, on the figures' time axis."""
    lines = ["", "## Design revisions", "",
             "Every design on the axis's `design_record` (hls_interfaces/DesignRecord) in each "
             "bag. Times are on the figures' axis (0 = "
             "the run's first position sample); *in force from* is the stamp of the first "
             "controller update computed with the revision. A design the controller never "
             "used says so (a PID run: the design node served it, the controller ran on its "
             "own gains).", "",
             "| run | revision | design | γ | ncf margin b | ωc [rad/s] | published [s] | "
             "in force from [s] |", "|---|---|---|---|---|---|---|---|"]
    for run, _values, run_dir in entries:
        t0 = _time_origin(run)
        if not run.revisions:
            lines.append(f"| [{run.name}]({run_dir}/metrics.json) | – | no design_record in the "
                         "bag | | | | | |")
        own_gains = all(revision.effective_s is None for revision in run.revisions)
        for revision in run.revisions:
            if revision.effective_s is not None:
                effective, design = f"{revision.effective_s - t0:.4f}", revision.label
            else:
                effective = "–"
                design = (f"{revision.label}, served but not used: the controller ran on its "
                          "own gains" if own_gains else f"{revision.label}, never in force")
            lines.append(f"| [{run.name}]({run_dir}/metrics.json) | {revision.revision} | "
                         f"{design} | {_fmt(revision.gamma)} | "
                         f"{_fmt(revision.ncf_margin)} | {_fmt(revision.crossover_rad_s)} | "
                         f"{revision.published_s - t0:.4f} | {effective} |")
    return lines


#: The design figures of the report (``hls_design.plots``), with their captions.
DESIGN_FIGURES = (
    ("sensitivity.png", "Sensitivity S = 1/(1 + L) and complementary sensitivity T = L/(1 + L), "
                        "loop broken at the plant input, continuous and sampled; the peaks "
                        "marked."),
    ("ncf_margin.png", "ncf stability margin b(ω) = 1/σ̄ of the four-block [I; K](I − Ps K)⁻¹ "
                       "[I Ps] (Eq. 7) of the full-order and reduced C∞; its minimum is the "
                       "design's ncf margin, 1/γ the guaranteed one."),
    ("nyquist.png", "Nyquist plot of the sampled loop Ld = Cd Pd near −1, with the unit circle "
                    "and the gain- and phase-crossover points of its phase and gain margins."),
)


def _design_figures_section(entries: Sequence[Tuple[RunSignals, Dict[str, Any], str]],
                            out_dir: Path, design_plots: Optional[Path] = None
                            ) -> Tuple[List[str], List[Path], List[Tuple[Any, ...]]]:
    """``## Designs``: the design figures of every distinct design the controllers used
    (rebuilt from the revision's ``inputs``), in ``out_dir/design/<label>/``.

    Returns the lines, the figure paths and the drawings that write them
    (``(_draw_design_figures, ...)``, for :func:`_map`)."""
    from hls_design import design_from_params
    from hls_common.errors import ParameterError

    designs: Dict[str, Tuple[DesignRevision, List[str]]] = {}
    for run, _values, _run_dir in entries:
        for revision in run.revisions:
            if revision.inputs is None or revision.effective_s is None:
                continue
            key = json.dumps(revision.inputs, sort_keys=True)
            designs.setdefault(key, (revision, []))[1].append(f"{run.name} r{revision.revision}")
    if not designs:
        return [], [], []
    lines = ["", "## Designs", "",
             "The designs the controllers ran on, rebuilt from the `inputs` of their "
             "design record (`design_record`).", ""]
    figures: List[Path] = []
    drawings: List[Tuple[Any, ...]] = []
    names = [name for name, _ in DESIGN_FIGURES]
    used: set = set()
    for revision, where in designs.values():
        slug = _slug(revision.label)
        while slug in used:
            slug += "_"
        used.add(slug)
        lines += [f"### {revision.label} ({', '.join(where)})", ""]
        try:
            # Here, not only where it is drawn: a design refused is a line of the report.
            design_from_params(revision.inputs)
        except (ParameterError, ValueError) as err:
            lines += [f"The design cannot be rebuilt from its inputs: {err}", ""]
            continue
        paths = [out_dir / "design" / slug / name for name in names]
        drawings.append((_draw_design_figures, revision.inputs, out_dir / "design" / slug,
                         names, design_plots))
        figures += paths
        for path, (_name, caption) in zip(paths, DESIGN_FIGURES):
            lines += [f"![{revision.label}: {path.stem}]({path.relative_to(out_dir)})", "",
                      caption, ""]
    return lines, figures, drawings


def _drawn_design_figures(inputs: Dict[str, Any], names: Sequence[str],
                          design_plots: Optional[Path]) -> Optional[Path]:
    """The directory under ``design_plots`` holding ``names`` of the design with exactly
    these ``inputs`` (``<name>.json``'s ``inputs``, compared as sorted JSON), or None."""
    if design_plots is None:
        return None
    key = json.dumps(inputs, sort_keys=True)
    for document in sorted(Path(design_plots).glob("*.json")):
        try:
            other = json.loads(document.read_text()).get("inputs")
        except (OSError, ValueError, AttributeError):
            continue
        folder = document.with_suffix("")
        if (isinstance(other, dict) and json.dumps(other, sort_keys=True) == key
                and all((folder / name).is_file() for name in names)):
            return folder
    return None


def _draw_design_figures(inputs: Dict[str, Any], out: Path, names: Sequence[str],
                         design_plots: Optional[Path] = None) -> List[Path]:
    """Write the design figures ``names`` of the design of ``inputs`` into ``out``: copied
    from ``design_plots`` when it has them (:func:`_drawn_design_figures`), else drawn."""
    import shutil

    from hls_design import design_from_params
    from hls_design.plots import write_design_plots

    source = _drawn_design_figures(inputs, names, design_plots)
    if source is None:
        return write_design_plots(design_from_params(inputs), out, names)
    out.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copyfile(source / name, out / name)) for name in names]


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


def add_metric_options(parser: argparse.ArgumentParser) -> None:
    """The options of the metrics (:class:`ReportOptions`) as command-line flags
    (``--transient-s``, ...), for ``hls report`` and ``hls regress`` alike."""
    defaults = ReportOptions()
    for flag, help_ in _TUNING_OPTIONS:
        parser.add_argument(flag, type=float, default=getattr(defaults, flag[2:].replace("-", "_")),
                            help=help_)


def metric_options(args: argparse.Namespace) -> ReportOptions:
    """The :class:`ReportOptions` of flags added by :func:`add_metric_options`."""
    fields = [flag[2:].replace("-", "_") for flag, _ in _TUNING_OPTIONS]
    return ReportOptions(**{field: getattr(args, field) for field in fields})


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hls report", description="Metrics (metrics.json per bag), figures and report.md "
                                       "from rosbag2 bags of the ball-screw graph.")
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                        help="rosbag2 directories, run directories holding bag/ (hls run --out), "
                             "or directories of runs (hls demo's runs/latest)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--labels", nargs="+", default=None,
                        help="legend labels, one per bag (default: design preset or run name)")
    add_metric_options(parser)
    parser.add_argument("--jobs", type=int, default=default_jobs(), metavar="N",
                        help="processes reading bags and drawing figures (default: the CPUs, "
                             "at most 4; 1: none)")
    parser.add_argument("--design-plots", type=Path, default=None, metavar="DIR",
                        help="copy the design figures of a design from DIR (<name>.json of "
                             "hls design --json and its --plots directory <name>/, as in "
                             "hls demo's design/) when its inputs are those of the bag's")
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """``hls report``; returns 0, or 2 with the reason on stderr."""
    args = _parser().parse_args(argv)
    options = metric_options(args)
    try:
        bags = [bag for path in args.bags for bag in find_bags(path)]
        if args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
        result = write_report(bags, args.out, options, args.labels, jobs=args.jobs,
                              design_plots=args.design_plots)
    except (BagError, m.MetricError, ValueError) as err:
        print(f"hls report: {err}", file=sys.stderr)
        return 2
    for run_dir, values in result["runs"].items():
        print(f"{run_dir}: {values['label']} ({values['reference_kind']})")
    print(f"report: {result['report']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
