"""Benchmarks of the suite against the limits of issue 6: ``python -m bench [NAME] [--quick]``.

=============  ========================================================================
``lockstep``   closed-loop lockstep steps per wall second through the ROS graph, as
               separate processes and composed in one process, against the same plant and
               controller code stepped by a Python loop and by the fused njit loop
``realtime``   the graph in real time at 1 kHz: reaction latency, period jitter, missed
               periods, CPU and resident memory (slope) of every node process
``drive``      the paper's 10 kHz loop in real time, in one process with the simulated
               drive (controller node ``drive.plugin``): missed periods, reaction
               latency, period jitter, without and with the recorder, against the same
               loop without ROS
``canopen``    the 1 kHz loop through a CiA 402 drive on CANopen in real time, 60 s: the
               simulated drive in its own process behind python-can-remote's bridge on
               127.0.0.1, against both in one process on python-can's virtual bus (the
               floor): missed periods, TPDO latency p50/p99 against the period, the periods
               without TPDOs by their deadline, and the bus load
``nogil``      the 10 kHz Case 2 period in Python (as the drive loop runs it) and compiled
               off the interpreter (numba ``nogil``, waiting with ``clock_nanosleep``),
               each alone and beside a thread that holds the interpreter as the drive
               graph's executor does: missed periods and reaction latency (issue 15's lever)
``offline``    plant sub-steps per second of the fused njit closed loop against a
               pure-Python loop of the same equations
``design``     design stages (median of N) and the time from a SetParameters on
               design_node to the controller running on the new gains
``shutdown``   the graph started and stopped node by node with SIGINT, 50 times in
               lockstep and 20 in real time: hangs, non-zero exits, FATAL and traceback
               lines
``liveview``   the live view (Foxglove WebSocket): the message rate a client receives with
               decimation on and off, and the lockstep steps/s with and without a
               connected client, against the loop without the live view
=============  ========================================================================

Each benchmark prints its figures with the ratio to a baseline measured in the same run and
returns them as :class:`Figure` rows; ``__main__`` prints the summary table and writes
``bench.json`` and PNG figures into ``--out``. None of this is a timed test.

ROS isolation: :func:`isolate_ros` is called before anything imports rclpy; the benchmark
uses a DDS domain of its own (derived from its pid) on loopback, and every process it
starts is stopped by its pid (:class:`Processes`).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Mapping, Optional, Sequence

__all__ = [
    "Figure",
    "Processes",
    "isolate_ros",
    "machine_load",
    "percentile",
    "ProcessSampler",
    "BENCH_DOMAIN_ENV",
    "print_figure",
    "slope_per_minute",
]

#: Environment variable that pins the benchmark's DDS domain (default: from the pid).
BENCH_DOMAIN_ENV = "HLS_BENCH_DOMAIN_ID"


def isolate_ros() -> int:
    """Give this process (and its children) a DDS domain of its own on loopback.

    Must run before rclpy is imported. Returns the domain id.
    """
    # Domain ids 1..100 are valid with the default port mapping; 1 + pid % 100 is what the
    # test suite uses, shifted by 50 so that a test run and a benchmark of neighbouring
    # pids do not meet.
    domain = int(os.environ.get(BENCH_DOMAIN_ENV) or 1 + (os.getpid() + 50) % 100)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")
    return domain


def machine_load() -> str:
    """``uptime``-style load averages and the core count, to print next to the figures."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


@dataclass
class Figure:
    """One benchmark figure.

    Attributes
    ----------
    benchmark : str
        ``lockstep``, ``realtime``, ``offline`` or ``design``.
    name : str
        What was measured.
    value : float
        The figure, in ``unit``.
    unit : str
    target : str
        The issue's limit, as text (``'>= 5000'``), or ``''``.
    met : bool or None
        Whether ``value`` meets ``target`` (None without a target).
    baseline : str
        What the ratio compares against, or ``''``.
    ratio : float
        ``value / baseline value`` (NaN without a baseline).
    command : str
        The command that produced it.
    extra : dict
        Further numbers of the same measurement.
    """

    benchmark: str
    name: str
    value: float
    unit: str
    target: str = ""
    met: Optional[bool] = None
    baseline: str = ""
    ratio: float = math.nan
    command: str = ""
    extra: Dict[str, object] = field(default_factory=dict)

    def to_dict(self) -> Dict[str, object]:
        data = asdict(self)
        for key in ("value", "ratio"):
            if isinstance(data[key], float) and not math.isfinite(data[key]):
                data[key] = None
        return data


def _format_value(value: float) -> str:
    if not math.isfinite(value):
        return "n/a"
    if value == 0:
        return "0"
    magnitude = abs(value)
    if magnitude >= 1e6:
        return f"{value:.3g}"
    if magnitude >= 100:
        return f"{value:,.0f}"
    if magnitude >= 1:
        return f"{value:.2f}"
    return f"{value:.3g}"


def print_figure(figure: Figure) -> None:
    """One line per figure: value, target (met or not), fraction of its floor, ratio to the baseline."""
    parts = [f"  {figure.name:<52} {_format_value(figure.value):>12} {figure.unit}"]
    if figure.target:
        parts.append(f"target {figure.target} {figure.unit} [{'met' if figure.met else 'MISSED'}]")
    fraction = figure.extra.get("fraction_of_floor")
    if isinstance(fraction, float) and math.isfinite(fraction):
        parts.append(
            f"{fraction:.3g} of floor ({_format_value(float(figure.extra['floor_steps_per_s']))}"
            f" {figure.unit})"
        )
    if figure.baseline and math.isfinite(figure.ratio):
        parts.append(f"{figure.ratio:.3g}x {figure.baseline}")
    print("   ".join(parts), flush=True)


def figure_printer(figures: List[Figure]) -> Callable[[Figure], None]:
    """``add(figure)``: print ``figure`` as it is measured and keep it in ``figures``."""

    def add(figure: Figure) -> None:
        print_figure(figure)
        figures.append(figure)

    return add


def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile (0..100) of ``values`` (NaN when empty)."""
    import numpy as np

    if len(values) == 0:
        return math.nan
    return float(np.percentile(np.asarray(values, dtype=float), q))


def slope_per_minute(times_s: Sequence[float], values: Sequence[float]) -> float:
    """Least-squares slope of ``values`` over ``times_s``, per minute (NaN for < 3 points)."""
    import numpy as np

    if len(times_s) < 3:
        return math.nan
    slope, _ = np.polyfit(np.asarray(times_s, dtype=float), np.asarray(values, dtype=float), 1)
    return float(slope * 60.0)


class Processes:
    """Start console scripts of the venv; stop exactly those, by pid, at the end.

    Parameters
    ----------
    log_dir : Path
        One ``<name>.log`` per process.
    """

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: Dict[str, subprocess.Popen] = {}

    def start(
        self, name: str, command: Sequence[str], env: Optional[Mapping[str, Optional[str]]] = None
    ) -> subprocess.Popen:
        """Start ``command`` with this environment updated by ``env`` (None removes a key)."""
        full = dict(os.environ)
        for key, value in (env or {}).items():
            if value is None:
                full.pop(key, None)
            else:
                full[key] = value
        log = open(self.log_dir / f"{name}.log", "wb")
        proc = subprocess.Popen(
            list(command), stdout=log, stderr=subprocess.STDOUT, env=full, start_new_session=True
        )
        log.close()
        self.procs[name] = proc
        return proc

    def check_alive(self) -> None:
        """Raise RuntimeError naming a process that exited, with the end of its log."""
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise RuntimeError(f"{name} exited with code {proc.returncode}:\n{self.tail(name)}")

    def tail(self, name: str, lines: int = 12) -> str:
        try:
            text = (self.log_dir / f"{name}.log").read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])

    def stop(self, names: Optional[Iterable[str]] = None, timeout_s: float = 15.0) -> Dict[str, int]:
        """SIGINT once to each (in order), wait, SIGKILL what is still alive; exit codes."""
        names = list(self.procs) if names is None else list(names)
        for name in names:
            proc = self.procs[name]
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        codes = {}
        for name in names:
            proc = self.procs.pop(name)
            try:
                codes[name] = proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = proc.wait(5)
        return codes

    def __enter__(self) -> "Processes":
        return self

    def __exit__(self, *exc_info) -> None:
        self.stop()


class ProcessSampler:
    """CPU time and resident memory of processes from ``/proc`` (Linux).

    ``sample()`` records, per pid, the wall time, user+system CPU seconds and VmRSS [KiB].
    """

    def __init__(self, pids: Mapping[str, int]) -> None:
        self.pids = dict(pids)
        self.samples: Dict[str, List[tuple]] = {name: [] for name in self.pids}
        self._ticks = os.sysconf("SC_CLK_TCK")

    def _read(self, pid: int) -> Optional[tuple]:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return None
        fields = stat[stat.rindex(")") + 2 :].split()
        cpu_s = (int(fields[11]) + int(fields[12])) / self._ticks  # utime + stime
        rss_kib = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0)
        return cpu_s, rss_kib

    def sample(self) -> None:
        now = time.monotonic()
        for name, pid in self.pids.items():
            values = self._read(pid)
            if values is not None:
                self.samples[name].append((now, *values))

    def cpu_percent(self, name: str) -> float:
        """Mean CPU use of one process over the sampled interval [% of one core]."""
        rows = self.samples[name]
        if len(rows) < 2:
            return math.nan
        return 100.0 * (rows[-1][1] - rows[0][1]) / max(rows[-1][0] - rows[0][0], 1e-9)

    def rss_slope_kib_per_min(self, name: str, skip_s: float = 0.0) -> float:
        """RSS growth after the first ``skip_s`` seconds (start-up allocation) [KiB/min]."""
        rows = self.samples[name]
        if not rows:
            return math.nan
        t0 = rows[0][0]
        rows = [r for r in rows if r[0] - t0 >= skip_s]
        return slope_per_minute([r[0] - t0 for r in rows], [r[2] for r in rows])


def python_command(module: str, *args: str) -> List[str]:
    """``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *args]
