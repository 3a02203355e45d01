"""``hls report BAG [BAG...] --out DIR``: metrics, figures and a Markdown report from bags.

The package, one concern per module: :mod:`.signals` (a run's signals and labels from its
bag), :mod:`.evaluation` (its metrics), :mod:`.figures` (matplotlib), :mod:`.document`
(``report.md``), :mod:`.pool` (the worker processes) and :mod:`.cli` (the command line).

Reads bags with rosbags alone (no ROS needed). For each bag it writes
``DIR/<run>/metrics.json`` (definitions in :mod:`hls_tools.metrics` and the README);
bags are grouped by the kind of reference (step, ramp, other) and each group gets figures
like the paper's Fig. 8-9 (step) and Fig. 12-13 (ramp): position and reference against
time with each run's error in a panel below, and the motor current (and for ramps the
velocity) one panel per run, with markers where a design revision took effect. The
designs the controllers ran on get their S/T, ncf-margin and Nyquist figures
(:mod:`hls_design.plots`). ``DIR/report.md`` ties them together and lists every design
revision of each bag with its times. A command-line path may be a bag, a run directory
holding ``bag/`` or a directory of runs (:func:`find_bags`).

Signals used, by preference: true position and velocity from ``/ballscrew/true_state``
(header stamps; else the encoder ``/ballscrew/joint_states``); the reference and the
current the controller actually used from ``/ballscrew/controller_state`` (``stamp_s``,
``reference_m``, ``command_a``; else ``/ballscrew/reference`` and
``/ballscrew/current_command`` at receipt time), held (zero-order) onto the position stamps.

A loop that runs in one process with its drive (a controller node with ``drive.plugin``)
records ``/ballscrew/loop_samples`` instead: every period's measurement, reference and
command, with the drive's true state when it has one (a simulated drive). An axis with
``loop_samples`` and neither ``true_state`` nor ``joint_states`` is read from it
(:func:`drive_run_signals`): every period that ran, on the loop's own time ``k Ts``.
"""

from __future__ import annotations

from .cli import add_metric_options, find_bags, main, metric_options
from .document import DESIGN_FIGURES, TABLE_ROWS, BagAnalysis, analyse_bag, analysis_key, write_report
from .evaluation import (
    COUNT_METRICS,
    FLAG_METRICS,
    POSITIONING_METRICS,
    SIGNAL_METRICS,
    STATE_METRICS,
    TIME_TO_METRICS,
    bag_integrity,
    run_metrics,
    signal_metrics,
)
from .pool import default_jobs
from .signals import (
    GENERIC_BAG_NAMES,
    PRESET_LABELS,
    BagRecords,
    DesignRevision,
    ReportOptions,
    RunSignals,
    bag_records,
    case_label,
    controller_label,
    design_label,
    design_revisions,
    run_signals,
)

__all__ = [
    "ReportOptions",
    "RunSignals",
    "SIGNAL_METRICS",
    "COUNT_METRICS",
    "FLAG_METRICS",
    "STATE_METRICS",
    "POSITIONING_METRICS",
    "TIME_TO_METRICS",
    "run_signals",
    "signal_metrics",
    "run_metrics",
    "case_label",
    "find_bags",
    "DesignRevision",
    "design_label",
    "design_revisions",
    "BagRecords",
    "bag_records",
    "BagAnalysis",
    "analyse_bag",
    "default_jobs",
    "analysis_key",
    "add_metric_options",
    "metric_options",
    "write_report",
    "main",
    "GENERIC_BAG_NAMES",
    "PRESET_LABELS",
    "controller_label",
    "bag_integrity",
    "DESIGN_FIGURES",
    "TABLE_ROWS",
]
