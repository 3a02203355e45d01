"""Shared inputs of the controller tests: designs from hls_design, the plant from ballscrew_sim."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_controller.pid import PidRule, pid_controller, plant_coefficients, tune_pid
from hls_controller.gains import ControllerGains
from hls_controller.runtime import ControllerRuntime
from hls_design.design import design_from_params

SAMPLE_TIME_S = 1.0e-4
R0_M = 0.05  # the plant's initial position (mid stroke)


@lru_cache(maxsize=None)
def design(preset: str = "case2"):
    """The hls_design result for a weight preset (defaults otherwise)."""
    return design_from_params({"weight.preset": preset})


def gains(preset: str = "case2") -> ControllerGains:
    return ControllerGains.from_design(design(preset), revision=1, source=preset)


def pid_gains(rule: PidRule = PidRule()) -> ControllerGains:
    b, a = plant_coefficients(0.49, 5.0e3, 0.34, 6.37e-4)
    return pid_controller(
        tune_pid(b, a, design("case2").continuous_margins.crossover_rad_s, SAMPLE_TIME_S, rule), SAMPLE_TIME_S
    )


def times(n: int) -> np.ndarray:
    return np.arange(n) * SAMPLE_TIME_S


def step_reference(n: int, size_m: float, start_s: float = 0.01) -> np.ndarray:
    t = times(n)
    return np.where(t >= start_s, R0_M + size_m, R0_M)


def ramp_reference(n: int, speed_m_s: float, start_s: float = 0.01):
    t = times(n)
    return R0_M + speed_m_s * np.clip(t - start_s, 0.0, None), np.where(t >= start_s, speed_m_s, 0.0)


def stepwise(
    runtime: ControllerRuntime,
    plant_params: PlantParameters,
    reference_m,
    reference_velocity_m_s=None,
    on_step=None,
):
    """The node path without ROS: BallscrewPlant + ControllerRuntime one step at a time."""
    plant = BallscrewPlant(plant_params)
    n = len(reference_m)
    out = {
        "command_a": np.empty(n),
        "true_position_m": np.empty(n),
        "position_m": np.empty(n),
        "reference_m": np.empty(n),
    }
    for k in range(n):
        if on_step is not None:
            on_step(k, runtime)
        runtime.set_reference(float(reference_m[k]))
        if reference_velocity_m_s is not None:
            runtime.set_reference_velocity(float(reference_velocity_m_s[k]))
        out["true_position_m"][k] = plant.position_m
        y, v = plant.measure()
        out["position_m"][k] = y
        u = runtime.step(k * SAMPLE_TIME_S, y, v)
        out["reference_m"][k] = runtime.row[1]
        out["command_a"][k] = u
        plant.advance(u)
    return out
