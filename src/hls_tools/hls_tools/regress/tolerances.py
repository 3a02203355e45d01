"""Tolerances of ``hls regress``: the one loader of a tolerances file, and its checks.

A tolerances file (YAML; the shipped defaults are ``config/regress_tolerances.yaml`` of
hls_tools, :func:`default_tolerances_path`, which ``hls regress --default-tolerances``
prints) says, per metric of ``metrics.json``, how far a candidate may be from its baseline
and which direction is worse:

.. code-block:: yaml

    version: 1
    extends: default        # optional: start from the shipped defaults, override below
    unlisted: report        # a metric with no entry: report (shown, never fails) | exact
    improvement: pass       # a change for the better beyond the bound: pass | fail
    metrics:
      settling_time_s: {abs: 2.0e-3, rel: 0.05, worse: higher}
      steady_state_error_m: {abs: 3.0e-7, worse: magnitude}
      peak_current_time_s: ignore
    signals:                # hls regress --signals: the largest difference allowed
      position_m: {abs: 1.0e-6}
      current_a: {abs: 0.05}

The bound of a metric is ``abs + rel · |baseline|``. ``worse`` is the direction that counts
against the candidate: ``higher`` (``candidate - baseline > bound``), ``lower``
(``baseline - candidate > bound``), ``either`` (``|candidate - baseline| > bound``) or
``magnitude`` (``|candidate| - |baseline| > bound``, for signed errors). Every error names
the file and the key (``tol.yaml:metrics.overshot_pct: is not a metric of metrics.json (did
you mean 'overshoot_pct'?)``).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Union

from hls_common.ament import package_config
from hls_common.params_file import parse_ros_value
from hls_common.validation import positive_real

from .errors import ToleranceError
from .metric_names import known_metrics

__all__ = [
    "WORSE",
    "UNLISTED",
    "IMPROVEMENT",
    "SIGNALS",
    "Tolerance",
    "SignalBand",
    "Tolerances",
    "default_tolerances_path",
    "load_tolerances",
    "parse_tolerances",
]

#: Directions that count as worse (module docstring).
WORSE = ("higher", "lower", "either", "magnitude")
#: What a metric with no entry gets: shown and never failing, or an exact match.
UNLISTED = ("report", "exact")
#: What a change for the better beyond the bound gets.
IMPROVEMENT = ("pass", "fail")
#: The signals ``--signals`` can compare (:class:`hls_tools.report.RunSignals` arrays).
SIGNALS = ("position_m", "velocity_m_s", "reference_m", "current_a")
_TOP_KEYS = ("version", "extends", "unlisted", "improvement", "metrics", "signals")
_ENTRY_KEYS = ("abs", "rel", "worse", "ignore")
VERSION = 1

PathLike = Union[str, Path]


@dataclass(frozen=True)
class Tolerance:
    """How far one metric may move: ``abs + rel · |baseline|`` in the ``worse`` direction.

    ``ignore``: the metric is not compared (an option echoed into ``metrics.json``, or a
    figure too noisy for the runs compared).
    """

    abs: float = 0.0
    rel: float = 0.0
    worse: str = "either"
    ignore: bool = False

    def bound(self, baseline: float) -> float:
        """The largest change allowed from ``baseline``."""
        return self.abs + self.rel * abs(baseline)

    def describe(self) -> str:
        """``'2e-3 + 5 %, higher'``, ``'exact'``, ``'ignored'``."""
        if self.ignore:
            return "ignored"
        parts = []
        if self.abs:
            parts.append(f"{self.abs:g}")
        if self.rel:
            parts.append(f"{100 * self.rel:g} %")
        size = " + ".join(parts) if parts else "exact"
        return f"{size}, {self.worse}" if parts or self.worse != "either" else size


@dataclass(frozen=True)
class SignalBand:
    """The largest difference allowed between a candidate's signal and its baseline's."""

    abs: float


@dataclass(frozen=True)
class Tolerances:
    """A tolerances file, checked (:func:`load_tolerances`).

    Attributes
    ----------
    metrics : dict of str to Tolerance
        Per metric name.
    signals : dict of str to SignalBand
        Per signal of :data:`SIGNALS`.
    unlisted : {'report', 'exact'}
        A metric with no entry: shown with no verdict, or held to an exact match.
    improvement : {'pass', 'fail'}
        ``fail``: a change for the better beyond the bound fails too (the baseline is out
        of date), as the project's own golden tests want.
    source : str
        The file, or ``'<defaults>'``.
    """

    metrics: Mapping[str, Tolerance] = field(default_factory=dict)
    signals: Mapping[str, SignalBand] = field(default_factory=dict)
    unlisted: str = "report"
    improvement: str = "pass"
    source: str = "<defaults>"

    def for_metric(self, name: str) -> Optional[Tolerance]:
        """The entry of ``name``; for a metric with none, None (``unlisted: report``) or an
        exact match (``unlisted: exact``)."""
        found = self.metrics.get(name)
        if found is None and self.unlisted == "exact":
            return Tolerance()
        return found


def default_tolerances_path() -> Path:
    """``config/regress_tolerances.yaml`` of hls_tools (installed share, else the sources)."""
    return package_config("hls_tools", "regress_tolerances.yaml")


def _check_known(names: Iterable[Any], known: Iterable[str], what: str, prefix: str, source: str) -> None:
    """Refuse a name not in ``known``, naming ``<source>:<prefix><name>`` and the closest."""
    known = list(known)
    for name in names:
        if name not in known:
            close = difflib.get_close_matches(str(name), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ToleranceError(f"{source}:{prefix}{name}", f"is not a {what}{hint}")


def _number(value: Any, key: str, source: str) -> float:
    return positive_real(f"{source}:{key}", value, allow_zero=True, error=ToleranceError)


def _choice(value: Any, choices: Iterable[str], key: str, source: str) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ToleranceError(f"{source}:{key}", f"must be one of {'|'.join(choices)}, got {value!r}")
    return value


def _mapping(value: Any, key: str, source: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ToleranceError(
            f"{source}:{key}", f"must be a mapping of names to entries, got {type(value).__name__}"
        )
    return value


def _metric_entry(value: Any, key: str, source: str) -> Tolerance:
    if value == "ignore":
        return Tolerance(ignore=True)
    entry = _mapping(value, key, source)
    _check_known(entry, _ENTRY_KEYS, "tolerance key", f"{key}.", source)
    ignore = entry.get("ignore", False)
    if not isinstance(ignore, bool):
        raise ToleranceError(f"{source}:{key}.ignore", f"must be true or false, got {ignore!r}")
    if ignore:
        return Tolerance(ignore=True)
    if "abs" not in entry and "rel" not in entry:
        raise ToleranceError(
            f"{source}:{key}", "gives neither abs nor rel (write abs: 0 for an exact match, or ignore)"
        )
    return Tolerance(
        abs=_number(entry.get("abs", 0.0), f"{key}.abs", source),
        rel=_number(entry.get("rel", 0.0), f"{key}.rel", source),
        worse=_choice(entry.get("worse", "either"), WORSE, f"{key}.worse", source),
    )


def _signal_entry(value: Any, key: str, source: str) -> SignalBand:
    entry = _mapping(value, key, source)
    _check_known(entry, ("abs",), "signal tolerance key", f"{key}.", source)
    if "abs" not in entry:
        raise ToleranceError(f"{source}:{key}", "has no abs (the largest difference allowed)")
    return SignalBand(abs=_number(entry["abs"], f"{key}.abs", source))


def parse_tolerances(
    document: Any, source: str, known: Iterable[str] = (), base: Optional[Tolerances] = None
) -> Tolerances:
    """Check a tolerances document (the YAML content) and build :class:`Tolerances`.

    Parameters
    ----------
    document : mapping
        The file's content.
    source : str
        Its name, for the errors.
    known : iterable of str
        Metric names to accept beyond :func:`~hls_tools.regress.metric_names.known_metrics`
        (those of the runs being compared).
    base : Tolerances, optional
        What ``extends: default`` starts from (default: the shipped file).

    Raises
    ------
    ToleranceError
        Naming the file and the key.
    """
    top = _mapping(document, "", source) if document is not None else {}
    _check_known(top, _TOP_KEYS, "key of a tolerances file", "", source)
    version = top.get("version", VERSION)
    if version != VERSION:
        raise ToleranceError(f"{source}:version", f"must be {VERSION}, got {version!r}")
    start = Tolerances(source=source)
    if "extends" in top:
        _choice(top["extends"], ("default",), "extends", source)
        start = replace(base if base is not None else load_tolerances(), source=source)
    names = known_metrics(known)
    metrics: Dict[str, Tolerance] = dict(start.metrics)
    raw_metrics = _mapping(top.get("metrics", {}) or {}, "metrics", source)
    _check_known(raw_metrics, names, "metric of metrics.json", "metrics.", source)
    for name, value in raw_metrics.items():
        metrics[name] = _metric_entry(value, f"metrics.{name}", source)
    signals: Dict[str, SignalBand] = dict(start.signals)
    raw_signals = _mapping(top.get("signals", {}) or {}, "signals", source)
    _check_known(raw_signals, SIGNALS, "signal hls regress compares", "signals.", source)
    for name, value in raw_signals.items():
        signals[name] = _signal_entry(value, f"signals.{name}", source)
    return Tolerances(
        metrics=metrics,
        signals=signals,
        unlisted=_choice(top.get("unlisted", start.unlisted), UNLISTED, "unlisted", source),
        improvement=_choice(top.get("improvement", start.improvement), IMPROVEMENT, "improvement", source),
        source=source,
    )


def load_tolerances(path: Optional[PathLike] = None, known: Iterable[str] = ()) -> Tolerances:
    """Read and check a tolerances file; ``None``: the shipped defaults.

    Raises
    ------
    ToleranceError
        The file cannot be read, is not YAML, or has an entry that is not allowed (the
        message names the file and the key).
    """
    default = path is None
    path = Path(default_tolerances_path() if default else path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ToleranceError(source, f"cannot read the tolerances file ({exc.strerror})") from exc
    try:
        document = parse_ros_value(text)
    except Exception as exc:  # yaml.YAMLError
        raise ToleranceError(source, f"is not valid YAML: {exc}") from exc
    if default and isinstance(document, Mapping) and "extends" in document:
        raise ToleranceError(f"{source}:extends", "the shipped defaults extend nothing")
    return parse_tolerances(document, source, known)
