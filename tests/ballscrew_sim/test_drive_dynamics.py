"""The simulator's optional drive dynamics: the current loop and the compliant two-mass table.

Both are off by default, and the rigid table is then integrated as before (the golden bags
replay bit for bit: tests/system/test_golden_bags.py). Here: each mode against its linear
theory, its stick/slip and end stops, and that the default parameter vector leaves them off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from ballscrew_sim import kernel
from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.plant import BallscrewPlant, PlantParameters

COMPLIANT = PlantParameters(compliance_enabled=True)


def test_both_are_off_by_default():
    p = PlantParameters().to_array()
    assert p[kernel.P_COMPLIANT] == 0.0 and p[kernel.P_CURRENT_TAU] == 0.0
    assert p[kernel.P_CURRENT_DECAY] == 0.0


def test_the_current_loop_is_a_first_order_lag():
    params = PlantParameters(current_loop_bandwidth_hz=500.0)
    plant = BallscrewPlant(params)
    currents = []
    for _ in range(40):
        plant.advance(1.0)
        currents.append(plant.state[kernel.S_DRIVE_CURRENT])
    t = np.arange(1, 41) * params.control_period_s
    np.testing.assert_allclose(currents, 1.0 - np.exp(-2 * math.pi * 500.0 * t), rtol=1e-12)
    # The commanded (saturated) current is what S_CURRENT reports, as in the ideal case.
    assert plant.applied_current_a == 1.0


def test_an_ideal_current_loop_with_compliance_applies_the_command_at_once():
    plant = BallscrewPlant(COMPLIANT)
    plant.advance(0.3)
    assert plant.state[kernel.S_DRIVE_CURRENT] == 0.3
    assert plant.motor_force_n == pytest.approx(0.3 * COMPLIANT.force_per_ampere_n_per_a, rel=1e-12)


def test_the_sliding_two_mass_table_follows_its_linear_model():
    """Sliding one way (Fs = Fc: no Stribeck term), the kernel is the exact solution of the
    linear two-mass model with the Coulomb force as a constant input."""
    params = COMPLIANT.replace(static_friction_n=80.0, coulomb_friction_n=80.0)
    a, b = params.two_mass_matrices()
    plant = BallscrewPlant(params)
    for _ in range(200):  # the stiffness winds up, the table breaks away and slides forward
        plant.advance(1.0)
    x = np.array(
        [
            plant.state[kernel.S_MOTOR_POSITION],
            plant.state[kernel.S_MOTOR_VELOCITY],
            plant.position_m,
            plant.velocity_m_s,
        ]
    )
    assert x[3] > 0.0
    u = np.array([params.force_per_ampere_n_per_a * 1.0, -params.coulomb_friction_n])
    ts = params.control_period_s
    augmented = np.zeros((6, 6))
    augmented[:4, :4], augmented[:4, 4:] = a * ts, b * ts
    step = expm(augmented)
    for _ in range(50):
        x = step[:4, :4] @ x + step[:4, 4:] @ u
        plant.advance(1.0)
    got = [
        plant.state[kernel.S_MOTOR_POSITION],
        plant.state[kernel.S_MOTOR_VELOCITY],
        plant.position_m,
        plant.velocity_m_s,
    ]
    assert plant.velocity_m_s > 0.0
    np.testing.assert_allclose(got, x, rtol=1e-9, atol=1e-15)


def test_a_sinusoidal_force_shows_the_resonance_where_the_model_has_it():
    """The table's response to a small sine around a constant slide peaks at the complex
    pole pair's natural frequency (resonance_hz), not at the rigid model's."""
    params = COMPLIANT.replace(encoder_resolution_m=0.0, static_friction_n=80.0)
    f_r = params.resonance_hz
    assert 250.0 < f_r < 350.0
    ts = params.control_period_s

    def gain(f_hz: float) -> float:
        plant = BallscrewPlant(params)
        n = 4000
        t = np.arange(n) * ts
        current = 0.6 + 0.05 * np.sin(2 * math.pi * f_hz * t)
        y = np.empty(n)
        for k in range(n):
            y[k] = plant.position_m
            plant.advance(current[k])
        tail = slice(n // 2, n)
        basis = np.column_stack(
            [
                np.sin(2 * math.pi * f_hz * t[tail]),
                np.cos(2 * math.pi * f_hz * t[tail]),
                np.ones(n // 2),
                t[tail],
            ]
        )
        coefficients = np.linalg.lstsq(basis, y[tail], rcond=None)[0]
        return math.hypot(coefficients[0], coefficients[1]) * 2 * math.pi * f_hz

    frequencies = f_r * np.array([0.6, 0.9, 1.0, 1.1, 1.6])
    velocity_gains = [gain(f) for f in frequencies]
    assert int(np.argmax(velocity_gains)) == 2
    assert velocity_gains[2] > 2.0 * velocity_gains[0]


def test_the_table_sticks_while_the_stiffness_holds_less_than_fs():
    plant = BallscrewPlant(COMPLIANT.replace(damping_n_s_per_m=200.0))
    for _ in range(2000):
        plant.advance(0.1)  # 53 N: below Fs even with the stiffness's overshoot, well damped
    assert plant.stuck and plant.position_m == COMPLIANT.initial_position_m
    deflection = plant.state[kernel.S_MOTOR_POSITION] - plant.position_m
    assert deflection == pytest.approx(
        0.1 * COMPLIANT.force_per_ampere_n_per_a / COMPLIANT.stiffness_n_per_m, rel=1e-6
    )
    assert plant.friction_n == pytest.approx(0.1 * COMPLIANT.force_per_ampere_n_per_a, rel=1e-6)


def test_the_compliant_table_stops_at_the_end_of_the_stroke():
    plant = BallscrewPlant(COMPLIANT.replace(initial_position_m=0.0995))
    for _ in range(3000):
        plant.advance(1.0)
    assert plant.position_m == COMPLIANT.travel_max_m and plant.velocity_m_s == 0.0
    assert plant.at_limit == 1 and plant.limit_hits == 1


def test_the_motor_side_must_be_lighter_than_the_whole_mass():
    with pytest.raises(PlantParameterError, match="compliance.motor_mass_kg"):
        PlantParameters(compliance_enabled=True, motor_mass_kg=0.6)
    with pytest.raises(PlantParameterError, match="compliance.enabled"):
        PlantParameters(compliance_enabled=1)
    with pytest.raises(PlantParameterError, match="plant.current_loop_bandwidth_hz"):
        PlantParameters(current_loop_bandwidth_hz=-1.0)
