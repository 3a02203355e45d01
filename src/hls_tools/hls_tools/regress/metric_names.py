"""Which entries of a ``metrics.json`` are metrics, found from the report's own code.

``hls report`` writes a run's metrics at the top level of ``metrics.json``: the report's
:data:`hls_tools.report.SIGNAL_METRICS`, the fields of the metric records it spreads there
(step, tracking, current, ...) and the counts :func:`hls_tools.report.run_metrics` adds
(:data:`RUN_COUNTS`). :func:`known_metrics` takes the first from the report and finds the
second by running :func:`hls_tools.report.signal_metrics` itself on a synthetic step and a
synthetic ramp, so that a metric the report gains is known, and compared, from then on.

Every top-level entry that is a number, a boolean or ``null`` is a metric
(:func:`metric_values`), and so is a string under a metric's name: a named state
(``positioning_state``: settled, stuck, hunting); other strings, lists and mappings (labels,
sources, the design, the options, notes) are not.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple, Union

import numpy as np

__all__ = ["RUN_COUNTS", "Scalar", "known_metrics", "metric_values", "as_number"]

#: The counts of a run that :func:`hls_tools.report.run_metrics` adds to its signal metrics.
RUN_COUNTS = ("n_sim_steps", "n_controller_updates", "loop_periods_due", "loop_missed_periods")

Scalar = Union[None, bool, int, float, str]


def _synthetic_run(kind: str):
    """A run of the report's kind ``kind`` ('step' or 'ramp') made of arrays: a first-order
    table following the reference, and a current that decays."""
    from ..report import RunSignals

    t = np.arange(0.0, 0.6, 1e-4)
    if kind == "step":
        reference = np.where(t >= 0.01, 0.051, 0.05)
    else:
        reference = 0.05 + 1e-4 * np.clip(t - 0.01, 0.0, 0.4)
    lag = np.exp(-np.maximum(t - 0.01, 0.0) / 0.02)
    position = reference - (reference - 0.05) * lag * (t >= 0.01)
    velocity = np.gradient(position, t)
    current = 0.5 * lag * (t >= 0.01)
    return RunSignals(
        label=kind,
        name=kind,
        bag=None,
        kind=kind,
        time_s=t,
        position_m=position,
        velocity_m_s=velocity,
        reference_m=reference,
        current_time_s=t,
        current_a=current,
        encoder_position_m=position,
    )


@functools.lru_cache(maxsize=1)
def _report_metrics() -> Tuple[str, ...]:
    from ..report import SIGNAL_METRICS, ReportOptions, signal_metrics

    names = list(SIGNAL_METRICS)
    options = ReportOptions(transient_s=0.1)
    for kind in ("step", "ramp"):
        found = signal_metrics(_synthetic_run(kind), options)
        names += [
            name
            for name, value in found.items()
            if value is None or isinstance(value, (bool, int, float, str, np.generic))
        ]
    names += RUN_COUNTS
    # What kind of run it is, not how it ran (runs of other kinds are not compared at all).
    return tuple(dict.fromkeys(name for name in names if name != "reference_kind"))


def known_metrics(extra: Iterable[str] = ()) -> Tuple[str, ...]:
    """Every metric name a ``metrics.json`` can hold, and ``extra`` (names seen in data).

    Returns
    -------
    tuple of str
        In a stable order: the report's list, the other scalar entries its metrics write,
        the counts, then ``extra``; no duplicates.
    """
    return tuple(dict.fromkeys([*_report_metrics(), *extra]))


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float))


def metric_values(document: Mapping[str, Any]) -> Dict[str, Scalar]:
    """The metrics of one run: the top-level scalar entries of its ``metrics.json`` content
    (numbers, booleans; ``null`` and NaN as ``None``; strings under a metric's name)."""
    states = None
    out: Dict[str, Scalar] = {}
    for name, value in document.items():
        if hasattr(value, "item") and not isinstance(value, (list, dict, str)):
            value = value.item()  # a NumPy scalar
        if isinstance(value, str):
            states = set(known_metrics()) if states is None else states
            if name in states:
                out[name] = value
        elif _is_scalar(value):
            out[name] = None if isinstance(value, float) and not math.isfinite(value) else value
    return out


def as_number(value: Scalar) -> Optional[float]:
    """``value`` as a float for the arithmetic of a comparison (``true`` is 1); None for null
    (a named state has no number: it is compared for equality)."""
    if value is None:
        return None
    return float(value)
