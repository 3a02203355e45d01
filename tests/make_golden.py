"""Regenerate the golden bags in tests/data/golden/ from the project's own runs.

    make golden        # or: .venv/bin/python -m tests.make_golden

Each golden run is `hls run` through the ROS graph (separate processes, lockstep), kept
short so that the bags stay small: the Case-2 step and the Case-1 ramp (stick-slip).
The directory holds the bag and `run.json` (the runner's summary: steps, counts).
"""
from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parent / "data" / "golden"
#: name -> (case, scenario, sim time [s])
GOLDEN_RUNS = {
    "case2_step": ("case2", "step", 0.25),
    "case1_ramp": ("case1", "ramp", 0.6),
}


def main() -> int:
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from hls_bringup.runner import run_scenario

    for name, (case, scenario, duration_s) in GOLDEN_RUNS.items():
        out = GOLDEN_DIR / name
        if out.exists():
            shutil.rmtree(out)
        summary = run_scenario(case, scenario, out, duration_s=duration_s)
        shutil.rmtree(out / "logs")
        shutil.rmtree(out / "params")
        (out / "run.json").write_text(json.dumps(
            {k: summary[k] for k in ("case", "scenario", "duration_s", "steps", "recorded_counts")},
            indent=2))
        print(f"{name}: {summary['steps']} steps -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
