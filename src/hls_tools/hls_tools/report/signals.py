"""A run's signals from its bag: position, reference, current and velocity on one time
axis, the designs it carried, and the labels the report gives it.

Signals used, by preference: true position and velocity from ``<axis>/true_state`` (header
stamps; else the encoder ``<axis>/joint_states``); the reference and the current the
controller actually used from ``<axis>/controller_state``, else ``<axis>/reference`` and
``<axis>/current_command`` at receipt time, held (zero-order) onto the position stamps. An
axis that recorded only ``loop_samples`` (a loop in one process with its drive) is read from
them (:func:`drive_run_signals`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from hls_common import topics

from .. import metrics as m
from ..bag import BagData, BagError, LoopSamplesData, ScalarSeries, bag_namespaces

#: Display names of the design presets (hls_design weight presets).
PRESET_LABELS = {"case1": "Case 1", "case2": "Case 2", "eq9": "Eq. 9"}
#: Bag directory names that say nothing; the parent directory names the run instead.
GENERIC_BAG_NAMES = {"bag", "rosbag", "rosbag2"}
KIND_TITLES = {
    "step": "Step response",
    "ramp": "Ramp response",
    "other": "Moving reference",
    "constant": "Constant reference",
}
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
    from ..bag.reader import read_axis_records

    designs, controllers = read_axis_records(data.path, data.namespace, skip_undecodable_controllers=True)
    gains = controllers[-1][1][1] if controllers else None
    return BagRecords(
        designs=designs,
        controller_source=gains.source if gains is not None else None,
        controller_parameters=dict(controllers[-1][1][0]) if controllers else {},
    )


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
    has_state = state is not None and len(state) and {"design_revision", "stamp_s"} <= set(state.fields)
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
        out.append(
            DesignRevision(
                revision=revision,
                label=design_label(design) or f"revision {revision}",
                published_s=float(published_s),
                effective_s=effective,
                gamma=_number(design.get("gamma")),
                ncf_margin=_number(design.get("ncf_margin")),
                crossover_rad_s=_number(design.get("crossover_rad_s")),
                inputs=design.get("inputs") if isinstance(design.get("inputs"), dict) else None,
            )
        )
    return out


def case_label(
    data: BagData, revisions: Optional[Sequence[DesignRevision]] = None, records: Optional[BagRecords] = None
) -> str:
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


def _stamped_signal(
    data: BagData, field: str, fallback: Optional[ScalarSeries], topic: str
) -> Tuple[np.ndarray, np.ndarray, str]:
    """``(time [s], values, source)`` of a controller signal: the controller state's ``field``
    at the measurement stamps, else the topic ``fallback`` at its receipt times, else empty
    arrays and ``'none'``."""
    state = data.controller_state
    if state is not None and len(state) and {"stamp_s", field} <= set(state.fields):
        return (
            state["stamp_s"],
            state[field],
            f"{topics.qualify(topics.CONTROLLER_STATE, data.namespace)} {field}",
        )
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
    name = {
        key: topics.qualify(key, data.namespace)
        for key in (
            topics.PLANT_STATE,
            topics.JOINT_STATES,
            topics.REFERENCE,
            topics.CONTROLLER_STATE,
            topics.CURRENT_COMMAND,
        )
    }
    state, sources["position"] = data.true_state, name[topics.PLANT_STATE]
    if state is None or len(state) < 2:
        state, sources["position"] = data.joint_states, name[topics.JOINT_STATES]
    if state is None or len(state) < 2:
        raise BagError(
            f"bag {str(data.path)!r} has fewer than 2 samples on "
            f"{name[topics.PLANT_STATE]} and {name[topics.JOINT_STATES]}; nothing to analyse"
        )
    order = np.argsort(state.stamp_s, kind="stable")
    t = state.stamp_s[order]
    ref_t, ref, sources["reference"] = _stamped_signal(
        data, "reference_m", data.reference, name[topics.REFERENCE]
    )
    if sources["reference"] == "none":
        raise BagError(
            f"bag {str(data.path)!r} has no reference ({name[topics.CONTROLLER_STATE]} "
            f"or {name[topics.REFERENCE]})"
        )
    ref_order = np.argsort(ref_t, kind="stable")
    reference = m.zero_order_hold(ref_t[ref_order], t, ref[ref_order])
    cur_t, cur, sources["current"] = _stamped_signal(
        data, "command_a", data.current_command, name[topics.CURRENT_COMMAND]
    )
    cur_order = np.argsort(cur_t, kind="stable")
    encoder = (
        data.joint_states.position_m[np.argsort(data.joint_states.stamp_s, kind="stable")]
        if data.joint_states is not None and len(data.joint_states)
        else np.empty(0)
    )
    return _run(
        data,
        label,
        sources,
        time_s=t,
        position_m=state.position_m[order],
        velocity_m_s=state.velocity_m_s[order],
        reference_m=reference,
        current_time_s=cur_t[cur_order],
        current_a=cur[cur_order],
        encoder_position_m=encoder,
    )


def _run(data: BagData, label: Optional[str], sources: Dict[str, str], **signals: np.ndarray) -> RunSignals:
    """:class:`RunSignals` of ``signals`` with what the bag says about the run: its name
    (the axis appended in a bag of several), the kind of reference, the design revisions
    and, unless given, the label of the case."""
    name = _run_name(data.path)
    if len(bag_namespaces(data.metadata)) > 1:
        name = f"{name}{data.namespace.replace('/', '_')}"
    records = bag_records(data)
    revisions = tuple(design_revisions(data, records))
    return RunSignals(
        label=label or case_label(data, revisions, records),
        name=name,
        bag=data.path,
        kind=m.classify_reference(signals["time_s"], signals["reference_m"]),
        revisions=revisions,
        sources=sources,
        **signals,
    )


def drive_run_signals(data: BagData, loop: LoopSamplesData, label: Optional[str] = None) -> RunSignals:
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
        raise BagError(f"bag {str(data.path)!r} has fewer than 2 periods on {topic}; nothing to analyse")
    columns = loop.columns
    position, velocity = (
        ("true_position_m", "true_velocity_m_s") if simulated_drive(loop) else ("position_m", "velocity_m_s")
    )
    t = loop.period.astype(np.float64) * loop.period_s
    sources = {
        "position": f"{topic} {position}",
        "reference": f"{topic} reference_m",
        "current": f"{topic} command_a",
    }
    return _run(
        data,
        label,
        sources,
        time_s=t,
        position_m=columns[position],
        velocity_m_s=columns[velocity],
        reference_m=columns["reference_m"],
        current_time_s=t,
        current_a=columns["command_a"],
        encoder_position_m=columns["position_m"],
    )


def simulated_drive(loop: LoopSamplesData) -> bool:
    """The drive reported a true state for every period (a simulated drive; NaN: hardware)."""
    return bool(
        np.all(np.isfinite(loop.columns["true_position_m"]))
        and np.all(np.isfinite(loop.columns["true_velocity_m_s"]))
    )


def relabel(run: RunSignals, label: str) -> RunSignals:
    return replace(run, label=label)
