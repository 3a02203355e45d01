"""2-DOF H∞ loop shaping (S&P §9.4.3) on the Case-2 shaped plant.

Reference model: critically damped, ωn = 300 rad/s (2 % settling 5.83/ωn = 19.4 ms, no
overshoot). Not the 2.2e3 rad/s crossover: the S&P cost from the reference contains the
shaped velocity ``50 y' = (50/4000) s · (4000 y)``, about ``0.0125 ωn/2`` per unit
reference for a critically damped T_ref, against a budget γ/ρ of 1.5–2; with ωn = 2000
the model-matching error below crossover stays at 0.7 for any ρ in 1 ... 3 (measured),
with ωn = 300 it is 0.05. ωn = 300 also keeps the current of a 1 mm step at 1.0 A, under
the simulator's 2 A current limit (ωn = 2000 would need 2.3–3 A), and still settles 2.3x
faster than the 1-DOF loop (45 ms). ρ = 2: γ/ρ² = 0.78 < 1, so the model-matching bound
``‖T_ry - T_ref‖∞ <= γ/ρ²`` means something (ρ = 1 gives 2.1: no matching enforced).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from hls_design import DesignError, design_from_params, final_controller
from hls_design.analysis import (
    frequency_grid,
    frequency_response,
    hinf_norm,
    loop_gain_function,
    loop_margins,
    ncf_margin,
)
from hls_design.two_dof import TwoDofSynthesis, reference_model, two_dof_generalised_plant, two_dof_synthesis

NATURAL_FREQUENCY = 300.0  # rad/s, see the module docstring
RHO = 2.0
TRACKED = [0]  # the shaped position 4000 y


def abcd(system):
    return tuple(np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))


@pytest.fixture(scope="module")
def case2():
    return design_from_params({"weight.preset": "case2"})


@pytest.fixture(scope="module")
def t_ref():
    return reference_model(natural_frequency_rad_s=NATURAL_FREQUENCY)


@pytest.fixture(scope="module")
def two_dof(case2, t_ref) -> TwoDofSynthesis:
    return two_dof_synthesis(case2.synthesis.shaped_plant, t_ref, rho=RHO, tracked_outputs=TRACKED)


def step_samples(system, times, output=0):
    """Exact unit-step response of a stable system (input 0): y(t) = y∞ - C e^{At} x∞."""
    a, b, c, d = abcd(system)
    x_inf = -np.linalg.solve(a, b[:, 0])
    final = float(c[output] @ x_inf + d[output, 0])
    values = np.array([final - c[output] @ sla.expm(a * t) @ x_inf for t in times])
    return values, final


def overshoot_and_settling(system, output=0):
    times = np.unique(np.concatenate([np.linspace(0.0, 0.06, 1201), np.logspace(-1.3, 1, 150)]))
    values, final = step_samples(system, times, output)
    outside = np.flatnonzero(np.abs(values - final) > 0.02 * abs(final))
    settling = times[outside[-1] + 1] if outside.size else 0.0
    return max(0.0, values.max() / final - 1.0), settling, values, final


# --------------------------------------------------------------------------- reference model


def test_reference_models_are_the_requested_transfer_functions():
    omega = np.logspace(0, 5, 40)
    s = 1j * omega
    second = reference_model(natural_frequency_rad_s=300.0, damping=0.7)
    expected = 300.0**2 / (s**2 + 2 * 0.7 * 300.0 * s + 300.0**2)
    np.testing.assert_allclose(frequency_response(second, omega)[:, 0, 0], expected, rtol=1e-12)
    first = reference_model(time_constant_s=2e-3)
    np.testing.assert_allclose(frequency_response(first, omega)[:, 0, 0], 1 / (2e-3 * s + 1), rtol=1e-12)
    critical = reference_model(natural_frequency_rad_s=300.0)
    np.testing.assert_allclose(np.linalg.eigvals(critical.A), [-300.0, -300.0], rtol=1e-6)


# ---------------------------------------------------------------------- generalised plant


def test_generalised_plant_partition_and_coprime_factor(case2, t_ref):
    shaped = case2.synthesis.shaped_plant
    n, (p, m) = shaped.nstates, shaped.D.shape
    plant = two_dof_generalised_plant(shaped, t_ref, RHO, TRACKED)
    assert plant.nstates == n + t_ref.nstates
    assert plant.ninputs == 1 + p + m  # [r; φ; u_s]
    assert plant.noutputs == m + p + 1 + 1 + p  # [u_s; y_s; e; β; y_s]
    omega = np.logspace(-1, 5, 60)
    response = frequency_response(plant, omega)
    ps = frequency_response(shaped, omega)
    # u_s -> y_s is Ps (both copies); u_s -> z_u is I; r -> β is ρ; r -> e is -ρ² T_ref.
    np.testing.assert_allclose(response[:, m : m + p, -m:], ps, rtol=1e-9, atol=0)
    np.testing.assert_allclose(response[:, -p:, -m:], ps, rtol=1e-9, atol=0)
    np.testing.assert_allclose(response[:, :m, -m:], 1.0)
    np.testing.assert_allclose(response[:, m + p + 1, 0], RHO)
    np.testing.assert_allclose(
        response[:, m + p, 0], -(RHO**2) * frequency_response(t_ref, omega)[:, 0, 0], rtol=1e-9
    )
    # φ -> y_s is M̃⁻¹ of a *normalised* left coprime factorisation: [Ñ M̃] = M̃ [Ps I]
    # is co-inner, so its singular values are 1 at every frequency.
    m_inv = response[:, -p:, 1 : 1 + p]
    m_tilde = np.linalg.inv(m_inv)
    factors = np.concatenate([m_tilde @ ps, m_tilde], axis=2)
    np.testing.assert_allclose(np.linalg.svd(factors, compute_uv=False), 1.0, atol=1e-8)


def test_second_riccati_equation_has_the_solution_zero(case2, t_ref):
    """Disturbance feedforward: D21 invertible makes Y∞ = 0 exact (module docstring)."""
    plant = two_dof_generalised_plant(case2.synthesis.shaped_plant, t_ref, RHO, TRACKED)
    a, b, c, d = abcd(plant)
    m, p = 1, 2
    nw, nmeas = 1 + p, 1 + p
    nz = c.shape[0] - nmeas
    b1, c2, d11, d21 = b[:, :nw], c[nz:], d[:nz, :nw], d[nz:, :nw]
    gamma = 3.0
    d_col = np.vstack([d11, d21])
    r_tilde = d_col @ d_col.T
    r_tilde[:nz, :nz] -= gamma**2 * np.eye(nz)
    constant = b1 @ (np.eye(nw) - d_col.T @ np.linalg.solve(r_tilde, d_col)) @ b1.T
    assert np.linalg.norm(constant) <= 1e-10 * np.linalg.norm(b1 @ b1.T)
    assert np.max(np.linalg.eigvals(a - b1 @ np.linalg.solve(d21, c2)).real) < 0
    assert m == plant.ninputs - nw


# ----------------------------------------------------------------------------- rho = 0


def test_rho_zero_is_the_one_dof_design(case2, t_ref):
    """ρ = 0: the same γ_min and, at the same γ, the same central controller.

    Both are the central controller of the same problem (the disturbance-feedforward
    formula of two_dof reduces to Eq. 6 of the paper); measured agreement 1e-12, the
    tolerance 1e-8 leaves room for Riccati rounding on the 1e6-scaled plant.
    """
    syn1 = case2.synthesis
    shaped = syn1.shaped_plant
    first = two_dof_synthesis(shaped, t_ref, rho=0.0, tracked_outputs=TRACKED)
    assert first.gamma_min == pytest.approx(syn1.gamma_min, rel=1e-4)
    assert first.gamma_min >= syn1.gamma_min * (1 - 1e-9)
    same = two_dof_synthesis(
        shaped, t_ref, rho=0.0, tracked_outputs=TRACKED, gamma_factor=syn1.gamma / first.gamma_min
    )
    assert same.gamma == pytest.approx(syn1.gamma, rel=1e-12)
    omega = np.logspace(-2, 7, 300)
    k2 = frequency_response(same.feedback, omega)
    c_inf = frequency_response(syn1.controller, omega)
    np.testing.assert_allclose(k2, c_inf, rtol=1e-8, atol=0)
    # K1 = 0, nothing to scale.
    np.testing.assert_array_equal(np.asarray(same.prefilter.B), 0.0)
    np.testing.assert_array_equal(np.asarray(same.prefilter.D), 0.0)
    np.testing.assert_array_equal(same.dc_scaling, np.eye(1))
    assert ncf_margin(shaped, same.feedback) == pytest.approx(case2.ncf_margin, rel=1e-6)


# ------------------------------------------------------------------- gamma, four-block norm


def test_gamma_bounds_the_closed_loop_of_the_generalised_plant(case2, two_dof):
    plant = two_dof.generalised_plant()
    closed = two_dof.closed_loop()
    # Independent interconnection: python-control's lft (u = K y, checked in two_dof).
    reference = plant.lft(two_dof.controller, 1, 1 + 2)
    omega = np.logspace(-1, 6, 50)
    np.testing.assert_allclose(
        frequency_response(closed, omega), frequency_response(reference, omega), rtol=1e-8, atol=1e-10
    )
    norm = hinf_norm(reference)
    assert norm <= two_dof.gamma * (1 + 1e-6)
    assert two_dof.gamma_min <= norm
    assert two_dof.gamma == pytest.approx(1.1 * two_dof.gamma_min, rel=1e-12)
    assert two_dof.gamma_min > case2.synthesis.gamma_min  # the φ column is the 1-DOF problem


def test_gamma_min_is_tight(case2, t_ref):
    """At γ = 1.0001 γ_min the central controller exists and its norm lies in [γ_min, γ].

    No stabilising controller does better than the true optimum, so γ_min is not above it
    (to the 1e-6 of the norm computation); and the controller exists, so γ_min is within
    1e-4 of it from below. Measured: norm = γ (1 - 6e-9).
    """
    tight = two_dof_synthesis(
        case2.synthesis.shaped_plant, t_ref, rho=RHO, tracked_outputs=TRACKED, gamma_factor=1.0001
    )
    norm = tight.closed_loop_norm()
    assert tight.gamma_min * (1 - 1e-6) <= norm <= tight.gamma * (1 + 1e-6)


def test_agrees_with_slicot_sb10ad_where_it_works(two_dof):
    slycot = pytest.importorskip("slycot")
    plant = two_dof.generalised_plant()
    # python-control's hinfsyn: SB10AD's own optimal-γ search.
    _, _, gamma_estimate, _ = ct.hinfsyn(plant, 1 + 2, 1)
    assert gamma_estimate == pytest.approx(two_dof.gamma_min, rel=1e-4)
    # SB10AD job 4 at our γ: the same central controller.
    a, b, c, d = abcd(plant)
    out = slycot.sb10ad(a.shape[0], b.shape[1], c.shape[0], 1, 3, two_dof.gamma, a, b, c, d, job=4)
    theirs = ct.ss(*out[1:5])
    omega = np.logspace(-2, 6, 80)
    ours = frequency_response(two_dof.controller, omega)
    scale = np.abs(ours).max(axis=0)
    np.testing.assert_allclose(frequency_response(theirs, omega) / scale, ours / scale, rtol=0, atol=1e-6)


# ------------------------------------------------------------------------- model matching


def test_reference_response_follows_the_reference_model_below_crossover(case2, two_dof, t_ref):
    crossover = case2.continuous_margins.crossover_rad_s
    omega = np.logspace(-2, math.log10(crossover), 400)
    t_ry = frequency_response(two_dof.reference_response(), omega)[:, 0, 0]
    wanted = frequency_response(t_ref, omega)[:, 0, 0]
    error = np.abs(t_ry - wanted)
    # Measured: 0.0098 up to ωn/10, 0.047 (at ωn, a phase lag of ~0.3 ms) up to crossover;
    # magnitudes agree to 0.002. Bounds with ~25 % room.
    assert error[omega <= NATURAL_FREQUENCY / 10].max() <= 0.0125
    assert error.max() <= 0.06
    assert np.abs(np.abs(t_ry) - np.abs(wanted)).max() <= 0.005
    mismatch = two_dof.model_matching_error()
    norm = hinf_norm(mismatch)
    print(f"model-matching error ||T_ry - T_ref||_inf = {norm:.4f}")
    assert norm <= 0.06
    # The dc scaling makes the steady state exact.
    a, b, c, d = abcd(mismatch)
    assert abs((d - c @ np.linalg.solve(a, b)).item()) <= 1e-9
    # The 1-DOF loop does not come close to this T_ref.
    one_dof = ct.feedback(case2.plant * case2.controller_continuous, np.eye(2))
    one_error = np.abs(frequency_response(one_dof, omega)[:, 0, 0] - wanted)
    assert one_error.max() >= 5 * error.max()


def test_model_matching_bound_without_dc_scaling(case2, t_ref):
    """The e row guarantees ‖S (I - Ps K2)⁻¹ Ps K1 - T_ref‖∞ <= γ/ρ² (= 0.78 here)."""
    raw = two_dof_synthesis(
        case2.synthesis.shaped_plant, t_ref, rho=RHO, tracked_outputs=TRACKED, match_dc=False
    )
    np.testing.assert_array_equal(raw.dc_scaling, np.eye(1))
    norm = hinf_norm(raw.model_matching_error())
    assert norm <= raw.gamma / RHO**2
    # Measured 0.45: the H∞ design alone reaches 1/W_i = 0.55 of a step; W_i fixes that.
    scaled = two_dof_synthesis(case2.synthesis.shaped_plant, t_ref, rho=RHO, tracked_outputs=TRACKED)
    assert scaled.dc_scaling.item() == pytest.approx(1.805, rel=0.01)
    assert hinf_norm(scaled.model_matching_error()) < norm


# ------------------------------------------------------------------ stability and margins


def test_feedback_loop_margins(case2, two_dof):
    shaped = case2.synthesis.shaped_plant
    margin = ncf_margin(shaped, two_dof.feedback)
    # b(Ps, K2) = 1/‖φ -> [u_s; y_s]‖∞ >= 1/‖F_l(P, K)‖∞ >= 1/γ, and never above the
    # 1-DOF optimum 1/γ_min(1-DOF). Measured 0.446 (1-DOF design: 0.557; 1/γ = 0.32).
    assert margin >= 1.0 / two_dof.closed_loop_norm() >= 1.0 / two_dof.gamma
    assert margin <= 1.0 / case2.synthesis.gamma_min
    assert margin >= 0.4
    # Loop broken at the plant input: u = W K2 Q^½ y, i.e. C = W (-K2) Q^½ for u = -C y.
    controller = final_controller(two_dof.feedback, case2.weight, case2.spec.q_sqrt)
    poles = np.linalg.eigvals(np.asarray(ct.feedback(case2.plant, controller, sign=-1).A))
    assert np.max(poles.real) < 0
    margins = loop_margins(
        loop_gain_function(controller, case2.plant), frequency_grid(case2.plant, controller)
    )
    assert margins.phase_margin_deg >= 45.0  # measured 58.5°
    assert margins.gain_margin_db >= 6.0  # measured 18.8 dB


def test_closed_loops_are_stable(two_dof):
    for system in (two_dof.closed_loop(), two_dof.reference_response()):
        assert np.max(np.linalg.eigvals(np.asarray(system.A)).real) < 0


def test_step_response_is_faster_than_the_one_dof_loop_without_overshoot(case2, two_dof):
    overshoot, settling, _, final = overshoot_and_settling(two_dof.reference_response())
    assert final == pytest.approx(1.0, rel=1e-9)
    one_dof = ct.feedback(case2.plant * case2.controller_continuous, np.eye(2))
    overshoot_1, settling_1, _, _ = overshoot_and_settling(one_dof)
    print(
        f"2-DOF: overshoot {100 * overshoot:.3f} %, 2 % settling {1e3 * settling:.2f} ms; "
        f"1-DOF: overshoot {100 * overshoot_1:.3f} %, settling {1e3 * settling_1:.2f} ms"
    )
    # Measured: 2-DOF 0 %, 19.8 ms (T_ref: 19.4 ms); 1-DOF 0.06 %, 45.3 ms.
    assert overshoot <= 0.005
    assert settling <= 0.022
    assert settling <= 0.5 * settling_1
    # Current of a 1 mm step: u = W u_s; Ps's states are [x_P (2); x_W (2)].
    loop = two_dof.reference_response()
    a, b, c, d = abcd(loop)
    cw, dw = np.asarray(case2.weight.C), np.asarray(case2.weight.D)
    c_u = np.zeros((1, a.shape[0]))
    c_u[:, 2:4] = cw
    current = ct.ss(a, b, c_u + dw @ c[[2]], dw @ d[[2]])
    times = np.linspace(0.0, 0.03, 601)
    samples, _ = step_samples(current, times)
    peak = np.abs(samples).max() * case2.spec.q_sqrt[0, 0] * 1e-3  # r = 4000 · 1 mm
    assert peak <= 2.0  # ballscrew_sim's default current limit [A]; measured 1.03 A


# -------------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "kwargs, parameter",
    [
        ({"rho": -1.0}, "two_dof.rho"),
        ({"rho": math.nan}, "two_dof.rho"),
        ({"rho": math.inf}, "two_dof.rho"),
        ({"rho": True}, "two_dof.rho"),
        ({"gamma_factor": 1.0}, "gamma_factor"),
        ({"tracked_outputs": [2]}, "two_dof.tracked_outputs"),
        ({"tracked_outputs": [0, 0]}, "two_dof.tracked_outputs"),
        ({"tracked_outputs": []}, "two_dof.tracked_outputs"),
        ({"tracked_outputs": [0.5]}, "two_dof.tracked_outputs"),
        ({"match_dc": "yes"}, "two_dof.match_dc"),
    ],
)
def test_bad_synthesis_inputs_name_the_parameter(case2, t_ref, kwargs, parameter):
    arguments = {"rho": RHO, "tracked_outputs": TRACKED, **kwargs}
    with pytest.raises(DesignError) as info:
        two_dof_synthesis(case2.synthesis.shaped_plant, t_ref, **arguments)
    assert info.value.parameter == parameter


@pytest.mark.parametrize(
    "reference",
    [
        ct.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]]),  # unstable
        ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]),  # pole at s = 0
        ct.tf([1.0, 0.0, 0.0], [1.0, 1.0]),  # improper
        ct.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))),  # 2x2 for one tracked output
        ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.01),  # discrete
    ],
)
def test_bad_reference_models_name_the_parameter(case2, reference):
    for function in (two_dof_synthesis, two_dof_generalised_plant):
        with pytest.raises(DesignError) as info:
            function(case2.synthesis.shaped_plant, reference, rho=RHO, tracked_outputs=TRACKED)
        assert info.value.parameter == "two_dof.reference_model"


@pytest.mark.parametrize(
    "kwargs, parameter",
    [
        ({}, "two_dof.natural_frequency_rad_s"),
        ({"natural_frequency_rad_s": 300.0, "time_constant_s": 1e-3}, "two_dof.time_constant_s"),
        ({"natural_frequency_rad_s": 0.0}, "two_dof.natural_frequency_rad_s"),
        ({"natural_frequency_rad_s": math.inf}, "two_dof.natural_frequency_rad_s"),
        ({"natural_frequency_rad_s": 300.0, "damping": 0.0}, "two_dof.damping"),
        ({"natural_frequency_rad_s": 300.0, "damping": math.nan}, "two_dof.damping"),
        ({"time_constant_s": -1e-3}, "two_dof.time_constant_s"),
        ({"time_constant_s": 1e-3, "damping": 0.7}, "two_dof.damping"),
    ],
)
def test_bad_reference_model_parameters_are_named(kwargs, parameter):
    with pytest.raises(DesignError) as info:
        reference_model(**kwargs)
    assert info.value.parameter == parameter
