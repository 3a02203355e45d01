"""Which entries of a ``metrics.json`` are metrics, found from the report's own lists.

``hls report`` writes a run's metrics at the top level of ``metrics.json``: the report's
:data:`hls_tools.report.SIGNAL_METRICS`, the fields of the metric records of
:mod:`hls_tools.metrics` that it spreads there (step, tracking, current: every dataclass
with ``as_dict``), and the counts :func:`hls_tools.report.run_metrics` adds
(:data:`RUN_COUNTS`). Every top-level entry that is a number, a boolean or ``null`` is a
metric (:func:`metric_values`); strings, lists and mappings (labels, sources, the design,
the options, notes) are not. Nothing here lists metrics by hand beyond the counts: a metric
the report gains is compared from then on.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple, Union

__all__ = ["RUN_COUNTS", "Scalar", "known_metrics", "metric_values", "as_number"]

#: The counts of a run that :func:`hls_tools.report.run_metrics` adds to its signal metrics.
RUN_COUNTS = ("n_sim_steps", "n_controller_updates", "loop_periods_due", "loop_missed_periods")

Scalar = Union[None, bool, int, float]


def known_metrics(extra: Iterable[str] = ()) -> Tuple[str, ...]:
    """Every metric name a ``metrics.json`` can hold, and ``extra`` (names seen in data).

    Returns
    -------
    tuple of str
        In a stable order: the report's list, the metric records' fields, the counts, then
        ``extra``; no duplicates.
    """
    from .. import metrics
    from ..report import SIGNAL_METRICS

    names = list(SIGNAL_METRICS)
    for export in metrics.__all__:
        value = getattr(metrics, export)
        if dataclasses.is_dataclass(value) and hasattr(value, "as_dict"):
            names += [f.name for f in dataclasses.fields(value)]
    names += RUN_COUNTS
    names += list(extra)
    return tuple(dict.fromkeys(names))


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float))


def metric_values(document: Mapping[str, Any]) -> Dict[str, Scalar]:
    """The metrics of one run: the top-level scalar entries of its ``metrics.json`` content
    (numbers, booleans; ``null`` and NaN as ``None``)."""
    out: Dict[str, Scalar] = {}
    for name, value in document.items():
        if hasattr(value, "item") and not isinstance(value, (list, dict)):
            value = value.item()  # a NumPy scalar
        if _is_scalar(value):
            out[name] = None if isinstance(value, float) and not math.isfinite(value) else value
    return out


def as_number(value: Scalar) -> Optional[float]:
    """``value`` as a float for the arithmetic of a comparison (``true`` is 1); None for null."""
    if value is None:
        return None
    return float(value)
