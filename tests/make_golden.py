"""Regenerate the golden bags in tests/data/golden/ from the project's own runs.

    make golden        # or: .venv/bin/python -m tests.make_golden

Each golden run is `hls run` through the ROS graph (separate processes, lockstep), kept
short so that the bags stay small: the Case-2 step and the Case-1 ramp (stick-slip). Each
is written as a baseline of the public regression tool (``hls_tools.regress.write_baseline``:
the bag, ``run.json``, ``params/`` and ``metrics.json``), after ``hls regress`` has printed
what changed against the golden bag it replaces: the same path a user's baselines take.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parent / "data" / "golden"
#: The golden tests' tolerances (the shipped defaults; an improvement fails too).
GOLDEN_TOLERANCES = GOLDEN_DIR / "tolerances.yaml"
#: name -> (case, scenario, sim time [s])
GOLDEN_RUNS = {
    "case2_step": ("case2", "step", 0.25),
    "case1_ramp": ("case1", "ramp", 0.6),
}


def _golden_options():
    from hls_tools.report import ReportOptions

    # The ramp runs 0.6 s: the tracking metrics start 0.1 s after the ramp does.
    return ReportOptions(transient_s=0.1)


#: The metrics' options of the golden comparisons (hls regress --transient-s 0.1).
GOLDEN_OPTIONS = _golden_options()


def main() -> int:
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from hls_bringup.runner import run_scenario
    from hls_tools.regress import compare, write_baseline

    with tempfile.TemporaryDirectory(prefix="hls_golden_") as scratch:
        for name, (case, scenario, duration_s) in GOLDEN_RUNS.items():
            run = Path(scratch) / name
            summary = run_scenario(case, scenario, run, duration_s=duration_s)
            target = GOLDEN_DIR / name
            if target.exists():
                regression = compare(target, run, GOLDEN_TOLERANCES, options=GOLDEN_OPTIONS)
                print(regression.table(verbose=False))
            write_baseline(run, target, GOLDEN_OPTIONS)
            print(f"{name}: {summary['steps']} steps -> {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
