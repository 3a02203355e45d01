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
        functions = {name: module.interpreted(value) for name, value in vars(module).items()
                     if hasattr(value, "py_func") and getattr(value.py_func, "__module__", "") ==
                     module.__name__}
        return types.SimpleNamespace(**{**vars(module), **functions})
    namespace = dict(vars(module))
    for name, value in list(namespace.items()):
        if hasattr(value, "py_func") and getattr(value.py_func, "__module__", "") == module.__name__:
            function = value.py_func
            namespace[name] = types.FunctionType(function.__code__, namespace, name,
                                                 function.__defaults__, function.__closure__)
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


def _arguments(n_steps: int):
    import numpy as np

    from ballscrew_sim.plant import PlantParameters, new_state
    from hls_controller.discrete_controller import ControllerOptions, DiscreteController
    from hls_controller.gains import ControllerGains
    from hls_design.design import design_from_params

    plant = PlantParameters.from_file()
    gains = ControllerGains.from_design(design_from_params({}), revision=1)
    options = ControllerOptions()
    controller = DiscreteController(gains, options)
    reference = np.full(n_steps, plant.initial_position_m)
    reference[10:] += 1.0e-3
    return (new_state(plant), plant.to_array(), np.zeros(n_steps), controller.state, gains.a,
            gains.b, gains.c, gains.d, controller.anti_windup_gain, options.feedforward.to_array(),
            options.current_limit_a, options.anti_windup_code, reference, np.zeros(n_steps),
            np.zeros((n_steps, 13))), plant.substeps


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run benchmark 3; ``quick``: 1 s of sim time compiled, 0.05 s interpreted."""
    import numpy as np

    from hls_tools.closed_loop import _run

    compiled_steps = 10_000 if quick else 100_000
    python_steps = 500 if quick else 2_000
    args, substeps = _arguments(compiled_steps)
    _run(*_arguments(10)[0])  # load/compile outside the timing
    start = time.perf_counter()
    _run(*args)
    compiled_s = time.perf_counter() - start
    compiled_rate = compiled_steps * substeps / compiled_s

    interpreted = interpreted_closed_loop()
    py_args, _ = _arguments(python_steps)
    start = time.perf_counter()
    interpreted(*py_args)
    python_s = time.perf_counter() - start
    python_rate = python_steps * substeps / python_s
    # Same equations: the interpreted record must match the compiled one.
    check_args, _ = _arguments(python_steps)
    start = time.perf_counter()
    _run(*check_args)
    same_work_rate = python_steps * substeps / (time.perf_counter() - start)
    deviation = float(np.max(np.abs(check_args[-1] - py_args[-1])))

    realtime_rate = 10_000.0 * substeps
    figures = [
        Figure("offline", "pure-Python loop (same code, interpreted)", python_rate, "substeps/s",
               command=COMMAND, extra={"steps": python_steps, "wall_s": python_s}),
        Figure("offline", f"fused njit, the same {python_steps} steps", same_work_rate, "substeps/s",
               baseline="pure-Python loop", ratio=same_work_rate / python_rate, command=COMMAND),
        Figure("offline", f"fused njit closed loop, {compiled_steps} steps", compiled_rate, "substeps/s", target=">= 1e7",
               met=compiled_rate >= 1e7,
               command=COMMAND, extra={"steps": compiled_steps, "wall_s": compiled_s,
                                       "per_control_step_ns": compiled_s / compiled_steps * 1e9}),
        Figure("offline", "  real-time factor at 10 kHz x 10 sub-steps", compiled_rate / realtime_rate,
               "", target=">= 100", met=compiled_rate / realtime_rate >= 100),
        Figure("offline", "  max |compiled - interpreted| over the record", deviation, "",
               extra={"note": "same equations; differences are libm rounding only"}),
    ]
    for figure in figures:
        print_figure(figure)
    return figures



