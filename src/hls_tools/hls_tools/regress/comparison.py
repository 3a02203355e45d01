"""``compare(baseline, candidate)``: the Python API of ``hls regress``.

Pairs the runs the two paths name (:mod:`~hls_tools.regress.runs`): two single runs are
paired whatever their names (axis by axis in bags of several axes); a directory of runs is
paired by run name with the other side's, and a run on one side only is a failure of the
comparison. Each pair gets its metrics compared (:mod:`~hls_tools.regress.compare`) and, on
request, its signals (:mod:`~hls_tools.regress.signals`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import List, Optional, Tuple, Union

from ..report import ReportOptions
from .compare import MetricComparison, compare_metrics
from .errors import RegressError
from .runs import LoadedRun, RunSource, find_runs, load_run
from .signals import SignalComparison, compare_signal, signal_arrays
from .tolerances import Tolerances, load_tolerances

__all__ = ["RunComparison", "Regression", "compare", "compare_loaded"]

PathLike = Union[str, Path]


@dataclass(frozen=True)
class RunComparison:
    """One run against its baseline.

    Attributes
    ----------
    name : str
        The candidate's run name (the baseline's when there is no candidate).
    baseline, candidate : Path or None
        What was compared (None: that side has no such run).
    kind : str or None
        The reference kind (``step``, ``ramp``, ...).
    metrics : list of MetricComparison
    signals : list of SignalComparison
    problems : list of str
        What made the runs not comparable (a run missing on one side, other reference
        kinds); each is a failure.
    figure : Path or None
        Its figure (``plots``), when one was drawn.
    """

    name: str
    baseline: Optional[Path]
    candidate: Optional[Path]
    kind: Optional[str] = None
    metrics: List[MetricComparison] = field(default_factory=list)
    signals: List[SignalComparison] = field(default_factory=list)
    problems: List[str] = field(default_factory=list)
    figure: Optional[Path] = None

    @property
    def regressions(self) -> List[MetricComparison]:
        """The failing metric comparisons."""
        return [m for m in self.metrics if m.failed]

    @property
    def passed(self) -> bool:
        return not (self.problems or self.regressions or any(s.failed for s in self.signals))


@dataclass(frozen=True)
class Regression:
    """The outcome of :func:`compare`: every run pair, and the tolerances used."""

    runs: List[RunComparison]
    tolerances: Tolerances

    @property
    def passed(self) -> bool:
        return all(run.passed for run in self.runs)

    @property
    def failures(self) -> List[str]:
        """One line per failure: ``run: metric: reason``."""
        lines = []
        for run in self.runs:
            lines += [f"{run.name}: {problem}" for problem in run.problems]
            lines += [f"{run.name}: {m.name}: {m.reason}" for m in run.regressions]
            lines += [f"{run.name}: signal {s.name}: {s.reason}" for s in run.signals if s.failed]
        return lines

    def table(self, verbose: bool = True) -> str:
        """The comparison as text for people (:func:`hls_tools.regress.text.format_regression`)."""
        from .text import format_regression

        return format_regression(self, verbose=verbose)

    def write_junit(self, path: PathLike) -> Path:
        """JUnit XML for CI systems (:func:`hls_tools.regress.junit.write_junit`)."""
        from .junit import write_junit

        return write_junit(self, path)


def _pairs(
    baseline: PathLike, candidate: PathLike
) -> List[Tuple[str, Optional[RunSource], Optional[RunSource]]]:
    base_many, base_runs = find_runs(Path(baseline))
    cand_many, cand_runs = find_runs(Path(candidate))
    if not base_many and not cand_many:
        if len(base_runs) == 1 and len(cand_runs) == 1:
            return [(cand_runs[0].name, base_runs[0], cand_runs[0])]
        by_axis = {run.namespace: run for run in base_runs}
        pairs = []
        for run in cand_runs:
            pairs.append((run.name, by_axis.pop(run.namespace, None), run))
        pairs += [(run.name, run, None) for run in by_axis.values()]
        return pairs
    by_name = {run.name: run for run in base_runs}
    pairs = [(run.name, by_name.pop(run.name, None), run) for run in cand_runs]
    pairs += [(name, run, None) for name, run in by_name.items()]
    return pairs


def _key(source: RunSource) -> Tuple[str, Optional[str]]:
    """The same run named twice (a run against itself) is read once."""
    return str(source.path.resolve()), source.namespace


def compare_loaded(
    name: str, baseline: LoadedRun, candidate: LoadedRun, tolerances: Tolerances, signals: bool = False
) -> RunComparison:
    """Compare two runs already loaded (:func:`~hls_tools.regress.runs.load_run`)."""
    kinds = (baseline.values.get("reference_kind"), candidate.values.get("reference_kind"))
    result = RunComparison(name, baseline.source.path, candidate.source.path, kind=kinds[1])
    if kinds[0] != kinds[1]:
        result.problems.append(
            f"the baseline's reference is a {kinds[0]}, the candidate's a {kinds[1]}: not the same scenario"
        )
        return result
    result.metrics.extend(compare_metrics(baseline.values, candidate.values, tolerances))
    if signals:
        starts = tuple(
            values.get("step_start_s", values.get("motion_start_s"))
            for values in (baseline.values, candidate.values)
        )
        for signal, band in tolerances.signals.items():
            result.signals.append(
                compare_signal(
                    signal,
                    signal_arrays(baseline.signals, signal),
                    signal_arrays(candidate.signals, signal),
                    band,
                    motion_start_s=starts,
                )
            )
    return result


def compare(
    baseline: PathLike,
    candidate: PathLike,
    tolerances: Union[Tolerances, PathLike, None] = None,
    signals: bool = False,
    options: ReportOptions = ReportOptions(),
    plots: Optional[PathLike] = None,
) -> Regression:
    """Compare a candidate run (or a directory of runs) with its baseline.

    Parameters
    ----------
    baseline, candidate : path
        A bag, a run directory holding one, a directory with a ``metrics.json``, or a
        directory of such runs (:mod:`hls_tools.regress.runs`).
    tolerances : Tolerances or path, optional
        A tolerances file or its content (default: the shipped defaults,
        :func:`~hls_tools.regress.tolerances.default_tolerances_path`).
    signals : bool
        Also compare the traces named in the tolerances' ``signals`` (both runs need bags).
    options : ReportOptions
        The metrics' options, as for ``hls report``.
    plots : path, optional
        A directory to draw each compared run's figure into (``<run>.png``,
        :func:`~hls_tools.regress.figure.plot_comparison`; both runs need bags).

    Returns
    -------
    Regression
        ``.passed``, ``.failures``, ``.table()``, ``.write_junit(path)``.

    Raises
    ------
    RegressError
        A path names no run, a bag cannot be read, metrics were computed with other options.
    ToleranceError
        The tolerances file is not valid (naming the key).
    """
    pairs = _pairs(baseline, candidate)
    loaded = {}
    for name, base, cand in pairs:
        for source in (base, cand):
            if source is not None and _key(source) not in loaded:
                loaded[_key(source)] = load_run(source, options, signals=signals or plots is not None)
    if not isinstance(tolerances, Tolerances):
        seen: List[str] = [key for run in loaded.values() for key in run.values]
        tolerances = load_tolerances(tolerances, known=seen)
    if signals and not tolerances.signals:
        raise RegressError(
            f"{tolerances.source} names no signals: --signals has nothing to compare (add a signals: section)"
        )
    out: List[RunComparison] = []
    for name, base, cand in pairs:
        if base is None or cand is None:
            there, missing = ("candidate", "baseline") if base is None else ("baseline", "candidate")
            source = cand if base is None else base
            out.append(
                RunComparison(
                    name,
                    None if base is None else base.path,
                    None if cand is None else cand.path,
                    problems=[f"in the {there} ({source.path}) but not in the {missing}"],
                )
            )
            continue
        result = compare_loaded(name, loaded[_key(base)], loaded[_key(cand)], tolerances, signals)
        if plots is not None and not result.problems:
            from .figure import plot_comparison

            result = replace(
                result,
                figure=plot_comparison(
                    result,
                    loaded[_key(base)].signals,
                    loaded[_key(cand)].signals,
                    Path(plots) / f"{name}.png",
                ),
            )
        out.append(result)
    return Regression(out, tolerances)
