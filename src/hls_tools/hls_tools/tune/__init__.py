"""Designs chosen for the worst case of a sweep: ``hls tune``.

* :mod:`~hls_tools.tune.space`: the design choices (W's gain, zero and roll-off, Q^½
  entries, any numeric design parameter) and how they write the design node's parameters;
* :mod:`~hls_tools.tune.spec`: the spec file, its objective and constraints, validated;
* :mod:`~hls_tools.tune.evaluate`: one design over the uncertainty set (a sweep's cases),
  the worst case of every metric;
* :mod:`~hls_tools.tune.study`: optuna's sampler asking, Dask evaluating, the journal
  (resumable), progress;
* :mod:`~hls_tools.tune.results`: ``trials.parquet``, ``best.yaml``, ``pareto.png``,
  ``summary.md``.

``hls tune`` (:mod:`hls_bringup.tune`) ties them to ``config/scenarios.yaml``.
"""
