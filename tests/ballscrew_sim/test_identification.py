"""Friction identification (§2.3): recover known Tustin parameters within 5 %."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ballscrew_sim.errors import IdentificationError
from ballscrew_sim.identification import identify_friction, identify_from_run, recommended_excitation
from ballscrew_sim.openloop import simulate_open_loop, sinusoidal_current
from ballscrew_sim.plant import PlantParameters

CASES = {
    "defaults": {},
    "defaults_noisy": {"noise_std_m": 2e-7, "noise_seed": 11},
    "other_plant_noisy": {
        "static_friction_n": 130.0,
        "coulomb_friction_n": 60.0,
        "stribeck_velocity_m_s": 2.5e-3,
        "viscous_friction_n_s_per_m": 3500.0,
        "noise_std_m": 1e-7,
        "noise_seed": 3,
    },
    "shallow_stribeck": {
        "static_friction_n": 90.0,
        "coulomb_friction_n": 85.0,
        "stribeck_velocity_m_s": 5e-3,
        "noise_std_m": 1e-7,
    },
}


@functools.lru_cache(maxsize=None)
def recorded_run(truth: PlantParameters):
    excitation = recommended_excitation(truth)
    current = sinusoidal_current(
        excitation["amplitude_a"],
        excitation["frequency_rad_s"],
        excitation["duration_s"],
        truth.control_period_s,
    )
    return simulate_open_loop(truth, current)


@pytest.mark.parametrize("case", list(CASES))
def test_recovers_known_parameters_within_5_percent(case):
    truth = PlantParameters(**CASES[case])
    run = recorded_run(truth)
    # The excitation visits stick, breakaway and sliding.
    assert 0.2 < np.mean(run["stuck"]) < 0.8
    estimate = identify_from_run(run, truth)
    assert len(estimate.breakaway_forces_n) == 4
    for name, true_value in (
        ("static_n", truth.static_friction_n),
        ("coulomb_n", truth.coulomb_friction_n),
        ("viscous_n_s_per_m", truth.viscous_friction_n_s_per_m),
        ("stribeck_velocity_m_s", truth.stribeck_velocity_m_s),
    ):
        assert getattr(estimate, name) == pytest.approx(true_value, rel=0.05), name
    assert estimate.to_ros_params()["friction.static_n"] == estimate.static_n
    assert set(estimate.to_dict()) >= {"static_n", "residual_rms_n", "breakaway_forces_n"}


def test_identified_model_reproduces_the_run():
    truth = PlantParameters(noise_std_m=2e-7, noise_seed=5)
    run = recorded_run(truth)
    estimate = identify_from_run(run, truth)
    refit = truth.replace(
        static_friction_n=estimate.static_n,
        coulomb_friction_n=estimate.coulomb_n,
        viscous_friction_n_s_per_m=estimate.viscous_n_s_per_m,
        stribeck_velocity_m_s=estimate.stribeck_velocity_m_s,
        noise_std_m=0.0,
    )
    replay = simulate_open_loop(refit, run["applied_current_a"])
    excursion = np.ptp(run["true_position_m"])
    assert np.max(np.abs(replay["true_position_m"] - run["true_position_m"])) < 0.02 * excursion


def test_wrong_mass_is_not_silently_absorbed():
    """Inertia is modelled: a much wrong mass shows up in the fit residual."""
    truth = PlantParameters(noise_std_m=1e-7)
    run = recorded_run(truth)
    good = identify_from_run(run, truth, refine=False)
    bad = identify_friction(
        run["time_s"],
        run["applied_current_a"],
        run["position_m"],
        mass_kg=200 * truth.mass_kg,
        force_per_ampere_n_per_a=truth.force_per_ampere_n_per_a,
        refine=False,
    )
    assert bad.residual_rms_n > 1.5 * good.residual_rms_n


def test_equation_error_alone_is_close_and_the_refinement_closes_the_gap():
    """Where the Stribeck drop is shallow the curve fit alone misses ws; the output-error
    refinement, which simulates the same model, recovers it."""
    truth = PlantParameters(**CASES["shallow_stribeck"])
    run = recorded_run(truth)
    quick = identify_from_run(run, truth, refine=False)
    refined = identify_from_run(run, truth)
    assert quick.method == "equation error" and refined.method == "output error"
    assert refined.equation_error["stribeck_velocity_m_s"] == quick.stribeck_velocity_m_s
    quick_error = abs(quick.stribeck_velocity_m_s / truth.stribeck_velocity_m_s - 1)
    refined_error = abs(refined.stribeck_velocity_m_s / truth.stribeck_velocity_m_s - 1)
    assert refined_error < quick_error / 2
    assert refined.position_rms_m < 2 * truth.noise_std_m
    default = PlantParameters(noise_std_m=2e-7, noise_seed=11)
    assert identify_from_run(recorded_run(default), default, refine=False).static_n == pytest.approx(
        100.0, rel=0.05
    )


def test_amplitude_below_static_friction_is_reported(params):
    current = sinusoidal_current(0.9 * params.breakaway_current_a, np.pi, 4.0, params.control_period_s)
    run = simulate_open_loop(params, current)
    with pytest.raises(IdentificationError, match="no breakaway"):
        identify_from_run(run, params)


@pytest.mark.parametrize(
    "change, fragment",
    [
        (lambda t, i, y: (t, i[:-1], y), "equal lengths"),
        (lambda t, i, y: (t, np.where(np.arange(i.size) == 5, np.nan, i), y), "current_a contains NaN"),
        (lambda t, i, y: (t[:100], i[:100], y[:100]), "at least 200"),
        (lambda t, i, y: (t**1.5, i, y), "uniformly sampled"),
    ],
)
def test_bad_inputs(params, change, fragment):
    run = recorded_run(params)
    t, i, y = change(run["time_s"], run["applied_current_a"], run["position_m"])
    with pytest.raises(IdentificationError, match=fragment):
        identify_friction(
            t, i, y, mass_kg=params.mass_kg, force_per_ampere_n_per_a=params.force_per_ampere_n_per_a
        )


def test_bad_options(params):
    run = recorded_run(params)
    args = (run["time_s"], run["applied_current_a"], run["position_m"])
    with pytest.raises(IdentificationError, match="smoothing_window"):
        identify_friction(*args, mass_kg=0.49, force_per_ampere_n_per_a=534.0, smoothing_window=40)
    with pytest.raises(IdentificationError, match="mass_kg"):
        identify_friction(*args, mass_kg=-1.0, force_per_ampere_n_per_a=534.0)
