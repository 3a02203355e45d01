"""The 2-DOF design through the design pipeline: the published controller, its checks, and
the step it gives on the simulated table (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_controller.gains import INPUT_LAYOUTS, ControllerGains
from hls_design import DesignError, design_from_params
from hls_design.two_dof import DESIGN_PRESETS
from hls_tools import metrics as m
from hls_tools.closed_loop import simulate_closed_loop


@pytest.fixture(scope="module")
def two_dof():
    return design_from_params(DESIGN_PRESETS["case2_2dof"])


@pytest.fixture(scope="module")
def one_dof():
    return design_from_params({"weight.preset": "case2"})


def _step(result, seconds: float = 1.0):
    n = int(round(seconds / 1e-4))
    r = np.full(n, 0.05)
    r[100:] += 1e-3
    out = simulate_closed_loop(ControllerGains.from_design(result), PlantParameters(), r)
    return out, m.step_metrics(out["t_s"], out["true_position_m"], r)


def test_the_published_controller_takes_the_four_inputs_the_runtime_feeds(two_dof):
    served = two_dof.served_parameters()
    assert served["controller.n_inputs"] == 4
    assert two_dof.input_names == INPUT_LAYOUTS[4]
    assert served["analysis.gamma"] == pytest.approx(two_dof.two_dof.synthesis.gamma)
    assert two_dof.to_dict()["two_dof"]["model_matching_error"] < 0.1


def test_the_feedback_keeps_the_margins_the_issue_asks_for(two_dof):
    cm = two_dof.continuous_margins
    assert cm.phase_margin_deg >= 45.0 and cm.gain_margin_db >= 6.0
    assert two_dof.ncf_margin_reduced >= 0.3
    assert two_dof.discrete_closed_loop_stable
    assert cm.crossover_rad_s <= 0.2 * np.pi / 1e-4
    assert np.all(two_dof.continuous_closed_loop_poles.real < 0.0)


def test_a_disabled_block_leaves_the_1dof_design_unchanged(one_dof):
    other = design_from_params({"weight.preset": "case2", "two_dof.rho": 7.0, "two_dof.reduced_order": 3})
    assert other.two_dof is None
    np.testing.assert_array_equal(
        np.asarray(other.controller_discrete.B), np.asarray(one_dof.controller_discrete.B)
    )
    assert other.served_parameters() == one_dof.served_parameters()


def test_the_2dof_step_is_fast_without_overshoot_and_reaches_the_encoders_tolerance(two_dof, one_dof):
    """Friction on (Fs 100 N): Case 2 needs about 0.7 s to stay within ±1 µm; the 2-DOF design
    follows its 300 rad/s reference model to 2 % in about 20 ms, with no overshoot beyond
    ±1 µm and within the current limit."""
    out2, step2 = _step(two_dof)
    _, step1 = _step(one_dof)
    assert step2.overshoot_pct * 1e-3 / 100.0 <= 1e-6  # overshoot within 1 µm
    assert step2.settling_time_s < 0.5 * step1.settling_time_s
    assert step2.time_within_tolerance_s < 0.2 < step1.time_within_tolerance_s
    assert np.max(np.abs(out2["command_a"])) < 2.0


def test_truncating_the_2dof_controller_is_checked(two_dof):
    four = design_from_params({**DESIGN_PRESETS["case2_2dof"], "two_dof.reduced_order": 4})
    assert four.reduction.order == 4 and four.two_dof.model_matching_error < 0.1
    with pytest.raises(DesignError, match="two_dof.reduced_order"):
        design_from_params({**DESIGN_PRESETS["case2_2dof"], "two_dof.reduced_order": 7})


@pytest.mark.parametrize(
    "params, parameter",
    [
        ({"two_dof.enabled": "yes"}, "two_dof.enabled"),
        ({"two_dof.enabled": True, "two_dof.rho": -1.0}, "two_dof.rho"),
        (
            {"two_dof.enabled": True, "two_dof.reference_model.damping": 0.0},
            "two_dof.reference_model.damping",
        ),
        ({"two_dof.enabled": True, "plant.outputs": "position", "q_sqrt": [4000.0]}, "two_dof.enabled"),
    ],
)
def test_bad_2dof_parameters_are_refused_naming_them(params, parameter):
    with pytest.raises(DesignError) as info:
        design_from_params({"weight.preset": "case2", **params})
    assert info.value.parameter == parameter
