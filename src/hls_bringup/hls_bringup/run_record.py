"""``OUT/run.json``: what one ``hls run`` did, written the same way by every way of running it.

The process runner (:mod:`hls_bringup.runner`) and the composed graph
(:mod:`hls_bringup.composed`) both start from :func:`begin_run` (the output layout and the
graph), add the timing with :func:`record_timing` and end with :func:`write_run_json`, so
their summaries have the same keys and the same meaning.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Type

from .graph import Scenario, graph_description

__all__ = [
    "RunProgress",
    "begin_run",
    "record_timing",
    "write_run_json",
    "log_errors",
    "check_stopped_cleanly",
    "ERROR_MARKERS",
    "BAG_BYTES_PER_STEP",
    "FREE_SPACE_MARGIN_BYTES",
    "RUN_JSON_RESERVE_BYTES",
    "needed_free_bytes",
]

#: What one lockstep step of one axis adds to a bag [bytes]: measured on the golden bags
#: (565-594), rounded up for the typed states' refusal counters.
BAG_BYTES_PER_STEP = 650
#: Free space a run needs beyond its estimated bag: the bag's close reserve, run.json, the
#: params files and the logs [bytes].
FREE_SPACE_MARGIN_BYTES = 16 * 2**20
#: run.json is written into space taken when the run starts, so that a disk that fills
#: during the run still gets it [bytes].
RUN_JSON_RESERVE_BYTES = 512 * 1024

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
    #: Why the run was stopped before its end (the recorder's ``on_disk_full: stop_run``).
    stopped: Optional[str] = None


def needed_free_bytes(graph: Scenario) -> int:
    """The free space a run of ``graph`` needs [bytes]: its bag (steps x axes x
    :data:`BAG_BYTES_PER_STEP`) and :data:`FREE_SPACE_MARGIN_BYTES`."""
    steps = int(round(graph.duration_s / _control_period(graph)))
    return steps * len(graph.namespaces) * BAG_BYTES_PER_STEP + FREE_SPACE_MARGIN_BYTES


def _control_period(graph: Scenario) -> float:
    sim = next(spec for spec in graph.nodes if spec.name == "ballscrew_sim")
    return float(sim.flat_parameters()["control_period_s"])


def _free_bytes(path: Path) -> int:
    while not path.exists() and path != path.parent:
        path = path.parent
    stat = os.statvfs(path)
    return stat.f_bavail * stat.f_frsize


def begin_run(
    case: str,
    scenario: str,
    out_dir: Path,
    params_files: Sequence[Path],
    duration_s: Optional[float],
    error: Type[Exception],
    axes: Sequence[str] = (),
    view: bool = False,
    min_free_bytes: Optional[int] = None,
) -> Tuple[Scenario, Dict[str, object]]:
    """The graph of one run and the head of its summary; the bag goes to ``OUT/bag``;
    ``view`` adds the live view (:func:`~hls_bringup.graph.graph_description`).

    The free space under ``OUT`` is checked first: at least ``min_free_bytes`` (default
    :func:`needed_free_bytes`, the estimated bag and a margin). ``OUT/run.json`` is then
    created at :data:`RUN_JSON_RESERVE_BYTES`, holding the space its final content needs.

    Raises
    ------
    error
        ``OUT/bag`` exists already (a bag is never overwritten), or too little free space.
    GraphError
        Unknown case or scenario, or a bad scenario file.
    """
    out_dir = Path(out_dir)
    bag_path = out_dir / "bag"
    if bag_path.exists():
        raise error(f"{bag_path} exists already; choose a new --out directory")
    graph = graph_description(
        case,
        scenario,
        bag_path=bag_path,
        extra_params_files=[Path(p) for p in params_files],
        duration_s=duration_s,
        axes=axes,
        view=view,
    )
    needed = needed_free_bytes(graph) if min_free_bytes is None else int(min_free_bytes)
    free = _free_bytes(out_dir)
    if free < needed:
        raise error(
            f"{out_dir}: {free / 2**20:.1f} MiB free, and the run needs about "
            f"{needed / 2**20:.1f} MiB ({graph.duration_s:g} s of sim time on "
            f"{len(graph.namespaces)} axis(es), ~{BAG_BYTES_PER_STEP} bytes per step and "
            f"axis, and {FREE_SPACE_MARGIN_BYTES // 2**20} MiB for the bag's close, "
            "run.json and the logs); free some space, choose another --out, a shorter "
            "--duration, or set the bound with --min-free-mb"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    _reserve_run_json(out_dir)
    return graph, {
        "case": case,
        "scenario": scenario,
        "duration_s": graph.duration_s,
        "bag": str(bag_path),
        "axes": list(graph.namespaces),
    }


def _reserve_run_json(out_dir: Path) -> None:
    """``run.json`` as a valid placeholder of :data:`RUN_JSON_RESERVE_BYTES` (padded)."""
    head = json.dumps({"status": "running"}).encode()
    with open(Path(out_dir) / "run.json", "wb") as file:
        file.write(head + b" " * max(RUN_JSON_RESERVE_BYTES - len(head), 0))


def record_timing(
    summary: Dict[str, object],
    steps: int,
    sim_time_s: float,
    t_start: float,
    t_go: float,
    t_done: float,
    errors: List[str],
) -> None:
    """Add the steps, sim time and wall times [s] (monotonic clock) of a finished run."""
    summary.update(
        steps=steps,
        sim_time_s=round(sim_time_s, 9),
        wall_time_s=round(t_done - t_go, 3),
        steps_per_s=round(steps / max(t_done - t_go, 1e-9), 1),
        startup_s=round(t_go - t_start, 3),
        node_errors=errors,
    )


def log_errors(name: str, log_path: Path) -> List[str]:
    """``'<node>: <line>'`` for every line of a node's log that holds an :data:`ERROR_MARKERS`."""
    try:
        lines = Path(log_path).read_text(errors="replace").splitlines()
    except OSError:
        return []
    return [f"{name}: {line.strip()}" for line in lines if any(marker in line for marker in ERROR_MARKERS)]


def write_run_json(out_dir: Path, summary: Dict[str, object]) -> Path:
    """Write ``OUT/run.json``: in the space :func:`begin_run` took for it when it fits (a
    full disk cannot leave it empty or half written), else to a new file renamed over it.

    Raises
    ------
    OSError
        Neither fitted (the placeholder stays, valid JSON); the caller reports it.
    """
    path = Path(out_dir) / "run.json"
    text = json.dumps(summary, indent=2).encode()
    reserved = path.stat().st_size if path.exists() else 0
    if 0 < len(text) <= reserved:
        # Overwritten in place: the blocks are the file's already, no new space is needed.
        with open(path, "r+b") as file:
            file.write(text)
            file.truncate(len(text))
        return path
    partial = path.with_suffix(".json.tmp")
    try:
        partial.write_bytes(text)
        partial.replace(path)
    except OSError:
        partial.unlink(missing_ok=True)
        raise
    return path


def check_stopped_cleanly(summary: Dict[str, object], procs, codes, error: Type[Exception]) -> None:
    """Raise ``error`` naming the nodes that did not exit 0 (with their logs' ends), or the
    run's errors (``summary["node_errors"]``); ``procs`` maps names to processes with a
    ``log_path`` and ``tail()``."""
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        details = "\n".join(
            f"  {name}: exit {code}, log {procs[name].log_path}:\n{procs[name].tail()}"
            for name, code in bad.items()
        )
        raise error(f"nodes did not stop cleanly:\n{details}")
    if summary["node_errors"]:
        raise error(
            "errors during the run (run.json: node_errors):\n"
            + "\n".join(f"  {line}" for line in summary["node_errors"])
        )
