"""Bag-based regression tests: ``hls regress``, its Python API and the tolerances it uses.

::

    from hls_tools.regress import compare

    result = compare("baselines/case2_step", "runs/case2_step", tolerances="tol.yaml")
    assert result.passed, result.table(verbose=False)

The modules: :mod:`~.runs` (what a path names), :mod:`~.metric_names` (which entries of a
``metrics.json`` are metrics), :mod:`~.tolerances` (the tolerances file), :mod:`~.compare`
(the verdict per metric), :mod:`~.signals` (traces aligned by stamp), :mod:`~.comparison`
(:func:`compare`), :mod:`~.text` and :mod:`~.junit` (the outputs), :mod:`~.baseline`
(writing a baseline), :mod:`~.cli` (``hls regress``). No module imports rclpy.
"""

from __future__ import annotations

from .baseline import write_baseline
from .compare import MetricComparison, compare_metrics
from .comparison import Regression, RunComparison, compare
from .errors import RegressError, ToleranceError
from .signals import SignalComparison
from .tolerances import Tolerance, Tolerances, default_tolerances_path, load_tolerances

__all__ = [
    "compare",
    "compare_metrics",
    "write_baseline",
    "load_tolerances",
    "default_tolerances_path",
    "Regression",
    "RunComparison",
    "MetricComparison",
    "SignalComparison",
    "Tolerance",
    "Tolerances",
    "RegressError",
    "ToleranceError",
]
