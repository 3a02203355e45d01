"""The whole design: closed loop, reduction, discretisation, margins, Eq. 18-20, output."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from hls_design import OUTPUT_PARAMETER_NAMES, SampleRateError, design_from_params, final_controller
from hls_design.analysis import frequency_response, hinf_norm
from hls_design.discretise import add_output_delay
from hls_design.report import (
    PAPER_EQ18,
    PAPER_EQ19,
    PAPER_EQ20,
    compare_coefficients,
    monic_transfer_coefficients,
)

PRESETS = ("case2", "eq9", "case1")


def loop_gain(controller, plant, omega):
    return (frequency_response(controller, omega) @ frequency_response(plant, omega))[:, 0, 0]


@pytest.mark.parametrize("preset", PRESETS)
def test_closed_loops_are_stable(designs, preset):
    result = designs[preset]
    # Continuous loop, recomputed with python-control's own feedback().
    cl = ct.feedback(result.plant, result.controller_continuous, sign=-1)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert np.max(result.continuous_closed_loop_poles.real) < 0
    # Sampled loop: ZOH plant and the published discrete controller.
    cl_d = ct.feedback(result.sampled_plant, result.controller_discrete, sign=-1)
    assert np.max(np.abs(np.linalg.eigvals(cl_d.A))) < 1
    assert result.discrete_closed_loop_stable
    assert result.max_abs_discrete_pole == pytest.approx(np.max(np.abs(np.linalg.eigvals(cl_d.A))), rel=1e-9)


@pytest.mark.parametrize("preset", PRESETS)
def test_margins_agree_with_python_control(designs, preset):
    result = designs[preset]
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(result.controller_continuous * result.plant)
    margins = result.continuous_margins
    assert margins.crossover_rad_s == pytest.approx(wgc, rel=1e-5)
    assert margins.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=1e-3)
    assert margins.phase_crossover_rad_s == pytest.approx(wpc, rel=1e-5)


@pytest.mark.parametrize("preset, method", [(p, "tustin") for p in PRESETS] + [("case2", "zoh")])
def test_discrete_margins_agree_with_a_dense_grid(designs, preset, method):
    # python-control's discrete margins go through a badly scaled transfer function (for
    # the ZOH controller it reports a 109 rad/s crossover); check against brute force.
    result = (
        designs[preset]
        if method == "tustin"
        else design_from_params({"weight.preset": preset, "discretisation.method": method})
    )
    nyquist = result.spec.nyquist_rad_s
    omega = np.logspace(-1, math.log10(nyquist * 0.999999), 200000)
    values = loop_gain(result.controller_discrete, result.sampled_plant, omega)
    k = np.argmin(np.abs(np.abs(values) - 1.0))
    margins = result.discrete_margins
    assert margins.crossover_rad_s == pytest.approx(omega[k], rel=1e-3)
    assert margins.phase_margin_deg == pytest.approx(
        (math.degrees(np.angle(values[k])) % 360) - 180, abs=0.05
    )
    phase = np.degrees(np.unwrap(np.angle(values)))
    crossing = np.flatnonzero(np.diff(np.sign(phase + 180.0)))[0]
    assert margins.gain_margin_db == pytest.approx(-20 * math.log10(abs(values[crossing])), abs=0.01)


def test_default_design_numbers_are_in_the_expected_ranges(designs):
    # Orders of magnitude from NOTES.md, not printed digits: crossover 2e3-4e3 rad/s,
    # sensible margins, 10 kHz control stable.
    result = designs["case2"]
    assert 1.5e3 < result.continuous_margins.crossover_rad_s < 4.5e3
    assert result.continuous_margins.phase_margin_deg > 45
    assert result.continuous_margins.gain_margin_db > 6
    assert result.discrete_margins.phase_margin_deg > 45
    assert designs["case1"].continuous_margins.crossover_rad_s < 200  # Case 1 is far slower


@pytest.mark.parametrize("preset", PRESETS)
def test_reduced_controller_stays_close_over_the_loop_bandwidth(designs, preset):
    result = designs[preset]
    full = final_controller(result.synthesis.controller, result.weight, result.spec.q_sqrt)
    omega = np.logspace(-3, 7, 3000)
    loop_full = loop_gain(full, result.plant, omega)
    loop_reduced = loop_gain(result.controller_continuous, result.plant, omega)
    # |L_r - L| / |1 + L| < 1 at all frequencies: the reduced loop is stable because the
    # full one is (Nyquist), with room to spare.
    relative_to_return_difference = np.abs(loop_reduced - loop_full) / np.abs(1 + loop_full)
    assert relative_to_return_difference.max() < 0.5
    # Balanced truncation bound ||K - K_r||∞ <= 2 Σ discarded Hankel singular values.
    difference = result.synthesis.controller - result.reduction.system
    assert hinf_norm(difference) <= result.reduction.error_bound * (1 + 1e-6)
    assert result.reduction.system.nstates == 2


def test_reduced_default_loop_is_within_15_percent_up_to_crossover(designs):
    result = designs["case2"]
    full = final_controller(result.synthesis.controller, result.weight, result.spec.q_sqrt)
    omega = np.logspace(-2, math.log10(result.continuous_margins.crossover_rad_s), 400)
    loop_full = loop_gain(full, result.plant, omega)
    loop_reduced = loop_gain(result.controller_continuous, result.plant, omega)
    assert np.max(np.abs(loop_reduced / loop_full - 1)) < 0.15
    assert result.ncf_margin_reduced > 0.9 * result.ncf_margin


@pytest.mark.parametrize("method, tolerance", [("tustin", 2e-4), ("zoh", 2e-2)])
def test_discretisation_matches_the_continuous_response_at_low_frequency(method, tolerance):
    # Up to 1 % of Nyquist (314 rad/s). Tustin's error is the (ωT)²/12 warping; ZOH's is
    # first order, the half-sample lag ωT/2 = 1.6e-2 at 314 rad/s.
    result = design_from_params({"discretisation.method": method})
    nyquist = result.spec.nyquist_rad_s
    omega = np.logspace(-2, math.log10(0.01 * nyquist), 100)
    continuous = frequency_response(result.controller_continuous, omega)
    discrete = frequency_response(result.controller_discrete, omega)
    assert np.max(np.abs(discrete - continuous) / np.abs(continuous)) < tolerance
    # Closed-loop friction-to-position response of the sampled loop, too.
    from hls_design.analysis import disturbance_to_position_gain

    k_f = result.spec.plant.force_per_ampere_n_per_a
    g_c = disturbance_to_position_gain(result.plant, result.controller_continuous, omega, k_f)
    g_d = disturbance_to_position_gain(result.sampled_plant, result.controller_discrete, omega, k_f)
    # The plant's hold adds the same kind of lag inside the loop; the loop gain is large
    # at these frequencies, so the closed loop differs less than the controller (ZOH).
    assert np.max(np.abs(g_d / g_c - 1)) < 5e-3
    # Tustin keeps W's integrator exactly at z = 1.
    if method == "tustin":
        assert np.min(np.abs(np.linalg.eigvals(result.controller_discrete.A) - 1.0)) < 1e-12


def test_eq18_20_structure_and_orders_of_magnitude(designs):
    """Case 2 at gamma_factor 1.1 against the paper's printed controllers (not the digits)."""
    result = designs["case2"]
    # Eq. 18: C∞ is 1x2 of order 4, numerators of degree 3.
    numerators, denominator = monic_transfer_coefficients(-result.synthesis.controller)
    assert len(denominator) == 5 and all(len(n) == 4 for n in numerators)
    for ours, printed in zip(numerators, PAPER_EQ18["numerators"]):
        assert np.nanmax(np.abs(compare_coefficients(ours, printed))) < 1.0
    assert np.nanmax(np.abs(compare_coefficients(denominator, PAPER_EQ18["denominator"]))) < 1.0
    # Eq. 19: order 2, first-order numerators; denominator and DC gains within a decade.
    numerators, denominator = monic_transfer_coefficients(-result.reduction.system)
    assert len(denominator) == 3 and all(len(n) == 2 for n in numerators)
    assert np.nanmax(np.abs(compare_coefficients(denominator, PAPER_EQ19["denominator"]))) < 1.0
    for ours, printed in zip(numerators, PAPER_EQ19["numerators"]):
        dc_ours = ours[-1] / denominator[-1]
        dc_paper = printed[-1] / PAPER_EQ19["denominator"][-1]
        assert abs(math.log10(dc_ours / dc_paper)) < 1.0
    # Eq. 20: C = W C∞2 Q^½ is order 4 with W's poles (0 and -100) and W's zero (-2).
    numerators, denominator = monic_transfer_coefficients(result.controller_continuous)
    printed_den = np.array(PAPER_EQ20["denominator"]) / PAPER_EQ20["denominator"][0]
    assert len(denominator) == len(printed_den) == 5
    poles = result.controller_poles
    assert np.min(np.abs(poles)) < 1e-9
    assert np.min(np.abs(poles + 100.0)) < 1e-9
    for numerator in numerators:
        assert len(numerator) == 3  # degree 2, as printed
        assert np.min(np.abs(np.roots(numerator) + 2.0)) < 1e-6
    # Same sign as printed (positive coefficients) and the position channel dominating.
    assert all(np.all(n > 0) for n in numerators)
    assert numerators[0][-1] > numerators[1][-1]


@pytest.mark.parametrize("preset", ["case2", "eq9"])
def test_sample_time_of_1ms_fails_with_the_numbers_that_show_why(preset):
    with pytest.raises(SampleRateError) as info:
        design_from_params({"weight.preset": preset, "sample_time": 1e-3})
    error = info.value
    assert error.parameter == "sample_time"
    # The numbers, recomputed independently.
    reference = design_from_params({"weight.preset": preset})
    _, _, _, _, wgc, _ = ct.stability_margins(reference.controller_continuous * reference.plant)
    controller_1ms = ct.sample_system(reference.controller_continuous, 1e-3, method="tustin")
    plant_1ms = ct.sample_system(reference.plant, 1e-3, method="zoh")
    max_abs = np.max(np.abs(np.linalg.eigvals(ct.feedback(plant_1ms, controller_1ms).A)))
    assert max_abs > 1.0
    details = error.details
    assert details["crossover_rad_s"] == pytest.approx(wgc, rel=1e-5)
    assert details["nyquist_rad_s"] == pytest.approx(math.pi / 1e-3)
    assert details["max_abs_discrete_pole"] == pytest.approx(max_abs, rel=1e-6)
    assert details["discrete_closed_loop_stable"] is False
    message = str(error)
    for number in (f"{wgc:.4g}", f"{math.pi / 1e-3:.4g}", f"{max_abs:.6g}"):
        assert number in message
    assert "UNSTABLE" in message


def test_crossover_rule_alone_can_refuse_a_stable_sampled_loop():
    # 2.5 kHz sampling: the default loop is still stable but has lost over half of its
    # phase margin; 2194 rad/s > 0.2 x Nyquist (7854 rad/s) = 1571 rad/s.
    relaxed = {"sample_time": 4e-4, "checks.max_crossover_fraction": 1.0}
    result = design_from_params(relaxed)
    assert result.discrete_closed_loop_stable
    assert result.discrete_margins.phase_margin_deg < 0.5 * result.continuous_margins.phase_margin_deg
    with pytest.raises(SampleRateError) as info:
        design_from_params({"sample_time": 4e-4})
    assert "stable (max |z|" in str(info.value)
    assert info.value.details["discrete_closed_loop_stable"] is True


def test_case1_is_slow_enough_for_1ms():
    result = design_from_params({"weight.preset": "case1", "sample_time": 1e-3})
    assert result.discrete_closed_loop_stable
    assert result.continuous_margins.crossover_rad_s < 0.2 * math.pi / 1e-3


def test_computation_delay_options():
    none = design_from_params({})
    in_loop = design_from_params({"discretisation.computation_delay": "loop"})
    in_controller = design_from_params({"discretisation.computation_delay": "controller"})
    # 'loop': published controller unchanged, analysis pays ωc·T of phase.
    np.testing.assert_allclose(in_loop.controller_discrete.A, none.controller_discrete.A)
    expected_loss = math.degrees(none.discrete_margins.crossover_rad_s * none.spec.sample_time)
    loss = none.discrete_margins.phase_margin_deg - in_loop.discrete_margins.phase_margin_deg
    assert loss == pytest.approx(expected_loss, rel=0.05)
    assert in_loop.discrete_closed_loop_stable
    # 'controller': z^-1 appended to the published controller (one more state), same analysis.
    assert in_controller.controller_discrete.nstates == none.controller_discrete.nstates + 1
    assert np.all(np.asarray(in_controller.controller_discrete.D) == 0)
    omega = np.logspace(0, 4, 50)
    delayed = frequency_response(add_output_delay(none.controller_discrete), omega)
    np.testing.assert_allclose(
        frequency_response(in_controller.controller_discrete, omega), delayed, rtol=1e-9
    )
    assert in_controller.discrete_margins.phase_margin_deg == pytest.approx(
        in_loop.discrete_margins.phase_margin_deg, abs=1e-6
    )
    np.testing.assert_allclose(
        np.sort(np.abs(in_controller.discrete_closed_loop_poles)),
        np.sort(np.abs(in_loop.discrete_closed_loop_poles)),
        atol=1e-9,
    )


def test_position_only_output_option():
    result = design_from_params({"plant.outputs": "position", "q_sqrt": [4000.0]})
    assert result.controller_discrete.ninputs == 1
    assert result.input_names == ("position_error_m",)
    assert result.discrete_closed_loop_stable
    assert max(result.synthesis.riccati_residuals()) < 1e-10


def test_result_is_json_with_the_required_keys(designs):
    result = designs["case2"]
    document = json.loads(result.to_json())
    for key in (
        "gamma_min",
        "gamma",
        "ncf_margin",
        "controller_continuous",
        "controller_discrete",
        "reduced_order",
        "controller_poles",
        "crossover_rad_s",
        "phase_margin_deg",
        "gain_margin_db",
        "discrete_closed_loop_stable",
        "inputs",
    ):
        assert key in document
    discrete = document["controller_discrete"]
    np.testing.assert_array_equal(np.array(discrete["a"]), result.controller_discrete.A)
    assert discrete["dt"] == result.spec.sample_time
    assert document["inputs"]["weight.preset"] == "case2"
    assert document["reduced_order"] == 2 and len(document["controller_poles"]) == 4
    # The inputs recorded reproduce the design.
    again = design_from_params(document["inputs"])
    np.testing.assert_allclose(again.controller_discrete.A, result.controller_discrete.A)


def test_served_parameters_rebuild_the_discrete_controller(designs):
    result = designs["case2"]
    served = result.served_parameters()
    assert set(served) == set(OUTPUT_PARAMETER_NAMES) - {"design_revision", "design_json"}
    n, p, m = (served[f"controller.{k}"] for k in ("n_states", "n_inputs", "n_outputs"))
    a = np.array(served["controller.a"]).reshape(n, n)
    b = np.array(served["controller.b"]).reshape(n, p)
    c = np.array(served["controller.c"]).reshape(m, n)
    d = np.array(served["controller.d"]).reshape(m, p)
    rebuilt = ct.ss(a, b, c, d, served["controller.sample_time"])
    omega = np.logspace(0, 4, 20)
    np.testing.assert_array_equal(
        frequency_response(rebuilt, omega), frequency_response(result.controller_discrete, omega)
    )
    assert served["analysis.ncf_margin"] == result.ncf_margin


@pytest.mark.parametrize("preset", ["case2", "eq9", "case1", "case2_2dof"])
def test_ncf_margin_curve_minimum_is_the_ncf_margin(designs, preset):
    """min over ω of b(ω) = 1/σ̄(four-block(jω)) is ``ncf_margin`` = 1/‖four-block‖∞.

    Tolerance: σ̄ on any grid is at most the H∞ norm, which SLICOT's AB13DD computes to a
    relative 1e-10, so the grid minimum cannot fall below the margin by more than that
    (1e-9 allowed). From above, a grid 2000 points per decade (log spacing δ = 1.15e-3)
    misses a smooth peak of ln σ̄ with curvature κ in ln ω by about κ·(δ/2)²/2 ≈ 1.7e-6
    for κ = 10; the four designs here are observed within 3e-8. 1e-5 is the bound.
    """
    from hls_design.analysis import ncf_margin_curve
    from hls_design.plots import ncf_loop

    result = (
        design_from_params({"weight.preset": "case2", "two_dof.enabled": True})
        if preset == "case2_2dof"
        else designs[preset]
    )
    shaped, full, reduced = ncf_loop(result)
    omega = np.logspace(-4, 8, 12 * 2000)
    for controller, margin in ((full, result.ncf_margin), (reduced, result.ncf_margin_reduced)):
        curve = ncf_margin_curve(shaped, controller, omega)
        assert curve.shape == omega.shape
        assert curve.min() >= margin * (1.0 - 1e-9)
        assert curve.min() <= margin * (1.0 + 1e-5)
        assert np.all(curve <= 1.0 + 1e-12)  # σ̄ of the four-block is >= 1 at every ω


def test_sensitivities_sum_to_one_and_peak_where_the_loop_nears_minus_one(designs):
    from hls_design.analysis import loop_gain_function, sensitivity_functions

    result = designs["case2"]
    omega = np.logspace(-2, math.log10(result.spec.nyquist_rad_s), 4000)
    s, t = sensitivity_functions(result.feedback_discrete, result.sampled_plant, omega)
    np.testing.assert_allclose(s + t, 1.0, atol=1e-12)
    loop = loop_gain_function(result.feedback_discrete, result.sampled_plant)(omega)
    # ‖S‖∞ is the inverse of the Nyquist curve's closest distance to -1.
    assert np.max(np.abs(s)) == pytest.approx(1.0 / np.min(np.abs(1.0 + loop)), rel=1e-12)
    assert 1.0 < np.max(np.abs(s)) < 2.0  # a PM of 62° keeps the peak below 6 dB
