"""Simulated axes for the commissioning tests: plants drawn at random within ±50 % of the
suite's default axis, with or without a first resonance between 150 and 600 Hz, and the
commissioning file a user of such an axis would write (datasheet Kt and R, the rest the
default axis's guesses)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, Optional

import numpy as np
from scipy import optimize

from ballscrew_sim.plant import PlantParameters
from hls_common.axis import load_axis

#: Drawn fields and the default each is drawn around (±50 %).
DRAWN = ("plant.mass_kg", "plant.torque_constant_n_m_per_a", "plant.screw_constant_m_per_rad",
         "plant.viscous_friction_n_s_per_m", "friction.coulomb_n", "friction.stribeck_velocity_m_s")


def draw_truth(seed: int, resonance: bool) -> Dict[str, float]:
    """An axis's true values (axis-file names) and, with ``resonance``, ``resonance_hz``."""
    rng = np.random.default_rng(seed)
    default = load_axis()
    truth = {name: default[name] * rng.uniform(0.5, 1.5) for name in DRAWN}
    # Fs >= Fc: the Stribeck drop Fs - Fc is drawn around the default's 20 N as well.
    drop = (default["friction.static_n"] - default["friction.coulomb_n"]) * rng.uniform(0.5, 1.5)
    truth["friction.static_n"] = truth["friction.coulomb_n"] + drop
    if resonance:
        target_hz = rng.uniform(150.0, 600.0)
        mass = truth["plant.mass_kg"]
        motor = mass * rng.uniform(0.25, 0.5)
        damping = rng.uniform(10.0, 40.0)

        def frequency(stiffness: float) -> float:
            return _parameters(truth, True, motor, stiffness, damping).resonance_hz - target_hz

        w = 2 * math.pi * target_hz
        stiffness = optimize.brentq(frequency, 0.2 * motor * w * w, 20.0 * motor * w * w)
        truth.update({"compliance.enabled": True, "compliance.motor_mass_kg": motor,
                      "compliance.stiffness_n_per_m": stiffness,
                      "compliance.damping_n_s_per_m": damping,
                      "resonance_hz": _parameters(truth, True, motor, stiffness,
                                                  damping).resonance_hz})
    return truth


def _parameters(truth, compliant, motor=0.2, stiffness=7e5, damping=10.0) -> PlantParameters:
    return PlantParameters(
        mass_kg=truth["plant.mass_kg"], torque_constant_n_m_per_a=truth["plant.torque_constant_n_m_per_a"],
        screw_constant_m_per_rad=truth["plant.screw_constant_m_per_rad"],
        viscous_friction_n_s_per_m=truth["plant.viscous_friction_n_s_per_m"],
        static_friction_n=truth["friction.static_n"], coulomb_friction_n=truth["friction.coulomb_n"],
        stribeck_velocity_m_s=truth["friction.stribeck_velocity_m_s"], compliance_enabled=compliant,
        motor_mass_kg=motor, stiffness_n_per_m=stiffness, damping_n_s_per_m=damping)


def write_truth_axis(truth: Dict[str, float], path: Path) -> Path:
    """The true axis as an axis file (what the simulated drive simulates)."""
    fields = {name: value for name, value in truth.items() if name != "resonance_hz"}
    return load_axis().replace(fields).write(path, header="the simulated truth")


def write_commissioning_file(truth_axis: Path, truth: Dict[str, float], path: Path,
                             extra: Optional[str] = "") -> Path:
    """What the axis's user writes: the simulated drive, the datasheet Kt and R; every other
    value the default axis's guess."""
    path.write_text(
        "axis:\n"
        f"  plant: {{torque_constant_n_m_per_a: {truth['plant.torque_constant_n_m_per_a']!r}, "
        f"screw_constant_m_per_rad: {truth['plant.screw_constant_m_per_rad']!r}}}\n"
        f"  drive: {{plugin: simulated, params_file: {str(truth_axis)!r}}}\n"
        "commission:\n  clock: drive\n" + (extra or ""))
    return path
