"""Robustness sweeps: the graph's cases over many plants and designs, offline, on Dask.

* :mod:`~hls_tools.sweep.spec`: the spec file, its grid and Monte Carlo draws, validated;
* :mod:`~hls_tools.sweep.case`: one case through the fused loop and the report's metrics;
* :mod:`~hls_tools.sweep.certificate`: the ν-gap certificate of a case;
* :mod:`~hls_tools.sweep.engine`: chunks of cases as Dask tasks, progress;
* :mod:`~hls_tools.sweep.store`: ``results.parquet``, part by part (resumable);
* :mod:`~hls_tools.sweep.summary`: ``summary.md``, worst cases, heatmaps, the ν-gap scatter.

``hls sweep`` (:mod:`hls_bringup.sweep`) ties them to ``config/scenarios.yaml``.
"""
