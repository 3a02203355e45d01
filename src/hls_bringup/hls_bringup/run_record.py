"""``OUT/run.json``: what one ``hls run`` did, written the same way by every way of running it.

The process runner (:mod:`hls_bringup.runner`) and the composed graph
(:mod:`hls_bringup.composed`) both start from :func:`begin_run` (the output layout and the
graph), add the timing with :func:`record_timing` and end with :func:`write_run_json`, so
their summaries have the same keys and the same meaning.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Type

from .graph import Scenario, graph_description

__all__ = ["RunProgress", "begin_run", "record_timing", "write_run_json", "log_errors",
           "check_stopped_cleanly", "ERROR_MARKERS"]

#: What marks a problem in a node's log: rclpy's FATAL and ERROR severities, and a Python
#: traceback (an exception that escaped a callback or ``main``).
ERROR_MARKERS = ("[FATAL]", "[ERROR]", "Traceback (most recent call last)")


@dataclass
class RunProgress:
    """Where a lockstep run is: steps taken, sim time reached [s], whether the simulator
    reported the end, and the errors seen on the way."""

    steps: int = 0
    sim_time_s: float = 0.0
    finished: bool = False
    errors: List[str] = field(default_factory=list)


def begin_run(case: str, scenario: str, out_dir: Path, params_files: Sequence[Path],
              duration_s: Optional[float], error: Type[Exception], axes: Sequence[str] = (),
              view: bool = False) -> Tuple[Scenario, Dict[str, object]]:
    """The graph of one run and the head of its summary; the bag goes to ``OUT/bag``;
    ``view`` adds the live view (:func:`~hls_bringup.graph.graph_description`).

    Raises
    ------
    error
        ``OUT/bag`` exists already (a bag is never overwritten).
    GraphError
        Unknown case or scenario, or a bad scenario file.
    """
    bag_path = Path(out_dir) / "bag"
    if bag_path.exists():
        raise error(f"{bag_path} exists already; choose a new --out directory")
    graph = graph_description(case, scenario, bag_path=bag_path,
                              extra_params_files=[Path(p) for p in params_files],
                              duration_s=duration_s, axes=axes, view=view)
    return graph, {"case": case, "scenario": scenario, "duration_s": graph.duration_s,
                   "bag": str(bag_path), "axes": list(graph.namespaces)}


def record_timing(summary: Dict[str, object], steps: int, sim_time_s: float, t_start: float,
                  t_go: float, t_done: float, errors: List[str]) -> None:
    """Add the steps, sim time and wall times [s] (monotonic clock) of a finished run."""
    summary.update(steps=steps, sim_time_s=round(sim_time_s, 9),
                   wall_time_s=round(t_done - t_go, 3),
                   steps_per_s=round(steps / max(t_done - t_go, 1e-9), 1),
                   startup_s=round(t_go - t_start, 3), node_errors=errors)


def log_errors(name: str, log_path: Path) -> List[str]:
    """``'<node>: <line>'`` for every line of a node's log that holds an :data:`ERROR_MARKERS`."""
    try:
        lines = Path(log_path).read_text(errors="replace").splitlines()
    except OSError:
        return []
    return [f"{name}: {line.strip()}" for line in lines
            if any(marker in line for marker in ERROR_MARKERS)]


def write_run_json(out_dir: Path, summary: Dict[str, object]) -> Path:
    """Write ``OUT/run.json``."""
    path = Path(out_dir) / "run.json"
    path.write_text(json.dumps(summary, indent=2))
    return path


def check_stopped_cleanly(summary: Dict[str, object], procs, codes, error: Type[Exception]) -> None:
    """Raise ``error`` naming the nodes that did not exit 0 (with their logs' ends), or the
    run's errors (``summary["node_errors"]``); ``procs`` maps names to processes with a
    ``log_path`` and ``tail()``."""
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        details = "\n".join(f"  {name}: exit {code}, log {procs[name].log_path}:\n{procs[name].tail()}"
                            for name, code in bad.items())
        raise error(f"nodes did not stop cleanly:\n{details}")
    if summary["node_errors"]:
        raise error("errors during the run (run.json: node_errors):\n"
                    + "\n".join(f"  {line}" for line in summary["node_errors"]))
