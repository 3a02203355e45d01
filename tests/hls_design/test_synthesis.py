"""McFarlane–Glover synthesis: Riccati equations, LQ equivalence, gamma_min, Eq. 7 identity."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from hls_design.analysis import frequency_response, hinf_norm, loop_interconnection, ncf_margin
from hls_design.synthesis import ncf_synthesis, riccati_residual_x, riccati_residual_z

PRESETS = ("case2", "eq9", "case1")


def abcd(system):
    return (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))


@pytest.mark.parametrize("preset", PRESETS)
def test_riccati_residuals_are_near_zero(designs, preset):
    syn = designs[preset].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    x, z = syn.x, syn.z
    # Eq. 10 and Eq. 11 written out (D = 0 for the ball screw), relative to their terms.
    eq10 = a.T @ x + x @ a - x @ b @ b.T @ x + c.T @ c
    eq11 = a @ z + z @ a.T - z @ c.T @ c @ z + b @ b.T
    assert np.linalg.norm(eq10) / np.linalg.norm(c.T @ c) < 1e-9
    assert np.linalg.norm(eq11) / np.linalg.norm(b @ b.T) < 1e-9
    assert max(syn.riccati_residuals()) < 1e-10
    # Stabilising, symmetric, positive semi-definite solutions.
    assert np.max(np.linalg.eigvals(a - b @ b.T @ x).real) < 0
    assert np.max(np.linalg.eigvals(a - z @ c.T @ c).real) < 0
    for solution in (x, z):
        np.testing.assert_allclose(solution, solution.T, rtol=0, atol=1e-12 * np.abs(solution).max())
        assert np.min(np.linalg.eigvalsh(solution)) > -1e-9 * np.abs(solution).max()


@pytest.mark.parametrize("preset", PRESETS)
def test_riccati_solutions_match_an_independent_solver(designs, preset):
    syn = designs[preset].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    x_slicot, _, _ = ct.care(a, b, c.T @ c)  # SLICOT SB02MD, not scipy
    z_slicot, _, _ = ct.care(a.T, c.T, b @ b.T)
    # SB02MD does not balance; for case1 its own X residual is ~2e-6, hence rtol 1e-4.
    np.testing.assert_allclose(syn.x, x_slicot, rtol=1e-4, atol=1e-9 * np.abs(x_slicot).max())
    np.testing.assert_allclose(syn.z, z_slicot, rtol=1e-4, atol=1e-9 * np.abs(z_slicot).max())


@pytest.mark.parametrize("preset", PRESETS)
def test_state_feedback_is_the_lq_gain_for_q_equal_cdt_cd(designs, preset):
    """Eq. 14-16: F = -Bd' X minimises J = ∫ x_d' Cd' Cd x_d + u' u."""
    syn = designs[preset].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    k_lq, _, _ = ct.lqr(a, b, c.T @ c, np.eye(b.shape[1]))
    np.testing.assert_allclose(syn.f, -k_lq, rtol=1e-4)

    def cost_matrix(gain):
        closed = a + b @ gain
        return solve_continuous_lyapunov(closed.T, -(c.T @ c + gain.T @ gain))

    # The value function of u = F x is X itself ...
    np.testing.assert_allclose(cost_matrix(syn.f), syn.x, rtol=1e-6, atol=1e-8 * np.abs(syn.x).max())
    # ... and every nearby stabilising gain costs more.
    rng = np.random.default_rng(0)
    base = np.trace(cost_matrix(syn.f))
    for _ in range(5):
        perturbed = syn.f * (1 + 0.05 * rng.normal(size=syn.f.shape))
        if np.max(np.linalg.eigvals(a + b @ perturbed).real) < 0:
            assert np.trace(cost_matrix(perturbed)) > base


def test_gamma_min_equals_the_hankel_norm_formula(designs):
    # b_opt = sqrt(1 - ||[N M]||_H^2) for the normalised left coprime factors of Ps.
    syn = designs["case2"].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    p = c.shape[0]
    h = -syn.z @ c.T
    factors = ct.ss(a + h @ c, np.hstack([b, h]), c, np.hstack([np.zeros((p, b.shape[1])), np.eye(p)]))
    hankel = float(np.max(ct.hsvd(factors)))
    assert syn.gamma_min == pytest.approx(1.0 / np.sqrt(1.0 - hankel**2), rel=1e-8)


def test_gamma_min_equals_the_optimum_of_the_four_block_problem(designs):
    # General H-infinity synthesis (SLICOT SB10AD, gamma iteration) on the four-block
    # problem [w1; w2] -> [y; u] with y = Ps (u + w2) + w1 finds the same optimum.
    syn = designs["case2"].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    n, p, m = a.shape[0], c.shape[0], b.shape[1]
    generalised = ct.ss(
        a,
        np.hstack([np.zeros((n, p)), b, b]),
        np.vstack([c, np.zeros((m, n)), c]),
        np.block(
            [
                [np.eye(p), np.zeros((p, m)), np.zeros((p, m))],
                [np.zeros((m, p)), np.zeros((m, m)), np.eye(m)],
                [np.eye(p), np.zeros((p, m)), np.zeros((p, m))],
            ]
        ),
    )
    _, _, gamma_opt, _ = ct.hinfsyn(generalised, p, m)
    assert gamma_opt == pytest.approx(syn.gamma_min, rel=1e-6)


@pytest.mark.parametrize("preset", PRESETS)
def test_ncf_margin_identity_eq7(designs, preset):
    """What holds: 1/γ <= b(Ps, C∞) <= 1/γ_min, and b -> 1/γ as γ -> γ_min.

    The central controller's four-block norm is *at most* γ; at gamma_factor 1.1 it is
    within 1 % of γ (0.2 % for case2), not equal to it.
    """
    result = designs[preset]
    syn = result.synthesis
    b = result.ncf_margin
    assert 1.0 / syn.gamma <= b * (1 + 1e-9)
    assert b <= 1.0 / syn.gamma_min * (1 + 1e-9)
    assert b * syn.gamma == pytest.approx(1.0, abs=0.01)
    # Independent evaluation of the norm on a dense grid (a lower bound of the sup).
    loop = loop_interconnection(syn.shaped_plant, syn.controller, +1)
    omega = np.logspace(-4, 7, 4000)
    grid_peak = max(np.linalg.svd(frequency_response(loop, omega), compute_uv=False)[:, 0])
    assert grid_peak <= 1.0 / b * (1 + 1e-8)
    assert grid_peak == pytest.approx(1.0 / b, rel=1e-3)


def test_ncf_margin_tends_to_one_over_gamma_near_the_optimum_and_not_far_from_it(designs):
    shaped = designs["case2"].synthesis.shaped_plant
    near = ncf_synthesis(shaped, 1.0001)
    assert ncf_margin(shaped, near.controller) * near.gamma == pytest.approx(1.0, abs=1e-4)
    far = ncf_synthesis(shaped, 2.0)
    # Far from the optimum the bound is loose: the margin is much better than 1/γ.
    assert ncf_margin(shaped, far.controller) > 1.2 / far.gamma


@pytest.mark.parametrize("preset", PRESETS)
def test_observer_form_eq12_13_is_the_same_controller(designs, preset):
    syn = designs[preset].synthesis
    a, b, c, _ = abcd(syn.shaped_plant)
    observer = syn.observer_form()
    omega = np.logspace(-2, 6, 200)
    np.testing.assert_allclose(
        frequency_response(observer, omega), -frequency_response(syn.controller, omega), rtol=1e-8
    )
    # Separation structure: LQ state feedback and a stable estimator.
    assert np.max(np.linalg.eigvals(a + b @ syn.f).real) < 0
    assert np.max(np.linalg.eigvals(a + syn.h @ c).real) < 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_general_form_with_feedthrough(seed):
    """D ≠ 0 (Eq. 4–6 with R = I + DDᵀ, S = I + DᵀD) on random shaped plants."""
    rng = np.random.default_rng(seed)
    n, p, m = 3, 2, 1
    shaped = ct.ss(
        rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))
    )
    syn = ncf_synthesis(shaped, 1.1)
    assert riccati_residual_x(shaped, syn.x) < 1e-10
    assert riccati_residual_z(shaped, syn.z) < 1e-10
    np.testing.assert_allclose(syn.controller.D, -np.asarray(shaped.D).T)
    norm = hinf_norm(loop_interconnection(shaped, syn.controller, +1))
    assert syn.gamma_min * (1 - 1e-6) <= norm <= syn.gamma * (1 + 1e-9)
    # γ_min is the optimum: a slightly-better-than-γ_min target is infeasible for hinfsyn.
    a, b, c, d = abcd(shaped)
    generalised = ct.ss(
        a,
        np.hstack([np.zeros((n, p)), b, b]),
        np.vstack([c, np.zeros((m, n)), c]),
        np.block([[np.eye(p), d, d], [np.zeros((m, p)), np.zeros((m, m)), np.eye(m)], [np.eye(p), d, d]]),
    )
    _, _, gamma_opt, _ = ct.hinfsyn(generalised, p, m)
    assert gamma_opt == pytest.approx(syn.gamma_min, rel=1e-5)
