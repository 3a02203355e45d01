"""Benchmark: ``hls sweep`` throughput on Dask against the bare fused loop, in the same run.

A step sweep of 2,000 cases (one design; Fs, Fc on a grid, the mass drawn) is run:

* **bare fused loop**: ``simulate_closed_loop`` of each case in this process, with gains,
  plant and reference prepared beforehand: the floor of what a case costs;
* **serial cases**: :func:`hls_tools.sweep.engine.run_serial`, everything a row needs (the
  reference, the loop, the report's metrics, the ν-gap), in this process, no Dask;
* **Dask, 1 and 2 workers**: :func:`hls_tools.sweep.engine.run_cases` on a LocalCluster
  started and warmed up beforehand (imports and compiled kernels loaded), results written
  to Parquet as in ``hls sweep``; the design task is inside the timed run.

Figures: cases/s of each, the 2-worker scaling efficiency ``rate2 / (2 rate1)``, the
per-case overhead of a worker's case against the bare loop and against the serial case, and
how that overhead splits: the wall time a worker spends outside its cases (Dask's own
scheduling, transfer, the Parquet writes, the start) and how much slower the same case runs
inside a worker process than in this one.
"""

from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path
from typing import List, Optional

from . import Figure, print_figure

__all__ = ["run"]

COMMAND = "python -m bench sweep"


def _spec(samples: int):
    from hls_tools.sweep.spec import parse_spec

    return parse_spec(
        {
            "base": {"case": "case2", "scenario": "step"},
            "grid": {
                "ballscrew_sim.friction.static_n": [90.0, 110.0, 130.0, 150.0, 170.0],
                "ballscrew_sim.friction.coulomb_n": [60.0, 70.0, 80.0, 90.0],
            },
            "random": {"samples": samples, "seed": 0, "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]}},
        },
        "bench",
    )


def _bare_loop_s(cases) -> float:
    """Seconds per case of the fused loop alone (inputs prepared outside the timing)."""
    from hls_tools.closed_loop import simulate_closed_loop
    from hls_tools.sweep.case import (
        _controller_config,
        _reference_config,
        case_design,
        lockstep_reference,
        n_steps,
        plant_parameters,
    )

    from hls_controller.discrete_controller import DiscreteController

    design = case_design(cases[0])
    gain = DiscreteController(design.gains, _controller_config(cases[0]).options).anti_windup_gain
    prepared = []
    for inputs in cases:
        plant = plant_parameters(inputs)
        controller = _controller_config(inputs)
        r, rv = lockstep_reference(
            _reference_config(inputs), controller, n_steps(inputs, plant), plant.control_period_s
        )
        prepared.append((plant, r, rv, controller.options))
    simulate_closed_loop(design.gains, *prepared[0][:3], prepared[0][3])  # compiled
    start = time.perf_counter()
    for plant, r, rv, options in prepared:
        simulate_closed_loop(design.gains, plant, r, rv, options, anti_windup_gain=gain)
    return (time.perf_counter() - start) / len(prepared)


def _dask_rate(cases, spec, workers: int, directory: Path) -> float:
    from distributed import LocalCluster

    from hls_tools.sweep.engine import run_cases
    from hls_tools.sweep.store import ResultsStore, row_schema

    swept = {k: [c.values[k] for c in cases] for k in spec.swept_keys}
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    try:
        # Warm-up: imports and the compiled kernels in every worker, not in the timing.
        run_cases(
            cases[: 4 * workers],
            ResultsStore(directory / f"warm{workers}", row_schema(swept)),
            workers=workers,
            scheduler=cluster.scheduler_address,
        )
        store = ResultsStore(directory / f"run{workers}", row_schema(swept))
        start = time.perf_counter()
        run_cases(cases, store, workers=workers, scheduler=cluster.scheduler_address)
        wall = time.perf_counter() - start
        table = store.read()
        assert table.num_rows == len(cases)
        in_cases = sum(table.column("wall_time_s").to_pylist())
    finally:
        cluster.close()
    return len(cases) / wall, in_cases / (wall * workers)


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    from hls_bringup.sweep import base_parameters_for
    from hls_tools.sweep.engine import run_serial, validate_case
    from hls_tools.sweep.spec import expand

    samples = 10 if quick else 100  # 20 grid points x samples
    spec = _spec(samples)
    cases = expand(spec, base_parameters_for([]), validate_case)
    n = len(cases)
    print(f"   {n} step cases of 1 s (10,000 control steps each), one design", flush=True)
    bare_s = _bare_loop_s(cases[: min(n, 400)])
    subset = cases[: min(n, 400)]
    list(run_serial(subset[:2]))  # compiled, design made
    start = time.perf_counter()
    rows = list(run_serial(subset))
    serial_s = (time.perf_counter() - start) / len(subset)
    assert all(r["error"] is None for r in rows), rows[0]["error"]
    with tempfile.TemporaryDirectory() as tmp:
        rate1, busy1 = _dask_rate(cases, spec, 1, Path(tmp))
        rate2, busy2 = _dask_rate(cases, spec, 2, Path(tmp))
    efficiency = rate2 / (2.0 * rate1)
    worker_case_s = 1.0 / rate1
    figures = [
        Figure(
            "sweep",
            "bare fused loop (1 core, in process)",
            1.0 / bare_s,
            "cases/s",
            command=COMMAND,
            extra={"seconds_per_case": bare_s},
        ),
        Figure(
            "sweep",
            "serial cases: loop + metrics + nu-gap (1 core)",
            1.0 / serial_s,
            "cases/s",
            baseline="of the bare fused loop",
            ratio=bare_s / serial_s,
            command=COMMAND,
            extra={"seconds_per_case": serial_s},
        ),
        Figure(
            "sweep",
            "Dask, 1 worker",
            rate1,
            "cases/s",
            baseline="of serial cases",
            ratio=rate1 * serial_s,
            command=COMMAND,
            extra={"cases": n},
        ),
        Figure(
            "sweep",
            "Dask, 2 workers",
            rate2,
            "cases/s",
            target=">= 200",
            met=rate2 >= 200,
            baseline="of the 1-worker rate",
            ratio=rate2 / rate1,
            command=COMMAND,
            extra={"cases": n},
        ),
        Figure(
            "sweep",
            "scaling efficiency, 2 workers",
            100.0 * efficiency,
            "%",
            target=">= 80",
            met=efficiency >= 0.8,
            command=COMMAND,
        ),
        Figure(
            "sweep",
            "Dask's own share of a worker's wall time, 1 worker",
            100.0 * (1.0 - busy1),
            "%",
            target="<= 10",
            met=1.0 - busy1 <= 0.10,
            command=COMMAND,
            extra={
                "two_workers_pct": 100.0 * (1.0 - busy2),
                "note": "wall time not spent inside the cases: scheduling, transfer, Parquet writes, start",
            },
        ),
        Figure(
            "sweep",
            "a case inside a worker vs in process",
            100.0 * (busy1 * worker_case_s / serial_s - 1.0),
            "%",
            command=COMMAND,
        ),
        Figure(
            "sweep",
            "per-case overhead of Dask vs serial cases",
            100.0 * (worker_case_s / serial_s - 1.0),
            "%",
            target="<= 10",
            met=worker_case_s / serial_s - 1.0 <= 0.10,
            command=COMMAND,
        ),
        Figure(
            "sweep",
            "per-case overhead vs the bare fused loop",
            100.0 * (worker_case_s / bare_s - 1.0),
            "%",
            target="<= 10",
            met=worker_case_s / bare_s - 1.0 <= 0.10,
            command=COMMAND,
            extra={"metrics_and_nu_gap_s": serial_s - bare_s, "dask_s": worker_case_s - serial_s},
        ),
    ]
    for figure in figures:
        print_figure(figure)
    return figures
