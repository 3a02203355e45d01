"""hls tune's core without ROS: the search space, the spec's validation, the worst case, the
objective and constraints, and the Pareto front."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_bringup.sweep import base_parameters_for
from hls_design.design import design_from_params
from hls_tools.tune.errors import TuneSpecError
from hls_tools.tune.evaluate import NOMINAL, CaseFactory, evaluate_design, worst_case
from hls_tools.tune.results import pareto_front
from hls_tools.tune.space import design_overrides, weight_factors
from hls_tools.tune.spec import Constraint, constraint_values, objective_value, parse_tune_spec
from hls_tools.tune.study import record_outcome

BASE = base_parameters_for([])


def _document(**extra):
    document = {
        "base": {"case": "case2"},
        "scenarios": ["step"],
        "parameters": {"gamma_factor": {"uniform": [1.05, 1.4]}},
        "uncertainty": {"grid": {"ballscrew_sim.friction.static_n": [100.0, 150.0]}},
        "objective": [{"scenario": "step", "metric": "overshoot_pct"}],
        "constraints": {"phase_margin_deg": {"min": 45.0}},
        "budget": {"trials": 4},
        "baselines": ["pid"],
    }
    document.update(extra)
    return document


def _spec(**extra):
    return parse_tune_spec(_document(**extra), BASE, "tune.yaml")


# -- the search space ----------------------------------------------------------------------
def test_the_weight_factors_are_read_off_case_2s_weight_and_written_back():
    params = dict(BASE("case2", "step")[1]["design_node"])
    k, z, tau = weight_factors(params)
    assert (k, z, tau) == pytest.approx((5.0, 2.0, 0.01))
    overrides = design_overrides({"weight.zero_rad_s": 4.0, "q_sqrt[1]": 80.0}, params)
    assert overrides == {
        "weight.preset": "custom",
        "weight.numerator": [5.0, 20.0],
        "weight.denominator": [0.01, 1.0, 0.0],
        "q_sqrt": [4000.0, 80.0],
    }
    # The same W written as factors designs the same controller as the preset.
    same = design_overrides({"weight.gain": 5.0, "weight.zero_rad_s": 2.0, "weight.rolloff_s": 0.01}, params)
    a = design_from_params({**params, **same}).controller_discrete
    b = design_from_params(params).controller_discrete
    for x, y in zip((a.A, a.B, a.C, a.D), (b.A, b.B, b.C, b.D)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-9, atol=1e-12)


def test_a_weight_of_another_form_needs_all_three_factors():
    params = dict(BASE("case1", "step")[1]["design_node"])
    with pytest.raises(TuneSpecError, match="is not k"):
        design_overrides({"weight.gain": 3.0}, params)
    full = design_overrides({"weight.gain": 3.0, "weight.zero_rad_s": 1.0, "weight.rolloff_s": 0.02}, params)
    assert full["weight.numerator"] == [3.0, 3.0]


# -- the spec ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "extra, message",
    [
        (
            {"parameters": {"gama_factor": {"uniform": [1.05, 1.4]}}},
            "is not a design parameter (did you mean 'gamma_factor'?)",
        ),
        ({"parameters": {"gamma_factor": {"uniform": [1.4, 1.05]}}}, "needs low < high"),
        (
            {"parameters": {"gamma_factor": {"uniform": [0.9, 1.4]}}},
            "parameters.gamma_factor: 0.9 is refused by the design node",
        ),
        ({"parameters": {"q_sqrt[2]": {"uniform": [1.0, 2.0]}}}, "0 <= i < 2"),
        ({"parameters": {"weight.preset": {"uniform": [1.0, 2.0]}}}, "is not a number"),
        ({"parameters": {"two_dof.rho": {"lognormal": [1.0, 2.0]}}}, "is not a range (did you mean"),
        (
            {"objective": [{"scenario": "ramp", "metric": "overshoot_pct"}]},
            "must be one of the spec's scenarios",
        ),
        ({"objective": [{"scenario": "step", "metric": "overshoot"}]}, "did you mean 'overshoot_pct'"),
        ({"constraints": {"phase_margin": {"min": 45.0}}}, "did you mean 'phase_margin_deg'"),
        ({"constraints": {"phase_margin_deg": {"min": 50.0, "max": 40.0}}}, "needs min <= max"),
        ({"constraints": {"discrete_closed_loop_stable": False}}, "can only be true"),
        ({"uncertainty": {"grid": {"design_node.gamma_factor": [1.1]}}}, "the tuner's to choose"),
        (
            {"uncertainty": {"grid": {"ballscrew_sim.friction.static": [100.0]}}},
            "did you mean 'friction.static_n'",
        ),
        ({"budget": {"trials": 0}}, "budget.trials: must be an integer >= 1"),
        ({"baselines": ["case3"]}, "unknown case 'case3'"),
        ({"objectve": []}, "is not a top-level key (did you mean 'objective'?)"),
    ],
)
def test_a_bad_spec_is_refused_before_anything_runs_with_the_key_named(extra, message):
    with pytest.raises(TuneSpecError, match=None) as info:
        _spec(**extra)
    assert message in str(info.value), str(info.value)


def test_plants_the_simulator_refuses_are_an_error_unless_dropped():
    grid = {
        "ballscrew_sim.friction.static_n": [80.0, 160.0],
        "ballscrew_sim.friction.coulomb_n": [60.0, 120.0],
    }
    spec = _spec(uncertainty={"grid": grid})
    with pytest.raises(Exception, match="drop_refused_plants"):
        CaseFactory(spec, BASE).plants("case2", "step")
    factory = CaseFactory(_spec(uncertainty={"grid": grid, "drop_refused_plants": True}), BASE)
    plants = factory.plants("case2", "step")
    # The nominal plant, then (80, 60), (160, 60), (160, 120): (80, 120) has Fs < Fc.
    assert [p.values.get("plant") for p in plants][0] == NOMINAL
    assert len(plants) == 4 and len(factory.dropped["step"]) == 1
    assert "Fs = 80.0 N must be >= the Coulomb friction Fc = 120.0 N" in factory.dropped["step"][0]


# -- worst case, objective and constraints ---------------------------------------------------
def test_the_worst_case_is_the_largest_magnitude_and_a_metric_never_reached_is_infinite():
    rows = {
        "step": [
            {
                "plant": NOMINAL,
                "overshoot_pct": 0.1,
                "peak_current_a": -1.5,
                "time_within_tolerance_s": 0.05,
                "tracking_error_p2p_m": None,
            },
            {
                "plant": "a",
                "overshoot_pct": 0.4,
                "peak_current_a": 1.2,
                "time_within_tolerance_s": math.nan,
                "tracking_error_p2p_m": None,
            },
        ],
        "ramp": [
            {"plant": NOMINAL, "tracking_error_p2p_m": 3e-6, "peak_current_a": 0.3, "overshoot_pct": None},
            {
                "plant": "a",
                "tracking_error_p2p_m": 5e-6,
                "peak_current_a": -0.4,
                "overshoot_pct": None,
                "diverged": True,
            },
        ],
    }
    worst = worst_case(rows)
    assert worst["step.overshoot_pct"] == 0.4
    assert worst["step.peak_current_a"] == 1.5 and worst["*.peak_current_a"] == 1.5
    assert worst["step.time_within_tolerance_s"] == math.inf
    assert worst["nominal.step.time_within_tolerance_s"] == 0.05
    assert worst["ramp.tracking_error_p2p_m"] == 5e-6
    assert "ramp.overshoot_pct" not in worst and "step.tracking_error_p2p_m" not in worst
    assert (worst["cases"], worst["diverged"], worst["errors"]) == (4, 1, 0)


def test_a_step_that_never_settles_counts_its_whole_run_as_the_time_to_settle():
    rows = {
        "step": [
            {"plant": NOMINAL, "reference_kind": "step", "duration_s": 2.0, "time_within_tolerance_s": 0.05},
            {"plant": "a", "reference_kind": "step", "duration_s": 2.0, "time_within_tolerance_s": math.nan},
        ]
    }
    worst = worst_case(rows)
    assert worst["step.time_within_tolerance_s"] == 2.0  # finite: the sampler can learn from it
    assert worst["nominal.step.time_within_tolerance_s"] == 0.05


def test_the_worst_case_of_a_yes_no_metric_is_how_many_cases_say_yes():
    rows = {
        "step": [
            {"plant": NOMINAL, "hunting": False, "positioning_state": "settled"},
            {"plant": "a", "hunting": True, "positioning_state": "hunting"},
            {"plant": "b", "hunting": True, "positioning_state": "hunting"},
        ],
        "ramp": [{"plant": NOMINAL, "hunting": None}, {"plant": "a", "hunting": True}],
    }
    worst = worst_case(rows)
    assert worst["step.hunting"] == 2.0 and worst["ramp.hunting"] == 1.0
    assert worst["*.hunting"] == 3.0 and worst["nominal.step.hunting"] == 0.0
    assert not any("positioning_state" in key for key in worst)  # a named state has no worst


def test_objective_and_constraint_violations():
    spec = _spec(
        objective=[
            {"scenario": "step", "metric": "overshoot_pct", "weight": 2.0},
            {"scenario": "step", "metric": "iae", "scale": 1e-6},
        ],
        constraints={
            "phase_margin_deg": {"min": 45.0},
            "peak_current_a": {"max": 2.0},
            "crossover_fraction_of_nyquist": {"max": 0.2},
            "discrete_closed_loop_stable": True,
        },
    )
    worst = {"step.overshoot_pct": 0.25, "step.iae": 3e-6, "*.peak_current_a": 2.5}
    assert objective_value(spec.objective, worst) == pytest.approx(2 * 0.25 + 3.0)
    analysis = {
        "phase_margin_deg": 50.0,
        "crossover_rad_s": 0.25 * math.pi / 1e-4,
        "discrete_closed_loop_stable": False,
    }
    violations = constraint_values(spec.constraints, analysis, worst, 1e-4)
    assert violations["phase_margin_deg"] == pytest.approx(-5.0)
    assert violations["peak_current_a"] == pytest.approx(0.5)
    assert violations["crossover_fraction_of_nyquist"] == pytest.approx(0.05)
    assert violations["discrete_closed_loop_stable"] == 1.0
    assert Constraint("ncf_margin", 0.3).violation(None) == 1.0


def test_the_pareto_front_keeps_exactly_the_non_dominated_points():
    points = [(1.0, 5.0, 1.0), (2.0, 2.0, 1.0), (3.0, 3.0, 1.0), (2.0, 2.0, 0.5), (5.0, 1.0, 2.0)]
    # (3, 3, 1) is dominated by (2, 2, 1) and (2, 2, 0.5); (2, 2, 1) by (2, 2, 0.5).
    assert pareto_front(points) == [0, 3, 4]


# -- a design over the plants ---------------------------------------------------------------
def test_a_trial_runs_the_nominal_plant_and_the_uncertainty_set_and_records_its_margins():
    spec = _spec()
    factory = CaseFactory(spec, BASE)
    cases = factory.cases({"gamma_factor": 1.2})
    assert cases.design_params["gamma_factor"] == 1.2
    outcome = evaluate_design(cases)
    rows = outcome["rows"]["step"]
    assert [r["plant"] for r in rows][0] == NOMINAL and len(rows) == 3
    assert [r.get("ballscrew_sim.friction.static_n") for r in rows] == [None, 100.0, 150.0]
    # The margins are the design node's, at the nominal plant.
    served = design_from_params(cases.design_params).served_parameters()
    assert outcome["analysis"]["phase_margin_deg"] == served["analysis.phase_margin_deg"]
    record = record_outcome(spec, {"gamma_factor": 1.2}, {"gamma_factor": 1.2}, outcome, 1e-4, 0.0)
    assert record.objective == pytest.approx(max(abs(r["overshoot_pct"]) for r in rows))
    assert record.constraints["phase_margin_deg"] == pytest.approx(45.0 - served["analysis.phase_margin_deg"])
    # A design the synthesis refuses is a failed trial that says why, not a crash.
    too_fast = design_overrides({"weight.gain": 500.0}, cases.design_params)
    failed = evaluate_design(factory.cases(too_fast))
    record = record_outcome(spec, {"weight.gain": 500.0}, too_fast, failed, 1e-4, 0.0)
    assert record.objective is None and not record.feasible
    assert "design failed" in record.attrs["error"] and "max_crossover_fraction" in record.attrs["error"]
