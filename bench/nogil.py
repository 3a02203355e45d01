"""Benchmark: what moving the 10 kHz period off the interpreter would buy (issue 15's lever).

In the composed drive graph (``bench drive``) the loop's thread needs the interpreter to wake
and to run its period, and waits for it while the executor thread runs Python: a
``loop_samples`` publish costs that thread 520-570 us of CPU ten times a second (profile in
the README). Here the period of the Case 2 loop, the kernels the node runs (ballscrew_sim's
``measure`` and ``advance_period``, hls_controller's controller step: one step of
:func:`hls_tools.closed_loop.simulate_closed_loop`'s compiled loop), runs at 10 kHz under
SCHED_FIFO in two forms:

* **Python loop**, the form of :class:`~hls_controller.realtime_loop.RealtimeLoop`: it sleeps
  to each due time (``time.sleep``, then spins) and calls the compiled period from Python;
* **compiled loop**: one numba function, ``nogil``, waits for each due time itself
  (``clock_nanosleep`` with ``TIMER_ABSTIME``: :mod:`hls_common.compiled_clock`, which the
  controller's compiled periods use) and runs the period: it never takes the interpreter;

each alone (its floor) and beside a thread that holds the interpreter as the graph's
executor does: :data:`HOLD_S` of Python :data:`HOLDS_PER_S` times a second. Figures: missed
periods (skipped, or computed after the next was due) and reaction latency p50/p99 (from the
due time to the period's command). The lever in isolation; the product's
loop has it (``hls_controller.compiled_loop``, ``drive.compiled``), which ``bench drive``
measures in the node.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from . import Figure, percentile, print_figure

__all__ = ["run"]

COMMAND = "python -m bench nogil"
PERIOD_S = 1.0e-4
FIFO_PRIORITY = 50
#: The interpreter held by the other thread: for this long [s], this many times a second.
HOLD_S = 500e-6
HOLDS_PER_S = 10
#: The reference steps by this much [m] a tenth of the way into the run.
STEP_M = 1.0e-4
MISSED_TARGET = 0.1  # % of periods (the drive loop's goal)
LATENCY_TARGET_US = 50.0


def _kernels():
    """The compiled loop (numba, built on first use: the bench imports numba only here)."""
    from numba import njit

    from hls_common.compiled_clock import monotonic_ns, sleep_until_ns
    from hls_tools.closed_loop import _run as period_kernel

    @njit(nogil=True)
    def compiled_loop(start_ns, period_ns, loop, reaction_ns):
        (
            plant_state,
            p,
            noise,
            x,
            a,
            b,
            c,
            d,
            l_aw,
            ff,
            limit,
            anti_windup,
            hybrid,
            reference,
            velocity,
            record,
            controller_soft,
            drive_soft,
        ) = loop
        for k in range(reference.shape[0]):
            due = start_ns + k * period_ns
            sleep_until_ns(due)
            if monotonic_ns() >= due + period_ns:
                reaction_ns[k] = -1  # woke after the next period was due: skipped
                continue
            period_kernel(
                plant_state,
                p,
                noise[k : k + 1],
                x,
                a,
                b,
                c,
                d,
                l_aw,
                ff,
                limit,
                anti_windup,
                hybrid,
                reference[k : k + 1],
                velocity[k : k + 1],
                record[k : k + 1],
                controller_soft,
                drive_soft,
            )
            reaction_ns[k] = monotonic_ns() - due

    return period_kernel, compiled_loop


def _loop_arrays(n: int):
    """The arguments of one run of the Case 2 loop, as ``closed_loop`` builds them."""
    from ballscrew_sim.plant import PlantParameters
    from hls_controller.gains import ControllerGains
    from hls_design.design import design_from_params
    from hls_tools.closed_loop import loop_arguments

    gains = ControllerGains.from_design(design_from_params({"weight.preset": "case2"}), revision=1)
    plant = PlantParameters.from_file(None).replace(control_period_s=gains.sample_time_s)
    reference = np.full(n, plant.initial_position_m)
    reference[n // 10 :] += STEP_M
    return loop_arguments(gains, plant, reference)


def _python_loop(period_kernel, start_ns: int, period_ns: int, loop, reaction_ns) -> None:
    (
        plant_state,
        p,
        noise,
        x,
        a,
        b,
        c,
        d,
        l_aw,
        ff,
        limit,
        anti_windup,
        hybrid,
        reference,
        velocity,
        record,
        controller_soft,
        drive_soft,
    ) = loop
    clock, sleep = time.monotonic_ns, time.sleep
    for k in range(reference.shape[0]):
        due = start_ns + k * period_ns
        remaining = due - clock()
        if remaining > 0:
            sleep(remaining * 1e-9)
        while clock() < due:
            pass
        if clock() >= due + period_ns:
            reaction_ns[k] = -1
            continue
        period_kernel(
            plant_state,
            p,
            noise[k : k + 1],
            x,
            a,
            b,
            c,
            d,
            l_aw,
            ff,
            limit,
            anti_windup,
            hybrid,
            reference[k : k + 1],
            velocity[k : k + 1],
            record[k : k + 1],
            controller_soft,
            drive_soft,
        )
        reaction_ns[k] = clock() - due


def _hold_interpreter(until: threading.Event) -> int:
    """Hold the interpreter for HOLD_S, HOLDS_PER_S times a second, until ``until``; the count."""
    holds = 0
    while not until.is_set():
        start = time.perf_counter()
        while time.perf_counter() - start < HOLD_S:
            pass
        holds += 1
        until.wait(1.0 / HOLDS_PER_S)
    return holds


def _one_run(form: str, hold: bool, n: int) -> np.ndarray:
    """Reaction latencies [ns] of ``n`` periods (-1: skipped)."""
    period_kernel, compiled_loop = _kernels()
    loop = _loop_arrays(n)
    reaction_ns = np.zeros(n, dtype=np.int64)
    period_ns = int(round(PERIOD_S * 1e9))
    warm = _loop_arrays(10)  # compile (or load) both paths before the timed run
    compiled_loop(time.monotonic_ns() + 1_000_000, period_ns, warm, np.zeros(10, np.int64))
    _python_loop(
        period_kernel, time.monotonic_ns() + 1_000_000, period_ns, _loop_arrays(10), np.zeros(10, np.int64)
    )

    def body() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
        except PermissionError:
            pass  # normal scheduling: the figures say less, the comparison still holds
        start = time.monotonic_ns() + 2_000_000
        if form == "compiled":
            compiled_loop(start, period_ns, loop, reaction_ns)
        else:
            _python_loop(period_kernel, start, period_ns, loop, reaction_ns)

    done = threading.Event()
    thread = threading.Thread(target=lambda: (body(), done.set()), name=f"{form}_loop")
    thread.start()
    if hold:
        _hold_interpreter(done)
    thread.join()
    return reaction_ns


def _figures(label: str, reaction_ns: np.ndarray, floor: Optional[Dict[str, float]]) -> List[Figure]:
    ran = reaction_ns[reaction_ns >= 0] / 1e3
    skipped = int((reaction_ns < 0).sum())
    late = int((ran > PERIOD_S * 1e6).sum())
    missed = 100.0 * (skipped + late) / reaction_ns.size
    p99 = percentile(ran, 99)
    extra = {"periods": int(reaction_ns.size), "skipped": skipped, "late": late}
    return [
        Figure(
            "nogil",
            f"[{label}] missed periods",
            missed,
            "%",
            target=f"<= {MISSED_TARGET:g}",
            met=missed <= MISSED_TARGET,
            baseline="its floor (no interpreter held)" if floor else "",
            ratio=missed / floor["missed"] if floor and floor["missed"] else math.nan,
            command=COMMAND,
            extra=extra,
        ),
        Figure("nogil", f"[{label}] reaction latency p50", percentile(ran, 50), "us", command=COMMAND),
        Figure(
            "nogil",
            f"[{label}] reaction latency p99",
            p99,
            "us",
            target=f"<= {LATENCY_TARGET_US:g}",
            met=p99 <= LATENCY_TARGET_US,
            baseline="its floor p99" if floor else "",
            ratio=p99 / floor["p99"] if floor and floor["p99"] else math.nan,
            command=COMMAND,
        ),
    ]


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Both forms, each alone and beside the held interpreter (``duration_s`` each)."""
    duration_s = 10.0 if quick else 30.0
    n = int(round(duration_s / PERIOD_S))
    print(
        f"nogil: the Case 2 period at 10 kHz, SCHED_FIFO {FIFO_PRIORITY}, {duration_s:g} s per "
        f"variant; the interpreter held {HOLD_S * 1e6:g} us {HOLDS_PER_S} times a second",
        flush=True,
    )
    figures: List[Figure] = []
    latencies: Dict[str, np.ndarray] = {}
    for form in ("python", "compiled"):
        floor = None
        for hold in (False, True):
            label = f"{form} loop{', interpreter held' if hold else ', alone'}"
            reaction_ns = _one_run(form, hold, n)
            latencies[label] = reaction_ns
            rows = _figures(label, reaction_ns, floor)
            if floor is None:
                floor = {"missed": rows[0].value, "p99": rows[2].value}
            for figure in rows:
                print_figure(figure)
            figures += rows
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        _plot(latencies, Path(out_dir) / "nogil_10khz.png")
    return figures


def _plot(latencies: Dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    bins = np.logspace(0, 4, 120)
    for label, reaction_ns in latencies.items():
        ran = reaction_ns[reaction_ns >= 0] / 1e3
        axes[0].hist(ran, bins=bins, histtype="step", label=label)
        seconds = np.arange(reaction_ns.size) * PERIOD_S
        missed = (reaction_ns < 0) | (reaction_ns > PERIOD_S * 1e9)
        per_second = np.bincount(seconds.astype(int), weights=missed.astype(float))
        axes[1].plot(np.arange(per_second.size), per_second, marker=".", label=label)
    axes[0].set(
        xscale="log",
        yscale="log",
        xlabel="reaction latency [us]",
        ylabel="periods",
        title="reaction latency (due time to command)",
    )
    axes[0].axvline(PERIOD_S * 1e6, color="k", lw=0.8, ls="--")
    axes[1].set(
        xlabel="time [s]",
        ylabel="missed periods per second",
        title=f"missed periods (goal <= {MISSED_TARGET:g} % = {MISSED_TARGET / 100 / PERIOD_S:g}/s)",
    )
    axes[1].axhline(MISSED_TARGET / 100 / PERIOD_S, color="k", lw=0.8, ls="--")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[1].legend(fontsize=8)
    figure.suptitle("The 10 kHz Case 2 period: in Python, and compiled off the interpreter")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    print(f"  wrote {path}", flush=True)
