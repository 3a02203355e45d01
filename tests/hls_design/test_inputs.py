"""Bad design input raises a DesignError that names the parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_design import DesignError, ReductionError, StabilisabilityError, design_from_params
from hls_design.weights import q_sqrt_matrix, weight_system

CUSTOM = {"weight.preset": "custom"}

BAD_INPUTS = [
    # (overrides, parameter named, fragment of the message)
    ({"plant.mass_kg": math.nan}, "plant.mass_kg", "finite"),
    ({"plant.mass_kg": math.inf}, "plant.mass_kg", "finite"),
    ({"plant.mass_kg": 0.0}, "plant.mass_kg", "> 0"),
    ({"plant.mass_kg": "0.49"}, "plant.mass_kg", "must be a number"),
    ({"plant.torque_constant_n_m_per_a": -0.34}, "plant.torque_constant_n_m_per_a", "> 0"),
    ({"plant.viscous_friction_n_s_per_m": -1.0}, "plant.viscous_friction_n_s_per_m", ">= 0"),
    ({"plant.screw_constant_m_per_rad": [6.37e-4]}, "plant.screw_constant_m_per_rad", "must be a number"),
    ({"plant.outputs": "velocity"}, "plant.outputs", "both|position"),
    ({"q_sqrt": [4000.0, 50.0, 1.0]}, "q_sqrt", "needs 2 (diagonal) or 4"),
    ({"q_sqrt": []}, "q_sqrt", "at least 1"),
    ({"q_sqrt": [4000.0, math.nan]}, "q_sqrt", "entry 1 must be finite"),
    ({"q_sqrt": "diag(4000, 50)"}, "q_sqrt", "list of numbers"),
    ({"plant.outputs": "position"}, "q_sqrt", "needs 1"),
    ({"gamma_factor": 1.0}, "gamma_factor", "> 1"),
    ({"gamma_factor": 0.5}, "gamma_factor", "> 1"),
    ({"gamma_factor": True}, "gamma_factor", "must be a number"),
    ({"gamma_factor": math.inf}, "gamma_factor", "finite"),
    (
        {"gamma_factor": 8.195144448532023e153},
        "gamma_factor",
        "must be <= 1e+06",
    ),  # gamma^2 overflowed (fuzz)
    ({"sample_time": 0.0}, "sample_time", "> 0"),
    ({"sample_time": -1e-4}, "sample_time", "> 0"),
    ({"sample_time": math.nan}, "sample_time", "finite"),
    ({"reduced_order": 5}, "reduced_order", "larger than the full controller order 4"),
    ({"reduced_order": 0}, "reduced_order", ">= 1"),
    ({"reduced_order": 2.5}, "reduced_order", "integer"),
    ({"weight.preset": "eq18"}, "weight.preset", "eq9|case2|case1|custom"),
    ({"discretisation.method": "euler"}, "discretisation.method", "tustin|zoh"),
    ({"discretisation.computation_delay": True}, "discretisation.computation_delay", "none|loop"),
    ({"checks.max_crossover_fraction": 1.5}, "checks.max_crossover_fraction", "<= 1"),
    ({"checks.max_crossover_fraction": 0.0}, "checks.max_crossover_fraction", "> 0"),
    ({"plant.mas_kg": 0.49}, "plant.mas_kg", "did you mean 'plant.mass_kg'"),
    # W(s): improper, unstable, NaN, zero, cancelling, and one that kills stabilisability.
    (
        {**CUSTOM, "weight.numerator": [1.0, 0.0, 1.0], "weight.denominator": [1.0, 0.0]},
        "weight.numerator",
        "must be proper",
    ),
    (
        {**CUSTOM, "weight.numerator": [1.0], "weight.denominator": [1.0, -1.0]},
        "weight.denominator",
        "right-half-plane root s = 1",
    ),
    ({**CUSTOM, "weight.numerator": [math.inf, 1.0]}, "weight.numerator", "entry 0 must be finite"),
    ({"weight.denominator": [1.0, math.nan]}, "weight.denominator", "entry 1 must be finite"),
    ({**CUSTOM, "weight.denominator": [0.0, 0.0]}, "weight.denominator", "identically zero"),
    (
        {**CUSTOM, "weight.numerator": [1.0, 1.0], "weight.denominator": [1.0, 1.0, 0.0]},
        "weight.numerator",
        "shares the root s = -1",
    ),
    (
        {**CUSTOM, "weight.numerator": [1.0, 0.0], "weight.denominator": [0.01, 1.0]},
        "weight.numerator",
        "not stabilisable",
    ),
    # Q^1/2 blind to position: the integrators are undetectable.
    ({"q_sqrt": [0.0, 50.0]}, "q_sqrt", "not detectable"),
]


@pytest.mark.parametrize(
    "overrides, parameter, fragment", BAD_INPUTS, ids=[f"{p}:{f}" for _, p, f in BAD_INPUTS]
)
def test_bad_input_names_the_parameter(overrides, parameter, fragment):
    with pytest.raises(DesignError) as info:
        design_from_params(overrides)
    error = info.value
    assert isinstance(error, ValueError)
    assert error.parameter == parameter
    assert str(error).startswith(parameter + ":")
    assert fragment in str(error)


def test_stabilisability_errors_carry_the_modes():
    with pytest.raises(StabilisabilityError) as info:
        design_from_params({**CUSTOM, "weight.numerator": [1.0, 0.0], "weight.denominator": [0.01, 1.0]})
    modes = info.value.details["uncontrollable_modes"]
    assert modes and all(abs(re) < 1e-6 and abs(im) < 1e-6 for re, im in modes)


@pytest.mark.parametrize("rolloff_s", [0.05, 0.01, 0.003, 0.001])
def test_a_fast_weight_roll_off_is_stabilisable(rolloff_s):
    """W = 5 (s + 2) / (s (τ s + 1)) cancels nothing whatever τ is. The PBH test blamed
    weight.numerator for τ <= 3 ms (an absolute tolerance on an unbalanced realisation);
    found by hls tune."""
    result = design_from_params(
        {
            **CUSTOM,
            "weight.numerator": [5.0, 10.0],
            "weight.denominator": [rolloff_s, 1.0, 0.0],
            "sample_time": 1e-5,
        }
    )
    assert result.gamma > 1.0


def test_reduced_order_equal_to_full_keeps_the_controller():
    result = design_from_params({"reduced_order": 4})
    assert result.reduction.system.nstates == 4
    assert result.reduction.error_bound == 0.0
    np.testing.assert_allclose(result.reduction.system.A, result.synthesis.controller.A)


def test_integer_inputs_where_floats_are_expected_are_accepted():
    as_int = design_from_params({"plant.viscous_friction_n_s_per_m": 5000, "q_sqrt": [4000, 50]})
    as_float = design_from_params({})
    assert as_int.gamma_min == pytest.approx(as_float.gamma_min, rel=1e-12)


def test_q_sqrt_full_matrix_and_diagonal_forms_agree():
    np.testing.assert_array_equal(
        q_sqrt_matrix([4000.0, 50.0], 2), q_sqrt_matrix([4000.0, 0.0, 0.0, 50.0], 2)
    )
    full = design_from_params({"q_sqrt": [4000.0, 0.0, 0.0, 50.0]})
    diagonal = design_from_params({})
    assert full.gamma_min == pytest.approx(diagonal.gamma_min, rel=1e-12)
    coupled = design_from_params({"q_sqrt": [4000.0, 10.0, 0.0, 50.0]})
    assert coupled.gamma_min != pytest.approx(diagonal.gamma_min, rel=1e-6)


def test_weight_realisation_matches_the_coefficients():
    w = weight_system([5.0, 10.0], [0.01, 1.0, 0.0])
    # Exact integrator pole (companion form) and W(j) from the polynomial ratio.
    assert 0.0 in np.linalg.eigvals(w.A)
    s = 1j * 3.0
    expected = (5 * s + 10) / (0.01 * s**2 + s)
    assert complex(w(s)) == pytest.approx(expected, rel=1e-12)
    static = weight_system([2.0], [4.0])
    assert static.nstates == 0 and float(static.D[0, 0]) == 0.5


def test_reduction_that_destabilises_is_refused_with_the_reason():
    # Found by search: with a heavier velocity weight, truncating C_inf to one state
    # leaves a complex pair of closed-loop poles in the right half plane.
    with pytest.raises(ReductionError) as info:
        design_from_params({"q_sqrt": [4000.0, 500.0], "reduced_order": 1})
    error = info.value
    assert error.parameter == "reduced_order"
    assert "destabilises" in str(error) and "Hankel singular values" in str(error)
    assert error.details["max_real_closed_loop_pole"] > 0.0
    # Order 2 of the same weights is stable (it crosses over at ~1.7e4 rad/s, so it needs
    # a faster sample rate than the default to pass the crossover rule).
    kept = design_from_params({"q_sqrt": [4000.0, 500.0], "reduced_order": 2, "sample_time": 1e-5})
    assert np.max(kept.continuous_closed_loop_poles.real) < 0.0
