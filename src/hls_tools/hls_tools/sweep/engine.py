"""Running a sweep's cases on Dask distributed, in chunks, as they finish.

Task graph: one task per distinct design (:func:`~hls_tools.sweep.case.case_design`; a
synthesis takes about a second, and every case of that design reuses its result), then one
task per chunk of that design's cases, depending on the design's future. A case of a 1 s
step costs a few milliseconds (the fused loop runs about 1e6 steps/s per core), and Dask's
per-task overhead is about 2 ms of scheduler and worker CPU, so cases travel in chunks of
about :data:`CHUNK_SECONDS` of work (:func:`chunks`). Each finished chunk is written as one
part of ``results.parquet`` (:mod:`hls_tools.sweep.store`) before the next is taken.

With no scheduler address a ``LocalCluster`` of ``workers`` processes, one thread each, is
started (and stopped at the end); with one, the sweep connects to that scheduler, whose
workers must import this project's packages (start them from the project's venv).
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from dataclasses import dataclass
from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    Iterator,
    List,
    Mapping,
    Optional,
    Sequence,
    TextIO,
    Tuple,
    Union,
)

from ..report import ReportOptions
from .case import (
    CONTROLLER_NODE,
    DESIGN_NODE,
    OFFLINE_GAINS_SOURCES,
    REFERENCE_NODE,
    SIM_NODE,
    CaseInputs,
    case_design,
    run_case,
)
from .errors import SweepError
from .store import ResultsStore

__all__ = [
    "CHUNK_SECONDS",
    "STEP_COST_S",
    "DesignFailure",
    "validate_case",
    "chunks",
    "stream_chunks",
    "pack_chunk",
    "unpack_chunk",
    "run_chunk",
    "design_task",
    "SweepProgress",
    "dask_client",
    "run_cases",
    "run_serial",
]

#: Work per task [s] of an estimated cost: 50 ms makes Dask's ~2 ms per task 4 %.
CHUNK_SECONDS = 0.2
#: Estimated cost of one control step of a case [s]: the fused loop (~0.7 µs on this kind of
#: machine) and the metrics; used only to size chunks.
STEP_COST_S = 1.0e-6


@dataclass(frozen=True)
class DesignFailure:
    """A design task that failed: every case of the design gets this ``error``."""

    key: str
    error: str


def validate_case(inputs: CaseInputs) -> None:
    """Refuse what the nodes would refuse, before anything runs.

    Raises
    ------
    ValueError
        (an :class:`~hls_common.errors.HlsError`) naming the node and the parameter.
    """
    from ballscrew_sim.plant import PlantParameters
    from hls_controller.controller_config import ControllerNodeConfig, ReferenceNodeConfig
    from hls_design.design import DesignSpec

    params = inputs.parameters
    try:
        spec = DesignSpec.from_params(params[DESIGN_NODE])
    except ValueError as exc:
        raise SweepError(f"{DESIGN_NODE}: {exc}") from exc
    try:
        plant = PlantParameters.from_ros_params(params[SIM_NODE], strict=True)
    except ValueError as exc:
        raise SweepError(f"{SIM_NODE}: {exc}") from exc
    try:
        controller = ControllerNodeConfig.from_params(params[CONTROLLER_NODE])
    except ValueError as exc:
        raise SweepError(f"{CONTROLLER_NODE}: {exc}") from exc
    if controller.gains_source not in OFFLINE_GAINS_SOURCES:
        raise SweepError(
            f"{CONTROLLER_NODE}.gains_source = {controller.gains_source!r} cannot "
            f"run in a sweep; use one of {', '.join(OFFLINE_GAINS_SOURCES)}"
        )
    try:
        ReferenceNodeConfig.from_params(params[REFERENCE_NODE])
    except ValueError as exc:
        raise SweepError(f"{REFERENCE_NODE}: {exc}") from exc
    periods = {
        f"{DESIGN_NODE}.sample_time": spec.sample_time,
        f"{SIM_NODE}.control_period_s": plant.control_period_s,
        f"{CONTROLLER_NODE}.control_period_s": controller.control_period_s,
    }
    reference = plant.control_period_s
    if any(abs(p - reference) > 1e-9 * reference for p in periods.values()):
        shown = ", ".join(f"{k} = {v:g} s" for k, v in periods.items())
        raise SweepError(f"the sample times differ ({shown}); sweep them together")


def chunks(
    cases: Sequence[CaseInputs], workers: int, chunk_seconds: float = CHUNK_SECONDS
) -> List[Tuple[str, List[CaseInputs]]]:
    """``[(design_key, cases)]``: each design's cases cut into chunks of about
    ``chunk_seconds`` of estimated work, but at least 4 chunks per worker when the cases
    allow it, so that no worker idles at the end."""
    by_design: Dict[str, List[CaseInputs]] = {}
    for inputs in cases:
        by_design.setdefault(inputs.design_key, []).append(inputs)
    total_s = sum(STEP_COST_S * inputs.duration_s / _period(inputs) for inputs in cases)
    target_s = min(chunk_seconds, total_s / max(4 * workers, 1)) if cases else chunk_seconds
    out: List[Tuple[str, List[CaseInputs]]] = []
    for key, group in by_design.items():
        cost_s = STEP_COST_S * group[0].duration_s / _period(group[0])
        size = max(1, int(math.ceil(target_s / max(cost_s, 1e-9))))
        out += [(key, group[i : i + size]) for i in range(0, len(group), size)]
    return out


def stream_chunks(
    cases: Iterable[CaseInputs], workers: int, total_cost_s: float, chunk_seconds: float = CHUNK_SECONDS
) -> Iterator[Tuple[str, List[CaseInputs]]]:
    """:func:`chunks` of a stream of cases: each design's cases are gathered until a chunk is
    full and then handed on, so only the unfinished chunks are held; ``total_cost_s`` (the
    estimate of all the cases' work) sizes them as :func:`chunks` does."""
    target_s = min(chunk_seconds, total_cost_s / max(4 * workers, 1))
    pending: Dict[str, List[CaseInputs]] = {}
    sizes: Dict[str, int] = {}
    for inputs in cases:
        key = inputs.design_key
        group = pending.setdefault(key, [])
        if key not in sizes:
            cost_s = STEP_COST_S * inputs.duration_s / _period(inputs)
            sizes[key] = max(1, int(math.ceil(target_s / max(cost_s, 1e-9))))
        group.append(inputs)
        if len(group) >= sizes[key]:
            yield key, pending.pop(key)
    yield from pending.items()


def _period(inputs: CaseInputs) -> float:
    return float(inputs.parameters[SIM_NODE]["control_period_s"])


def pack_chunk(cases: Sequence[CaseInputs]) -> Tuple[Dict[str, Dict[str, Any]], List[Tuple[Any, ...]]]:
    """A chunk as it travels to a worker: the first case's parameters once, and for each case
    only what differs from them (``(duration_s, {node: {param: value}}, values)``). Sending
    every case's ~120 parameters would cost more than running it."""
    base = cases[0].parameters
    deltas = []
    for inputs in cases:
        diff = {
            node: {
                k: v
                for k, v in params.items()
                if k not in base[node] or base[node][k] != v or type(base[node][k]) is not type(v)
            }
            for node, params in inputs.parameters.items()
        }
        deltas.append((inputs.duration_s, {n: d for n, d in diff.items() if d}, inputs.values))
    return base, deltas


def unpack_chunk(
    base: Mapping[str, Mapping[str, Any]], deltas: Sequence[Tuple[Any, ...]]
) -> List[CaseInputs]:
    """The cases of :func:`pack_chunk`'s output."""
    return [
        CaseInputs(
            duration, {node: {**params, **diff.get(node, {})} for node, params in base.items()}, dict(values)
        )
        for duration, diff, values in deltas
    ]


def design_task(inputs: CaseInputs) -> Any:
    """A Dask task: :func:`case_design`, or a :class:`DesignFailure` saying why not."""
    try:
        return case_design(inputs)
    except Exception as exc:  # the design's cases record the reason; the sweep goes on
        return DesignFailure(inputs.design_key, f"design failed: {exc}")


def run_chunk(design: Any, cases: Any, options: ReportOptions = ReportOptions()) -> List[Dict[str, Any]]:
    """A Dask task: the rows of ``cases`` (one design; a sequence of CaseInputs or the
    output of :func:`pack_chunk`), in order."""
    if isinstance(cases, tuple):
        cases = unpack_chunk(*cases)
    if isinstance(design, DesignFailure):
        return [_failed_row(inputs, design.error) for inputs in cases]
    cache: Dict[str, Any] = {}
    return [run_case(inputs, design, options, cache) for inputs in cases]


def _failed_row(inputs: CaseInputs, error: str) -> Dict[str, Any]:
    row: Dict[str, Any] = {"case_id": inputs.case_id, "design": None}
    row.update(inputs.values)
    row.update({"error": error, "wall_time_s": 0.0})
    return row


class SweepProgress:
    """One line of progress on ``stream``: cases done, cases/s, ETA.

    On a terminal the line is redrawn in place; otherwise a line is printed every 10 % or
    30 s, so that CI logs stay short.
    """

    def __init__(
        self, total: int, already_done: int = 0, stream: Optional[TextIO] = None, enabled: bool = True
    ) -> None:
        self.total = total
        self.done = 0
        self.already_done = already_done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_print = -math.inf
        self._last_fraction = -1.0

    @property
    def rate(self) -> float:
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def line(self) -> str:
        fraction = self.done / self.total if self.total else 1.0
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_text = "--" if not math.isfinite(eta) else f"{eta:.0f} s"
        kept = f" (+{self.already_done} from before)" if self.already_done else ""
        return (
            f"sweep: {self.done}/{self.total} cases{kept} ({100 * fraction:.1f} %), "
            f"{rate:.1f} cases/s, ETA {eta_text}"
        )

    def update(self, n: int) -> None:
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        fraction = self.done / self.total if self.total else 1.0
        if self._tty:
            self.stream.write("\r" + self.line())
            self.stream.flush()
        elif (
            fraction - self._last_fraction >= 0.1 or now - self._last_print >= 30.0 or self.done == self.total
        ):
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last_print, self._last_fraction = now, fraction

    def close(self) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def dask_client(workers: int, scheduler: Optional[str] = None) -> Iterator[Any]:
    """A Dask client of a LocalCluster of ``workers`` processes, one thread each (started
    here and stopped at the end), or of the running scheduler at ``scheduler``.

    Raises
    ------
    SweepError
        The scheduler cannot be reached.
    """
    import logging

    from distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc
    else:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_cases(
    cases: Union[Sequence[CaseInputs], Iterable[Tuple[str, List[CaseInputs]]]],
    store: ResultsStore,
    *,
    workers: int,
    scheduler: Optional[str] = None,
    progress: Optional[SweepProgress] = None,
    options: ReportOptions = ReportOptions(),
    on_chunk: Optional[Callable[[List[Dict[str, Any]]], None]] = None,
) -> Dict[str, Any]:
    """Run ``cases`` on Dask; each finished chunk becomes a part of ``store``.

    Parameters
    ----------
    cases : sequence of CaseInputs, or iterable of (design key, cases)
        The cases still to run, or their chunks as :func:`stream_chunks` yields them (a
        stream: at most four chunks per worker are in flight, and the next is taken when
        one is done, so a sweep of any size holds only those).
    store : ResultsStore
    workers : int
        Processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        ``tcp://host:port`` of a running Dask scheduler.
    progress : SweepProgress, optional
    on_chunk : callable, optional
        Called with each chunk's rows after they are written.

    Returns
    -------
    dict
        ``{"chunks": n, "designs": n, "workers": n, "wall_time_s": s}``.
    """
    from distributed import as_completed

    start = time.perf_counter()
    planned = chunks(cases, workers) if isinstance(cases, Sequence) else cases
    n_chunks = 0
    designs: Dict[str, Any] = {}
    try:
        with dask_client(workers, scheduler) as client:
            n_workers = len(client.scheduler_info().get("workers", {})) or workers
            in_flight = as_completed()

            def take(limit: int) -> None:
                while in_flight.count() > limit:
                    future = next(in_flight)
                    rows = future.result()
                    store.write(rows)
                    if progress is not None:
                        progress.update(len(rows))
                    if on_chunk is not None:
                        on_chunk(rows)
                    future.release()

            for key, group in planned:
                if key not in designs:
                    designs[key] = client.submit(design_task, group[0], key=f"design-{key}", pure=False)
                in_flight.add(client.submit(run_chunk, designs[key], pack_chunk(group), options, pure=False))
                n_chunks += 1
                take(4 * n_workers)
            take(0)
    finally:
        if progress is not None:
            progress.close()
    return {
        "chunks": n_chunks,
        "designs": len(designs),
        "workers": n_workers,
        "wall_time_s": time.perf_counter() - start,
    }


def run_serial(
    cases: Sequence[CaseInputs], options: ReportOptions = ReportOptions()
) -> Iterator[Dict[str, Any]]:
    """The same rows in this process, one case after another (no Dask): the reference a
    distributed sweep is checked and measured against."""
    designs: Dict[str, Any] = {}
    cache: Dict[str, Any] = {}
    for inputs in cases:
        design = designs.get(inputs.design_key)
        if design is None:
            design = designs[inputs.design_key] = design_task(inputs)
        if isinstance(design, DesignFailure):
            yield _failed_row(inputs, design.error)
        else:
            yield run_case(inputs, design, options, cache)
