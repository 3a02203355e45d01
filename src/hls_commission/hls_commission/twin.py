"""A step of the designed controller on a drive: the identified axis's twin, or the axis itself.

The controller is the suite's own runtime (:class:`hls_controller.runtime.ControllerRuntime`
with the design's discrete gains, the node's anti-windup), stepped by the drive's periods
through the :class:`~hls_controller.drive.Drive` interface, with the reference a step of
``amplitude_m`` at 10 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict

import numpy as np

from hls_controller.discrete_controller import ControllerOptions
from hls_controller.drive import Drive
from hls_controller.gains import gains_from_params
from hls_controller.hybrid_integrator import HybridIntegrator
from hls_controller.runtime import ControllerRuntime
from hls_design.design import DesignResult

__all__ = ["SETTLE_BAND_M", "StepResponse", "step_response"]

_STEP_AT_S = 0.01
#: The band a step settles into [m]: the suite's precision target, ±1 µm.
SETTLE_BAND_M = 1e-6


@dataclass(frozen=True)
class StepResponse:
    """The step: per period time [s], position [m], reference [m] and current [A]."""

    time_s: np.ndarray
    position_m: np.ndarray
    reference_m: np.ndarray
    command_a: np.ndarray

    @property
    def error_m(self) -> np.ndarray:
        return self.reference_m - self.position_m

    def metrics(self) -> Dict[str, float]:
        """Overshoot [%], the time into ±1 µm for good [s] (NaN: never), final error [m], the
        largest error over the last fifth of the run [m] (how well it holds)."""
        after = self.time_s >= _STEP_AT_S
        start = self.reference_m[0]
        amplitude = self.reference_m[-1] - start
        travel = (self.position_m[after] - start) / amplitude
        outside = np.flatnonzero(np.abs(self.error_m[after]) > SETTLE_BAND_M)
        times = self.time_s[after]
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] == times.size - 1:
            settle = math.nan
        else:
            settle = float(times[outside[-1] + 1] - _STEP_AT_S)
        return {
            "overshoot_pct": float(max(0.0, 100.0 * (travel.max() - 1.0))),
            "settling_time_1um_s": settle,
            "final_error_m": float(self.error_m[-1]),
            "held_error_m": float(np.max(np.abs(self.error_m[-max(1, self.error_m.size // 5) :]))),
            "peak_current_a": float(np.max(np.abs(self.command_a))),
        }


def step_response(
    drive: Drive,
    result: DesignResult,
    amplitude_m: float,
    duration_s: float,
    current_limit_a: float,
    travel_m: tuple,
    hybrid: HybridIntegrator = HybridIntegrator(),
) -> StepResponse:
    """Run the step on ``drive`` (enabled for it, disabled after, whatever happens), the
    controller with the hybrid integrator ``hybrid`` (off by default)."""
    period_s = drive.control_period_s
    runtime = ControllerRuntime(
        ControllerOptions(current_limit_a=current_limit_a, hybrid_integrator=hybrid),
        travel_min_m=travel_m[0],
        travel_max_m=travel_m[1],
        control_period_s=period_s,
    )
    runtime.set_gains(gains_from_params(result.served_parameters(), source="commission"))
    n = int(round(duration_s / period_s))
    step_period = int(round(_STEP_AT_S / period_s))
    position = np.empty(n)
    reference = np.empty(n)
    command = np.empty(n)
    drive.enable()
    try:
        start = None
        for k in range(n):
            y, v = drive.read(k)
            if start is None:
                start = y
                runtime.set_reference(start)
            if k == step_period:
                runtime.set_reference(start + amplitude_m)
            u = runtime.step(k * period_s, y, v)
            drive.write(u)
            position[k], command[k] = y, u
            reference[k] = start + (amplitude_m if k >= step_period else 0.0)
    finally:
        drive.hold()
        drive.disable()
    return StepResponse(np.arange(n) * period_s, position, reference, command)
