"""Benchmark 3: offline closed-loop throughput, compiled against pure Python.

The fused loop ``hls_tools.closed_loop._run`` (plant measurement, controller update,
plant period of ``substeps`` sub-steps, all ``numba.njit``) is timed on a 1 mm step at
10 kHz with 10 sub-steps, and compared with the *same* function and kernels run by the
interpreter: ``_run``'s code object executed with the kernel modules replaced by their
interpreted versions (``ballscrew_sim.kernel.interpreted`` for the plant; the controller
kernels rebuilt from their ``py_func`` the same way). The figure is plant sub-steps per
wall second, controller included; the real-time factor is over 10 kHz x 10 sub-steps.
"""

from __future__ import annotations

import math
import time
import types
from pathlib import Path
from typing import List, Optional

from . import Figure, print_figure

__all__ = ["run", "interpreted_closed_loop"]

COMMAND = "python -m bench offline"


def _interpreted_module(module, interpreted_plant: bool):
    """A namespace with ``module``'s names, its njit functions replaced by Python ones."""
    if interpreted_plant:
        functions = {
            name: module.interpreted(value)
            for name, value in vars(module).items()
            if hasattr(value, "py_func") and getattr(value.py_func, "__module__", "") == module.__name__
        }
        return types.SimpleNamespace(**{**vars(module), **functions})
    namespace = dict(vars(module))
    for name, value in list(namespace.items()):
        if hasattr(value, "py_func") and getattr(value.py_func, "__module__", "") == module.__name__:
            function = value.py_func
            namespace[name] = types.FunctionType(
                function.__code__, namespace, name, function.__defaults__, function.__closure__
            )
    return types.SimpleNamespace(**namespace)


def interpreted_closed_loop():
    """``closed_loop._run`` with every kernel it calls run by the interpreter."""
    from ballscrew_sim import kernel as plant_kernel
    from hls_tools import closed_loop
    from hls_controller import kernel as controller_kernel

    namespace = dict(vars(closed_loop))
    namespace["plant_kernel"] = _interpreted_module(plant_kernel, True)
    namespace["kernel"] = _interpreted_module(controller_kernel, False)
    code = closed_loop._run.py_func.__code__
    return types.FunctionType(code, namespace, "_run_interpreted")


def _arguments(n_steps: int, moving: bool = False):
    """Arguments of ``closed_loop._run`` for ``n_steps`` periods, and the sub-steps per period.

    ``moving=False``: the 1 mm step (after its transient the table mostly sticks, and a
    stuck sub-step costs little); ``moving=True``: a 1 mm, 3 Hz sine reference with its
    velocity, which keeps the table sliding (two ``exp`` per sub-step: Stribeck and decay
    across a stop) for the slow end of the range.
    """
    import numpy as np

    from ballscrew_sim.plant import PlantParameters
    from hls_controller.gains import ControllerGains
    from hls_design.design import design_from_params
    from hls_tools.closed_loop import loop_arguments

    plant = PlantParameters.from_file()
    gains = ControllerGains.from_design(design_from_params({}), revision=1)
    reference = np.full(n_steps, plant.initial_position_m)
    velocity = np.zeros(n_steps)
    if moving:
        omega = 2.0 * np.pi * 3.0
        t = np.arange(n_steps) * plant.control_period_s
        reference += 1.0e-3 * np.sin(omega * t)
        velocity = 1.0e-3 * omega * np.cos(omega * t)
    else:
        reference[10:] += 1.0e-3
    return loop_arguments(gains, plant, reference, velocity, noise_m=np.zeros(n_steps)), plant.substeps


def _timed(function, make_args, repeats: int):
    """Best and median wall time [s] of ``function(*make_args())`` over ``repeats`` calls.

    The arguments are built outside the timing (fresh state each call). The best is the
    figure: on a shared machine the other processes only ever add time.
    """
    times = []
    args = None
    for _ in range(repeats):
        args = make_args()
        start = time.perf_counter()
        function(*args)
        times.append(time.perf_counter() - start)
    return min(times), float(sorted(times)[len(times) // 2]), args


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run benchmark 3; ``quick``: 1 s of sim time compiled, 0.05 s interpreted.

    The compiled and interpreted loops are timed in interleaved rounds (compiled, Python,
    compiled on the Python run's steps) so that a load change on the shared machine hits
    all of them; each figure is the best of its rounds.
    """
    import numpy as np

    from hls_tools.closed_loop import _run

    from . import machine_load

    compiled_steps = 10_000 if quick else 100_000
    python_steps = 500 if quick else 2_000
    rounds, compiled_repeats = (3, 5) if quick else (5, 7)
    _, substeps = _arguments(10)
    _run(*_arguments(10)[0])  # load/compile outside the timing
    interpreted = interpreted_closed_loop()
    load_before = machine_load()
    compiled_s = python_s = same_work_s = moving_s = math.inf
    compiled_median = []
    for _ in range(rounds):
        best, median, _args = _timed(_run, lambda: _arguments(compiled_steps)[0], compiled_repeats)
        compiled_s = min(compiled_s, best)
        compiled_median.append(median)
        best, _, moving_args = _timed(_run, lambda: _arguments(compiled_steps, True)[0], compiled_repeats)
        moving_s = min(moving_s, best)
        best, _, py_args = _timed(interpreted, lambda: _arguments(python_steps)[0], 1)
        python_s = min(python_s, best)
        best, _, check_args = _timed(_run, lambda: _arguments(python_steps)[0], compiled_repeats)
        same_work_s = min(same_work_s, best)
    load = machine_load()
    compiled_rate = compiled_steps * substeps / compiled_s
    python_rate = python_steps * substeps / python_s
    same_work_rate = python_steps * substeps / same_work_s
    moving_rate = compiled_steps * substeps / moving_s
    stuck = float(np.mean(moving_args.record[:, 4] == 0.0))  # column _VT: true velocity at t_k
    # Same equations: the interpreted record must match the compiled one.
    deviation = float(np.max(np.abs(check_args.record - py_args.record)))

    realtime_rate = 10_000.0 * substeps
    timing = {
        "rounds": rounds,
        "compiled_repeats_per_round": compiled_repeats,
        "load_before": load_before,
        "load_after": load,
    }
    figures = [
        Figure(
            "offline",
            "pure-Python loop (same code, interpreted)",
            python_rate,
            "substeps/s",
            command=COMMAND,
            extra={"steps": python_steps, "wall_s": python_s, **timing},
        ),
        Figure(
            "offline",
            f"fused njit, the same {python_steps} steps",
            same_work_rate,
            "substeps/s",
            baseline="pure-Python loop",
            ratio=same_work_rate / python_rate,
            command=COMMAND,
        ),
        Figure(
            "offline",
            f"fused njit closed loop, {compiled_steps} steps",
            compiled_rate,
            "substeps/s",
            target=">= 3e7",
            met=compiled_rate >= 3e7,
            baseline="pure-Python loop",
            ratio=compiled_rate / python_rate,
            command=COMMAND,
            extra={
                "steps": compiled_steps,
                "wall_s": compiled_s,
                "per_control_step_ns": compiled_s / compiled_steps * 1e9,
                "per_substep_ns": compiled_s / compiled_steps / substeps * 1e9,
                "median_of_round_medians_substeps_per_s": compiled_steps
                * substeps
                / float(np.median(compiled_median)),
                **timing,
            },
        ),
        Figure(
            "offline",
            f"  moving table (1 mm 3 Hz sine), {compiled_steps} steps",
            moving_rate,
            "substeps/s",
            baseline="pure-Python loop",
            ratio=moving_rate / python_rate,
            command=COMMAND,
            extra={
                "wall_s": moving_s,
                "fraction_of_periods_stuck": stuck,
                "per_substep_ns": moving_s / compiled_steps / substeps * 1e9,
            },
        ),
        Figure(
            "offline",
            "  real-time factor at 10 kHz x 10 sub-steps",
            compiled_rate / realtime_rate,
            "",
            target=">= 100",
            met=compiled_rate / realtime_rate >= 100,
        ),
        Figure(
            "offline",
            "  max |compiled - interpreted| over the record",
            deviation,
            "",
            extra={"note": "same equations; differences are libm rounding only"},
        ),
    ]
    print(f"  (best of {rounds} interleaved rounds; {load})")
    for figure in figures:
        print_figure(figure)
    return figures
