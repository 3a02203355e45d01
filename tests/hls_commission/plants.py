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
DRAWN = (
    "plant.mass_kg",
    "plant.torque_constant_n_m_per_a",
    "plant.screw_constant_m_per_rad",
    "plant.viscous_friction_n_s_per_m",
    "friction.coulomb_n",
    "friction.stribeck_velocity_m_s",
)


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
        truth.update(
            {
                "compliance.enabled": True,
                "compliance.motor_mass_kg": motor,
                "compliance.stiffness_n_per_m": stiffness,
                "compliance.damping_n_s_per_m": damping,
                "resonance_hz": _parameters(truth, True, motor, stiffness, damping).resonance_hz,
            }
        )
    return truth


def _parameters(truth, compliant, motor=0.2, stiffness=7e5, damping=10.0) -> PlantParameters:
    return PlantParameters(
        mass_kg=truth["plant.mass_kg"],
        torque_constant_n_m_per_a=truth["plant.torque_constant_n_m_per_a"],
        screw_constant_m_per_rad=truth["plant.screw_constant_m_per_rad"],
        viscous_friction_n_s_per_m=truth["plant.viscous_friction_n_s_per_m"],
        static_friction_n=truth["friction.static_n"],
        coulomb_friction_n=truth["friction.coulomb_n"],
        stribeck_velocity_m_s=truth["friction.stribeck_velocity_m_s"],
        compliance_enabled=compliant,
        motor_mass_kg=motor,
        stiffness_n_per_m=stiffness,
        damping_n_s_per_m=damping,
    )


def write_truth_axis(truth: Dict[str, float], path: Path) -> Path:
    """The true axis as an axis file (what the simulated drive simulates)."""
    fields = {name: value for name, value in truth.items() if name != "resonance_hz"}
    return load_axis().replace(fields).write(path, header="the simulated truth")


def write_commissioning_file(
    truth_axis: Path, truth: Dict[str, float], path: Path, extra: Optional[str] = ""
) -> Path:
    """What the axis's user writes: the simulated drive, the datasheet Kt and R; every other
    value the default axis's guess."""
    path.write_text(
        "axis:\n"
        f"  plant: {{torque_constant_n_m_per_a: {truth['plant.torque_constant_n_m_per_a']!r}, "
        f"screw_constant_m_per_rad: {truth['plant.screw_constant_m_per_rad']!r}}}\n"
        f"  drive: {{plugin: simulated, params_file: {str(truth_axis)!r}}}\n"
        "commission:\n  clock: drive\n" + (extra or "")
    )
    return path


def relative(got: float, want: float) -> float:
    """``|got / want - 1|``: the relative error of an identified value."""
    return abs(got / want - 1.0)


#: Every file ``hls commission`` leaves a user.
OUTPUT_FILES = (
    "identified.yaml",
    "design.yaml",
    "report.md",
    "friction.png",
    "frf.png",
    "loop.png",
    "twin_step.png",
    "measurements.npz",
    "identification.json",
)


def check_identification(truth: Dict[str, float], result, log) -> str:
    """The checks every identified axis passes (the issue's bounds): mass and force constant
    within 3 %, Fv within 10 %, Fs and Fc within 5 %, every output written. Returns the line
    a test prints: each identified value next to its truth."""
    assert result.status == "done", (result.message, log)
    identified = result.identified
    # mass and force constant as one gain: K/M (Kt/R from the datasheet, as the user gives it)
    want = (
        truth["plant.torque_constant_n_m_per_a"]
        / truth["plant.screw_constant_m_per_rad"]
        / truth["plant.mass_kg"]
    )
    assert relative(result.model.values["inertia_gain_m_s2_per_a"], want) < 0.03
    assert relative(identified["plant.mass_kg"], truth["plant.mass_kg"]) < 0.03
    assert (
        relative(identified["plant.viscous_friction_n_s_per_m"], truth["plant.viscous_friction_n_s_per_m"])
        < 0.10
    )
    for name in ("friction.static_n", "friction.coulomb_n"):
        assert relative(identified[name], truth[name]) < 0.05, name
    for name in OUTPUT_FILES:
        assert (result.out / name).is_file(), name
    return ", ".join(
        f"{name} {identified[name]:.5g} (truth {truth[name]:.5g})"
        for name in (
            "plant.mass_kg",
            "plant.viscous_friction_n_s_per_m",
            "friction.static_n",
            "friction.coulomb_n",
            "friction.stribeck_velocity_m_s",
        )
    )
