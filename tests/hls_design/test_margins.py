"""The batched margin scan (hls_design.analysis) against the former one (bench.margins_reference).

The former algorithm (Brent per crossover, resolvent solved per point) is kept in the bench
as the reference; both must give the same margins to 1e-9 relative on every preset, for
the continuous loop, the sampled loop and the sampled loop with the computation delay.
The only allowed difference is the former scan's phase "crossover" at the Nyquist
frequency where L is zero up to rounding (the hold's zero at z = -1): noise, not a margin.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_design import analysis
from hls_design.design import design_from_params

from bench import margins_reference as reference

SCALARS = (
    "crossover_rad_s",
    "phase_margin_deg",
    "gain_margin_db",
    "lower_gain_margin_db",
    "phase_crossover_rad_s",
)
CASES = [
    {"weight.preset": "case1"},
    {"weight.preset": "case2"},
    {"weight.preset": "eq9"},
    {"weight.preset": "case2", "gamma_factor": 1.5},
    {"weight.preset": "eq9", "reduced_order": 4},
]


def _loops(result, module):
    discrete, sampled = result.feedback_discrete, result.sampled_plant
    grid_c = analysis.frequency_grid(result.plant, result.feedback_continuous)
    grid_d = analysis.frequency_grid(sampled, discrete)
    return {
        "continuous": (module.loop_gain_function(result.feedback_continuous, result.plant), grid_c),
        "sampled": (module.loop_gain_function(discrete, sampled), grid_d),
        "sampled, 1 sample delay": (module.loop_gain_function(discrete, sampled, 1), grid_d),
    }


def _close(new: float, old: float) -> bool:
    if not (math.isfinite(new) and math.isfinite(old)):
        return new == old or (math.isnan(new) and math.isnan(old))
    return abs(new - old) <= 1e-9 * abs(old)


def _without_nyquist_noise(crossovers, loop, grid):
    """Drop a crossover at the Nyquist end where |L| is rounding noise next to its neighbour."""
    end = abs(loop(grid[-1:])[0])
    neighbour = abs(loop(grid[-2:-1])[0])
    return tuple(
        w for w in crossovers if not (abs(w - grid[-1]) <= 1e-9 * grid[-1] and end <= 1e-9 * neighbour)
    )


@pytest.mark.parametrize("params", CASES, ids=lambda p: ",".join(f"{v}" for v in p.values()))
def test_batched_margins_equal_the_former_algorithm(params):
    result = design_from_params(params)
    new_loops, old_loops = _loops(result, analysis), _loops(result, reference)
    for name in new_loops:
        (new_loop, grid), (old_loop, _) = new_loops[name], old_loops[name]
        new = analysis.loop_margins(new_loop, grid)
        old = reference.loop_margins(old_loop, grid)
        for field in SCALARS:
            assert _close(getattr(new, field), getattr(old, field)), (name, field, new, old)
        np.testing.assert_allclose(
            new.gain_crossovers_rad_s, old.gain_crossovers_rad_s, rtol=1e-9, err_msg=name
        )
        np.testing.assert_allclose(
            new.phase_crossovers_rad_s,
            _without_nyquist_noise(old.phase_crossovers_rad_s, old_loop, grid),
            rtol=1e-9,
            err_msg=name,
        )


def test_modal_loop_response_equals_the_resolvent_solve():
    result = design_from_params({"weight.preset": "eq9"})
    for controller, plant in (
        (result.feedback_continuous, result.plant),
        (result.feedback_discrete, result.sampled_plant),
    ):
        grid = analysis.frequency_grid(plant, controller)
        new = analysis.loop_gain_function(controller, plant)(grid)
        old = reference.loop_gain_function(controller, plant)(grid)
        if controller.dt:
            # The hold's zero at z = -1 (the grid's end): both are rounding noise there.
            assert abs(new[-1]) <= 1e-9 * abs(old[-2]) and abs(old[-1]) <= 1e-9 * abs(old[-2])
            new, old = new[:-1], old[:-1]
        # Measured: < 1e-12 (the modal sum's cancellation at 1e7 rad/s, continuous).
        assert np.max(np.abs(new - old) / np.abs(old)) < 1e-11


def test_ill_conditioned_modes_fall_back_to_the_resolvent():
    import control as ct

    # A Jordan block (defective A): the modal sum is not defined, the solve is.
    system = ct.ss([[-1.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    omega = np.logspace(-2, 2, 50)
    np.testing.assert_allclose(
        analysis._response_evaluator(system)(omega), analysis.frequency_response(system, omega), rtol=1e-13
    )


def test_refinement_reaches_the_root_tolerance():
    # L = 1 / (j w): |L| = 1 at w = 1, phase margin 90 degrees. L = 2 / (1 + j w)^3: phase
    # -180 degrees at w = sqrt(3), where |L| = 2 / 8.
    def loop(omega):
        s = 1j * np.asarray(omega, dtype=float)
        return np.where(np.abs(s) > 0, 1.0 / s, 0.0)

    grid = np.logspace(-2.05, 2, 241)  # no grid point on a root
    margins = analysis.loop_margins(loop, grid)
    assert margins.crossover_rad_s == pytest.approx(1.0, rel=1e-11)
    assert margins.phase_margin_deg == pytest.approx(90.0, rel=1e-11)

    def third_order(omega):
        s = 1j * np.asarray(omega, dtype=float)
        return 2.0 / (1.0 + s) ** 3

    margins = analysis.loop_margins(third_order, grid)
    assert margins.phase_crossover_rad_s == pytest.approx(math.sqrt(3.0), rel=1e-11)
    assert margins.gain_margin_db == pytest.approx(-20 * math.log10(2.0 / 8.0), rel=1e-11)
