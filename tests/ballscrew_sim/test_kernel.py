"""The compiled plant kernel: exact linear part, stick/slip, end stops, encoder, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ballscrew_sim import kernel
from ballscrew_sim.openloop import simulate_open_loop
from ballscrew_sim.plant import BallscrewPlant, PlantParameters, new_state, noise_sequence


def run_current(params, current_a, n_periods):
    plant = BallscrewPlant(params)
    positions, velocities, frictions = [], [], []
    for _ in range(n_periods):
        plant.advance(current_a)
        positions.append(plant.position_m)
        velocities.append(plant.velocity_m_s)
        frictions.append(plant.friction_n)
    return plant, np.array(positions), np.array(velocities), np.array(frictions)


def test_new_state_layout(params):
    state = new_state(params)
    assert state.shape == (kernel.STATE_SIZE,)
    assert state[kernel.S_POSITION] == params.initial_position_m
    assert state[kernel.S_VELOCITY] == 0.0 and state[kernel.S_STEP] == 0.0
    assert new_state(params.replace(initial_position_m=0.1))[kernel.S_AT_LIMIT] == 1.0


def test_linear_part_is_exact_without_stribeck(params):
    # With Fs = Fc the sliding dynamics are linear: M v' = F - Fc - Fv v, solved exactly.
    p = params.replace(static_friction_n=80.0, coulomb_friction_n=80.0)
    current = 0.4
    _, x, v, _ = run_current(p, current, 30)
    t = np.arange(1, 31) * p.control_period_s
    tau = p.mechanical_time_constant_s
    v_inf = (p.force_per_ampere_n_per_a * current - p.coulomb_friction_n) / p.viscous_friction_n_s_per_m
    v_exact = v_inf * (1 - np.exp(-t / tau))
    x_exact = p.initial_position_m + v_inf * (t - tau * (1 - np.exp(-t / tau)))
    np.testing.assert_allclose(v, v_exact, rtol=1e-9)
    np.testing.assert_allclose(x - p.initial_position_m, x_exact - p.initial_position_m, rtol=1e-8)


def test_stribeck_sliding_against_a_tight_ode_reference(params):
    """Held-level error is first order in the sub-step: halving h halves it."""
    current = 0.4
    force = params.force_per_ampere_n_per_a * current

    def rhs(_, y):
        friction = (
            params.coulomb_friction_n
            + (params.static_friction_n - params.coulomb_friction_n)
            * math.exp(-abs(y[1]) / params.stribeck_velocity_m_s)
            + params.viscous_friction_n_s_per_m * y[1]
        )
        return [y[1], (force - friction) / params.mass_kg]

    t = np.arange(1, 51) * params.control_period_s
    reference = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, method="LSODA", rtol=1e-12, atol=1e-15).y[0]
    errors = []
    for substeps in (10, 20):
        _, x, _, _ = run_current(params.replace(substeps=substeps), current, 50)
        displacement = x - params.initial_position_m
        errors.append(np.max(np.abs(displacement[9:] - reference[9:]) / reference[9:]))
    assert errors[0] < 2e-3
    assert 0.4 < errors[1] / errors[0] < 0.6


def test_stays_stuck_while_force_within_static_friction(params):
    current = 0.999 * params.breakaway_current_a
    plant, x, v, friction = run_current(params, current, 2000)
    assert np.all(x == params.initial_position_m)
    assert np.all(v == 0.0)
    # Friction balances the applied force exactly.
    np.testing.assert_allclose(friction, params.force_per_ampere_n_per_a * current, rtol=1e-15)
    assert plant.stuck


def test_breaks_away_when_force_exceeds_static_friction(params):
    _, x, v, friction = run_current(params, 1.001 * params.breakaway_current_a, 200)
    assert x[-1] > params.initial_position_m and v[-1] > 0
    # Sliding friction follows Eq. 3 and, past the Stribeck dip, ends below Fs.
    assert friction[-1] == pytest.approx(
        kernel.tustin_friction(
            v[-1],
            params.static_friction_n,
            params.coulomb_friction_n,
            params.stribeck_velocity_m_s,
            params.viscous_friction_n_s_per_m,
        )
    )
    # A negative force breaks away the other way.
    _, x_neg, v_neg, _ = run_current(params, -1.001 * params.breakaway_current_a, 200)
    assert x_neg[-1] < params.initial_position_m and v_neg[-1] < 0


def test_slowing_down_ends_stuck_not_chattering(params):
    plant = BallscrewPlant(params)
    for _ in range(50):
        plant.advance(0.4)
    assert plant.velocity_m_s > 0.02
    # Drop to a small force (below Fc): the table decelerates, stops and stays stopped.
    small = 0.3 * params.coulomb_friction_n / params.force_per_ampere_n_per_a
    velocities = []
    for _ in range(200):
        plant.advance(small)
        velocities.append(plant.velocity_m_s)
    velocities = np.array(velocities)
    assert np.all(velocities >= 0.0)  # never reverses
    stop = int(np.argmax(velocities == 0.0))
    assert 0 < stop < 20
    assert np.all(velocities[stop:] == 0.0)
    assert plant.friction_n == pytest.approx(small * params.force_per_ampere_n_per_a)


def test_reversal_through_zero_without_sticking(params):
    plant = BallscrewPlant(params)
    for _ in range(50):
        plant.advance(0.4)
    velocities = []
    for _ in range(50):
        plant.advance(-0.4)
        velocities.append(plant.velocity_m_s)
    velocities = np.array(velocities)
    # |F| > Fs: the zero crossing is passed inside a sub-step, never resting at a period end.
    assert np.all(velocities != 0.0)
    assert velocities[-1] == pytest.approx(-0.0267, rel=1e-3)


def test_current_saturation_and_non_finite_command_holds(params):
    plant = BallscrewPlant(params)
    assert plant.advance(10.0) == params.current_limit_a
    assert plant.motor_force_n == pytest.approx(params.current_limit_a * params.force_per_ampere_n_per_a)
    assert plant.advance(-10.0) == -params.current_limit_a
    assert plant.advance(0.3) == 0.3
    for bad in (math.nan, math.inf, -math.inf):
        assert plant.advance(bad) == 0.3
    assert plant.step == 6


def test_travel_limit_stops_the_table_and_raises_the_flag(params):
    p = params.replace(initial_position_m=0.099)
    plant = BallscrewPlant(p)
    for _ in range(2000):
        plant.advance(2.0)
        assert plant.position_m <= p.travel_max_m
    assert plant.position_m == p.travel_max_m
    assert plant.velocity_m_s == 0.0
    assert plant.at_limit == 1 and plant.limit_hits == 1
    assert plant.friction_n == p.static_friction_n  # the end stop takes the rest
    # Pulled back with more than Fs it leaves the stop; flag clears, hit count stays.
    for _ in range(50):
        plant.advance(-0.4)
    assert plant.position_m < p.travel_max_m and plant.at_limit == 0 and plant.limit_hits == 1
    # The lower end behaves the same.
    low = BallscrewPlant(params.replace(initial_position_m=0.0005))
    for _ in range(500):
        low.advance(-2.0)
    assert low.position_m == params.travel_min_m and low.at_limit == -1 and low.limit_hits == 1


def test_encoder_quantisation_and_differenced_velocity(params):
    p = params.replace(initial_position_m=0.05 + 0.77e-7)  # 0.77 count rounds to 1
    plant = BallscrewPlant(p)
    position, velocity = plant.measure()
    assert position == pytest.approx(0.05 + 1e-7, abs=1e-15)
    assert velocity == 0.0  # first reading: nothing to difference
    for _ in range(100):
        plant.advance(0.4)
        plant.measure()
    before = plant.state[kernel.S_PREV_COUNT]
    plant.advance(0.4)
    position, velocity = plant.measure()
    count = round(position / p.encoder_resolution_m)
    assert abs(position - plant.position_m) <= p.encoder_resolution_m / 2 + 1e-15
    assert velocity == pytest.approx((count - before) * p.encoder_resolution_m / p.control_period_s)
    assert abs(velocity - plant.velocity_m_s) < 2 * p.encoder_resolution_m / p.control_period_s


def test_ideal_velocity_and_no_quantisation(params):
    plant = BallscrewPlant(params.replace(velocity_source="ideal", encoder_resolution_m=0.0))
    for _ in range(20):
        plant.advance(0.4)
    position, velocity = plant.measure()
    assert position == plant.position_m
    assert velocity == plant.velocity_m_s


def test_noise_one_by_one_equals_batch(params):
    p = params.replace(noise_std_m=3e-7, noise_seed=7)
    batch = noise_sequence(p, 50)
    assert np.std(batch) > 1e-7
    plant = BallscrewPlant(p.replace(encoder_resolution_m=0.0))
    stepwise = np.array([plant.measure()[0] for _ in range(50)])
    np.testing.assert_array_equal(stepwise, p.initial_position_m + batch)
    # The offline run draws the same sequence: stepwise plant == simulate_open_loop, bitwise.
    current = np.linspace(-0.3, 0.3, 300)
    offline = simulate_open_loop(p, current)
    plant = BallscrewPlant(p)
    for k, value in enumerate(current):
        position, velocity = plant.measure()
        assert position == offline["position_m"][k] and velocity == offline["velocity_m_s"][k]
        plant.advance(value)
    plant.reset()
    assert plant.measure()[0] == offline["position_m"][0]  # reset re-seeds


def test_interpreted_kernel_matches_compiled(params):
    advance_py = kernel.interpreted(kernel.advance_period)
    measure_py = kernel.interpreted(kernel.measure)
    assert not hasattr(advance_py, "py_func")
    p = params.to_array()
    compiled, python = new_state(params), new_state(params)
    for k in range(300):
        current = 0.3 * math.sin(0.05 * k) + 0.1
        assert kernel.advance_period(compiled, current, p) == advance_py(python, current, p)
        assert kernel.measure(compiled, p, 0.0) == measure_py(python, p, 0.0)
    np.testing.assert_allclose(python, compiled, rtol=1e-13, atol=1e-18)
    # numba's own py_func exists too (it calls the compiled helpers).
    assert callable(kernel.advance_period.py_func)
    with pytest.raises(TypeError):
        kernel.interpreted(math.sin)


@settings(max_examples=60, deadline=None)
@given(velocity=st.floats(-0.05, 0.05).filter(lambda v: abs(v) > 1e-9), current=st.floats(-0.13, 0.13))
def test_friction_opposes_motion_and_a_weak_force_brings_rest(velocity, current):
    """|F| < Fc: whatever the initial velocity, the table stops without reversing and stays."""
    params = PlantParameters()
    p = params.to_array()
    state = new_state(params)
    state[kernel.S_VELOCITY] = velocity
    direction = math.copysign(1.0, velocity)
    for _ in range(40):
        kernel.advance_period(state, current, p)
        v = state[kernel.S_VELOCITY]
        assert v * direction >= 0.0
        if v != 0.0:
            assert state[kernel.S_FRICTION] * v > 0.0  # friction dissipates
    assert state[kernel.S_VELOCITY] == 0.0
    assert state[kernel.S_FRICTION] == pytest.approx(current * params.force_per_ampere_n_per_a)


@settings(max_examples=40, deadline=None)
@given(currents=st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=60), start=st.floats(0.0, 0.1))
def test_never_leaves_the_travel(currents, start):
    params = PlantParameters(initial_position_m=start)
    p = params.to_array()
    state = new_state(params)
    for current in currents:
        applied = kernel.advance_period(state, current, p)
        assert abs(applied) <= params.current_limit_a
        assert params.travel_min_m <= state[kernel.S_POSITION] <= params.travel_max_m
        assert math.isfinite(state[kernel.S_VELOCITY])


def test_kernel_is_callable_from_other_njit_code(params):
    """Other packages fuse the plant into their own njit loops: that must compile and
    agree with the stepwise wrapper bit for bit."""
    import numba

    @numba.njit
    def proportional_loop(state, p, noise, gain_a_per_m, target_m, out):
        for k in range(out.shape[0]):
            position, _ = kernel.measure(state, p, noise[k])
            out[k] = kernel.advance_period(state, gain_a_per_m * (target_m - position), p)

    n = 200
    target = params.initial_position_m + 5e-5
    out = np.empty(n)
    state = new_state(params)
    proportional_loop(state, params.to_array(), noise_sequence(params, n), 3000.0, target, out)
    plant = BallscrewPlant(params)
    for k in range(n):
        position, _ = plant.measure()
        assert plant.advance(3000.0 * (target - position)) == out[k]
    np.testing.assert_array_equal(plant.state, state)
