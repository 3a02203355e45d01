"""The LuGre friction model of the plant kernel, against an ODE solved here and against the
switch model it must agree with in steady sliding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_common.friction import tustin_friction


@pytest.fixture
def lugre(params) -> PlantParameters:
    return params.replace(friction_model="lugre", encoder_resolution_m=0.0)


def _run(params, current_a, n):
    plant = BallscrewPlant(params)
    x = np.empty(n)
    for k in range(n):
        plant.advance(current_a)
        x[k] = plant.position_m - params.initial_position_m
    return plant, x


def _lugre_rhs(p: PlantParameters, force_n: float):
    """Canudas de Wit et al. 1995 with the suite's Stribeck level, written out here."""

    def rhs(_, y):
        _x, v, z = y
        level = p.coulomb_friction_n + (p.static_friction_n - p.coulomb_friction_n) * math.exp(
            -abs(v) / p.stribeck_velocity_m_s
        )
        z_dot = v - p.lugre_stiffness_n_per_m * abs(v) * z / level
        friction = (
            p.lugre_stiffness_n_per_m * z
            + p.lugre_damping_n_s_per_m * z_dot
            + p.viscous_friction_n_s_per_m * v
        )
        return [v, (force_n - friction) / p.mass_kg, z_dot]

    return rhs


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # scipy's numerical Jacobian
@pytest.mark.parametrize("force_n", [60.0, 140.0])
def test_the_kernel_follows_the_lugre_ode(lugre, force_n):
    """Below Fs: pre-sliding; above: breakaway and sliding. Backward Euler with 1 us steps is
    first order: within a few percent of a tight reference over 5 ms."""
    n = 50
    t = np.arange(1, n + 1) * lugre.control_period_s
    reference = solve_ivp(
        _lugre_rhs(lugre, force_n),
        (0, t[-1]),
        [0.0, 0.0, 0.0],
        t_eval=t,
        method="Radau",
        rtol=1e-10,
        atol=1e-16,
    ).y[0]
    _, x = _run(lugre, force_n / lugre.force_per_ampere_n_per_a, n)
    scale = np.max(np.abs(reference))
    assert np.max(np.abs(x - reference)) < 0.02 * scale
    if force_n < lugre.static_friction_n:
        # Pre-sliding only: of the order of F/sigma0, nothing like sliding.
        assert (
            0.3 * force_n / lugre.lugre_stiffness_n_per_m
            < x[-1]
            < 3 * force_n / lugre.lugre_stiffness_n_per_m
        )
    else:
        assert x[-1] > 10 * force_n / lugre.lugre_stiffness_n_per_m


def test_steady_sliding_has_the_friction_of_eq_3(lugre, params):
    for force_n in (150.0, 250.0):
        current = force_n / lugre.force_per_ampere_n_per_a
        plant, _ = _run(lugre, current, 3000)
        v = plant.velocity_m_s
        assert plant.friction_n == pytest.approx(force_n, rel=1e-9)  # no acceleration left
        assert plant.friction_n == pytest.approx(
            tustin_friction(
                v,
                lugre.static_friction_n,
                lugre.coulomb_friction_n,
                lugre.stribeck_velocity_m_s,
                lugre.viscous_friction_n_s_per_m,
            ),
            rel=1e-9,
        )
        switch, _ = _run(params, current, 3000)
        assert switch.velocity_m_s == pytest.approx(v, rel=1e-6)


def test_a_force_below_the_breakaway_level_creeps_and_comes_to_rest(lugre):
    plant, x = _run(lugre, 50.0 / lugre.force_per_ampere_n_per_a, 2000)
    assert abs(plant.velocity_m_s) < 1e-12 and x[-1] < 2e-6
    assert np.all(np.diff(x) >= -1e-15)  # it never slides back


def test_the_friction_model_is_checked_by_name(params):
    with pytest.raises(PlantParameterError, match=r"friction.model: must be one of switch\|lugre"):
        params.replace(friction_model="dahl")
    with pytest.raises(PlantParameterError, match="friction.lugre_stiffness_n_per_m: must be > 0"):
        params.replace(lugre_stiffness_n_per_m=0.0)
    assert PlantParameters.from_ros_params({"friction.model": "lugre"}).friction_model == "lugre"
