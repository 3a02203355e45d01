"""Open-loop runs (§2.4): what a rigid table with Eq. 3 does under constant current."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.openloop import RECORD_FIELDS, constant_current, simulate_open_loop, sinusoidal_current
from ballscrew_sim.plant import BallscrewPlant


def test_result_arrays(params):
    run = simulate_open_loop(params, constant_current(0.4, 0.01, params.control_period_s))
    assert set(run) == set(RECORD_FIELDS) | {"stuck"}
    assert all(a.shape == (100,) for a in run.values())
    np.testing.assert_allclose(run["time_s"], np.arange(100) * params.control_period_s)
    assert run["stuck"][0] and not run["stuck"][-1]


def test_constant_04_A_breaks_away_and_slides_steadily(params):
    """§2.4's 0.4 A exceeds Fs: breakaway, then steady sliding at (F - Fc)/Fv, no stick-slip."""
    run = simulate_open_loop(params, constant_current(0.4, 1.0, params.control_period_s))
    force = 0.4 * params.force_per_ampere_n_per_a
    steady = (force - params.coulomb_friction_n) / params.viscous_friction_n_s_per_m
    v = run["true_velocity_m_s"]
    assert v[-1] == pytest.approx(steady, rel=1e-9)  # exp(-v/ws) is ~e^-27 there
    assert np.count_nonzero(run["stuck"]) == 1  # only the initial sample
    assert np.all(np.diff(v[1:]) >= -1e-15)  # monotone: no periodic stick-slip
    assert run["friction_n"][-1] == pytest.approx(force, rel=1e-6)


def test_constant_current_below_breakaway_never_moves(params):
    run = simulate_open_loop(
        params, constant_current(0.95 * params.breakaway_current_a, 0.5, params.control_period_s)
    )
    assert np.all(run["stuck"])
    assert np.all(run["position_m"] == run["position_m"][0])


def test_sinusoidal_current_sticks_near_each_zero_crossing(params):
    w = 10.0
    run = simulate_open_loop(params, sinusoidal_current(0.4, w, 2 * math.pi / w * 3, params.control_period_s))
    stuck = run["stuck"]
    breakaways = np.count_nonzero(~stuck[1:] & stuck[:-1])
    assert breakaways == 6  # two per period: the force passes +-Fs twice per period
    # While stuck, the force is within +-Fs (friction balances it).
    assert np.all(np.abs(run["friction_n"][stuck]) <= params.static_friction_n)


def test_offline_run_equals_stepwise_plant_bit_for_bit(params):
    current = sinusoidal_current(0.35, 25.0, 0.3, params.control_period_s)
    current[100] = math.nan  # held, as in the node
    run = simulate_open_loop(params, current)
    plant = BallscrewPlant(params)
    for k, value in enumerate(current):
        position, velocity = plant.measure()
        assert (position, velocity) == (run["position_m"][k], run["velocity_m_s"][k])
        assert plant.position_m == run["true_position_m"][k]
        assert plant.friction_n == run["friction_n"][k]
        assert plant.advance(value) == run["applied_current_a"][k]
    assert run["applied_current_a"][100] == run["applied_current_a"][99]


def test_travel_limit_in_a_long_run(params):
    run = simulate_open_loop(params, constant_current(0.4, 2.5, params.control_period_s))
    assert run["true_position_m"].max() == params.travel_max_m
    assert run["at_limit"][-1] == 1
    assert np.all(run["true_velocity_m_s"][run["at_limit"] == 1] == 0.0)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda ts: constant_current(math.nan, 1.0, ts), "current_a"),
        (lambda ts: constant_current(0.4, -1.0, ts), "duration_s"),
        (lambda ts: sinusoidal_current(0.4, 0.0, 1.0, ts), "frequency_rad_s"),
        (lambda ts: sinusoidal_current(-0.4, 1.0, 1.0, ts), "amplitude_a"),
    ],
)
def test_profile_errors_name_the_argument(params, call, name):
    with pytest.raises(PlantParameterError) as info:
        call(params.control_period_s)
    assert info.value.parameter == name


def test_bad_current_array(params):
    with pytest.raises(PlantParameterError, match="current_a"):
        simulate_open_loop(params, np.zeros((3, 2)))
    with pytest.raises(TypeError):
        simulate_open_loop({"plant.mass_kg": 1.0}, np.zeros(3))  # type: ignore[arg-type]
