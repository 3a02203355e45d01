"""Vinnicombe's ν-gap: factorisations, closed forms, winding condition, robust stability."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from hls_design.analysis import closed_loop_poles, frequency_response, ncf_margin
from hls_design.errors import DesignError
from hls_design.nu_gap import NuGap, _factors, chordal_distance, nu_gap
from hls_design.plant import NominalPlant, ballscrew_plant
from hls_design.synthesis import shaped_plant

MASS_KG = 0.49
FRICTION_N_S_PER_M = 5000.0
FORCE_PER_AMPERE = 0.34 / 6.37e-4


def ballscrew(mass_kg=MASS_KG, friction=FRICTION_N_S_PER_M, outputs=2):
    """M y'' + Fv y' = k u, states [y, y'], outputs [y, y'] (or y)."""
    a = np.array([[0.0, 1.0], [0.0, -friction / mass_kg]])
    b = np.array([[0.0], [FORCE_PER_AMPERE / mass_kg]])
    return ct.ss(a, b, np.eye(2)[:outputs], np.zeros((outputs, 1)))


def static(gain):
    return ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[gain]])


def first_order(gain, pole):
    """gain / (s - pole)."""
    return ct.ss([[pole]], [[1.0]], [[gain]], [[0.0]])


def random_plant(seed, n, p, m, unstable=0, feedthrough=True):
    """Minimal (generically) random plant with ``unstable`` real poles in the RHP."""
    rng = np.random.default_rng(seed)
    poles = -rng.uniform(0.2, 5.0, n)
    poles[:unstable] = rng.uniform(0.2, 3.0, unstable)
    basis = rng.standard_normal((n, n))
    a = basis @ np.diag(poles) @ np.linalg.inv(basis)
    d = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    return ct.ss(a, rng.standard_normal((n, m)), rng.standard_normal((p, n)), d)


def inverse_sqrt(hermitian):
    values, vectors = np.linalg.eigh(hermitian)
    return (vectors / np.sqrt(values)) @ vectors.conj().T


def chordal_from_plants(p0, p1, omega):
    """κ from the plants' own responses (no factorisation); finite ω off their poles."""
    r0, r1 = frequency_response(p0, omega), frequency_response(p1, omega)
    out = []
    for g0, g1 in zip(r0, r1):
        left = inverse_sqrt(np.eye(g1.shape[0]) + g1 @ g1.conj().T)
        right = inverse_sqrt(np.eye(g0.shape[1]) + g0.conj().T @ g0)
        out.append(np.linalg.norm(left @ (g1 - g0) @ right, 2))
    return np.array(out)


def plant_winding_number(p0, p1, points=20001):
    """wno det(I + P1^* P0) + η(P1) - η(P0), from the plants only (no axis poles).

    G1^* G0 = M1^* (I + P1^* P0) M0, and det M (zeros at the plant poles, poles at the
    stable closed-loop poles) winds -η(P) times counter-clockwise as ω goes -∞ -> ∞.
    """
    theta = np.linspace(-math.pi / 2, math.pi / 2, points)[1:-1]
    omega = np.tan(theta) * 10.0  # dense near 0 and reaching ±1e6
    r0, r1 = frequency_response(p0, omega), frequency_response(p1, omega)
    identity = np.eye(r0.shape[2])
    det = np.linalg.det(identity + np.conj(np.swapaxes(r1, 1, 2)) @ r0)
    steps = np.angle(det[1:] / det[:-1])
    assert np.max(np.abs(steps)) < 0.5, "sampling too coarse for the phase"
    # The ends, ω = ±1e6, are within 1e-5 of the common limit det(I + D1ᵀ D0).
    wno = np.sum(steps) / (2 * math.pi)

    def unstable(p):
        return int(np.sum(np.linalg.eigvals(np.asarray(p.A)).real > 0)) if p.nstates else 0

    return round(wno) + unstable(p1) - unstable(p0)


# --- factorisation conventions ------------------------------------------------------------

FACTOR_PLANTS = {
    "ballscrew_2x1": ballscrew(),
    "ballscrew_position": ballscrew(outputs=1),
    "unstable_first_order": first_order(1.0, 0.7),
    "mimo_2x3_with_d": random_plant(1, 4, 2, 3, unstable=1),
    "mimo_3x2_with_d": random_plant(2, 3, 3, 2),
    "static_2x2": ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), [[1.0, -2.0], [0.5, 3.0]]),
}


@pytest.mark.parametrize("name", sorted(FACTOR_PLANTS))
def test_graph_symbols_are_normalised_coprime_factors_of_the_plant(name):
    plant = FACTOR_PLANTS[name]
    p, m = plant.noutputs, plant.ninputs
    factors = _factors(plant, "p0")
    right, left = factors.right, factors.left
    for system in (right, left):
        if system.a.size:
            assert np.max(np.linalg.eigvals(system.a).real) < 0
    omega = np.logspace(-3, 5, 57)  # ω > 0: the ball screw's only axis pole is s = 0
    g = right.response(omega)  # [N; M]
    gt = left.response(omega)  # [-M̃, Ñ]
    n_, m_ = g[:, :p, :], g[:, p:, :]
    mt, nt = -gt[:, :, :p], gt[:, :, p:]
    plant_response = frequency_response(plant, omega)
    scale = 1.0 + np.abs(plant_response).max()
    for k in range(omega.size):
        np.testing.assert_allclose(g[k].conj().T @ g[k], np.eye(m), atol=1e-10)
        np.testing.assert_allclose(gt[k] @ gt[k].conj().T, np.eye(p), atol=1e-10)
        np.testing.assert_allclose(gt[k] @ g[k], 0.0, atol=1e-10)
        np.testing.assert_allclose(
            n_[k] @ np.linalg.inv(m_[k]), plant_response[k], rtol=1e-9, atol=1e-12 * scale
        )
        np.testing.assert_allclose(
            np.linalg.solve(mt[k], nt[k]), plant_response[k], rtol=1e-9, atol=1e-12 * scale
        )
    # At s = 0 the integrator is a zero of M, not a pole of anything: G stays finite.
    g0 = right.response(np.array([0.0, math.inf]))
    assert np.all(np.isfinite(g0))
    np.testing.assert_allclose(g0[0].conj().T @ g0[0], np.eye(m), atol=1e-10)


# --- basic properties ---------------------------------------------------------------------


@pytest.mark.parametrize("outputs", [2, 1])
def test_nu_gap_of_the_ballscrew_plant_with_itself_is_zero(outputs):
    result = nu_gap(ballscrew(outputs=outputs), ballscrew(outputs=outputs))
    assert isinstance(result, NuGap)
    assert 0.0 <= result.value < 1e-9
    assert result.winding_condition_met and result.winding_number == 0


def test_nu_gap_is_symmetric():
    pairs = [
        (ballscrew(0.4), ballscrew(0.6)),
        (ballscrew(0.4, outputs=1), ballscrew(0.6, outputs=1)),
        (first_order(1.0, -0.3), first_order(1.0, 0.3)),  # stable vs unstable
        (first_order(2.0, -1.0), first_order(1.0, 2.0)),
        (random_plant(3, 3, 2, 2), random_plant(4, 2, 2, 2, unstable=1)),
        (static(0.5), first_order(1.0, 1.0)),  # fails the winding condition
    ]
    for p0, p1 in pairs:
        forward, backward = nu_gap(p0, p1), nu_gap(p1, p0)
        assert forward.value == pytest.approx(backward.value, abs=1e-9)
        assert forward.chordal_peak == pytest.approx(backward.chordal_peak, abs=1e-9)
        assert forward.winding_condition_met == backward.winding_condition_met
        # det(G0^* G1) is the complex conjugate of det(G1^* G0): opposite winding.
        assert forward.winding_number == -backward.winding_number


def test_first_order_plants_with_a_common_pole_match_the_closed_form():
    """P_i = k_i/(s+a), a > 0, k_0 k_1 > 0.

    With x = ω² + a², |P_i|² = k_i²/x and |P1 - P0|² = (k1-k0)²/x, so
    κ² = (k1-k0)² x / ((x + k0²)(x + k1²)), which increases in x up to x* = k0 k1 and then
    decreases. Hence sup κ = |k1-k0|/(k0+k1) at ω* = √(k0 k1 - a²) if k0 k1 >= a², else
    κ(0) = |k1-k0| a / √((a²+k0²)(a²+k1²)) (the static formula for k_i/a). Both plants are
    stable and 1 + P1^* P0 = 1 + k0 k1/x > 0, so the winding number is 0 and δν = sup κ.
    """
    interior = nu_gap(first_order(2.0, -1.0), first_order(4.0, -1.0))
    assert interior.value == pytest.approx(2.0 / 6.0, abs=1e-6)
    assert interior.peak_frequency_rad_s == pytest.approx(math.sqrt(7.0), rel=1e-4)
    assert interior.winding_condition_met

    at_dc = nu_gap(first_order(0.5, -1.0), first_order(1.0, -1.0))
    expected = 0.5 * 1.0 / math.sqrt((1 + 0.25) * (1 + 1.0))
    assert at_dc.value == pytest.approx(expected, abs=1e-6)
    assert at_dc.peak_frequency_rad_s == 0.0


@pytest.mark.parametrize("k0, k1", [(0.5, 1.0), (2.0, -2.0), (0.0, 3.0), (-1.5, 4.0)])
def test_static_gains_match_the_closed_form(k0, k1):
    """δν(k0, k1) = |k0-k1| / √((1+k0²)(1+k1²)): G1^* G0 is the constant
    (1 + k1 k0)/√((1+k0²)(1+k1²)) ≠ 0 (k0 k1 ≠ -1), so its winding number is 0."""
    result = nu_gap(static(k0), static(k1))
    assert result.value == pytest.approx(abs(k0 - k1) / math.sqrt((1 + k0**2) * (1 + k1**2)), abs=1e-12)
    assert result.winding_condition_met


@pytest.mark.parametrize("eps", [1e-3, 0.3, -0.3, 2.0])
def test_an_integrator_and_a_nearby_first_order_plant_match_the_closed_form(eps):
    """P0 = 1/s (pole on the axis), P1 = 1/(s-ε): |P1 - P0| = |ε|/(ω √(ω²+ε²)) and
    √((1+|P0|²)(1+|P1|²)) = √((ω²+1)(ω²+ε²+1))/(ω √(ω²+ε²)), so
    κ = |ε|/√((ω²+1)(ω²+ε²+1)), largest at ω = 0: δν = |ε|/√(1+ε²), for either sign of ε
    (1/(s-t), t from 0 to ε, never reaches κ = 1, so the winding number stays 0)."""
    result = nu_gap(first_order(1.0, 0.0), first_order(1.0, eps))
    assert result.winding_condition_met and result.winding_number == 0
    assert result.value == pytest.approx(abs(eps) / math.sqrt(1 + eps**2), abs=1e-9)


@pytest.mark.parametrize("eps", [1e-3, 0.05, 0.3])
def test_a_stable_and_an_unstable_plant_can_be_close(eps):
    """P0 = 1/(s+ε), P1 = 1/(s-ε): |P1 - P0| = 2ε/(ω²+ε²) and
    √((1+|P0|²)(1+|P1|²)) = (ω²+ε²+1)/(ω²+ε²), so κ = 2ε/(ω²+ε²+1), largest at ω = 0:
    δν = 2ε/(1+ε²). The winding condition holds: 1 + P1^* P0 = 1 - 1/(jω+ε)² encircles the
    origin once clockwise (1/ε² > 1), cancelling η(P1) - η(P0) = 1."""
    result = nu_gap(first_order(1.0, -eps), first_order(1.0, eps))
    assert result.winding_condition_met and result.winding_number == 0
    assert result.value == pytest.approx(2 * eps / (1 + eps**2), abs=1e-9)
    assert result.peak_frequency_rad_s == 0.0


def test_the_winding_condition_not_the_chordal_distance_sets_one():
    """P1 = 1/(s-1) against P0 = 0.5 and against P0 = 2.

    The chordal peaks are equal (at ω = 0: 1.5/√(1.25·2) = 3/√(5·2) = 0.9487 < 1). For
    P0 = k: 1 + k/(-jω-1) encircles the origin (clockwise) iff k > 1, so
    wno det(I + P1^*P0) + η(P1) - η(P0) is 1 for k = 0.5 (condition fails, δν = 1) and 0
    for k = 2 (δν = 0.9487). Had δν(0.5, P1) been 0.9487, the theorem would certify
    K = -0.5 (b(0.5, K) = 1) on P1, whose closed-loop pole is at s = +0.5.
    """
    chordal = 1.5 / math.sqrt(2.5)
    failing = nu_gap(static(0.5), first_order(1.0, 1.0))
    assert failing.chordal_peak == pytest.approx(chordal, abs=1e-9) and chordal < 1.0
    assert failing.winding_number == 1 and not failing.winding_condition_met
    assert failing.value == 1.0
    assert plant_winding_number(static(0.5), first_order(1.0, 1.0)) == 1

    passing = nu_gap(static(2.0), first_order(1.0, 1.0))
    assert passing.chordal_peak == pytest.approx(chordal, abs=1e-9)
    assert passing.winding_condition_met and passing.value == pytest.approx(chordal, abs=1e-9)
    assert plant_winding_number(static(2.0), first_order(1.0, 1.0)) == 0

    controller = static(-0.5)
    assert ncf_margin(static(0.5), controller) == pytest.approx(1.0, abs=1e-9)
    assert np.max(closed_loop_poles(first_order(1.0, 1.0), controller, +1).real) > 0


def test_a_small_plant_with_two_unstable_poles_is_at_distance_one_from_zero():
    """P0 = 0, P1 = 0.1/((s-1)(s-2)): κ = |P1|/√(1+|P1|²) peaks at ω = 0 at
    0.05/√1.0025 = 0.0499, yet wno = η(P1) + wno det(I) - η(P0) = 2 (K = 0 stabilises P0
    with b = 1 and not P1)."""
    p1 = ct.ss(ct.tf([0.1], [1.0, -3.0, 2.0]))
    result = nu_gap(static(0.0), p1)
    assert result.chordal_peak == pytest.approx(0.05 / math.sqrt(1.0025), abs=1e-9)
    assert result.winding_number == 2 == plant_winding_number(static(0.0), p1)
    assert result.value == 1.0


@pytest.mark.parametrize("grid", [None, [1.0]])
def test_the_winding_number_is_tracked_where_the_chordal_distance_is_flat(grid):
    """P0 = 0, P1 = 3((s+1)/(s-1))³: |P1(jω)| = 3, so κ = 3/√10 at every ω and only the
    phase of det(G1^* G0) = conj M1 drives the grid refinement; wno = η(P1) = 3."""
    p1 = ct.ss(3.0 * ct.tf([1.0, 1.0], [1.0, -1.0]) ** 3)
    result = nu_gap(static(0.0), p1, omega=None if grid is None else np.array(grid))
    assert result.chordal_peak == pytest.approx(3.0 / math.sqrt(10.0), abs=1e-9)
    assert result.winding_number == 3 == plant_winding_number(static(0.0), p1)
    assert result.value == 1.0


@pytest.mark.parametrize("seed", range(8))
def test_winding_number_agrees_with_the_plant_level_argument_principle(seed):
    rng = np.random.default_rng(100 + seed)
    p, m = [(1, 1), (2, 1), (2, 2), (1, 2)][seed % 4]
    p0 = random_plant(
        200 + seed,
        int(rng.integers(1, 4)),
        p,
        m,
        unstable=int(rng.integers(0, 2)),
        feedthrough=bool(seed % 2),
    )
    p1 = random_plant(
        300 + seed,
        int(rng.integers(1, 4)),
        p,
        m,
        unstable=int(rng.integers(0, 3)),
        feedthrough=bool(seed % 3),
    )
    result = nu_gap(p0, p1)
    assert result.winding_number == plant_winding_number(p0, p1)
    assert result.winding_condition_met == (result.winding_number == 0 and result.chordal_peak < 1.0)
    # From a three-point grid {0, 1, ∞} the bisection alone must find the same count.
    coarse = nu_gap(p0, p1, omega=np.array([1.0]))
    assert coarse.winding_number == result.winding_number
    assert coarse.value == pytest.approx(result.value, abs=1e-9)


# --- cross-check of κ -------------------------------------------------------------------


@pytest.mark.parametrize(
    "pair", ["ballscrew_2x1", "ballscrew_position", "shaped_case2", "mimo_with_d", "stable_unstable"]
)
def test_chordal_distance_matches_the_plant_formula(pair, designs):
    result = designs["case2"]
    weight, q_sqrt = result.weight, result.spec.q_sqrt
    p0, p1 = {
        "ballscrew_2x1": (ballscrew(0.4), ballscrew(0.6, 4000.0)),
        "ballscrew_position": (ballscrew(0.4, outputs=1), ballscrew(0.6, outputs=1)),
        "shaped_case2": (
            shaped_plant(ballscrew(), weight, q_sqrt),
            shaped_plant(ballscrew(0.8, 6000.0), weight, q_sqrt),
        ),
        "mimo_with_d": (random_plant(5, 3, 2, 2), random_plant(6, 4, 2, 2, unstable=2)),
        "stable_unstable": (first_order(1.0, -0.2), first_order(1.5, 0.4)),
    }[pair]
    omega = np.logspace(-3, 6, 91)  # away from the integrators' pole at s = 0
    expected = chordal_from_plants(p0, p1, omega)
    np.testing.assert_allclose(chordal_distance(p0, p1, omega), expected, rtol=0, atol=1e-9)
    assert nu_gap(p0, p1).chordal_peak >= expected.max() - 1e-12


def test_chordal_distance_is_finite_at_the_integrator_pole():
    """Both plants go to ∞ at s = 0 and s = j∞ along the same direction: κ = 0 there."""
    values = chordal_distance(ballscrew(0.4), ballscrew(0.6), np.array([0.0, 1.0, math.inf]))
    assert values.shape == (3,)
    assert np.all(np.isfinite(values))
    assert values[0] < 1e-12 and values[2] < 1e-12 and values[1] > 0


@pytest.mark.parametrize("grid", [[0.1, 10.0], [1.0], [0.0, math.inf]])
def test_an_explicit_coarse_grid_is_refined_to_the_same_value(grid):
    p0, p1 = first_order(2.0, -1.0), first_order(4.0, -1.0)
    coarse = nu_gap(p0, p1, omega=np.array(grid))
    assert coarse.value == pytest.approx(1.0 / 3.0, abs=1e-6)
    assert coarse.peak_frequency_rad_s == pytest.approx(math.sqrt(7.0), rel=1e-4)


def test_transfer_functions_are_accepted():
    tf = nu_gap(ct.tf([1.0], [1.0, 0.05]), ct.tf([1.0], [1.0, -0.05]))
    assert tf.value == pytest.approx(2 * 0.05 / (1 + 0.05**2), abs=1e-9)


# --- robust stability on the ball screw ------------------------------------------------


def test_nu_gap_below_the_margin_certifies_the_perturbed_ballscrew_loop(designs):
    """δν(Ps0, Ps1) < b(Ps0, K)  =>  [Ps1, K] stable, and
    arcsin b(Ps1, K) >= arcsin b(Ps0, K) - arcsin δν (Vinnicombe 2001)."""
    result = designs["case2"]
    weight, q_sqrt = result.weight, result.spec.q_sqrt
    controller = result.reduction.system  # K = C∞,r, positive feedback
    nominal = result.synthesis.shaped_plant
    margin = ncf_margin(nominal, controller)
    assert margin == pytest.approx(result.ncf_margin_reduced, rel=1e-9)

    certified = []
    for mass in (0.1, 0.25, 0.4, 0.6, 1.0, 2.0, 5.0):
        for friction in (2500.0, 5000.0, 10000.0):
            plant = ballscrew_plant(NominalPlant(mass_kg=mass, viscous_friction_n_s_per_m=friction))
            perturbed = shaped_plant(plant, weight, q_sqrt)
            gap = nu_gap(nominal, perturbed)
            if gap.value < margin:
                certified.append((mass, friction))
                poles = closed_loop_poles(perturbed, controller, +1)
                assert np.max(poles.real) < 0, (mass, friction, gap)
                perturbed_margin = ncf_margin(perturbed, controller)
                assert math.asin(perturbed_margin) >= math.asin(margin) - math.asin(gap.value) - 1e-9, (
                    mass,
                    friction,
                )
    # The certificate is not vacuous: ±20 % mass at nominal friction is covered.
    assert (0.4, 5000.0) in certified and (0.6, 5000.0) in certified


# --- errors -----------------------------------------------------------------------------


def test_discrete_time_plants_are_rejected_naming_the_argument():
    discrete = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.01)
    with pytest.raises(DesignError) as info:
        nu_gap(discrete, first_order(1.0, -1.0))
    assert info.value.parameter == "p0" and "continuous-time" in str(info.value)
    with pytest.raises(DesignError) as info:
        chordal_distance(first_order(1.0, -1.0), ct.tf([1.0], [1.0, 0.5], 0.1), [1.0])
    assert info.value.parameter == "p1"


def test_mismatched_dimensions_are_rejected_naming_the_argument():
    with pytest.raises(DesignError) as info:
        nu_gap(ballscrew(outputs=2), ballscrew(outputs=1))
    assert info.value.parameter == "p1"
    assert "2 outputs x 1 inputs" in str(info.value) and "1 outputs x 1 inputs" in str(info.value)


def test_other_bad_inputs_are_rejected_naming_the_argument():
    bad = ct.ss([[np.nan]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(DesignError, match="matrix A has non-finite") as info:
        nu_gap(first_order(1.0, -1.0), bad)
    assert info.value.parameter == "p1"
    with pytest.raises(DesignError) as info:
        nu_gap(np.eye(1), first_order(1.0, -1.0))
    assert info.value.parameter == "p0"
    # An uncontrollable unstable mode: no normalised coprime factorisation exists.
    hidden = ct.ss(np.diag([1.0, -1.0]), [[0.0], [1.0]], [[1.0, 1.0]], [[0.0]])
    with pytest.raises(DesignError, match="not stabilisable") as info:
        nu_gap(first_order(1.0, -1.0), hidden)
    assert info.value.parameter == "p1"
    with pytest.raises(DesignError) as info:
        nu_gap(first_order(1.0, -1.0), first_order(1.0, -2.0), omega=np.array([-1.0, 1.0]))
    assert info.value.parameter == "omega"
