"""A run's metrics for ``metrics.json``: :mod:`hls_tools.metrics` applied to its signals
(:func:`signal_metrics`), with the bag's integrity, loop counters and design figures
(:func:`run_metrics`)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from hls_common import topics

from .. import metrics as m
from ..bag import BagData, LoopSamplesData
from .signals import ReportOptions, RunSignals, simulated_drive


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
SIGNAL_METRICS = (
    "overshoot_pct",
    "settling_time_s",
    "steady_state_error_m",
    "iae",
    "peak_current_a",
    "stick_slip_events",
    "tracking_error_p2p_m",
    "dominant_frequency_rad_s",
    "rise_time_s",
    "time_within_tolerance_s",
    "residual_error_counts",
    "breakaway_peak_current_a",
    "hold_current_p2p_a",
    "positioning_state",
    "settled",
    "hunting",
    "hunting_reversals",
    "hunting_amplitude_m",
    "hunting_period_s",
    "final_error_m",
    "hold_error_max_abs_m",
    "step_size_m",
    "motion_start_s",
    "n_samples",
    "duration_s",
)
#: Times to get somewhere, NaN when the run never got there (the worst a run can be).
TIME_TO_METRICS = ("settling_time_s", "time_within_tolerance_s")
#: Kinds of :data:`SIGNAL_METRICS` other than a float: counts, yes/no, and named states.
COUNT_METRICS = ("stick_slip_events", "n_samples", "hunting_reversals")
FLAG_METRICS = ("settled", "hunting")
STATE_METRICS = ("positioning_state",)
#: The :class:`~hls_tools.metrics.PositioningMetrics` fields among them (a run that ends at
#: rest); its ``time_within_tolerance_s`` is the step's for a step.
POSITIONING_METRICS = (
    "positioning_state",
    "settled",
    "hunting",
    "hunting_reversals",
    "hunting_amplitude_m",
    "hunting_period_s",
    "final_error_m",
    "hold_error_max_abs_m",
)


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
        step = m.step_metrics(
            t,
            y,
            r,
            settling_band=options.settling_band,
            tolerance_m=options.tolerance_m,
            steady_state_window_s=options.steady_state_window_s,
        )
        out.update(step.as_dict())
        out["step"] = step.as_dict()
        start = step.step_start_s
        if run.encoder_position_m.size:
            out["residual_error_counts"] = m.residual_error_counts(
                step.final_reference_m, float(run.encoder_position_m[-1]), options.encoder_resolution_m
            )
    elif run.kind in ("ramp", "other"):
        try:
            tracking = m.tracking_metrics(t, y, r, transient_s=options.transient_s)
        except m.MetricError as err:
            notes.append(f"tracking metrics: {err}")
        else:
            out.update({k: v for k, v in tracking.as_dict().items()})
            out["tracking"] = tracking.as_dict()
            start = tracking.motion_start_s
            events = m.stick_slip_events(
                t,
                run.velocity_m_s,
                r,
                stop_velocity_m_s=options.stop_velocity_m_s,
                min_dwell_s=options.min_dwell_s,
                position_m=y,
                min_lag_m=options.min_lag_m,
            )
            out["stick_slip_events"] = len(events)
            out["stick_slip"] = [
                {
                    "stop_s": e.stop_s,
                    "breakaway_s": e.breakaway_s,
                    "dwell_s": e.dwell_s,
                    "position_m": e.position_m,
                }
                for e in events
            ]
            try:
                out["dominant_frequency_rad_s"] = m.tracking_error_frequency(
                    t, y, r, transient_s=options.transient_s, min_frequency_rad_s=options.min_frequency_rad_s
                )
            except m.MetricError as err:
                notes.append(str(err))
            if run.encoder_position_m.size:
                out["residual_error_counts"] = m.residual_error_counts(
                    float(r[-1]), float(run.encoder_position_m[-1]), options.encoder_resolution_m
                )
    else:
        notes.append("the reference never moves: no step or tracking metrics")
    if start is not None and run.current_a.size:
        try:
            current = m.current_metrics(
                run.current_time_s, run.current_a, start, breakaway_window_s=options.breakaway_window_s
            )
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
                t,
                y,
                run.velocity_m_s,
                r,
                tolerance_m=options.tolerance_m,
                stop_velocity_m_s=options.stop_velocity_m_s,
                min_dwell_s=options.min_dwell_s,
                hold_window_s=options.hold_window_s,
            )
        except m.MetricError as err:
            notes.append(f"positioning at rest: {err}")
        else:
            found = positioning.as_dict()
            out.update({k: found[k] for k in POSITIONING_METRICS})
            out["positioning"] = found
    if run.kind != "constant" and run.current_a.size:
        try:
            hold = m.final_hold_window(t, r, hold_window_s=options.hold_window_s)
            out["hold_current_p2p_a"] = m.hold_current_p2p(run.current_time_s, run.current_a, *hold)
            out["hold"] = {"start_s": hold[0], "end_s": hold[1], "current_p2p_a": out["hold_current_p2p_a"]}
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
        return {
            "state": "recovered",
            "detail": f"rebuilt by hls recover from {recovered.get('chunks', '?')} complete "
            f"chunks ({recovered.get('messages', '?')} messages); "
            f"{recovered.get('discarded_bytes', '?')} bytes of an unfinished chunk lost",
        }
    if full:
        return {
            "state": "truncated",
            "detail": f"the disk filled during the run and recording stopped after "
            f"{full.get('messages', '?')} messages ({full.get('free_bytes', '?')} "
            "bytes were free); what follows is missing",
        }
    return {"state": "complete", "detail": ""}


def run_metrics(
    run: RunSignals,
    data: BagData,
    options: ReportOptions = ReportOptions(),
    loop: Optional[LoopSamplesData] = None,
) -> Dict[str, Any]:
    """The ``metrics.json`` content of one run (NaN becomes ``null``).

    The :func:`signal_metrics` of the run, with what the bag tells about it: message
    counts, bag metadata and the design in force. For a run read from ``loop_samples``
    (``loop``), the controller updates are the periods that ran, and ``loop_periods_due``
    and ``loop_missed_periods`` (the loop's own count, skipped or late) are added.
    """
    out: Dict[str, Any] = {"label": run.label, "run": run.name, "bag": str(run.bag), "sources": run.sources}
    out.update(signal_metrics(run, options))
    notes = out.pop("notes")
    counts = data.message_counts
    name = {
        key: topics.qualify(key, data.namespace)
        for key in (topics.JOINT_STATES, topics.PLANT_STATE, topics.CONTROLLER_STATE, topics.CURRENT_COMMAND)
    }
    out["axis"] = data.namespace
    out["n_sim_steps"] = counts.get(name[topics.JOINT_STATES], counts.get(name[topics.PLANT_STATE], 0))
    out["n_controller_updates"] = counts.get(
        name[topics.CONTROLLER_STATE], counts.get(name[topics.CURRENT_COMMAND], 0)
    )
    if loop is not None:
        out["n_controller_updates"] = int(loop.period.size)
        out["loop_periods_due"] = int(loop.period[-1] - loop.period[0] + 1)
        out["loop_missed_periods"] = int(loop.missed_periods)
        # A simulated drive steps its plant through every period due, the skipped ones too.
        out["n_sim_steps"] = out["loop_periods_due"] if simulated_drive(loop) else 0
    out["message_counts"] = dict(counts)
    meta = data.metadata
    integrity = bag_integrity(meta.custom_data)
    out["bag_integrity"] = integrity
    if integrity["state"] != "complete":
        notes.append(f"the bag is {integrity['state']}: {integrity['detail']}")
    out["bag_metadata"] = {
        "storage_id": meta.storage_id,
        "version": meta.version,
        "ros_distro": meta.ros_distro,
        "message_types": meta.message_types,
        "custom_data_keys": sorted(meta.custom_data),
    }
    if data.design:
        out["design"] = {
            k: data.design.get(k)
            for k in (
                "design_revision",
                "gamma",
                "gamma_min",
                "ncf_margin",
                "crossover_rad_s",
                "phase_margin_deg",
                "gain_margin_db",
            )
            if k in data.design
        }
        weight = data.design.get("weight")
        if isinstance(weight, dict):
            out["design"]["weight_preset"] = weight.get("preset")
    out["design_revisions"] = [asdict(r) for r in run.revisions]
    out["options"] = asdict(options)
    out["notes"] = notes
    return _finite_or_none(out)
