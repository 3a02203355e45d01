"""The verdict on each metric: a candidate's value against its baseline's, within a tolerance.

For a metric with a value on both sides, ``d = candidate - baseline`` and the bound
``b = abs + rel · |baseline|`` (:class:`~hls_tools.regress.tolerances.Tolerance`):

* ``regressed`` when the change in the worse direction exceeds ``b`` (``higher``: ``d > b``;
  ``lower``: ``-d > b``; ``either``: ``|d| > b``; ``magnitude``: ``|c| - |b₀| > b``);
* ``improved`` when the change in the better direction exceeds ``b`` (a failure only with
  ``improvement: fail``);
* ``ok`` otherwise.

A metric with a baseline value and none in the candidate (it could no longer be computed: a
step that no longer settles has no settling time) is ``regressed``, and so is one that the
candidate's ``metrics.json`` lacks. One with no baseline value and a candidate value is
``new`` (an improvement: it fails only with ``improvement: fail``); one that only the
candidate has (a metric newer than the baseline) is ``new`` and never fails. A metric with
no tolerance is ``unchecked``: shown, never failing (``unlisted: report``), or held to an
exact match (``unlisted: exact``). Metrics that neither side has a value of do not apply to
the run (a ramp's metrics for a step) and are left out. A named state
(``positioning_state``) has no distance: any change of it is a regression (shown with no
verdict when it has no tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List, Mapping, Optional

from .metric_names import Scalar, as_number, known_metrics, metric_values
from .tolerances import Tolerance, Tolerances

__all__ = [
    "REGRESSED",
    "IMPROVED",
    "OK",
    "NEW",
    "UNCHECKED",
    "IGNORED",
    "MetricComparison",
    "compare_metrics",
]

REGRESSED, IMPROVED, OK, NEW, UNCHECKED, IGNORED = (
    "regressed",
    "improved",
    "ok",
    "new",
    "unchecked",
    "ignored",
)
_ABSENT = object()


@dataclass(frozen=True)
class MetricComparison:
    """One metric of one run, compared.

    Attributes
    ----------
    name : str
    baseline, candidate : bool, int, float or None
        The values (None: null, or absent: see ``reason``).
    difference : float or None
        ``candidate - baseline`` where both have a value.
    tolerance : Tolerance or None
        None for a metric with no entry (``unchecked``).
    bound : float or None
        The bound the change was held to.
    verdict : str
        ``ok``, ``improved``, ``regressed``, ``new``, ``unchecked`` or ``ignored``.
    failed : bool
        Whether this comparison fails the run (a regression; an improvement or a new value
        with ``improvement: fail``).
    reason : str
        Why, in words, for anything but ``ok``.
    """

    name: str
    baseline: Scalar
    candidate: Scalar
    difference: Optional[float]
    tolerance: Optional[Tolerance]
    bound: Optional[float]
    verdict: str
    failed: bool
    reason: str = ""


def _worse_and_better(worse: str, baseline: float, candidate: float):
    d = candidate - baseline
    if worse == "higher":
        return d, -d
    if worse == "lower":
        return -d, d
    if worse == "magnitude":
        grown = abs(candidate) - abs(baseline)
        return grown, -grown
    return abs(d), 0.0


def _judge(
    name: str,
    baseline: Any,
    candidate: Any,
    tolerance: Optional[Tolerance],
    tolerances: Tolerances,
    candidate_notes: str,
) -> Optional[MetricComparison]:
    base = None if baseline is _ABSENT else baseline
    cand = None if candidate is _ABSENT else candidate
    if tolerance is not None and tolerance.ignore:
        return MetricComparison(
            name, base, cand, None, tolerance, None, IGNORED, False, "ignored by the tolerances"
        )
    if isinstance(base, str) or isinstance(cand, str):
        b, c = (None if v is None else 0.0 for v in (base, cand))  # a state: presence only
    else:
        b, c = as_number(base), as_number(cand)
    strict_improvement = tolerances.improvement == "fail"
    if b is None and c is None:
        return None
    if candidate is _ABSENT:
        return MetricComparison(
            name,
            base,
            None,
            None,
            tolerance,
            None,
            REGRESSED,
            True,
            "the candidate's metrics have no such entry",
        )
    if baseline is _ABSENT:
        return MetricComparison(
            name,
            None,
            cand,
            None,
            tolerance,
            None,
            NEW,
            False,
            "not in the baseline's metrics (a newer metric)",
        )
    if b is not None and c is None:
        why = "no value in the candidate"
        return MetricComparison(
            name,
            base,
            None,
            None,
            tolerance,
            None,
            REGRESSED,
            True,
            why + (f" ({candidate_notes})" if candidate_notes else ""),
        )
    if b is None:
        return MetricComparison(
            name,
            None,
            cand,
            None,
            tolerance,
            None,
            NEW,
            strict_improvement,
            "a value where the baseline had none" + (" (improvement: fail)" if strict_improvement else ""),
        )
    if isinstance(base, str) or isinstance(cand, str):
        return _judge_state(name, base, cand, tolerance, tolerances)
    d = c - b
    if tolerance is None:
        return MetricComparison(
            name, base, cand, d, None, None, UNCHECKED, False, "no tolerance (unlisted: report)"
        )
    bound = tolerance.bound(b)
    worse, better = _worse_and_better(tolerance.worse, b, c)
    if worse > bound:
        return MetricComparison(
            name,
            base,
            cand,
            d,
            tolerance,
            bound,
            REGRESSED,
            True,
            f"{_direction(tolerance.worse, d)} by {worse:.4g} > {bound:.4g}",
        )
    if better > bound:
        return MetricComparison(
            name,
            base,
            cand,
            d,
            tolerance,
            bound,
            IMPROVED,
            strict_improvement,
            f"better by {better:.4g} > {bound:.4g}" + (" (improvement: fail)" if strict_improvement else ""),
        )
    return MetricComparison(name, base, cand, d, tolerance, bound, OK, False)


def _judge_state(
    name: str, base: Any, cand: Any, tolerance: Optional[Tolerance], tolerances: Tolerances
) -> MetricComparison:
    """A named state (``positioning_state``): a change is a regression whatever the bound,
    since states have no distance; with no tolerance it is shown."""
    if base == cand:
        return MetricComparison(name, base, cand, None, tolerance, None, OK, False)
    if tolerance is None:
        return MetricComparison(
            name,
            base,
            cand,
            None,
            None,
            None,
            UNCHECKED,
            False,
            f"changed from {base!r} to {cand!r}; no tolerance (unlisted: report)",
        )
    return MetricComparison(
        name, base, cand, None, tolerance, None, REGRESSED, True, f"changed from {base!r} to {cand!r}"
    )


def _direction(worse: str, d: float) -> str:
    if worse == "magnitude":
        return "larger in magnitude"
    if worse == "either":
        return "changed"
    return "higher" if d > 0 else "lower"


def compare_metrics(
    baseline: Mapping[str, Any], candidate: Mapping[str, Any], tolerances: Tolerances
) -> List[MetricComparison]:
    """Compare every metric of two runs' ``metrics.json`` contents (or any mappings whose
    scalar entries are metrics, such as :func:`hls_tools.report.signal_metrics`).

    Parameters
    ----------
    baseline, candidate : mapping
        The two runs' metrics; only their scalar entries are read
        (:func:`~hls_tools.regress.metric_names.metric_values`).
    tolerances : Tolerances

    Returns
    -------
    list of MetricComparison
        In the order of :func:`~hls_tools.regress.metric_names.known_metrics`, then any other
        names in the baseline's and the candidate's order; metrics that neither run has a
        value of are left out.
    """
    base, cand = metric_values(baseline), metric_values(candidate)
    notes = candidate.get("notes")
    notes_text = "; ".join(str(n) for n in notes) if isinstance(notes, list) else ""
    order = known_metrics([*base, *cand])
    out: List[MetricComparison] = []
    for name in order:
        if name not in base and name not in cand:
            continue
        found = _judge(
            name,
            base.get(name, _ABSENT),
            cand.get(name, _ABSENT),
            tolerances.for_metric(name),
            tolerances,
            notes_text,
        )
        if found is not None:
            out.append(found)
    return out
